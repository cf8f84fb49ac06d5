#pragma once
// Step 3 of SPEC section 8: the quadratic programs of section 6 that turn the coverage rows into
// the autonomous input U_a, under safety (hard), stealth (hard while feasible) and performance
// (soft), with the fallbacks of sections 6–7.
#include <memory>
#include <span>
#include <vector>

#include "stealthcov/core/coverage.hpp"
#include "stealthcov/core/safety.hpp"
#include "stealthcov/core/stealth.hpp"
#include "stealthcov/core/swarm.hpp"
#include "stealthcov/qp/goldfarb_idnani.hpp"

namespace stealthcov::core {

struct ControllerParams {
  SafetyParams safety;
  StealthParams stealth;
  double slack_weight = 1e4;  // w_s
};

enum class ControlOutcome {
  Optimal,         // the hard problem solved to optimality
  StealthRelaxed,  // stealth as a penalty: the average moved as close to the command as it could
  Fallback,        // no QP reached optimality: the least input that is safe
};

const char* to_string(ControlOutcome outcome);

struct ControlDecision {
  // u_h', the command the swarm's average follows (`paper`, `exact`: the QP's choice, the
  // command itself wherever the swarm can follow it; `off`: the command).
  Vector5 applied_command = Vector5::Zero();
  Vector human_input;       // U_h (5n): the mode's mapping of u_h' (`off`: of u_h, clipped per drone)
  Vector autonomous_input;  // U_a (5n)
  Vector slacks;            // s (n): how much each performance row was relaxed
  ControlOutcome outcome = ControlOutcome::Optimal;
  bool human_clipped = false;    // the command was not applied in full: u_h' ≠ u_h (`off`: a drone's share was clipped)
  bool degenerate_axis = false;  // ‖s‖ < 1e−6: no orientation stealth was possible
  int orientation_rank = 0;      // rank of the basis Q
  qp::QpStatus qp_status = qp::QpStatus::Optimal;  // of the solve applied, else of the last one tried
  int qp_iterations = 0;         // over all solves of the step
  double kkt_residual = 0.0;     // of the solution applied (0 for the fallback)

  Vector total_input() const { return human_input + autonomous_input; }
};

// The controller's mutable side (Crocoddyl's data, as CoverageEvaluation is the coverage pass'):
// the decision it writes and every buffer a step needs (the Jacobian and its SVDs, the command map,
// the stealth rows, one QP with its solver and warm start per stage, the per-drone QPs of `off`).
// Created once per swarm size by StealthController::create_data, sized there for every stage's QP
// (with an orientation basis of rank 2), and reused: a step allocates nothing. Only a step where
// the orientation rank changes resizes the equality rows, and the paper's deleted-column projector
// (errata E2, a demonstration) allocates.
class ControllerData {
 public:
  ControllerData(ControllerData&&) noexcept;
  ControllerData& operator=(ControllerData&&) noexcept;
  ~ControllerData();

  Index num_drones() const;

  ControlDecision decision;  // of the last compute

  struct Workspace;  // defined where it is used, in controller.cpp

 private:
  friend class StealthController;
  explicit ControllerData(std::unique_ptr<Workspace> workspace);
  std::unique_ptr<Workspace> workspace_;
};

// The model: parameters only. compute() is const, so one controller serves any number of data
// objects (one per swarm or per thread).
class StealthController {
 public:
  explicit StealthController(const ControllerParams& params);

  const ControllerParams& params() const { return params_; }

  ControllerData create_data(Index num_drones) const;

  // Writes data.decision. The virtual drone supplies θ̄ for the exact mapping and its own safety
  // limits for u_h'; `human_command` is u_h after the deadman, saturation and the virtual drone's
  // own safety clip. Throws std::invalid_argument when data was made for another swarm size.
  void compute(ControllerData& data, const Swarm& swarm, const AveragePose& average,
               const VirtualDrone& virtual_drone, const Vector5& human_command,
               const CoverageEvaluation& coverage, StealthMode mode) const;

 private:
  ControllerParams params_;
};

// The two ways of writing the stealthy performance QP without safety and slack (section 6):
// the paper's min ‖U_c‖² s.t. B A U_c ≥ C, applied as U_a = A U_c*, and the equality form
// min ‖U_a‖² s.t. Vᵀ U_a^p = 0, Qᵀ U_a^θ = 0, B U_a ≥ C. They give the same U_a.
struct PerformanceOnlyInputs {
  qp::QpStatus paper_status = qp::QpStatus::InvalidInput;
  qp::QpStatus equality_status = qp::QpStatus::InvalidInput;
  Vector paper_form;
  Vector equality_form;
};
PerformanceOnlyInputs solve_performance_only(const Swarm& swarm, const AveragePose& average,
                                             const CoverageEvaluation& coverage,
                                             double rank_tolerance);

}  // namespace stealthcov::core
