#include "stealthcov/core/controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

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
Barrier virtual_barrier(const SafetyParams& safety, const VirtualDrone& virtual_drone, Index num_drones,
                        Index dof) {
  if (dof == kPitchDof) {
    const PitchRange pitch = average_pitch_range(safety, num_drones);
    return barrier(safety, virtual_drone.pitch, pitch.min, pitch.max);
  }
  return barrier(safety, virtual_drone.position[dof], safety.flight_lo[dof], safety.flight_hi[dof]);
}

// One QP of a step with its solver and solution, sized once and reused.
struct StageQp {
  qp::QpProblem problem;
  qp::QpSolution solution;
  qp::GoldfarbIdnaniSolver solver;
  std::vector<Index> warm_start;  // the active set of the last solve

  // Sized for its usual shape (p equalities, q rows, num_bounds bounds), so that the first step
  // that reaches this stage allocates nothing either.
  StageQp(Index num_vars, Index p, Index q, Index num_bounds) {
    problem.hessian.setZero(num_vars, num_vars);
    problem.gradient.setZero(num_vars);
    problem.eq_matrix.setZero(p, num_vars);
    problem.eq_vector.setZero(p);
    problem.ineq_matrix.setZero(q, num_vars);
    problem.ineq_vector.setZero(q);
    problem.lower.setZero(num_vars);
    problem.upper.setZero(num_vars);
    solver.reserve(num_vars, p, q, num_bounds);
    solution.x.setZero(num_vars);
    solution.eq_multipliers.setZero(p);
    solution.ineq_multipliers.setZero(q);
    solution.lower_multipliers.setZero(num_vars);
    solution.upper_multipliers.setZero(num_vars);
    solution.active_inequalities.reserve(static_cast<std::size_t>(num_vars));
    warm_start.reserve(static_cast<std::size_t>(num_vars));
  }
};

// The three solves of a step, tried in this order (SPEC section 7).
enum class CommandStage {
  Fixed,    // u_h' = u_h: the command as given
  Chosen,   // u_h' a decision of the QP, cost w_h‖u_h' − u_h‖²
  Relaxed,  // u_h' chosen, stealth a penalty of weight w_t (the last resort)
};

}  // namespace

struct ControllerData::Workspace {
  Workspace(Index num_drones, const StealthParams& stealth);

  Index n;
  Matrix jacobian;             // ∂ō/∂θ, 3×2n
  Matrix axis_transpose;       // E = (∂ō/∂θ)ᵀ, 2n×3
  TruncatedSvd basis_svd;      // of E: the orientation basis Q
  TruncatedSvd jacobian_svd;   // of ∂ō/∂θ: its pseudo-inverse
  Matrix pseudo_inverse;       // 2n×3
  Vector angular;              // 2n: one column of the exact map
  Matrix command_map;          // M (5n×5): U_h = M u_h'
  Matrix stealth_rows;         // on U_a, right-hand side 0: the first num_stealth_rows rows
  Index num_stealth_rows = 0;
  Vector nominal;              // M u_h, 5n
  Vector clipped;              // its per-drone clip
  StageQp fixed, chosen, relaxed;
  // `off`: one drone's QP, reused for every drone with a warm start of its own.
  StageQp single;
  std::vector<std::vector<Index>> single_warm_starts;
  Swarm single_drone;
  Matrix single_map;       // I₅
  Matrix no_rows;          // 0×5
  Vector single_nominal;   // the drone's share of U_h, 5
  Vector single_human;     // 5
  Vector5 single_applied;
};

