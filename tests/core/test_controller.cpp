#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <utility>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/geometry.hpp"

#include "test_grids.hpp"

namespace stealthcov::core {
namespace {

// A decision from data made for this swarm; `data` keeps the warm starts between calls.
const ControlDecision& decide(const StealthController& controller, ControllerData& data,
                              const Swarm& swarm, const AveragePose& average,
                              const VirtualDrone& virtual_drone, const Vector5& command,
                              const CoverageEvaluation& coverage, StealthMode mode) {
  controller.compute(data, swarm, average, virtual_drone, command, coverage, mode);
  return data.decision;
}

// A cold decision: fresh data.
ControlDecision decide(const StealthController& controller, const Swarm& swarm,
                       const AveragePose& average, const VirtualDrone& virtual_drone,
                       const Vector5& command, const CoverageEvaluation& coverage, StealthMode mode) {
  ControllerData data = controller.create_data(swarm.size());
  return decide(controller, data, swarm, average, virtual_drone, command, coverage, mode);
}

using test_support::small_grid;

struct Case {
  Swarm swarm;
  AveragePose average;
  CoverageEvaluation coverage;
};

// A random state with a partly observed field, so that the performance rows are active.
Case random_case(std::mt19937_64& rng, const CellGrid& grid, int n) {
  std::uniform_real_distribution<double> xy(-1.5, 1.5), z(2.05, 2.35), yaw(-3.1, 3.1), pitch(0.7, 1.4);
  std::vector<Vector5> poses;
  for (int i = 0; i < n; ++i) poses.push_back((Vector5() << xy(rng), xy(rng), z(rng), yaw(rng), pitch(rng)).finished());
  Case c{Swarm::from_poses(poses), {}, {}};
  c.average = average_pose(c.swarm);
  ImportanceField phi(grid.num_cells(), 0.0);
  std::uniform_real_distribution<float> unit(0.0f, 0.3f);
  for (float& value : phi.values) value = unit(rng);
  CoverageParams params;
  params.performance.gamma = 2e-3;  // demanding, so that rows bind
  CoverageEvaluator evaluator(grid, params);
  evaluator.evaluate(c.swarm, c.average, phi, 0.0, c.coverage);
  return c;
}

// The coverage rows of a swarm over a field not yet observed anywhere (φ = 1).
CoverageEvaluation unobserved_field_coverage(const CellGrid& grid, const Swarm& swarm, const AveragePose& average) {
  CoverageEvaluator evaluator(grid, CoverageParams{});
  ImportanceField phi(grid.num_cells(), 1.0);  // evaluate updates φ over dt = 0: unchanged
  CoverageEvaluation coverage;
  evaluator.evaluate(swarm, average, phi, 0.0, coverage);
  return coverage;
}

TEST(Controller, PaperFormAndEqualityFormGiveTheSameInput) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(21);
  int compared = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Case c = random_case(rng, grid, 2 + trial % 3);
    const PerformanceOnlyInputs forms = solve_performance_only(c.swarm, c.average, c.coverage, 1e-9);
    ASSERT_EQ(forms.paper_status, forms.equality_status) << "trial " << trial;
    if (forms.paper_status != qp::QpStatus::Optimal) continue;
    EXPECT_LT((forms.paper_form - forms.equality_form).norm(),
              1e-9 * std::max(1.0, forms.equality_form.norm())) << "trial " << trial;
    if (forms.equality_form.norm() > 0.0) ++compared;
  }
  EXPECT_GE(compared, 10) << "too few cases with an active performance row";
}

