#pragma once
// Step 2 of SPEC section 8 over the whole grid: f2, f1, the partition V_i, k, φ̇, J and the
// performance rows b_i, β_i, c_i of section 5, with the φ update of section 4 fused into the same
// pass over memory.
//
// The pass is organised by position cell: everything that depends only on the position
// (r, ‖r‖, r̂, c1, ρ and their factor of f1, for every drone and for ḡ) is computed once per
// position, and only c2 and the direction factor per direction bin. The gradient sums of β are
// factored the same way: Σ_b w f1 ∇f1 = (position terms)·Σ_b w f1 + Π/‖r‖ · Σ_b w f1 (1−c2)/σ2² d_b.
#include <cstdint>
#include <vector>

#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance.hpp"
#include "stealthcov/core/sensing.hpp"
#include "stealthcov/core/swarm.hpp"

namespace stealthcov::core {

struct PerformanceParams {
  double gamma = 4e-4;      // γ: required decay rate of J
  double alpha_gain = 1.0;  // a in α(b) = a·b
};

struct DroneCoverage {
  std::int64_t cells = 0;         // |V_i|
  double cost = 0.0;              // J_i
  double importance_decay = 0.0;  // I_i = −J̇_i
  double b = 0.0;                 // b_i = I_i − |V_i| γ/m
  Vector5 beta = Vector5::Zero(); // β_i = ∂b_i/∂g_i (ḡ held fixed)
  double c = 0.0;                 // c_i: the row reads β_iᵀ u_ai ≥ c_i
};

struct CoverageEvaluation {
  double cost = 0.0;       // J at the evaluated state (before any φ update)
  double cost_rate = 0.0;  // J̇ = (1/m) Σ φ̇ with the drones at rest
  std::vector<DroneCoverage> drones;
};

struct CoverageParams {
  SensingParams sensing;
  ImportanceParams importance;
  PerformanceParams performance;
};

class CoverageEvaluator {
 public:
  CoverageEvaluator(const CellGrid& grid, const CoverageParams& params);

  const CellGrid& grid() const { return grid_; }
  const CoverageParams& params() const { return params_; }

  // Evaluates the state: f2 from the average pose (zero where it is degenerate), f1 from every
  // drone. When advance_dt > 0, also replaces φ by its exact update over advance_dt with k frozen
  // at this state (step 5 of section 8); the returned figures are those of the state before it.
  void evaluate(const Swarm& swarm, const AveragePose& average, ImportanceField& phi,
                double advance_dt, CoverageEvaluation& out);

 private:
  struct DroneSums {
    std::int64_t cells = 0;
    double phi = 0.0;
    double phi_rate = 0.0;
    double k2_phi_rate = 0.0;
    Vector5 weighted_gradient = Vector5::Zero();  // Σ_{j∈V_i} w_j ∇f1(g_i, h_j)
  };
  struct ViewerAtPosition {
    Vector3 r_hat;
    double dist, c1, rho, position_factor;
  };

  void view_position(const Vector3& cell_center, const Vector3& viewer, const Vector3& axis,
                     double inv_two_s1, double inv_two_s3, ViewerAtPosition& out) const;

  const CellGrid& grid_;
  CoverageParams params_;
  // Per-evaluation buffers, sized once per swarm size.
  std::vector<ViewerAtPosition> drone_views_;
  std::vector<double> f1_;
  std::vector<double> direction_factor_;   // Σ_b w f1 for the current position, per drone
  std::vector<Vector3> direction_moment_;  // Σ_b w f1 (1−c2)/σ2² d_b
  std::vector<DroneSums> sums_;
  std::vector<Vector3> axes_, positions_;
};

}  // namespace stealthcov::core
