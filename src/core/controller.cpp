#include "stealthcov/core/controller.hpp"

#include <algorithm>
#include <cmath>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

constexpr double kMinRowNorm = 1e-12;  // performance rows with ‖β_i‖ below this are dropped
// m/s, rad/s: misses of the input limits, the barriers or the stealth rows beyond this are not the
// solver's rounding but a wrong answer.
constexpr double kInputTolerance = 1e-9;
constexpr Index kPositionDofs = 3;
constexpr Index kAngleDofs = 2;
constexpr Index kPitchDof = 4;
constexpr Index kBarrierDofs[] = {0, 1, 2, kPitchDof};  // x, y, z and the gimbal pitch
constexpr Index kNumBarrierDofs = 4;

Index var(Index drone, Index dof) { return kDroneDofs * drone + dof; }

// The barrier interval of SPEC section 6 for the total input of one degree of freedom.
struct Barrier {
  double lower, upper;
};
Barrier barrier(const SafetyParams& safety, double value, double lo, double hi) {
  return {-safety.barrier_gain * (value - lo), safety.barrier_gain * (hi - value)};
}
Barrier drone_barrier(const SafetyParams& safety, const Swarm& swarm, Index i, Index dof) {
  if (dof == kPitchDof) return barrier(safety, swarm.pitch(i), safety.pitch_min, safety.pitch_max);
  return barrier(safety, swarm.position(i)[dof], safety.flight_lo[dof], safety.flight_hi[dof]);
}
Barrier virtual_barrier(const SafetyParams& safety, const VirtualDrone& virtual_drone, Index dof) {
  if (dof == kPitchDof) return barrier(safety, virtual_drone.pitch, safety.pitch_min, safety.pitch_max);
  return barrier(safety, virtual_drone.position[dof], safety.flight_lo[dof], safety.flight_hi[dof]);
}

// Rows (over the 5n inputs of U_a, right-hand side 0) that keep U_a out of sight: Vᵀ U_a^p = 0 and
// Qᵀ U_a^θ = 0, with the orientation basis or the paper's projector; positions only without a
// Jacobian (degenerate axis).
Matrix stealth_rows(const Matrix* axis_jacobian, const StealthParams& stealth, Index n,
                    int& orientation_rank) {
  Matrix orientation_rows(0, kAngleDofs * n);
  if (axis_jacobian != nullptr) {
    if (stealth.basis == OrientationBasis::Svd) {
      orientation_rows = orientation_basis(*axis_jacobian, stealth.rank_tolerance).transpose();
    } else {
      const Matrix projector =
          deleted_column_projector(*axis_jacobian, stealth.deleted_column).projector;
      orientation_rows = Matrix::Identity(kAngleDofs * n, kAngleDofs * n) - projector;
    }
  }
  orientation_rank = static_cast<int>(orientation_rows.rows());

  Matrix rows = Matrix::Zero(kPositionDofs + orientation_rows.rows(), kDroneDofs * n);
  for (Index i = 0; i < n; ++i) {
    for (Index k = 0; k < kPositionDofs; ++k) rows(k, var(i, k)) = 1.0;
    for (Index r = 0; r < orientation_rows.rows(); ++r) {
      rows(kPositionDofs + r, var(i, 3)) = orientation_rows(r, kAngleDofs * i);
      rows(kPositionDofs + r, var(i, 4)) = orientation_rows(r, kAngleDofs * i + 1);
    }
  }
  return rows;
}

// The linear map M (5n×5) with U_h = M u_h': 1ₙ⊗u_h', in `exact` mode with the angular part
// through the pinv map of SPEC section 7 (linear in the angular rates).
Matrix command_map(Index n, const Matrix* axis_jacobian, const VirtualDrone& virtual_drone,
                   StealthMode mode, double rank_tolerance) {
  Matrix map = Matrix::Zero(kDroneDofs * n, kDroneDofs);
  for (Index i = 0; i < n; ++i) map.block<kDroneDofs, kDroneDofs>(var(i, 0), 0).setIdentity();
  if (mode != StealthMode::Exact || axis_jacobian == nullptr) return map;
  for (Index c = 0; c < kAngleDofs; ++c) {
    const Vector angular = exact_angular_human_input(*axis_jacobian, virtual_drone,
                                                     Vector2::Unit(c), rank_tolerance);
    for (Index i = 0; i < n; ++i) map.block<kAngleDofs, 1>(var(i, 3), 3 + c) = angular.segment<2>(2 * i);
  }
  return map;
}

}  // namespace

