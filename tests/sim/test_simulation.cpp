#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <random>
#include <string>
#include <tuple>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::sim {
namespace {

constexpr double kHalfPi = std::numbers::pi / 2.0;

// The E-circle set-up of SPEC section 10 on a coarser grid (stealth does not depend on the
// resolution, and this keeps the suite fast).
SimulationConfig circle_config(core::StealthMode mode) {
  SimulationConfig config;
  config.grid.cell_size = 0.4;
  config.grid.num_yaw_bins = 7;
  config.grid.num_pitch_bins = 3;
  config.mode = mode;
  for (int i = 0; i < 3; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / 3.0;
    config.initial_poses.push_back(
        (Vector5() << std::cos(angle), std::sin(angle), 2.2, core::wrap_angle(angle), kHalfPi).finished());
  }
  return config;
}

struct RunStats {
  long steps = 0;
  double max_position_deviation = 0.0;
  double max_axis_deviation = 0.0;
  double max_axis_drift = 0.0;
  double max_autonomous_input = 0.0;
  long relaxed = 0, fallback = 0, clipped = 0;
  double max_kkt_residual = 0.0;
  double first_cost = 0.0, last_cost = 0.0;
  double min_pitch = 10.0, max_pitch = -10.0;
};

// Runs the simulation, asserting the invariants of every run at every step: every drone inside P,
// every pitch inside its limits, nothing non-finite, φ in [0, 1].
RunStats run(Simulation& simulation, double duration) {
  RunStats stats;
  const core::SafetyParams& safety = simulation.config().controller.safety;
  const long steps = std::lround(duration / simulation.config().dt);
  for (long k = 0; k < steps; ++k) {
    const StepRecord& r = simulation.step();
    if (k == 0) stats.first_cost = r.cost;
    stats.last_cost = r.cost;
    stats.max_position_deviation = std::max(stats.max_position_deviation, r.position_deviation);
    stats.max_axis_deviation = std::max(stats.max_axis_deviation, r.axis_deviation);
    stats.max_axis_drift = std::max(stats.max_axis_drift, r.axis_drift);
    stats.max_autonomous_input =
        std::max(stats.max_autonomous_input, r.decision.autonomous_input.cwiseAbs().maxCoeff());
    stats.relaxed += r.decision.outcome == core::ControlOutcome::StealthRelaxed;
    stats.fallback += r.decision.outcome == core::ControlOutcome::Fallback;
    stats.clipped += r.decision.human_clipped;
    stats.max_kkt_residual = std::max(stats.max_kkt_residual, r.decision.kkt_residual);
    EXPECT_TRUE(std::isfinite(r.cost) && std::isfinite(r.cost_rate)) << "t = " << r.time;
    EXPECT_TRUE(r.decision.total_input().allFinite()) << "t = " << r.time;
    const core::Swarm& swarm = simulation.swarm();
    EXPECT_TRUE(swarm.state().allFinite()) << "t = " << r.time;
    for (Index i = 0; i < swarm.size(); ++i) {
      const Vector3 p = swarm.position(i);
      EXPECT_TRUE((p.array() >= safety.flight_lo.array() - 1e-12).all() &&
                  (p.array() <= safety.flight_hi.array() + 1e-12).all())
          << "drone " << i << " left P at t = " << r.time;
      EXPECT_GE(swarm.pitch(i), safety.pitch_min - 1e-12) << "t = " << r.time;
      EXPECT_LE(swarm.pitch(i), safety.pitch_max + 1e-12) << "t = " << r.time;
      EXPECT_GT(swarm.yaw(i), -std::numbers::pi);
      EXPECT_LE(swarm.yaw(i), std::numbers::pi);
      stats.min_pitch = std::min(stats.min_pitch, swarm.pitch(i));
      stats.max_pitch = std::max(stats.max_pitch, swarm.pitch(i));
    }
    if (::testing::Test::HasFailure()) return stats;  // one report, not thousands
  }
  const Deviations last = simulation.current_deviations();
  stats.max_position_deviation = std::max(stats.max_position_deviation, last.position);
  stats.max_axis_deviation = std::max(stats.max_axis_deviation, last.axis);
  for (float phi : simulation.importance().values) {
    EXPECT_GE(phi, 0.0f);
    EXPECT_LE(phi, 1.0f);
  }
  stats.last_cost = simulation.importance().mean();
  stats.steps = steps;
  return stats;
}

class ECircle : public ::testing::TestWithParam<core::StealthMode> {};

TEST_P(ECircle, StealthHoldsOverTheWholeRun) {
  Simulation simulation(circle_config(GetParam()), std::make_unique<CircleInput>(0.05));
  const RunStats stats = run(simulation, 300.0);
  EXPECT_EQ(stats.steps, 6000);
  EXPECT_LT(stats.last_cost, stats.first_cost) << "J falls";
  EXPECT_NEAR(stats.max_autonomous_input, 0.05, 1e-9) << "coverage control saturates at times";
  EXPECT_EQ(stats.fallback, 0);
  switch (GetParam()) {
    case core::StealthMode::Off:
      EXPECT_GT(stats.max_position_deviation, 0.01) << "without stealth the average drifts";
      break;
    case core::StealthMode::Paper:
      EXPECT_LT(stats.max_position_deviation, 1e-9);
      EXPECT_EQ(stats.relaxed, 0);
      break;
    case core::StealthMode::Exact:
      EXPECT_LT(stats.max_position_deviation, 1e-9);
      EXPECT_LT(stats.max_axis_deviation, 1e-9);
      EXPECT_EQ(stats.relaxed, 0);
      break;
  }
}

INSTANTIATE_TEST_SUITE_P(Modes, ECircle,
                         ::testing::Values(core::StealthMode::Off, core::StealthMode::Paper,
                                           core::StealthMode::Exact),
                         [](const auto& info) {
                           switch (info.param) {
                             case core::StealthMode::Off: return std::string("off");
                             case core::StealthMode::Paper: return std::string("paper");
                             case core::StealthMode::Exact: return std::string("exact");
                           }
                           return std::string("unknown");
                         });

// With yaw and pitch commands too, `exact` keeps ō on the virtual camera to rounding, while
// `paper` lets it drift: its Euler steps are stealthy to first order only (errata E3).
TEST(ECircleWithAngularCommand, ExactKeepsTheAxisOnTheVirtualCamera) {
  const Vector2 angular_rate(0.01, -0.002);  // over 300 s: pitch from π/2 to about 0.97 rad
  RunStats exact_stats, paper_stats;
  for (core::StealthMode mode : {core::StealthMode::Exact, core::StealthMode::Paper}) {
    Simulation simulation(circle_config(mode), std::make_unique<CircleInput>(0.05, angular_rate));
    (mode == core::StealthMode::Exact ? exact_stats : paper_stats) = run(simulation, 300.0);
  }
  EXPECT_EQ(exact_stats.relaxed, 0);
  EXPECT_EQ(exact_stats.clipped, 0);
  EXPECT_GT(exact_stats.min_pitch, 0.1 + 0.05) << "cameras stayed away from the pitch floor";
  EXPECT_LT(exact_stats.max_position_deviation, 1e-9);
  EXPECT_LT(exact_stats.max_axis_deviation, 1e-9);
  EXPECT_GT(exact_stats.max_axis_drift, 0.3) << "the command really turned the cameras";
  EXPECT_GT(paper_stats.max_axis_deviation, 1e3 * exact_stats.max_axis_deviation + 1e-9);
}

// The operator pitches the average toward the gimbal floor and holds it there: the drones reach
// the floor, the applied command stops there, and stealth holds in every step.
TEST(CommandLimits, PitchingIntoTheFloorStopsTheAverageStealthily) {
  SimulationConfig config = circle_config(core::StealthMode::Exact);
  config.initial_poses[0][4] = 0.3;
  config.initial_poses[1][4] = 0.6;
  config.initial_poses[2][4] = 0.9;
  Simulation simulation(config, std::make_unique<ConstantInput>((Vector5() << 0, 0, 0, 0, -0.15).finished()));
  const RunStats stats = run(simulation, 20.0);
  EXPECT_EQ(stats.relaxed, 0);
  EXPECT_EQ(stats.fallback, 0);
  EXPECT_GT(stats.clipped, 0) << "the command was held back at the floor";
  EXPECT_LT(stats.max_position_deviation, 1e-9);
  EXPECT_LT(stats.max_axis_deviation, 1e-9);
  EXPECT_NEAR(stats.min_pitch, config.controller.safety.pitch_min, 1e-6) << "the floor was reached, not crossed";
}

// An operator pushing at full speed into one face of P or one gimbal limit, with n drones near it.
enum class Face { XHigh, XLow, YHigh, YLow, ZHigh, ZLow, PitchFloor, PitchCeiling };
constexpr Face kFaces[] = {Face::XHigh, Face::XLow, Face::YHigh, Face::YLow,
                           Face::ZHigh, Face::ZLow, Face::PitchFloor, Face::PitchCeiling};

std::string face_name(Face face) {
  constexpr const char* names[] = {"x_high", "x_low", "y_high", "y_low", "z_high", "z_low", "pitch_floor", "pitch_ceiling"};
  return names[static_cast<int>(face)];
}

class PushIntoALimit : public ::testing::TestWithParam<std::tuple<int, Face>> {};

// Stealth by construction (SPEC 7): the average stops at the wall (or slides along it) as close as
// the swarm can follow, while every step stays optimal (no relaxed step, KKT residual checked),
// stealthy to 1e−9 and safe (run() checks P and the gimbal limits at every step).
TEST_P(PushIntoALimit, TheAverageStopsAtTheLimitAndStealthHolds) {
  const auto [n, face] = GetParam();
  SimulationConfig config = circle_config(core::StealthMode::Exact);
  const core::SafetyParams& safety = config.controller.safety;
  const bool pitch_face = face == Face::PitchFloor || face == Face::PitchCeiling;
  const int axis = static_cast<int>(face) / 2;  // x, y, z for the faces of P
  const bool high = static_cast<int>(face) % 2 == 0;
  std::mt19937_64 rng(static_cast<unsigned>(7 * n + static_cast<int>(face)));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  config.initial_poses.clear();
  for (int i = 0; i < n; ++i) {
    Vector5 pose;
    pose << -3.0 + 6.0 * unit(rng), -3.0 + 6.0 * unit(rng), 2.05 + 0.3 * unit(rng), -3.1 + 6.2 * unit(rng),
        0.8 + 0.5 * unit(rng);
    if (pitch_face) {
      pose[3] = 0.6 * (unit(rng) - 0.5);  // near-parallel cameras: ō pitches with them
      pose[4] = face == Face::PitchFloor ? 0.2 + 0.3 * unit(rng) : 1.2 + 0.25 * unit(rng);
    } else {
      const double depth = (axis == 2 ? 0.15 : 0.5) * unit(rng) + 0.02;  // inside, near the face
      pose[axis] = high ? safety.flight_hi[axis] - depth : safety.flight_lo[axis] + depth;
    }
    config.initial_poses.push_back(pose);
  }
  Vector5 command = Vector5::Zero();
  if (pitch_face) {
    command[4] = face == Face::PitchFloor ? -0.15 : 0.15;
  } else {
    command[axis] = high ? 0.5 : -0.5;
  }
  Simulation simulation(config, std::make_unique<ConstantInput>(command));
  const RunStats stats = run(simulation, 20.0);
  EXPECT_EQ(stats.relaxed, 0);
  EXPECT_EQ(stats.fallback, 0);
  EXPECT_LT(stats.max_position_deviation, 1e-9);
  EXPECT_LT(stats.max_axis_deviation, 1e-9);
  EXPECT_LT(stats.max_kkt_residual, 1e-9);

  const core::AveragePose average = core::average_pose(simulation.swarm());
  const core::VirtualDrone& v = simulation.virtual_drone();
  if (pitch_face) {
    // Every camera at the limit: ō as far as the swarm's yaws let it go.
    const double limit = face == Face::PitchFloor ? safety.pitch_min : safety.pitch_max;
    for (Index i = 0; i < simulation.swarm().size(); ++i) {
      EXPECT_NEAR(simulation.swarm().pitch(i), limit, 1e-2) << "drone " << i;
    }
    EXPECT_NEAR(v.pitch, limit, 0.05);
  } else {
    const double wall = high ? safety.flight_hi[axis] : safety.flight_lo[axis];
    EXPECT_LT(std::abs(average.position[axis] - wall), 1e-2) << "the average reached the wall";
  }
}

INSTANTIATE_TEST_SUITE_P(EveryFace, PushIntoALimit,
                         ::testing::Combine(::testing::Values(1, 3, 32), ::testing::ValuesIn(kFaces)),
                         [](const auto& info) {
                           return face_name(std::get<1>(info.param)) + "_n" + std::to_string(std::get<0>(info.param));
                         });

// Errata E1: with the paper's literal worst observer, the far drone decides k = f2 − min_i f1 ≥ 0
// almost everywhere, so φ* = (k + 1)/2 ≥ 1/2: no observation ever lowers φ below one half,
// while the best observer drives the observed cells toward 0.
TEST(ObserverRule, PaperLiteralStallsCoverage) {
  double final_cost[2], min_phi[2];
  for (int literal = 0; literal < 2; ++literal) {
    SimulationConfig config = circle_config(core::StealthMode::Exact);
    config.coverage.importance.observer =
        literal ? core::ObserverRule::PaperLiteral : core::ObserverRule::Best;
    config.initial_poses[0].head<2>() = Vector2(-3.0, -3.0);
    config.initial_poses[1].head<2>() = Vector2(3.0, -3.0);
    config.initial_poses[2].head<2>() = Vector2(0.0, 3.0);
    Simulation simulation(config, std::make_unique<ZeroInput>());
    final_cost[literal] = run(simulation, 30.0).last_cost;
    const std::vector<float>& phi = simulation.importance().values;
    min_phi[literal] = *std::min_element(phi.begin(), phi.end());
  }
  EXPECT_LT(min_phi[0], 0.2) << "the best observer lowers φ where it looks";
  EXPECT_GT(min_phi[1], 0.5 - 1e-3) << "the worst observer never lowers φ below one half";
  EXPECT_LT(final_cost[0], final_cost[1] - 0.01);
}

// A drone exactly on a cell centre makes ‖β‖ tiny against c: the normalised right-hand side of its
// row exceeds 1e6. Bounded at what the input limits can reach, its slack stays O(u_max), the QP's
// scale that of the inputs, and the average stays on the virtual drone to 1e−12.
TEST(ECircle, RowsThatCannotBeMetKeepTheSlackBounded) {
  SimulationConfig config;
  config.grid.lo = Vector3(-1.0, -1.0, 2.0);
  config.grid.hi = Vector3(1.0, 1.0, 2.4);
  config.grid.num_yaw_bins = 5;
  config.grid.num_pitch_bins = 3;
  config.initial_poses = {(Vector5() << 0.1, 0.1, 2.1, 0.0, 1.2).finished(),
                          (Vector5() << -0.5, 0.3, 2.3, 2.0, 1.0).finished()};
  Simulation simulation(config, std::make_unique<ZeroInput>());
  {
    const core::CellGrid grid(config.grid);
    core::CoverageEvaluator evaluator(grid, config.coverage);
    core::ImportanceField phi(grid.num_cells(), 1.0);
    core::CoverageEvaluation coverage;
    evaluator.evaluate(simulation.swarm(), core::average_pose(simulation.swarm()), phi, 0.0, coverage);
    const core::DroneCoverage& drone = coverage.drones[0];
    EXPECT_GT(drone.c / drone.beta.norm(), 1e6) << "the case this test is about";
  }
  double max_slack = 0.0, max_deviation = 0.0, max_kkt = 0.0;
  for (int k = 0; k < 200; ++k) {
    const StepRecord& r = simulation.step();
    max_slack = std::max(max_slack, r.decision.slacks.maxCoeff());
    max_deviation = std::max(max_deviation, r.position_deviation);
    max_kkt = std::max(max_kkt, r.decision.kkt_residual);
    ASSERT_EQ(r.decision.outcome, core::ControlOutcome::Optimal) << "step " << k;
  }
  EXPECT_LT(max_slack, 2.0 * (std::sqrt(5.0) + 1.0) * config.controller.safety.input_limit);
  EXPECT_LT(max_kkt, 1e-12);
  EXPECT_LT(std::max(max_deviation, simulation.current_deviations().position), 1e-12);
}

TEST(Deadman, StaleReplayedCommandsAreZeroed) {
  CommandLimits limits;
  ReplayInput replay({{0.0, (Vector5() << 0.2, 0, 0, 0, 0).finished()},
                      {1.0, (Vector5() << 0.9, 0, 0, 0, 0.5).finished()}});
  EXPECT_TRUE(gate_command(replay.latest(-0.1, core::VirtualDrone{}), -0.1, limits).deadman) << "nothing sent yet";
  EXPECT_DOUBLE_EQ(gate_command(replay.latest(0.2, core::VirtualDrone{}), 0.2, limits).value[0], 0.2);
  EXPECT_TRUE(gate_command(replay.latest(0.5, core::VirtualDrone{}), 0.5, limits).deadman) << "older than 0.3 s";
  const GatedCommand saturated = gate_command(replay.latest(1.1, core::VirtualDrone{}), 1.1, limits);
  EXPECT_FALSE(saturated.deadman);
  EXPECT_TRUE(saturated.saturated);
  EXPECT_DOUBLE_EQ(saturated.value[0], 0.5);
  EXPECT_DOUBLE_EQ(saturated.value[4], 0.15);
  const GatedCommand nan = gate_command(HumanCommand{0.0, Vector5::Constant(std::nan(""))}, 0.0, limits);
  EXPECT_TRUE(nan.deadman);
  EXPECT_TRUE(nan.value.isZero());
}

TEST(Waypoints, CommandIsTheSlopeOfTheCurrentSegment) {
  WaypointInput input({{0.0, (Vector5() << 0, 0, 2.2, 3.0, 1.0).finished()},
                       {10.0, (Vector5() << 1, -2, 2.2, -3.0, 1.5).finished()}});
  const Vector5 command = input.latest(5.0, core::VirtualDrone{})->value;
  EXPECT_NEAR(command[0], 0.1, 1e-15);
  EXPECT_NEAR(command[1], -0.2, 1e-15);
  EXPECT_NEAR(command[3], (2 * std::numbers::pi - 6.0) / 10.0, 1e-12) << "yaw takes the short way";
  EXPECT_NEAR(command[4], 0.05, 1e-15);
  EXPECT_TRUE(input.latest(10.5, core::VirtualDrone{})->value.isZero());
}

TEST(VirtualDrone, StaysInsideTheFlightFieldUnderAnyCommand) {
  SimulationConfig config = circle_config(core::StealthMode::Exact);
  Simulation simulation(config, std::make_unique<ConstantInput>((Vector5() << 0.5, 0.5, 0.5, 0.1, -0.15).finished()));
  run(simulation, 40.0);
  const core::VirtualDrone& v = simulation.virtual_drone();
  const core::SafetyParams& safety = config.controller.safety;
  EXPECT_TRUE((v.position.array() <= safety.flight_hi.array()).all());
  EXPECT_GE(v.pitch, safety.pitch_min);
}

// Cameras each inside a gimbal range that ends at pitch_max = 1 can average to straight down
// (four at pitch_max, yawed a quarter turn apart): the virtual drone starts there, inside the
// average's range [pitch_min, π/2], and with no command nothing moves it and nothing falls back.
// With the range [pitch_min, pitch_max] its barrier drove it back at 0.57 rad/s with no command,
// which the swarm could not follow: every step fell back.
TEST(VirtualDrone, AnAverageSteeperThanTheGimbalCeilingIsNotDrivenBack) {
  SimulationConfig config = circle_config(core::StealthMode::Exact);
  config.controller.safety.pitch_max = 1.0;
  config.initial_poses.clear();
  for (int i = 0; i < 4; ++i) {
    config.initial_poses.push_back((Vector5() << (i % 2 ? 1.0 : -1.0), (i / 2 ? 1.0 : -1.0), 2.2,
                                    core::wrap_angle(kHalfPi * i), 1.0).finished());
  }
  Simulation simulation(config, std::make_unique<ConstantInput>(Vector5::Zero()));
  ASSERT_NEAR(simulation.virtual_drone().pitch, kHalfPi, 1e-12);
  const RunStats stats = run(simulation, 5.0);
  EXPECT_EQ(stats.relaxed, 0);
  EXPECT_EQ(stats.fallback, 0);
  EXPECT_EQ(stats.clipped, 0) << "no command, nothing to hold back";
  EXPECT_LT(stats.max_position_deviation, 1e-9);
  EXPECT_LT(stats.max_axis_deviation, 1e-9);
  EXPECT_NEAR(simulation.virtual_drone().pitch, kHalfPi, 1e-9);

  // Pitching up, the operator turns the average as the swarm can follow; it stays stealthy.
  Simulation pitching_up(config, std::make_unique<ConstantInput>((Vector5() << 0, 0, 0, 0, -0.15).finished()));
  const RunStats up = run(pitching_up, 5.0);
  EXPECT_EQ(up.relaxed + up.fallback, 0);
  EXPECT_LT(up.max_position_deviation, 1e-9);
  EXPECT_LT(up.max_axis_deviation, 1e-9);
  EXPECT_LT(pitching_up.virtual_drone().pitch, kHalfPi - 0.1) << "the average turned up";
}

// The last resort through the simulator: a drone started e = 0.08 m above P while three sit on
// its floor (Controller.StealthIsRelaxedWhereNoStealthyInputIsSafeAndGivesUpTheLeast). Stealth is
// relaxed only while no stealthy input is safe (with the three on the floor: e > 4/3·u_max/a_f),
// each such step is flagged and shows the operator where the drones are (the virtual drone takes
// their average), the drones stay safe and the one above P comes back, and after that every step
// is optimal and stealthy again.
TEST(LastResort, ADroneAboveTheFlightFieldRelaxesStealthUntilItCanComeBackStealthily) {
  SimulationConfig config = circle_config(core::StealthMode::Exact);
  const core::SafetyParams& safety = config.controller.safety;
  config.initial_poses.clear();
  for (int i = 0; i < 3; ++i) config.initial_poses.push_back((Vector5() << i - 1.0, 0.5, safety.flight_lo.z(), 0.3, 1.0).finished());
  config.initial_poses.push_back((Vector5() << 0.0, -0.5, safety.flight_hi.z() + 0.08, 0.3, 1.0).finished());
  Simulation simulation(config, std::make_unique<ConstantInput>(Vector5::Zero()));
  long relaxed = 0;
  double height = config.initial_poses[3][2];
  for (int k = 0; k < 60; ++k) {
    const StepRecord& r = simulation.step();
    SCOPED_TRACE("step " + std::to_string(k));
    EXPECT_NE(r.decision.outcome, core::ControlOutcome::Fallback);
    const double excess = r.state[5 * 3 + 2] - safety.flight_hi.z();
    const core::Swarm& swarm = simulation.swarm();
    for (Index i = 0; i < 3; ++i) EXPECT_GE(swarm.position(i).z(), safety.flight_lo.z() - 1e-15) << "drone " << i;
    EXPECT_LE(swarm.position(3).z(), height - config.dt * safety.barrier_gain * excess + 1e-15) << "it comes back";
    height = swarm.position(3).z();
    const Deviations after = simulation.current_deviations();
    if (r.decision.outcome == core::ControlOutcome::StealthRelaxed) {
      ++relaxed;
      EXPECT_GT(safety.barrier_gain * excess, 4.0 / 3.0 * safety.input_limit - 1e-12) << "relaxed while a stealthy input was safe";
      EXPECT_LE(after.position, 1e-12) << "the virtual drone shows the drones' average";
      EXPECT_LE(after.axis, 1e-12);
    } else {
      EXPECT_EQ(r.decision.outcome, core::ControlOutcome::Optimal);
      EXPECT_LT(r.position_deviation, 1e-9);
      EXPECT_LT(r.axis_deviation, 1e-9);
    }
  }
  // e_k = 0.08·(1 − a_f·dt)^k, above 4/3·u_max/a_f = 0.0667 for k = 0..3 with the three on the floor.
  EXPECT_EQ(relaxed, 4);
  EXPECT_EQ(simulation.steps(), 60);
}

}  // namespace
}  // namespace stealthcov::sim
