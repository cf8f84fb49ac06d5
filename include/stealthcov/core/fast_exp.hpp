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

}  // namespace stealthcov::core