const char* to_string(ControlOutcome outcome) {
  switch (outcome) {
    case ControlOutcome::Optimal: return "optimal";
    case ControlOutcome::StealthRelaxed: return "stealth_relaxed";
    case ControlOutcome::Fallback: return "fallback";
  }
  return "unknown";
}

// One step's data shared by its solves.
struct StealthController::Step {
  const Swarm& swarm;
  const VirtualDrone* virtual_drone;  // its limits bound u_h'; null: none (`off`, per drone)
  Vector5 command;                    // u_h
  Matrix command_map;                 // M: U_h = M u_h'
  Matrix stealth_rows;                // on U_a, right-hand side 0; no rows in `off`
  std::span<const DroneCoverage> drones;
};

StealthController::StealthController(const ControllerParams& params) : params_(params) {}

Vector StealthController::clip_human_input(const Swarm& swarm, const Vector& nominal) const {
  // A drone's share of the command beyond its barrier by more than u_max cannot be made up by
  // its own autonomous input.
  const double limit = params_.safety.input_limit;
  Vector applied = nominal;
  for (Index i = 0; i < swarm.size(); ++i) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = drone_barrier(params_.safety, swarm, i, dof);
      applied[var(i, dof)] = std::clamp(nominal[var(i, dof)], b.lower - limit, b.upper + limit);
    }
  }
  return applied;
}

