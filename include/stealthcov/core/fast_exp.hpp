#pragma once
// exp(x) for x ≤ 0 in plain arithmetic that the compiler vectorises (no libm call in the loop):
// x = n ln2 + r with |r| ≤ ln2/2, e^r by a degree-11 Taylor polynomial (relative error < 1e−14),
// 2^n assembled in the exponent bits. Arguments below −708 return 0 (the double would be
// subnormal or zero anyway, and callers only use such values as "negligible"). The rounding
// trick needs strict IEEE evaluation order: never compile it with -fassociative-math.
#include <bit>
#include <cstdint>

namespace stealthcov::core {

[[gnu::always_inline]] inline double fast_exp(double x) {
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kShifter = 0x1.8p52;  // adding it rounds to an integer held in the low bits
  const bool underflow = x < -708.0;
  x = underflow ? -708.0 : x;
  const double shifted = x * kLog2e + kShifter;
  const double n = shifted - kShifter;
  const double r = (x - n * kLn2Hi) - n * kLn2Lo;
  double p = 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  // The low bits of `shifted` hold n; (n + 1023) << 52 is 2^n as a double.
  const std::uint64_t scale_bits = (std::bit_cast<std::uint64_t>(shifted) + 1023u) << 52;
  const double result = p * std::bit_cast<double>(scale_bits);
  return underflow ? 0.0 : result;
}

// exp(x) for x ≤ 0 in float32, the same scheme with 16 lanes per AVX-512 register: ln2 split
// in two (Cody–Waite) so that r is exact to float rounding, e^r = 1 + r + r² p(r) with Cephes'
// degree-5 minimax p, relative error < 1.2e−7 (2 ulp) over [−87, 0] (FastExp.MatchesStdExpOverItsDomain).
// Arguments below −87 return 0: 2^n would leave float's normal range, and e^−87 ≈ 1.6e−38.
[[gnu::always_inline]] inline float fast_exp(float x) {
  constexpr float kLog2e = 1.44269504f;
  constexpr float kLn2Hi = 0.693359375f;  // 8 significant bits: n · kLn2Hi is exact
  constexpr float kLn2Lo = -2.12194440e-4f;
  constexpr float kShifter = 0x1.8p23f;
  const bool underflow = x < -87.0f;
  x = underflow ? -87.0f : x;
  const float shifted = x * kLog2e + kShifter;
  const float n = shifted - kShifter;
  const float r = (x - n * kLn2Hi) - n * kLn2Lo;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * (r * r) + r + 1.0f;
  // The low bits of `shifted` hold n; (n + 127) << 23 is 2^n as a float.
  const std::uint32_t scale_bits = (std::bit_cast<std::uint32_t>(shifted) + 127u) << 23;
  const float result = p * std::bit_cast<float>(scale_bits);
  return underflow ? 0.0f : result;
}

}  // namespace stealthcov::core