namespace {

using Workspace = ControllerData::Workspace;

// One step's data shared by its solves.
struct StepView {
  const Swarm& swarm;
  const VirtualDrone* virtual_drone;  // its limits bound u_h'; null: none (`off`, per drone)
  Vector5 command;                    // u_h
  const Matrix& command_map;          // M: U_h = M u_h'
  const Matrix& stealth_rows;         // on U_a, right-hand side 0: the first num_stealth_rows
  Index num_stealth_rows;             // no rows in `off`
  const Vector& nominal;              // M u_h
  std::span<const DroneCoverage> drones;
};

// Where a solve writes its answer (the decision's vectors, or one drone's part of them).
struct StageOutput {
  Eigen::Ref<Vector> autonomous;  // U_a
  Eigen::Ref<Vector> human;       // U_h = M u_h'
  Eigen::Ref<Vector> slacks;      // s
  Vector5& applied;               // u_h'
  double& kkt_residual;
};

// Rows that keep U_a out of sight: Vᵀ U_a^p = 0 and Qᵀ U_a^θ = 0, with the orientation basis or
// the paper's projector; positions only without a Jacobian (degenerate axis). Returns the
// orientation rank.
int write_stealth_rows(Workspace& ws, bool has_jacobian, const StealthParams& stealth) {
  const Index n = ws.n;
  Matrix& rows = ws.stealth_rows;
  rows.setZero();
  for (Index i = 0; i < n; ++i) {
    for (Index k = 0; k < kPositionDofs; ++k) rows(k, var(i, k)) = 1.0;
  }
  Index rank = 0;
  if (has_jacobian && stealth.basis == OrientationBasis::Svd) {
    ws.axis_transpose = ws.jacobian.transpose();
    ws.basis_svd.compute(ws.axis_transpose, stealth.rank_tolerance);
    rank = ws.basis_svd.rank();
    const auto basis = ws.basis_svd.range_basis();
    for (Index r = 0; r < rank; ++r) {
      for (Index i = 0; i < n; ++i) {
        rows(kPositionDofs + r, var(i, 3)) = basis(kAngleDofs * i, r);
        rows(kPositionDofs + r, var(i, 4)) = basis(kAngleDofs * i + 1, r);
      }
    }
  } else if (has_jacobian) {  // a demonstration of errata E2 only: it allocates
    const Matrix orientation_rows =
        Matrix::Identity(kAngleDofs * n, kAngleDofs * n) -
        deleted_column_projector(ws.jacobian, stealth.deleted_column).projector;
    rank = orientation_rows.rows();
    for (Index r = 0; r < rank; ++r) {
      for (Index i = 0; i < n; ++i) {
        rows(kPositionDofs + r, var(i, 3)) = orientation_rows(r, kAngleDofs * i);
        rows(kPositionDofs + r, var(i, 4)) = orientation_rows(r, kAngleDofs * i + 1);
      }
    }
  }
  ws.num_stealth_rows = kPositionDofs + rank;
  return static_cast<int>(rank);
}

// The linear map M (5n×5) with U_h = M u_h': 1ₙ⊗u_h', in `exact` mode with the angular part
// through the pinv map of SPEC section 7 (linear in the angular rates).
void write_command_map(Workspace& ws, bool has_jacobian, const VirtualDrone& virtual_drone,
                       StealthMode mode, double rank_tolerance) {
  Matrix& map = ws.command_map;
  map.setZero();
  for (Index i = 0; i < ws.n; ++i) map.block<kDroneDofs, kDroneDofs>(var(i, 0), 0).setIdentity();
  if (mode != StealthMode::Exact || !has_jacobian) return;
  ws.jacobian_svd.compute(ws.jacobian, rank_tolerance);
  ws.jacobian_svd.pseudo_inverse(ws.pseudo_inverse);
  for (Index c = 0; c < kAngleDofs; ++c) {
    exact_angular_human_input(ws.jacobian, ws.pseudo_inverse, virtual_drone, Vector2::Unit(c), ws.angular);
    for (Index i = 0; i < ws.n; ++i) map.block<kAngleDofs, 1>(var(i, 3), 3 + c) = ws.angular.segment<2>(2 * i);
  }
}

// A drone's share of the command beyond its barrier by more than u_max cannot be made up by its
// own autonomous input.
void clip_human_input(const SafetyParams& safety, const Swarm& swarm, const Vector& nominal,
                      Vector& clipped) {
  clipped = nominal;
  for (Index i = 0; i < swarm.size(); ++i) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = drone_barrier(safety, swarm, i, dof);
      clipped[var(i, dof)] = std::clamp(nominal[var(i, dof)], b.lower - safety.input_limit,
                                        b.upper + safety.input_limit);
    }
  }
}

