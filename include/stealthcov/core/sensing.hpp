#pragma once
// Sensing performance f1, f2 and the analytic gradient of f1 (SPEC section 3), for one cell.
// The per-step evaluation over the whole grid (coverage.hpp) factors the same formulas by
// position cell; these single-cell forms are the definition it is tested against.
#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

struct SensingParams {
  double distance = 1.4;           // D
  double sigma_axis = 0.15;        // σ1
  double sigma_direction = 0.15;   // σ2
  double sigma_distance = 0.3;     // σ3
  double sigma_bar_axis = 0.12;    // σ̄1
  double sigma_bar_direction = 0.12;  // σ̄2
};

inline constexpr double kMinViewDistance = 1e-9;

// ln f1(g_i, h_j): finite wherever f1 is defined, −∞ where ‖r‖ < kMinViewDistance. The partition
// compares these (errata E5): f1 itself underflows to 0 beyond ~13 m.
double sensing_f1_exponent(const SensingParams& params, const Vector3& position, const Vector3& axis,
                           const Vector3& cell_center, const Vector3& cell_direction);

// f1(g_i, h_j) for a viewer at `position` with optical axis `axis`, cell centre q, direction d.
double sensing_f1(const SensingParams& params, const Vector3& position, const Vector3& axis,
                  const Vector3& cell_center, const Vector3& cell_direction);

// f2(ḡ, h_j): the virtual viewer, widths σ̄1, σ̄2, no distance term.
double sensing_f2(const SensingParams& params, const Vector3& position, const Vector3& axis,
                  const Vector3& cell_center, const Vector3& cell_direction);

// ∇_{g_i} f1 = (∂/∂p, ∂/∂θh, ∂/∂θv) for a drone pose (x, y, z, θh, θv).
Vector5 sensing_f1_gradient(const SensingParams& params, const Vector5& pose,
                            const Vector3& cell_center, const Vector3& cell_direction);

}  // namespace stealthcov::core
