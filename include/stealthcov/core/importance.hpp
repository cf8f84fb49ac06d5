#pragma once
// Importance indices φ (SPEC section 4): storage, dynamics and the exact update over a step.
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

namespace stealthcov::core {

enum class ObserverRule {
  Best,          // k = f2 − max_i f1_i (default)
  PaperLiteral,  // k = f2 − min_i f1_i, the paper's literal formula (errata E1)
};

struct ImportanceParams {
  double delta = 0.5;    // δ
  double initial = 1.0;  // φ0
  ObserverRule observer = ObserverRule::Best;
};

// φ_j ∈ [0, 1] for every cell, stored as float32 (sums are accumulated in double).
struct ImportanceField {
  std::vector<float> values;

  ImportanceField() = default;
  ImportanceField(std::int64_t num_cells, double initial)
      : values(static_cast<std::size_t>(num_cells), static_cast<float>(initial)) {}
  std::int64_t size() const { return static_cast<std::int64_t>(values.size()); }
  double mean() const;  // J
};

// φ̇ = δ k² ((k + 1)/2 − φ), in double (the reference) or float (the coverage pass's lanes).
template <class Real>
[[gnu::always_inline]] inline Real importance_rate(Real delta, Real k, std::type_identity_t<Real> phi) {
  return delta * k * k * (Real(0.5) * (k + Real(1)) - phi);
}

// φ⁺ = φ* + (φ − φ*)·exp(−δ k² dt), φ* = (k + 1)/2: exact for k frozen over the step.
inline double importance_step(double delta, double k, double phi, double dt) {
  const double target = 0.5 * (k + 1.0);
  return target + (phi - target) * std::exp(-delta * k * k * dt);
}

}  // namespace stealthcov::core
