#include "stealthcov/core/controller.hpp"

#include <algorithm>
#include <cmath>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

constexpr double kMinRowNorm = 1e-12;  // performance rows with ‖β_i‖ below this are dropped
// m/s, rad/s: misses of the box or the stealth rows beyond this are not the solver's rounding (that
// reaches ~1e-7 when a slack of 1e8 sets the QP's scale) but a wrong answer.
constexpr double kInputTolerance = 1e-6;
constexpr Index kPositionDofs = 3;
constexpr Index kAngleDofs = 2;

Index var(Index drone, Index dof) { return kDroneDofs * drone + dof; }

// Rows that make U_a^θ satisfy the orientation stealth condition, as (matrix over the 5n inputs,
// right-hand side), given the orientation basis or the paper's projector.
struct EqualityRows {
  Matrix matrix;
  Vector vector;
};

EqualityRows stealth_equalities(const Matrix* axis_jacobian, const StealthParams& stealth, Index n,
                                const Vector& human_shortfall, int& orientation_rank) {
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

  EqualityRows rows{Matrix::Zero(kPositionDofs + orientation_rows.rows(), kDroneDofs * n),
                    Vector::Zero(kPositionDofs + orientation_rows.rows())};
  for (Index i = 0; i < n; ++i) {
    for (Index k = 0; k < kPositionDofs; ++k) rows.matrix(k, var(i, k)) = 1.0;
    for (Index r = 0; r < orientation_rows.rows(); ++r) {
      rows.matrix(kPositionDofs + r, var(i, 3)) = orientation_rows(r, kAngleDofs * i);
      rows.matrix(kPositionDofs + r, var(i, 4)) = orientation_rows(r, kAngleDofs * i + 1);
    }
  }
  // Where the human part had to be clipped, U_a makes up the shortfall in the average.
  rows.vector = rows.matrix * human_shortfall;
  return rows;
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

StealthController::StealthController(const ControllerParams& params) : params_(params) {}

Vector StealthController::nominal_human_input(const Swarm& swarm, const AveragePose& average,
                                              const Matrix* jacobian,
                                              const VirtualDrone& virtual_drone,
                                              const Vector5& command, StealthMode mode) const {
  const Index n = swarm.size();
  Vector human = command.replicate(n, 1);
  if (mode == StealthMode::Exact && jacobian != nullptr && !average.degenerate) {
    const Vector angular = exact_angular_human_input(*jacobian, virtual_drone, command.tail<2>(),
                                                     params_.stealth.rank_tolerance);
    for (Index i = 0; i < n; ++i) human.segment<2>(var(i, 3)) = angular.segment<2>(2 * i);
  }
  return human;
}

Vector StealthController::clip_human_input(const Swarm& swarm, const Vector& nominal) const {
  // Safety on the total input is feasible for |u_a| ≤ u_max only if the human part leaves room.
  const SafetyParams& safety = params_.safety;
  Vector applied = nominal;
  for (Index i = 0; i < swarm.size(); ++i) {
    const Vector3 p = swarm.position(i);
    for (Index k = 0; k < kPositionDofs; ++k) {
      applied[var(i, k)] = std::clamp(
          nominal[var(i, k)],
          -safety.barrier_gain * (p[k] - safety.flight_lo[k]) - safety.input_limit,
          safety.barrier_gain * (safety.flight_hi[k] - p[k]) + safety.input_limit);
    }
    applied[var(i, 4)] = std::clamp(
        nominal[var(i, 4)],
        -safety.barrier_gain * (swarm.pitch(i) - safety.pitch_min) - safety.input_limit,
        safety.barrier_gain * (safety.pitch_max - swarm.pitch(i)) + safety.input_limit);
  }
  return applied;
}

StealthController::Box StealthController::safety_box(const Swarm& swarm,
                                                     const Vector& human_input) const {
  const SafetyParams& safety = params_.safety;
  const Index n = swarm.size();
  Box box{Vector::Constant(kDroneDofs * n, -safety.input_limit),
          Vector::Constant(kDroneDofs * n, safety.input_limit)};
  auto tighten = [&](Index v, double value, double lo, double hi) {
    box.lower[v] = std::max(box.lower[v], -safety.barrier_gain * (value - lo) - human_input[v]);
    box.upper[v] = std::min(box.upper[v], safety.barrier_gain * (hi - value) - human_input[v]);
  };
  for (Index i = 0; i < n; ++i) {
    const Vector3 p = swarm.position(i);
    for (Index k = 0; k < kPositionDofs; ++k) {
      tighten(var(i, k), p[k], safety.flight_lo[k], safety.flight_hi[k]);
    }
    tighten(var(i, 4), swarm.pitch(i), safety.pitch_min, safety.pitch_max);
  }
  return box;
}

bool StealthController::solve_joint(const Box& box, std::span<const DroneCoverage> drones,
                                    const Matrix& eq_matrix, const Vector& eq_vector, bool relaxed,
                                    std::vector<Index>& warm, ControlDecision& decision) {
  const Index n = static_cast<Index>(drones.size());
  const Index num_inputs = kDroneDofs * n;
  const Index num_vars = num_inputs + n;

  // The problem and solution buffers are members: same-size steps reuse their storage.
  qp::QpProblem& problem = problem_;
  problem.hessian.setZero(num_vars, num_vars);
  problem.hessian.diagonal().head(num_inputs).setConstant(2.0);
  problem.hessian.diagonal().tail(n).setConstant(2.0 * params_.slack_weight);
  problem.gradient.setZero(num_vars);
  if (relaxed) {
    const double w = params_.stealth.penalty_weight;
    problem.hessian.topLeftCorner(num_inputs, num_inputs) += 2.0 * w * eq_matrix.transpose() * eq_matrix;
    problem.gradient.head(num_inputs) = -2.0 * w * eq_matrix.transpose() * eq_vector;
    problem.eq_matrix.resize(0, num_vars);
    problem.eq_vector.resize(0);
  } else {
    problem.eq_matrix.setZero(eq_matrix.rows(), num_vars);
    problem.eq_matrix.leftCols(num_inputs) = eq_matrix;
    problem.eq_vector = eq_vector;
  }

  const Index num_box_rows = 2 * num_inputs;
  problem.ineq_matrix.setZero(num_box_rows + 2 * n, num_vars);
  problem.ineq_vector.setZero(num_box_rows + 2 * n);
  Index row = 0;
  for (Index v = 0; v < num_inputs; ++v) {
    problem.ineq_matrix(row, v) = 1.0;
    problem.ineq_vector[row++] = box.lower[v];
    problem.ineq_matrix(row, v) = -1.0;
    problem.ineq_vector[row++] = -box.upper[v];
  }
  for (Index i = 0; i < n; ++i) {
    const DroneCoverage& drone = drones[static_cast<std::size_t>(i)];
    const double beta_norm = drone.beta.norm();
    problem.ineq_matrix(row + i, num_inputs + i) = 1.0;  // s_i ≥ 0
    if (beta_norm < kMinRowNorm) continue;
    const Index perf_row = row + n + i;
    problem.ineq_matrix.block<1, kDroneDofs>(perf_row, var(i, 0)) = drone.beta.transpose() / beta_norm;
    problem.ineq_matrix(perf_row, num_inputs + i) = 1.0;
    problem.ineq_vector[perf_row] = drone.c / beta_norm;
  }

  qp::QpSolution& solution = solution_;
  solver_.solve(problem, warm, solution);
  decision.qp_iterations += solution.iterations;
  if (!relaxed) decision.qp_status = solution.status;
  if (solution.status != qp::QpStatus::Optimal) {
    warm.clear();
    return false;
  }
  warm = solution.active_inequalities;
  decision.autonomous_input = solution.x.head(num_inputs);
  decision.slacks = solution.x.tail(n);
  decision.kkt_residual = qp::kkt_residuals(problem, solution).max();
  if (!relaxed) {
    polish_equalities(box, eq_matrix, eq_vector, solution.active_inequalities, decision.autonomous_input);
  }
  // The solver's tolerance is relative to its largest variable, which a huge slack can make far
  // larger than the inputs (seen with the operator driving the swarm into a wall: "optimal" inputs
  // 0.2 m/s outside their box). An answer that misses the box, or for the hard problem the
  // stealth rows, by more than rounding of the inputs is no answer.
  const Vector& u = decision.autonomous_input;
  const double box_miss = std::max((box.lower - u).maxCoeff(), (u - box.upper).maxCoeff());
  const double stealth_miss =
      relaxed || eq_matrix.rows() == 0 ? 0.0 : (eq_matrix * u - eq_vector).cwiseAbs().maxCoeff();
  if (box_miss > kInputTolerance || stealth_miss > kInputTolerance) {
    warm.clear();
    return false;
  }
  return true;
}

// The solver meets its constraints to rounding of the problem's scale, which a huge slack (a row
// with tiny ‖β‖) can set far above the inputs'. Polishing on the solver's active set puts the
// active bounds exactly on their bounds and corrects the equalities with the least change of the
// other inputs, so that stealth holds to rounding of the inputs themselves.
void StealthController::polish_equalities(const Box& box, const Matrix& eq_matrix,
                                          const Vector& eq_vector,
                                          const std::vector<Index>& active_rows,
                                          Vector& input) const {
  if (eq_matrix.rows() == 0) return;
  const Vector before = input;
  std::vector<char> pinned(static_cast<std::size_t>(input.size()), 0);
  for (Index row : active_rows) {
    if (row >= 2 * input.size()) continue;  // a performance or slack row
    const Index v = row / 2;
    input[v] = row % 2 == 0 ? box.lower[v] : box.upper[v];
    pinned[static_cast<std::size_t>(v)] = 1;
  }
  std::vector<Index> free;
  for (Index v = 0; v < input.size(); ++v) {
    if (!pinned[static_cast<std::size_t>(v)]) free.push_back(v);
  }
  Matrix free_columns(eq_matrix.rows(), static_cast<Index>(free.size()));
  for (std::size_t k = 0; k < free.size(); ++k) free_columns.col(static_cast<Index>(k)) = eq_matrix.col(free[k]);
  const Vector change = -truncated_pseudo_inverse(free_columns, params_.stealth.rank_tolerance) *
                        (eq_matrix * input - eq_vector);
  for (std::size_t k = 0; k < free.size(); ++k) input[free[k]] += change[static_cast<Index>(k)];
  // Only a rounding matter is polished: anything larger keeps the solver's answer.
  const bool inside = (input.array() >= box.lower.array()).all() && (input.array() <= box.upper.array()).all();
  if (!inside || (input - before).cwiseAbs().maxCoeff() > 1e-6 * params_.safety.input_limit) input = before;
}

bool StealthController::solve_off(const Box& box, const CoverageEvaluation& coverage,
                                  ControlDecision& decision) {
  const Index n = static_cast<Index>(coverage.drones.size());
  warm_start_off_.resize(static_cast<std::size_t>(n));
  decision.autonomous_input = Vector::Zero(kDroneDofs * n);
  decision.slacks = Vector::Zero(n);
  decision.kkt_residual = 0.0;
  for (Index i = 0; i < n; ++i) {
    Box drone_box{box.lower.segment<kDroneDofs>(var(i, 0)), box.upper.segment<kDroneDofs>(var(i, 0))};
    ControlDecision drone_decision;
    const bool ok = solve_joint(drone_box, std::span(coverage.drones).subspan(static_cast<std::size_t>(i), 1),
                                Matrix::Zero(0, kDroneDofs), Vector::Zero(0), false,
                                warm_start_off_[static_cast<std::size_t>(i)], drone_decision);
    decision.qp_iterations += drone_decision.qp_iterations;
    if (!ok) {
      decision.qp_status = drone_decision.qp_status;
      return false;
    }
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

  Matrix jacobian;
  const bool orientation_stealth = mode != StealthMode::Off && !average.degenerate;
  if (orientation_stealth) jacobian = average_axis_jacobian(swarm, average);
  const Matrix* jacobian_ptr = orientation_stealth ? &jacobian : nullptr;

  const Vector nominal =
      nominal_human_input(swarm, average, jacobian_ptr, virtual_drone, human_command, mode);
  decision.human_input = clip_human_input(swarm, nominal);
  decision.human_clipped = decision.human_input != nominal;
  const Box box = safety_box(swarm, decision.human_input);

  bool solved = false;
  if (mode == StealthMode::Off) {
    solved = solve_off(box, coverage, decision);
  } else {
    const EqualityRows equalities = stealth_equalities(
        jacobian_ptr, params_.stealth, n, nominal - decision.human_input, decision.orientation_rank);
    const bool finite = equalities.matrix.allFinite() && equalities.vector.allFinite();
    solved = finite && solve_joint(box, coverage.drones, equalities.matrix, equalities.vector, false,
                                   warm_start_hard_, decision);
    if (!finite) decision.qp_status = qp::QpStatus::InvalidInput;
    if (!solved && finite) {
      solved = solve_joint(box, coverage.drones, equalities.matrix, equalities.vector, true,
                           warm_start_relaxed_, decision);
      if (solved) decision.outcome = ControlOutcome::StealthRelaxed;
    }
  }

  if (!solved) {
    decision.outcome = ControlOutcome::Fallback;
    decision.autonomous_input = Vector::Zero(kDroneDofs * n).cwiseMax(box.lower).cwiseMin(box.upper);
    decision.slacks = Vector::Zero(n);
    decision.kkt_residual = 0.0;
  }
  // Safety is hard: remove the rounding a solver may leave at an active bound.
  decision.autonomous_input = decision.autonomous_input.cwiseMax(box.lower).cwiseMin(box.upper);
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
  const EqualityRows equalities = stealth_equalities(
      &jacobian, StealthParams{.rank_tolerance = rank_tolerance}, n, Vector::Zero(num_inputs),
      orientation_rank);
  qp::QpProblem equality = paper;
  equality.eq_matrix = equalities.matrix;
  equality.eq_vector = equalities.vector;
  equality.ineq_matrix = rows;
  const qp::QpSolution equality_solution = solver.solve(equality);
  result.equality_status = equality_solution.status;
  if (equality_solution.status == qp::QpStatus::Optimal) result.equality_form = equality_solution.x;
  return result;
}

}  // namespace stealthcov::core