// Safety of the total input always; stealth when the step was not relaxed: the average moves
// exactly as the applied command u_h' moves the virtual drone (position), and ō turns as the mode
// promises.
void expect_decision_valid(const ControlDecision& d, const Swarm& swarm, const AveragePose& average,
                           const ControllerParams& params, StealthMode mode) {
  const Index n = swarm.size();
  ASSERT_TRUE(d.autonomous_input.allFinite());
  ASSERT_TRUE(d.human_input.allFinite());
  ASSERT_TRUE(d.slacks.allFinite());
  EXPECT_GE(d.slacks.minCoeff(), 0.0);
  EXPECT_LE(d.autonomous_input.cwiseAbs().maxCoeff(), params.safety.input_limit + 1e-15);
  const Vector total = d.total_input();
  const SafetyParams& safety = params.safety;
  for (Index i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      const double p = swarm.position(i)[k];
      EXPECT_GE(total[5 * i + k], -safety.barrier_gain * (p - safety.flight_lo[k]) - 1e-15);
      EXPECT_LE(total[5 * i + k], safety.barrier_gain * (safety.flight_hi[k] - p) + 1e-15);
    }
    EXPECT_GE(total[5 * i + 4], -safety.barrier_gain * (swarm.pitch(i) - safety.pitch_min) - 1e-15);
    EXPECT_LE(total[5 * i + 4], safety.barrier_gain * (safety.pitch_max - swarm.pitch(i)) + 1e-15);
  }
  if (mode == StealthMode::Off || d.outcome != ControlOutcome::Optimal) return;
  const Vector5& command = d.applied_command;
  Vector3 mean_velocity = Vector3::Zero();
  for (Index i = 0; i < n; ++i) mean_velocity += total.segment<3>(5 * i) / static_cast<double>(n);
  EXPECT_LT((mean_velocity - command.head<3>()).norm(), 1e-12) << "p̄ moves as p̄_v";
  const Matrix jacobian = average_axis_jacobian(swarm, average);
  Vector angular(2 * n);
  for (Index i = 0; i < n; ++i) angular.segment<2>(2 * i) = total.segment<2>(5 * i + 3);
  const VirtualDrone virtual_drone = VirtualDrone::from_average(average);
  const Vector3 wanted = mode == StealthMode::Exact
                             ? Vector3(optical_axis_jacobian(virtual_drone.yaw, virtual_drone.pitch) * command.tail<2>())
                             : Vector3(jacobian * command.tail<2>().replicate(n, 1));
  EXPECT_LT((jacobian * angular - wanted).norm(), 1e-12) << "ō turns as promised";
  EXPECT_LT(d.kkt_residual, 1e-9);
}

TEST(Controller, DecisionsAreSafeStealthyAndOptimal) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> v(-0.5, 0.5), w(-0.15, 0.15);
  ControllerParams params;
  int active = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const Case c = random_case(rng, grid, 3);
    const VirtualDrone virtual_drone = VirtualDrone::from_average(c.average);
    const Vector5 command = (Vector5() << 0.2 * v(rng), 0.2 * v(rng), 0.0, 0.1 * w(rng), 0.1 * w(rng)).finished();
    for (StealthMode mode : {StealthMode::Off, StealthMode::Paper, StealthMode::Exact}) {
      StealthController controller(params);
      const ControlDecision d = decide(controller, c.swarm, c.average, virtual_drone, command, c.coverage, mode);
      EXPECT_EQ(d.outcome, ControlOutcome::Optimal) << "trial " << trial;
      EXPECT_FALSE(d.human_clipped) << "trial " << trial;
      EXPECT_EQ(d.applied_command, command) << "nothing binds: the command exactly as given";
      expect_decision_valid(d, c.swarm, c.average, params, mode);
      if (d.autonomous_input.norm() > 1e-6) ++active;
    }
  }
  EXPECT_GT(active, 30) << "the performance rows should move the drones in most cases";
}

TEST(Controller, WarmStartGivesTheSameDecision) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(12);
  const Case c = random_case(rng, grid, 3);
  const VirtualDrone virtual_drone = VirtualDrone::from_average(c.average);
  StealthController controller{ControllerParams{}};
  ControllerData data = controller.create_data(c.swarm.size());
  const ControlDecision cold = decide(controller, data, c.swarm, c.average, virtual_drone, Vector5::Zero(), c.coverage, StealthMode::Exact);
  const ControlDecision warm = decide(controller, data, c.swarm, c.average, virtual_drone, Vector5::Zero(), c.coverage, StealthMode::Exact);
  EXPECT_LT((cold.autonomous_input - warm.autonomous_input).norm(), 1e-12);
  EXPECT_LE(warm.qp_iterations, cold.qp_iterations);
}