// Variables x = [U_a (5n) | δ = u_h' − u_h (5) | s (n)];
// cost ‖U_a‖² + w_h‖δ‖² + w_s‖s‖² (δ = 0 in the fixed stage).
bool StealthController::solve_joint(const Step& step, CommandStage stage, std::vector<Index>& warm,
                                    ControlDecision& decision) {
  const SafetyParams& safety = params_.safety;
  const Index n = step.swarm.size();
  const Index num_inputs = kDroneDofs * n;
  const Index command_var = num_inputs;
  const Index slack_var = num_inputs + kDroneDofs;
  const Index num_vars = slack_var + n;
  const Matrix& map = step.command_map;
  const Vector human_nominal = map * step.command;  // U_h for u_h' = u_h

  // The problem and solution buffers are members: same-size steps reuse their storage.
  qp::QpProblem& problem = problem_;
  problem.hessian.setZero(num_vars, num_vars);
  problem.hessian.diagonal().head(num_inputs).setConstant(2.0);
  problem.hessian.diagonal().segment<kDroneDofs>(command_var).setConstant(2.0 * params_.stealth.command_weight);
  problem.hessian.diagonal().tail(n).setConstant(2.0 * params_.slack_weight);
  problem.gradient.setZero(num_vars);
  const Matrix& stealth = step.stealth_rows;
  const Index num_command_rows = stage == CommandStage::Fixed ? kDroneDofs : 0;
  const Index num_stealth_rows = stage == CommandStage::Relaxed ? 0 : stealth.rows();
  if (stage == CommandStage::Relaxed) {
    problem.hessian.topLeftCorner(num_inputs, num_inputs) +=
        2.0 * params_.stealth.penalty_weight * stealth.transpose() * stealth;
  }
  problem.eq_matrix.setZero(num_stealth_rows + num_command_rows, num_vars);
  problem.eq_vector.setZero(num_stealth_rows + num_command_rows);
  problem.eq_matrix.topLeftCorner(num_stealth_rows, num_inputs) = stealth.topRows(num_stealth_rows);
  for (Index k = 0; k < num_command_rows; ++k) problem.eq_matrix(num_stealth_rows + k, command_var + k) = 1.0;

  const Index num_virtual_rows = step.virtual_drone != nullptr ? 2 * kNumBarrierDofs : 0;
  const Index num_rows = 2 * num_inputs + 2 * n * kNumBarrierDofs + num_virtual_rows + 2 * n;
  problem.ineq_matrix.setZero(num_rows, num_vars);
  problem.ineq_vector.setZero(num_rows);
  Index row = 0;
  // lower ≤ (a row of U_a) + (a row of the map)·δ ≤ upper, as two rows.
  const auto add_interval = [&](Index input, const auto& map_row, double lower, double upper) {
    for (double sign : {1.0, -1.0}) {
      if (input >= 0) problem.ineq_matrix(row, input) = sign;
      problem.ineq_matrix.block<1, kDroneDofs>(row, command_var) = sign * map_row;
      problem.ineq_vector[row++] = sign > 0 ? lower : -upper;
    }
  };
  const Eigen::Matrix<double, 1, kDroneDofs> no_command = Eigen::Matrix<double, 1, kDroneDofs>::Zero();
  for (Index v = 0; v < num_inputs; ++v) add_interval(v, no_command, -safety.input_limit, safety.input_limit);
  // Safety on the total input U_h + U_a (hard).
  for (Index i = 0; i < n; ++i) {
    for (Index dof : kBarrierDofs) {
      const Index v = var(i, dof);
      const Barrier b = drone_barrier(safety, step.swarm, i, dof);
      add_interval(v, map.row(v), b.lower - human_nominal[v], b.upper - human_nominal[v]);
    }
  }
  // The virtual drone's own limits on u_h', so that the operator is never shown a pose the
  // drones cannot have (u_h satisfies them already: the simulator clips it).
  if (step.virtual_drone != nullptr) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = virtual_barrier(safety, *step.virtual_drone, dof);
      add_interval(-1, Eigen::Matrix<double, 1, kDroneDofs>::Unit(dof), b.lower - step.command[dof],
                   b.upper - step.command[dof]);
    }
  }
  // Performance (soft, section 5), normalised by ‖β_i‖. Within the input limits (β_i/‖β_i‖)ᵀu_ai
  // reaches at most R_i = u_max‖β_i/‖β_i‖‖₁; a right-hand side beyond R_i + u_max asks for nothing
  // more than R_i + u_max does (u_ai saturated along β_i in every component that matters) but
  // would put a slack of up to 1e8 into the problem, set the solver's scale by it, and let a row
  // that cannot be met outweigh the operator's command. So the right-hand side is bounded there.
  for (Index i = 0; i < n; ++i) {
    const DroneCoverage& drone = step.drones[static_cast<std::size_t>(i)];
    const double beta_norm = drone.beta.norm();
    problem.ineq_matrix(row + i, slack_var + i) = 1.0;  // s_i ≥ 0
    if (beta_norm < kMinRowNorm) continue;
    const Index perf_row = row + n + i;
    const Vector5 direction = drone.beta / beta_norm;
    const double reach = safety.input_limit * (direction.lpNorm<1>() + 1.0);
    problem.ineq_matrix.block<1, kDroneDofs>(perf_row, var(i, 0)) = direction.transpose();
    problem.ineq_matrix(perf_row, slack_var + i) = 1.0;
    problem.ineq_vector[perf_row] = std::clamp(drone.c / beta_norm, -reach, reach);
  }
  if (!problem.ineq_vector.allFinite() || !problem.ineq_matrix.allFinite()) {
    decision.qp_status = qp::QpStatus::InvalidInput;
    return false;
  }

  qp::QpSolution& solution = solution_;
  solver_.solve(problem, warm, solution);
  decision.qp_iterations += solution.iterations;
  decision.qp_status = solution.status;
  if (solution.status != qp::QpStatus::Optimal) {
    warm.clear();
    return false;
  }
  const Vector autonomous = solution.x.head(num_inputs);
  const Vector5 applied = stage == CommandStage::Fixed
                              ? step.command
                              : Vector5(step.command + solution.x.segment<kDroneDofs>(command_var));
  const Vector human = map * applied;
  // An answer that misses the limits, the barriers or (hard stages) the stealth rows by more than
  // rounding of the inputs is no answer.
  double miss = (autonomous.cwiseAbs().array() - safety.input_limit).maxCoeff();
  for (Index i = 0; i < n; ++i) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = drone_barrier(safety, step.swarm, i, dof);
      const double total = human[var(i, dof)] + autonomous[var(i, dof)];
      miss = std::max({miss, b.lower - total, total - b.upper});
    }
  }
  if (step.virtual_drone != nullptr) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = virtual_barrier(safety, *step.virtual_drone, dof);
      miss = std::max({miss, b.lower - applied[dof], applied[dof] - b.upper});
    }
  }
  if (stage != CommandStage::Relaxed && stealth.rows() > 0) {
    miss = std::max(miss, (stealth * autonomous).cwiseAbs().maxCoeff());
  }
  if (!(miss <= kInputTolerance)) {
    warm.clear();
    return false;
  }
  warm = solution.active_inequalities;
  decision.applied_command = applied;
  decision.human_input = human;
  decision.autonomous_input = autonomous;
  decision.slacks = solution.x.tail(n);
  decision.kkt_residual = qp::kkt_residuals(problem, solution).max();
  return true;
}