// Variables x = [U_a (5n) | δ = u_h' − u_h (5) | s (n)]; cost ‖U_a‖² + w_h‖δ‖² + w_s‖s‖² (δ = 0 in
// the fixed stage). The input limits and s ≥ 0 are bounds; safety, the virtual drone's limits
// and performance are rows.
bool solve_joint(const ControllerParams& params, const StepView& step, CommandStage stage,
                 StageQp& qp, std::vector<Index>& warm, StageOutput out,
                 ControlDecision& decision) {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  const SafetyParams& safety = params.safety;
  const Index n = step.swarm.size();
  const Index num_inputs = kDroneDofs * n;
  const Index command_var = num_inputs;
  const Index slack_var = num_inputs + kDroneDofs;
  const Index num_vars = slack_var + n;
  const Matrix& map = step.command_map;
  const Vector& human_nominal = step.nominal;  // U_h for u_h' = u_h

  qp::QpProblem& problem = qp.problem;
  problem.hessian.setZero(num_vars, num_vars);
  problem.hessian.diagonal().head(num_inputs).setConstant(2.0);
  problem.hessian.diagonal().segment<kDroneDofs>(command_var).setConstant(2.0 * params.stealth.command_weight);
  problem.hessian.diagonal().tail(n).setConstant(2.0 * params.slack_weight);
  problem.gradient.setZero(num_vars);
  const auto stealth = step.stealth_rows.topRows(step.num_stealth_rows);
  const Index num_command_rows = stage == CommandStage::Fixed ? kDroneDofs : 0;
  const Index num_stealth_rows = stage == CommandStage::Relaxed ? 0 : stealth.rows();
  if (stage == CommandStage::Relaxed) {
    // H += 2 w_t SᵀS entry by entry: a matrix product would allocate its blocking workspace.
    const double weight = 2.0 * params.stealth.penalty_weight;
    for (Index b = 0; b < num_inputs; ++b) {
      for (Index a = 0; a < num_inputs; ++a) {
        problem.hessian(a, b) += weight * stealth.col(a).dot(stealth.col(b));
      }
    }
  }
  problem.eq_matrix.setZero(num_stealth_rows + num_command_rows, num_vars);
  problem.eq_vector.setZero(num_stealth_rows + num_command_rows);
  problem.eq_matrix.topLeftCorner(num_stealth_rows, num_inputs) = stealth.topRows(num_stealth_rows);
  for (Index k = 0; k < num_command_rows; ++k) problem.eq_matrix(num_stealth_rows + k, command_var + k) = 1.0;
  problem.lower.setConstant(num_vars, -kInfinity);
  problem.upper.setConstant(num_vars, kInfinity);
  problem.lower.head(num_inputs).setConstant(-safety.input_limit);
  problem.upper.head(num_inputs).setConstant(safety.input_limit);
  problem.lower.tail(n).setZero();  // s ≥ 0

  const Index num_virtual_rows = step.virtual_drone != nullptr ? 2 * kNumBarrierDofs : 0;
  const Index num_rows = 2 * n * kNumBarrierDofs + num_virtual_rows + n;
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
      const Barrier b = virtual_barrier(safety, *step.virtual_drone, n, dof);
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
    if (beta_norm < kMinRowNorm) continue;
    const Index perf_row = row + i;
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

  qp::QpSolution& solution = qp.solution;
  qp.solver.solve(problem, warm, solution);
  decision.qp_iterations += solution.iterations;
  decision.qp_status = solution.status;
  if (solution.status != qp::QpStatus::Optimal) {
    warm.clear();
    return false;
  }
  out.autonomous = solution.x.head(num_inputs);
  out.applied = step.command;
  if (stage != CommandStage::Fixed) out.applied += solution.x.segment<kDroneDofs>(command_var);
  out.human.noalias() = map * out.applied;
  // An answer that misses the limits, the barriers or (hard stages) the stealth rows by more than
  // rounding of the inputs is no answer.
  double miss = (out.autonomous.cwiseAbs().array() - safety.input_limit).maxCoeff();
  for (Index i = 0; i < n; ++i) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = drone_barrier(safety, step.swarm, i, dof);
      const double total = out.human[var(i, dof)] + out.autonomous[var(i, dof)];
      miss = std::max({miss, b.lower - total, total - b.upper});
    }
  }
  if (step.virtual_drone != nullptr) {
    for (Index dof : kBarrierDofs) {
      const Barrier b = virtual_barrier(safety, *step.virtual_drone, n, dof);
      miss = std::max({miss, b.lower - out.applied[dof], out.applied[dof] - b.upper});
    }
  }
  if (stage != CommandStage::Relaxed) {
    for (Index r = 0; r < stealth.rows(); ++r) miss = std::max(miss, std::abs(stealth.row(r).dot(out.autonomous)));
  }
  if (!(miss <= kInputTolerance)) {
    warm.clear();
    return false;
  }
  warm = solution.active_inequalities;
  out.slacks = solution.x.tail(n);
  out.kkt_residual = qp::kkt_residuals(problem, solution).max();
  return true;
}