// The operator pitches toward the gimbal floor while drone 0 already sits on it and the others are
// close to it: no input can turn ō as commanded. The QP applies the part of the command the
// swarm can follow; stealth holds exactly and safety holds.
TEST(Controller, PitchingIntoTheGimbalFloorLimitsTheCommandNotStealth) {
  const CellGrid grid(small_grid());
  ControllerParams params;
  std::vector<Vector5> poses = {(Vector5() << 0.0, 0.0, 2.2, 0.0, params.safety.pitch_min).finished(),
                                (Vector5() << 1.0, 0.0, 2.2, 2.0, params.safety.pitch_min + 0.02).finished(),
                                (Vector5() << 0.0, 1.0, 2.2, -2.0, params.safety.pitch_min + 0.03).finished()};
  const Swarm swarm = Swarm::from_poses(poses);
  const AveragePose average = average_pose(swarm);
  const CoverageEvaluation coverage = unobserved_field_coverage(grid, swarm, average);
  const Vector5 command = (Vector5() << 0, 0, 0, 0, -0.15).finished();
  for (StealthMode mode : {StealthMode::Paper, StealthMode::Exact}) {
    StealthController controller(params);
    const ControlDecision d = decide(controller, swarm, average, VirtualDrone::from_average(average), command, coverage, mode);
    EXPECT_EQ(d.outcome, ControlOutcome::Optimal);
    EXPECT_EQ(d.qp_status, qp::QpStatus::Optimal);
    EXPECT_TRUE(d.human_clipped);
    EXPECT_GT(d.applied_command[4], command[4] + 0.01) << "the pitch command is held back";
    EXPECT_LE(d.applied_command[4], 1e-12) << "but not reversed";
    EXPECT_LT(d.applied_command.head<4>().cwiseAbs().maxCoeff(), 1e-6) << "nothing else commanded";
    expect_decision_valid(d, swarm, average, params, mode);
    EXPECT_GE(d.total_input()[4], -1e-15) << "drone 0 must not pitch below its floor";
  }
}

// The operator drives the swarm into a wall at full speed (the leading drones' share of the
// command beyond their barriers) while every performance row has a tiny ‖β‖ and so a normalised
// right-hand side of ~1e10. The applied command stops at what the swarm can follow, the rows'
// right-hand sides are bounded so that the slacks stay O(u_max) and cannot outweigh the command,
// and every step is stealthy and optimal (KKT residual checked), warm-started or not.
TEST(Controller, AWallLimitsTheCommandAndRowsThatCannotBeMetStayBounded) {
  const CellGrid grid(small_grid());
  ControllerParams params;
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> y(-1.0, 1.0), near_wall(0.0, 0.06), yaw(-3.1, 3.1), pitch(0.7, 1.4);
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<Vector5> poses;
    for (int i = 0; i < 3; ++i) {
      const double x = params.safety.flight_hi.x() - (i == 2 ? 1.0 : near_wall(rng));
      poses.push_back((Vector5() << x, y(rng), 2.2, yaw(rng), pitch(rng)).finished());
    }
    const Swarm swarm = Swarm::from_poses(poses);
    const AveragePose average = average_pose(swarm);
    CoverageEvaluation coverage = unobserved_field_coverage(grid, swarm, average);
    for (DroneCoverage& drone : coverage.drones) {
      drone.beta *= 1e-10;
      drone.c = 1.0;
    }
    const Vector5 command = (Vector5() << 0.5, 0.3 * y(rng), 0, 0, 0).finished();
    StealthController controller(params);
    ControllerData data = controller.create_data(swarm.size());
    for (int step = 0; step < 3; ++step) {  // warm starts too
      const ControlDecision& d =
          decide(controller, data, swarm, average, VirtualDrone::from_average(average), command, coverage, StealthMode::Exact);
      SCOPED_TRACE("trial " + std::to_string(trial) + ", step " + std::to_string(step));
      EXPECT_EQ(d.outcome, ControlOutcome::Optimal);
      EXPECT_TRUE(d.human_clipped);
      // With Σ u_a = 0 the average's x-velocity is bounded by the drones' mean barrier.
      const double mean_barrier = params.safety.barrier_gain * (params.safety.flight_hi.x() - average.position.x());
      EXPECT_LE(d.applied_command[0], mean_barrier + 1e-12);
      EXPECT_GT(d.applied_command[0], 0.0) << "the average still moves toward the wall";
      EXPECT_LE(d.slacks.maxCoeff(), 2.0 * (std::sqrt(5.0) + 1.0) * params.safety.input_limit);
      expect_decision_valid(d, swarm, average, params, StealthMode::Exact);
    }
  }
}