bool StealthController::solve_off(const Swarm& swarm, const Vector& human_input,
                                  const CoverageEvaluation& coverage, ControlDecision& decision) {
  const Index n = swarm.size();
  warm_start_off_.resize(static_cast<std::size_t>(n));
  decision.autonomous_input = Vector::Zero(kDroneDofs * n);
  decision.slacks = Vector::Zero(n);
  decision.kkt_residual = 0.0;
  for (Index i = 0; i < n; ++i) {
    // Each drone its own QP, its share of the command fixed.
    const Swarm drone(swarm.pose(i));
    const Step drone_step{drone, nullptr, human_input.segment<kDroneDofs>(var(i, 0)),
                          Matrix::Identity(kDroneDofs, kDroneDofs), Matrix::Zero(0, kDroneDofs),
                          std::span(coverage.drones).subspan(static_cast<std::size_t>(i), 1)};
    ControlDecision drone_decision;
    const bool ok = solve_joint(drone_step, CommandStage::Fixed,
                                warm_start_off_[static_cast<std::size_t>(i)], drone_decision);
    decision.qp_iterations += drone_decision.qp_iterations;
    decision.qp_status = drone_decision.qp_status;
    if (!ok) return false;
    decision.autonomous_input.segment<kDroneDofs>(var(i, 0)) = drone_decision.autonomous_input;
    decision.slacks[i] = drone_decision.slacks[0];
    decision.kkt_residual = std::max(decision.kkt_residual, drone_decision.kkt_residual);
  }
  return true;
}

ControlDecision StealthController::compute(const Swarm& swarm, const AveragePose& average,
                                           const VirtualDrone& virtual_drone,
                                           const Vector5& human_command,
                                           const CoverageEvaluation& coverage, StealthMode mode) {
  const Index n = swarm.size();
  ControlDecision decision;
  decision.degenerate_axis = average.degenerate;
  decision.applied_command = human_command;

  bool solved = false;
  if (mode == StealthMode::Off) {
    // No stealth to protect: every drone flies its share of the command as far as its own
    // barriers let it, the baseline's per-drone QPs of section 6.
    const Vector nominal = human_command.replicate(n, 1);
    decision.human_input = clip_human_input(swarm, nominal);
    decision.human_clipped = decision.human_input != nominal;
    solved = solve_off(swarm, decision.human_input, coverage, decision);
  } else {
    Matrix jacobian;
    if (!average.degenerate) jacobian = average_axis_jacobian(swarm, average);
    const Matrix* jacobian_ptr = average.degenerate ? nullptr : &jacobian;
    const Step step{swarm, &virtual_drone, human_command,
                    command_map(n, jacobian_ptr, virtual_drone, mode, params_.stealth.rank_tolerance),
                    stealth_rows(jacobian_ptr, params_.stealth, n, decision.orientation_rank),
                    coverage.drones};
    if (step.command_map.allFinite() && step.stealth_rows.allFinite()) {
      // The command as given wherever the swarm can follow it (the per-drone clip tells cheaply
      // when it surely cannot), else the applied command the QP chooses; u_h' = 0 is always
      // feasible, so the relaxed form is the last resort against numerical failure only.
      const Vector nominal = step.command_map * human_command;
      solved = clip_human_input(swarm, nominal) == nominal &&
               solve_joint(step, CommandStage::Fixed, warm_start_fixed_, decision);
      if (!solved) solved = solve_joint(step, CommandStage::Chosen, warm_start_chosen_, decision);
      if (!solved) {
        solved = solve_joint(step, CommandStage::Relaxed, warm_start_relaxed_, decision);
        if (solved) decision.outcome = ControlOutcome::StealthRelaxed;
      }
    } else {
      decision.qp_status = qp::QpStatus::InvalidInput;
    }
    if (!solved) {
      // No input at all is safe and stealthy: the average stops.
      decision.applied_command.setZero();
      decision.human_input = Vector::Zero(kDroneDofs * n);
    }
    decision.human_clipped = decision.applied_command != human_command;
  }

  if (!solved) {
    decision.outcome = ControlOutcome::Fallback;
    decision.autonomous_input = Vector::Zero(kDroneDofs * n);
    decision.slacks = Vector::Zero(n);
    decision.kkt_residual = 0.0;
  }
  // Safety is hard: remove the rounding a solver may leave at an active bound.
  const double limit = params_.safety.input_limit;
  Vector& u = decision.autonomous_input;
  for (Index i = 0; i < n; ++i) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = drone_barrier(params_.safety, swarm, i, dof);
      const Index v = var(i, dof);
      u[v] = std::min(std::max(u[v], b.lower - decision.human_input[v]), b.upper - decision.human_input[v]);
    }
  }
  u = u.cwiseMax(-limit).cwiseMin(limit);
  return decision;
}