// The baseline's per-drone QPs of section 6: each drone its own, its share of the command fixed.
bool solve_off(const ControllerParams& params, Workspace& ws, const Swarm& swarm,
               const CoverageEvaluation& coverage, ControlDecision& decision) {
  decision.autonomous_input.setZero();
  decision.slacks.setZero();
  decision.kkt_residual = 0.0;
  for (Index i = 0; i < swarm.size(); ++i) {
    ws.single_drone.state() = swarm.pose(i);
    ws.single_nominal = decision.human_input.segment<kDroneDofs>(var(i, 0));
    const StepView drone_step{ws.single_drone, nullptr, ws.single_nominal, ws.single_map, ws.no_rows, 0,
                              ws.single_nominal,
                              std::span(coverage.drones).subspan(static_cast<std::size_t>(i), 1)};
    double kkt_residual = 0.0;
    StageOutput out{decision.autonomous_input.segment(var(i, 0), kDroneDofs), ws.single_human,
                          decision.slacks.segment(i, 1), ws.single_applied, kkt_residual};
    if (!solve_joint(params, drone_step, CommandStage::Fixed, ws.single,
                     ws.single_warm_starts[static_cast<std::size_t>(i)], out, decision)) {
      return false;
    }
    decision.kkt_residual = std::max(decision.kkt_residual, kkt_residual);
  }
  return true;
}