// The paper's form of the enlarged QP: U_a = A U_c with A = blockdiag(A^p, A^θ) the projector onto
// the stealthy inputs, min ‖U_c‖² + w_h‖δ‖² + w_s‖s‖² over U_c, δ = u_h' − u_h and s, with the same
// safety, input limits, virtual-drone limits and (bounded) performance rows. At a wall, where the
// QP chooses u_h', it gives the controller's U_a and u_h' (`paper` mode: U_h = 1ₙ⊗u_h').
TEST(Controller, PaperFormOfTheEnlargedQpGivesTheSameDecisionAtAWall) {
  const CellGrid grid(small_grid());
  ControllerParams params;
  const SafetyParams& safety = params.safety;
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> y(-1.0, 1.0), near_wall(0.0, 0.06), yaw(-3.1, 3.1), pitch(0.7, 1.4);
  int compared = 0;
  for (int trial = 0; trial < 10; ++trial) {
    std::vector<Vector5> poses;
    for (int i = 0; i < 3; ++i) {
      const double x = safety.flight_hi.x() - (i == 2 ? 0.8 : near_wall(rng));
      poses.push_back((Vector5() << x, y(rng), 2.2, yaw(rng), pitch(rng)).finished());
    }
    const Swarm swarm = Swarm::from_poses(poses);
    const AveragePose average = average_pose(swarm);
    const VirtualDrone virtual_drone = VirtualDrone::from_average(average);
    const CoverageEvaluation coverage = unobserved_field_coverage(grid, swarm, average);
    const Vector5 command = (Vector5() << 0.5, 0.2 * y(rng), 0, 0, 0).finished();
    StealthController controller(params);
    const ControlDecision d = decide(controller, swarm, average, virtual_drone, command, coverage, StealthMode::Paper);
    ASSERT_EQ(d.outcome, ControlOutcome::Optimal);
    ASSERT_TRUE(d.human_clipped) << "the case this test is about";

    const Index n = swarm.size(), num_inputs = 5 * n, num_vars = num_inputs + 5 + n;
    const Matrix basis = orientation_basis(average_axis_jacobian(swarm, average), params.stealth.rank_tolerance);
    Matrix projector = Matrix::Identity(num_inputs, num_inputs);
    for (Index i = 0; i < n; ++i) {
      for (Index l = 0; l < n; ++l) {
        for (int k = 0; k < 3; ++k) projector(5 * i + k, 5 * l + k) -= 1.0 / static_cast<double>(n);
        for (int a = 0; a < 2; ++a) {
          for (int b = 0; b < 2; ++b) projector(5 * i + 3 + a, 5 * l + 3 + b) -= basis.row(2 * i + a).dot(basis.row(2 * l + b));
        }
      }
    }
    qp::QpProblem paper;
    paper.hessian = Matrix::Zero(num_vars, num_vars);
    paper.hessian.diagonal().head(num_inputs).setConstant(2.0);
    paper.hessian.diagonal().segment(num_inputs, 5).setConstant(2.0 * params.stealth.command_weight);
    paper.hessian.diagonal().tail(n).setConstant(2.0 * params.slack_weight);
    paper.gradient = Vector::Zero(num_vars);
    paper.eq_matrix.resize(0, num_vars);
    paper.eq_vector.resize(0);
    std::vector<std::pair<Eigen::RowVectorXd, double>> rows;  // a x ≥ b
    const auto interval = [&](const Eigen::RowVectorXd& a, double lower, double upper) {
      rows.emplace_back(a, lower);
      rows.emplace_back(-a, -upper);
    };
    for (Index v = 0; v < num_inputs; ++v) {
      Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(num_vars);
      a.head(num_inputs) = projector.row(v);
      interval(a, -safety.input_limit, safety.input_limit);
      const Index i = v / 5, dof = v % 5;
      if (dof == 3) continue;
      const double value = dof == 4 ? swarm.pitch(i) : swarm.position(i)[dof];
      const double lo = dof == 4 ? safety.pitch_min : safety.flight_lo[dof];
      const double hi = dof == 4 ? safety.pitch_max : safety.flight_hi[dof];
      a[num_inputs + dof] = 1.0;
      interval(a, -safety.barrier_gain * (value - lo) - command[dof], safety.barrier_gain * (hi - value) - command[dof]);
    }
    for (int dof : {0, 1, 2, 4}) {
      Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(num_vars);
      a[num_inputs + dof] = 1.0;
      const double value = dof == 4 ? virtual_drone.pitch : virtual_drone.position[dof];
      const double lo = dof == 4 ? safety.pitch_min : safety.flight_lo[dof];
      const double hi = dof == 4 ? safety.pitch_max : safety.flight_hi[dof];
      interval(a, -safety.barrier_gain * (value - lo) - command[dof], safety.barrier_gain * (hi - value) - command[dof]);
    }
    for (Index i = 0; i < n; ++i) {
      Eigen::RowVectorXd a = Eigen::RowVectorXd::Zero(num_vars);
      a[num_inputs + 5 + i] = 1.0;
      rows.emplace_back(a, 0.0);
      const DroneCoverage& drone = coverage.drones[static_cast<std::size_t>(i)];
      if (drone.beta.norm() < 1e-12) continue;  // dropped, as in the controller
      const Vector5 direction = drone.beta.normalized();
      const double reach = safety.input_limit * (direction.lpNorm<1>() + 1.0);
      a.head(num_inputs) = direction.transpose() * projector.middleRows(5 * i, 5);
      rows.emplace_back(a, std::clamp(drone.c / drone.beta.norm(), -reach, reach));
    }
    paper.ineq_matrix.resize(static_cast<Index>(rows.size()), num_vars);
    paper.ineq_vector.resize(static_cast<Index>(rows.size()));
    for (std::size_t r = 0; r < rows.size(); ++r) {
      paper.ineq_matrix.row(static_cast<Index>(r)) = rows[r].first;
      paper.ineq_vector[static_cast<Index>(r)] = rows[r].second;
    }
    qp::GoldfarbIdnaniSolver solver;
    const qp::QpSolution solution = solver.solve(paper);
    ASSERT_EQ(solution.status, qp::QpStatus::Optimal) << "trial " << trial;
    EXPECT_LT(qp::kkt_residuals(paper, solution).max(), 1e-9);
    const Vector paper_input = projector * solution.x.head(num_inputs);
    const Vector5 paper_command = command + solution.x.segment<5>(num_inputs);
    EXPECT_LT((paper_input - d.autonomous_input).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_LT((paper_command - d.applied_command).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    ++compared;
  }
  EXPECT_EQ(compared, 10);
}

// A QP that cannot reach optimality (here: non-finite rows) is never applied: the controller
// falls back to the least safe input and says so.
TEST(Controller, UnsolvableProblemFallsBackSafely) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(30);
  Case c = random_case(rng, grid, 3);
  c.coverage.drones[1].beta[2] = std::numeric_limits<double>::quiet_NaN();
  ControllerParams params;
  const Vector5 command = (Vector5() << 0.1, 0, 0, 0, 0).finished();
  for (StealthMode mode : {StealthMode::Off, StealthMode::Paper, StealthMode::Exact}) {
    StealthController controller(params);
    const ControlDecision d = decide(controller, c.swarm, c.average, VirtualDrone::from_average(c.average),
                                                 command, c.coverage, mode);
    EXPECT_EQ(d.outcome, ControlOutcome::Fallback);
    EXPECT_EQ(d.qp_status, qp::QpStatus::InvalidInput);
    expect_decision_valid(d, c.swarm, c.average, params, mode);
    EXPECT_EQ(d.autonomous_input.norm(), 0.0) << "zero is safe in the interior of P";
    if (mode != StealthMode::Off) EXPECT_TRUE(d.applied_command.isZero()) << "and stealthy: the average stops";
  }
}

// The last resort (SPEC 7): a drone pushed e = 0.08 m above P (a gust, a flight field narrowed in
// flight) must come back at a_f·e = 0.08 m/s while three drones sit on the floor and may not sink.
// Each drone's share of any common command plus its own |u_a| ≤ 0.05 can do that, but not with
// Σ u_a = 0 (that needs e ≤ 4/3·u_max): the hard problem is infeasible and stealth is relaxed. The
// step is flagged, safe, and gives up as little stealth as the barriers allow: u_h',z = −0.03,
// u_a,z = (0.03, 0.03, 0.03, −0.05), so the average leaves the virtual drone at the least possible
// |Σ u_a,z|/n = (3·0.03 − 0.05)/4 = 0.01 m/s.
TEST(Controller, StealthIsRelaxedWhereNoStealthyInputIsSafeAndGivesUpTheLeast) {
  ControllerParams params;
  const SafetyParams& safety = params.safety;
  const double excess = 0.08;
  std::vector<Vector5> poses;
  for (int i = 0; i < 3; ++i) poses.push_back((Vector5() << i - 1.0, 0.5, safety.flight_lo.z(), 0.3, 1.0).finished());
  poses.push_back((Vector5() << 0.0, -0.5, safety.flight_hi.z() + excess, 0.3, 1.0).finished());
  const Swarm swarm = Swarm::from_poses(poses);
  const AveragePose average = average_pose(swarm);
  CoverageEvaluation coverage;
  coverage.drones.resize(4);  // β = 0: no performance rows, only safety against stealth
  for (StealthMode mode : {StealthMode::Paper, StealthMode::Exact}) {
    SCOPED_TRACE(mode == StealthMode::Paper ? "paper" : "exact");
    StealthController controller(params);
    const ControlDecision d =
        decide(controller, swarm, average, VirtualDrone::from_average(average), Vector5::Zero(), coverage, mode);
    EXPECT_EQ(d.outcome, ControlOutcome::StealthRelaxed);
    EXPECT_TRUE(d.human_clipped);
    expect_decision_valid(d, swarm, average, params, mode);  // safety of the total input
    const Vector total = d.total_input();
    EXPECT_LE(total[5 * 3 + 2], -safety.barrier_gain * excess + 1e-15) << "the drone above P comes back";
    EXPECT_NEAR(d.applied_command[2], -0.03, 1e-9);
    EXPECT_LT((d.applied_command - Vector5(0, 0, d.applied_command[2], 0, 0)).norm(), 1e-9);
    for (Index i = 0; i < 3; ++i) EXPECT_NEAR(d.autonomous_input[5 * i + 2], 0.03, 1e-9) << "drone " << i;
    EXPECT_NEAR(d.autonomous_input[5 * 3 + 2], -safety.input_limit, 1e-9);
    double mean_autonomous_z = 0.0;
    for (Index i = 0; i < 4; ++i) mean_autonomous_z += d.autonomous_input[5 * i + 2] / 4.0;
    EXPECT_NEAR(mean_autonomous_z, 0.01, 1e-9) << "the least stealth given up";
    for (Index i = 0; i < 4; ++i) {
      EXPECT_LT(d.autonomous_input.segment<2>(5 * i).norm(), 1e-9) << "nothing given up along x, y";
    }
  }
}

}  // namespace
}  // namespace stealthcov::core
