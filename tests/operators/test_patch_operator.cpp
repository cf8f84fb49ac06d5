#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "../core/test_grids.hpp"
#include "stealthcov/core/geometry.hpp"
#include "stealthcov/operators/patch_operator.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::operators {
namespace {

sim::SimulationConfig small_room() {
  sim::SimulationConfig config;
  config.grid = core::test_support::small_grid();
  config.controller.safety.flight_lo = Vector3(-2.0, -2.0, 2.0);
  config.controller.safety.flight_hi = Vector3(2.0, 2.0, 2.4);
  for (int i = 0; i < 3; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / 3.0;
    config.initial_poses.push_back(
        (Vector5() << 1.2 * std::cos(angle), 1.2 * std::sin(angle), 2.2, core::wrap_angle(angle), 1.2).finished());
  }
  return config;
}

PatchOperatorParams quick_params(const sim::SimulationConfig& config) {
  PatchOperatorParams params;
  params.start_time = 0.5;
  params.rescore_period = 1.0;
  params.dwell_timeout = 100.0;
  params.travel_timeout = 100.0;
  params.pilot.position_gain = 1.0;
  params.pilot.angle_gain = 1.0;
  params.pilot.limits = config.command_limits;
  params.flight = config.controller.safety;
  params.view_distance = 1.0;
  return params;
}

ScoredPatch patch_at(const Vector3& centre, const Vector3& normal, double area, double badness, int id) {
  return {.key = patch_key(centre, normal, 0.4, id), .centre = centre, .normal = normal.normalized(),
          .area = area, .badness = badness};
}

TEST(Pilot, SaturatesEveryComponentAtTheCommandLimits) {
  PilotParams pilot;
  const core::VirtualDrone at{.position = Vector3(0, 0, 2.2), .yaw = 3.0, .pitch = 0.2};
  const ViewPose far{.position = Vector3(10, -10, 12), .yaw = -3.0, .pitch = 1.5};
  const Vector5 command = pilot_command(at, far, pilot);
  EXPECT_DOUBLE_EQ(command[0], 0.5);
  EXPECT_DOUBLE_EQ(command[1], -0.5);
  EXPECT_DOUBLE_EQ(command[2], 0.5);
  // From yaw 3 to −3 the short way is +0.28 rad (through ±π), not −6.
  EXPECT_GT(command[3], 0.0);
  EXPECT_NEAR(command[3], std::min(0.15, 0.5 * (2 * std::numbers::pi - 6.0)), 1e-12);
  EXPECT_DOUBLE_EQ(command[4], 0.15);
  const Vector5 near = pilot_command(at, {.position = Vector3(0.1, 0, 2.2), .yaw = 3.0, .pitch = 0.2}, pilot);
  EXPECT_NEAR(near[0], 0.05, 1e-12) << "proportional inside the limits";
}

TEST(ViewingPose, StandsOffAlongTheNormalInsidePAndAimsAtThePatch) {
  core::SafetyParams flight;  // P = [−4, 4]² × [2.0, 2.4], pitch in [0.1, π/2]
  // A wardrobe side facing −x at x = 3.5, 0.8 m up.
  const ScoredPatch side = patch_at(Vector3(3.5, 1.0, 0.8), Vector3(-1, 0, 0), 0.16, 1.0, 0);
  const ViewPose pose = viewing_pose(side, 1.0, flight, 0.0);
  EXPECT_NEAR(pose.position.x(), 2.5, 1e-12);
  EXPECT_NEAR(pose.position.y(), 1.0, 1e-12);
  EXPECT_NEAR(pose.position.z(), 2.05, 1e-12) << "clamped into P with the margin";
  EXPECT_NEAR(pose.yaw, 0.0, 1e-12) << "looking +x, at the surface";
  const Vector3 axis = core::optical_axis(pose.yaw, pose.pitch);
  EXPECT_NEAR(core::angle_between(axis, side.centre - pose.position), 0.0, 1e-12);
  EXPECT_GT(-side.normal.dot(axis), 0.0) << "the camera sees the patch from the side it faces";

  // A floor patch straight below P's top: the pitch is clamped, the yaw kept.
  const ScoredPatch floor = patch_at(Vector3(-1.0, -1.0, 0.0), Vector3(0, 0, 1), 0.16, 1.0, 1);
  const ViewPose above = viewing_pose(floor, 1.0, flight, 0.7);
  EXPECT_NEAR(above.position.z(), 2.05, 1e-12);
  EXPECT_NEAR(above.yaw, 0.7, 1e-12);
  EXPECT_LE(above.pitch, flight.pitch_max);
  EXPECT_GT(above.pitch, flight.pitch_max - 0.05);
}

// The operator, given one bad patch, flies the virtual drone to its viewing pose within the command
// limits, and once the scorer says it improved, moves on to the next.
TEST(PatchOperator, DrivesTheVirtualDroneToTheWorstPatchAndMovesOnWhenItImproves) {
  const sim::SimulationConfig config = small_room();
  const PatchOperatorParams params = quick_params(config);
  const ScoredPatch first = patch_at(Vector3(1.5, 0.5, 0.8), Vector3(-1, 0, 0), 0.16, 0.9, 0);
  const ScoredPatch second = patch_at(Vector3(-1.0, -1.5, 0.6), Vector3(0, 1, 0), 0.16, 0.8, 1);
  const ScoredPatch small = patch_at(Vector3(0.0, 1.5, 0.6), Vector3(0, -1, 0), 0.01, 1.0, 2);
  double first_fixed_at = 1e9;
  auto scorer = [&](double t) {
    ScoredPatch a = first, b = second, c = small;
    if (t >= first_fixed_at) a.badness = 0.1;
    return std::vector<ScoredPatch>{a, b, c};
  };
  auto owned = std::make_unique<PatchOperator>(params, scorer);
  const PatchOperator& patrol = *owned;
  sim::Simulation simulation(config, std::move(owned));
  const ViewPose target = viewing_pose(first, params.view_distance, params.flight, 0.0);

  double max_linear = 0, max_angular = 0;
  const auto run_until = [&](double end) {
    while (simulation.time() < end - 1e-9) {
      const sim::StepRecord& r = simulation.step();
      max_linear = std::max(max_linear, r.human_command.head<3>().cwiseAbs().maxCoeff());
      max_angular = std::max(max_angular, r.human_command.tail<2>().cwiseAbs().maxCoeff());
      if (r.time < params.start_time) EXPECT_TRUE(r.human_command.isZero()) << "hands off before the start";
      EXPECT_FALSE(r.deadman) << "commands every 0.1 s never go stale at t = " << r.time;
    }
  };
  run_until(25.0);  // the yaw may need to turn up to π at 0.15 rad/s
  ASSERT_EQ(patrol.visits().size(), 1u);
  EXPECT_EQ(patrol.visits()[0].patch.key, first.key) << "largest area × badness first";
  const core::VirtualDrone& reached = simulation.virtual_drone();
  EXPECT_LT((reached.position - target.position).norm(), params.arrive_distance);
  EXPECT_LT(std::abs(core::wrap_angle(reached.yaw - target.yaw)), params.arrive_angle);
  EXPECT_LT(std::abs(reached.pitch - target.pitch), params.arrive_angle);
  EXPECT_GE(patrol.visits()[0].arrived_at, params.start_time);
  EXPECT_LE(max_linear, config.command_limits.linear + 1e-12);
  EXPECT_LE(max_angular, config.command_limits.angular + 1e-12);
  EXPECT_GT(max_linear, 0.49) << "a far target is approached at the limit";

  first_fixed_at = simulation.time();
  run_until(50.0);
  ASSERT_EQ(patrol.visits().size(), 2u);
  EXPECT_GE(patrol.visits()[0].left_at, first_fixed_at);
  EXPECT_NEAR(patrol.visits()[0].badness_when_left, 0.1, 1e-12);
  EXPECT_EQ(patrol.visits()[1].patch.key, second.key);
  const ViewPose second_target = viewing_pose(second, params.view_distance, params.flight, 0.0);
  EXPECT_LT((simulation.virtual_drone().position - second_target.position).norm(), params.arrive_distance);
  // Stealth: the drones' average follows the virtual drone throughout.
  EXPECT_LT(simulation.current_deviations().position, 1e-9);
}

// A slower operator than the deadman timeout is stopped by the same gate as a person: between its
// commands the simulation zeroes u_h.
TEST(PatchOperator, GoesThroughTheDeadmanGate) {
  sim::SimulationConfig config = small_room();
  PatchOperatorParams params = quick_params(config);
  params.command_period = 0.5;  // slower than the 0.3 s deadman timeout
  const ScoredPatch far = patch_at(Vector3(-1.5, -1.5, 0.6), Vector3(1, 0, 0), 0.16, 1.0, 0);
  sim::Simulation simulation(config, std::make_unique<PatchOperator>(params, [&](double) {
    return std::vector<ScoredPatch>{far};
  }));
  long deadman_steps = 0, moving_steps = 0;
  while (simulation.time() < 4.0) {
    const sim::StepRecord& r = simulation.step();
    if (r.time < params.start_time) continue;
    if (r.deadman) {
      ++deadman_steps;
      EXPECT_TRUE(r.human_command.isZero()) << "t = " << r.time;
    } else {
      moving_steps += !r.human_command.isZero();
    }
  }
  EXPECT_GT(deadman_steps, 0);
  EXPECT_GT(moving_steps, 0);
}

TEST(PatchOperator, HoldsStillWhenNothingIsWorthVisiting) {
  const sim::SimulationConfig config = small_room();
  const PatchOperatorParams params = quick_params(config);
  const ScoredPatch good = patch_at(Vector3(1.0, 1.0, 0.6), Vector3(0, 0, 1), 1.0, 0.01, 0);  // below min_badness
  auto owned = std::make_unique<PatchOperator>(params, [&](double) { return std::vector<ScoredPatch>{good}; });
  const PatchOperator& patrol = *owned;
  sim::Simulation simulation(config, std::move(owned));
  const Vector3 start = simulation.virtual_drone().position;
  while (simulation.time() < 3.0) EXPECT_TRUE(simulation.step().human_command.isZero());
  EXPECT_TRUE(patrol.visits().empty());
  EXPECT_EQ(simulation.virtual_drone().position, start);
}

}  // namespace
}  // namespace stealthcov::operators