// The shape of a stage's QP for n drones (with a virtual drone when there is more than one):
// variables, equalities (for an orientation basis of rank 2), rows and finite bounds.
Index joint_variables(Index n) { return kDroneDofs * n + kDroneDofs + n; }
StageQp stage_qp(Index n, CommandStage stage, bool has_virtual_drone) {
  const Index stealth_rows = has_virtual_drone ? kPositionDofs + 2 : 0;
  const Index p = (stage == CommandStage::Relaxed ? 0 : stealth_rows) + (stage == CommandStage::Fixed ? kDroneDofs : 0);
  const Index q = 2 * n * kNumBarrierDofs + (has_virtual_drone ? 2 * kNumBarrierDofs : 0) + n;
  return StageQp(joint_variables(n), p, q, 2 * kDroneDofs * n + n);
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

ControllerData::Workspace::Workspace(Index num_drones, const StealthParams& stealth)
    : n(num_drones),
      jacobian(3, kAngleDofs * num_drones),
      axis_transpose(kAngleDofs * num_drones, 3),
      basis_svd(kAngleDofs * num_drones, 3),
      jacobian_svd(3, kAngleDofs * num_drones),
      pseudo_inverse(kAngleDofs * num_drones, 3),
      angular(kAngleDofs * num_drones),
      command_map(kDroneDofs * num_drones, kDroneDofs),
      // Q has at most 3 columns; the paper's projector has 2n rows.
      stealth_rows(kPositionDofs + (stealth.basis == OrientationBasis::Svd ? 3 : kAngleDofs * num_drones),
                   kDroneDofs * num_drones),
      nominal(kDroneDofs * num_drones),
      clipped(kDroneDofs * num_drones),
      fixed(stage_qp(num_drones, CommandStage::Fixed, true)),
      chosen(stage_qp(num_drones, CommandStage::Chosen, true)),
      relaxed(stage_qp(num_drones, CommandStage::Relaxed, true)),
      single(stage_qp(1, CommandStage::Fixed, false)),
      single_warm_starts(static_cast<std::size_t>(num_drones)),
      single_drone(Vector::Zero(kDroneDofs)),
      single_map(Matrix::Identity(kDroneDofs, kDroneDofs)),
      no_rows(0, kDroneDofs),
      single_nominal(kDroneDofs),
      single_human(kDroneDofs) {
  for (std::vector<Index>& warm : single_warm_starts) warm.reserve(static_cast<std::size_t>(3 * joint_variables(1)));
}

ControllerData::ControllerData(std::unique_ptr<Workspace> workspace) : workspace_(std::move(workspace)) {
  const Index n = workspace_->n;
  decision.human_input = Vector::Zero(kDroneDofs * n);
  decision.autonomous_input = Vector::Zero(kDroneDofs * n);
  decision.slacks = Vector::Zero(n);
}
ControllerData::ControllerData(ControllerData&&) noexcept = default;
ControllerData& ControllerData::operator=(ControllerData&&) noexcept = default;
ControllerData::~ControllerData() = default;

Index ControllerData::num_drones() const { return workspace_->n; }

StealthController::StealthController(const ControllerParams& params) : params_(params) {}

ControllerData StealthController::create_data(Index num_drones) const {
  if (num_drones < 1) throw std::invalid_argument("the controller needs at least one drone");
  return ControllerData(std::make_unique<ControllerData::Workspace>(num_drones, params_.stealth));
}

void StealthController::compute(ControllerData& data, const Swarm& swarm, const AveragePose& average,
                                const VirtualDrone& virtual_drone, const Vector5& human_command,
                                const CoverageEvaluation& coverage, StealthMode mode) const {
  const Index n = swarm.size();
  if (n != data.num_drones() || static_cast<Index>(coverage.drones.size()) != n) {
    throw std::invalid_argument("StealthController::compute: data for " + std::to_string(data.num_drones()) +
                                " drones, swarm of " + std::to_string(n) + ", coverage of " +
                                std::to_string(coverage.drones.size()));
  }
  Workspace& ws = *data.workspace_;
  ControlDecision& decision = data.decision;
  decision.applied_command = human_command;
  decision.outcome = ControlOutcome::Optimal;
  decision.human_clipped = false;
  decision.degenerate_axis = average.degenerate;
  decision.orientation_rank = 0;
  decision.qp_status = qp::QpStatus::Optimal;
  decision.qp_iterations = 0;
  decision.kkt_residual = 0.0;

  bool solved = false;
  if (mode == StealthMode::Off) {
    // No stealth to protect: every drone flies its share of the command as far as its own
    // barriers let it, the baseline's per-drone QPs of section 6.
    for (Index i = 0; i < n; ++i) ws.nominal.segment<kDroneDofs>(var(i, 0)) = human_command;
    clip_human_input(params_.safety, swarm, ws.nominal, decision.human_input);
    decision.human_clipped = decision.human_input != ws.nominal;
    solved = solve_off(params_, ws, swarm, coverage, decision);
  } else {
    const bool has_jacobian = !average.degenerate;
    if (has_jacobian) average_axis_jacobian(swarm, average, ws.jacobian);
    write_command_map(ws, has_jacobian, virtual_drone, mode, params_.stealth.rank_tolerance);
    decision.orientation_rank = write_stealth_rows(ws, has_jacobian, params_.stealth);
    const StepView step{swarm, &virtual_drone, human_command, ws.command_map, ws.stealth_rows,
                        ws.num_stealth_rows, ws.nominal, coverage.drones};
    if (ws.command_map.allFinite() && ws.stealth_rows.allFinite()) {
      // The command as given wherever the swarm can follow it (the per-drone clip tells cheaply
      // when it surely cannot), else the applied command the QP chooses; u_h' = 0 is always
      // feasible, so the relaxed form is the last resort against numerical failure only.
      ws.nominal.noalias() = ws.command_map * human_command;
      clip_human_input(params_.safety, swarm, ws.nominal, ws.clipped);
      StageOutput out{decision.autonomous_input, decision.human_input, decision.slacks,
                            decision.applied_command, decision.kkt_residual};
      solved = ws.clipped == ws.nominal &&
               solve_joint(params_, step, CommandStage::Fixed, ws.fixed, ws.fixed.warm_start, out, decision);
      if (!solved) {
        solved = solve_joint(params_, step, CommandStage::Chosen, ws.chosen, ws.chosen.warm_start, out, decision);
      }
      if (!solved) {
        solved = solve_joint(params_, step, CommandStage::Relaxed, ws.relaxed, ws.relaxed.warm_start, out, decision);
        if (solved) decision.outcome = ControlOutcome::StealthRelaxed;
      }
    } else {
      decision.qp_status = qp::QpStatus::InvalidInput;
    }
    if (!solved) {
      // No input at all is safe and stealthy: the average stops.
      decision.applied_command.setZero();
      decision.human_input.setZero();
    }
    decision.human_clipped = decision.applied_command != human_command;
  }

  if (!solved) {
    decision.outcome = ControlOutcome::Fallback;
    decision.autonomous_input.setZero();
    decision.slacks.setZero();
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

  qp::QpProblem equality = paper;
  Workspace ws(n, StealthParams{.rank_tolerance = rank_tolerance});
  ws.jacobian = jacobian;
  write_stealth_rows(ws, true, StealthParams{.rank_tolerance = rank_tolerance});
  equality.eq_matrix = ws.stealth_rows.topRows(ws.num_stealth_rows);
  equality.eq_vector = Vector::Zero(equality.eq_matrix.rows());
  equality.ineq_matrix = rows;
  const qp::QpSolution equality_solution = solver.solve(equality);
  result.equality_status = equality_solution.status;
  if (equality_solution.status == qp::QpStatus::Optimal) result.equality_form = equality_solution.x;
  return result;
}

}  // namespace stealthcov::core
