#pragma once
// Step 2 of SPEC section 8 over the whole grid: f2, f1, the partition V_i, k, φ̇, J and the
// performance rows b_i, β_i, c_i of section 5, with the φ update of section 4 fused into the same
// pass over memory.
//
// The pass is organised by position cell: everything that depends only on the position
// (r, ‖r‖, r̂, c1, ρ and their factor of f1, for every drone and for ḡ) is computed once per
// position, and only c2 and the direction factor per direction bin. The gradient sums of β are
// factored the same way: Σ_b w f1 ∇f1 = (position terms)·Σ_b w f1 + Π/‖r‖ · Σ_b w f1 (1−c2)/σ2² d_b.
//
// Work is bounded two ways.
// - Ownership pruning (exact): f1 = exp(−P_i − Q_i(b)) with a position part P_i and a direction part
//   Q_i(b) ∈ [0, 2/σ2²]. A drone whose P_i exceeds the best P by more than 2/σ2² can own no cell
//   of that position and is skipped; tiles of positions are screened with distance bounds, so the
//   drones are never all visited per position. The owner is the argmax of the exponent, ties to
//   the lowest index (errata E5), also where every f1 underflows to 0 in double.
// - Culling (bounded, `EvaluationParams::culling`): a cell with f1 < ε for its owner and f2 < ε has
//   |k| < ε, so its |φ̇| ≤ δε², its share of β is O(ε²) and its φ moves by at most δε²dt; such
//   cells only count towards |V_i| and J_i, and positions where every viewer's position factor is
//   below ε are not visited per direction at all unless two drones compete for them.
#include <cstdint>
#include <memory>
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

struct EvaluationParams {
  bool culling = true;
  double cull_epsilon = 1e-10;  // ε of the culling bound
  int threads = 0;             // worker threads; 0 = every core
  // The per-direction terms in float32, 16 lanes per AVX-512 register, with every sum over cells
  // still in double: b, c, β agree with the double pass to ~1e−6 relative (coverage.cpp), J exactly.
  bool float_lanes = false;
};

struct CoverageParams {
  SensingParams sensing;
  ImportanceParams importance;
  PerformanceParams performance;
  EvaluationParams evaluation;
};

// How much of the grid the last evaluation visited per direction bin (the sum of its tiles' counts).
struct EvaluationStatistics {
  std::int64_t positions = 0;
  std::int64_t positions_active = 0;          // some viewer above ε: full per-direction pass
  std::int64_t positions_partition_only = 0;  // several owners possible: argmax pass only
  // The work of the pass in direction bins, padding to a multiple of 8 included where a kernel
  // sweeps it (for a flop count per step: scripts/roofline.py):
  std::int64_t bins_folded = 0;   // Σ over positions with owners to find: viewers × bins
  std::int64_t bins_summed = 0;   // Σ over active positions: owners × bins of their sums
  std::int64_t bins_counted = 0;  // Σ over partition-only positions: owners × bins counted

  EvaluationStatistics& operator+=(const EvaluationStatistics& part) {
    positions += part.positions;
    positions_active += part.positions_active;
    positions_partition_only += part.positions_partition_only;
    bins_folded += part.bins_folded;
    bins_summed += part.bins_summed;
    bins_counted += part.bins_counted;
    return *this;
  }
};

class CoverageEvaluator {
 public:
  CoverageEvaluator(const CellGrid& grid, const CoverageParams& params);
  ~CoverageEvaluator();
  CoverageEvaluator(const CoverageEvaluator&) = delete;
  CoverageEvaluator& operator=(const CoverageEvaluator&) = delete;

  const CellGrid& grid() const;
  const CoverageParams& params() const;
  const EvaluationStatistics& statistics() const;

  // Evaluates the state: f2 from the average pose (zero where it is degenerate), f1 from every
  // drone. When advance_dt > 0, also replaces φ by its exact update over advance_dt with k frozen
  // at this state (step 5 of section 8); the returned figures are those of the state before it.
  // The result does not depend on the number of threads: each tile of positions is summed by one
  // thread and the tiles are added in a fixed order.
  void evaluate(const Swarm& swarm, const AveragePose& average, ImportanceField& phi,
                double advance_dt, CoverageEvaluation& out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stealthcov::core