PerformanceOnlyInputs solve_performance_only(const Swarm& swarm, const AveragePose& average,
                                             const CoverageEvaluation& coverage,
                                             double rank_tolerance) {
  const Index n = swarm.size();
  const Index num_inputs = kDroneDofs * n;
  const Matrix jacobian = average_axis_jacobian(swarm, average);
  const Matrix basis = orientation_basis(jacobian, rank_tolerance);

  // A = blockdiag(A^p, A^θ) in the drone-major input order.
  Matrix projector = Matrix::Identity(num_inputs, num_inputs);
  for (Index i = 0; i < n; ++i) {
    for (Index l = 0; l < n; ++l) {
      for (Index k = 0; k < kPositionDofs; ++k) projector(var(i, k), var(l, k)) -= 1.0 / n;
      for (Index a = 0; a < kAngleDofs; ++a) {
        for (Index b = 0; b < kAngleDofs; ++b) {
          projector(var(i, 3 + a), var(l, 3 + b)) -=
              basis.row(kAngleDofs * i + a).dot(basis.row(kAngleDofs * l + b));
        }
      }
    }
  }
  Matrix rows = Matrix::Zero(n, num_inputs);
  Vector rhs(n);
  for (Index i = 0; i < n; ++i) {
    rows.block<1, kDroneDofs>(i, var(i, 0)) = coverage.drones[static_cast<std::size_t>(i)].beta.transpose();
    rhs[i] = coverage.drones[static_cast<std::size_t>(i)].c;
  }

  qp::GoldfarbIdnaniSolver solver;
  PerformanceOnlyInputs result;
  qp::QpProblem paper;
  paper.hessian = 2.0 * Matrix::Identity(num_inputs, num_inputs);
  paper.gradient = Vector::Zero(num_inputs);
  paper.eq_matrix.resize(0, num_inputs);
  paper.eq_vector.resize(0);
  paper.ineq_matrix = rows * projector;
  paper.ineq_vector = rhs;
  const qp::QpSolution paper_solution = solver.solve(paper);
  result.paper_status = paper_solution.status;
  if (paper_solution.status == qp::QpStatus::Optimal) result.paper_form = projector * paper_solution.x;

  int orientation_rank = 0;
  qp::QpProblem equality = paper;
  equality.eq_matrix = stealth_rows(&jacobian, StealthParams{.rank_tolerance = rank_tolerance}, n, orientation_rank);
  equality.eq_vector = Vector::Zero(equality.eq_matrix.rows());
  equality.ineq_matrix = rows;
  const qp::QpSolution equality_solution = solver.solve(equality);
  result.equality_status = equality_solution.status;
  if (equality_solution.status == qp::QpStatus::Optimal) result.equality_form = equality_solution.x;
  return result;
}

}  // namespace stealthcov::core
