// Randomised missions (issue 10): thousands of short missions on coarse grids, with drones started
// at and near every limit of P and the gimbal and an operator who sends anything at all, hold the
// invariants of SPEC sections 6–8 at every step: safety (P, the gimbal, |u_a| ≤ u_max), nothing
// non-finite in the state or the record, and stealth to 1e−9 wherever the step is not flagged.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <string>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/safety.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kStealthTolerance = 1e-9;  // m and rad (SPEC section 7)
constexpr double kSafetyTolerance = 1e-12;  // rounding of a state of order 1
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using Random = std::mt19937_64;

double uniform(Random& random, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(random);
}
int uniform_int(Random& random, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(random);
}
bool chance(Random& random, double p) { return std::bernoulli_distribution(p)(random); }

// ∠(a, b) by atan2, written out here rather than taken from the code under test.
double angle(const Vector3& a, const Vector3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

// A value of [lo, hi] drawn to hit the limits: exactly on one, a hair inside one, or anywhere.
double near_limit(Random& random, double lo, double hi) {
  static constexpr std::array<double, 4> kHairs{0.0, 1e-12, 1e-9, 1e-6};
  const double hair = kHairs[static_cast<std::size_t>(uniform_int(random, 0, 3))];
  switch (uniform_int(random, 0, 2)) {
    case 0: return lo + hair;
    case 1: return hi - hair;
    default: return uniform(random, lo, hi);
  }
}

// What an operator script or a broken client may send: commands inside and far beyond the limits,
// NaN, ±inf, huge and subnormal components, stale, future and NaN time stamps, nothing at all, or
// a full push toward the nearest wall of P or of the gimbal, often held over several steps.
class AdversarialInput final : public OperatorInput {
 public:
  AdversarialInput(std::uint64_t seed, const core::SafetyParams& safety)
      : random_(seed), safety_(safety) {}

  std::optional<HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) override {
    if (held_ && chance(random_, 0.7)) return HumanCommand{t, held_value_};
    held_ = false;
    HumanCommand command{t, Vector5::Zero()};
    switch (uniform_int(random_, 0, 9)) {
      case 0: return std::nullopt;
      case 1:
        for (int k = 0; k < 5; ++k) command.value[k] = uniform(random_, -0.6, 0.6);
        break;
      case 2:
        for (int k = 0; k < 5; ++k) command.value[k] = uniform(random_, -1.0, 1.0) * std::pow(10.0, uniform_int(random_, 1, 12));
        break;
      case 3: {
        static constexpr std::array<double, 8> kHostile{kNaN, kInf, -kInf, 1e300, -1e300,
                                                        std::numeric_limits<double>::max(),
                                                        std::numeric_limits<double>::denorm_min(), -0.0};
        for (int k = 0; k < 5; ++k) {
          command.value[k] = chance(random_, 0.5) ? kHostile[static_cast<std::size_t>(uniform_int(random_, 0, 7))]
                                                  : uniform(random_, -0.5, 0.5);
        }
        break;
      }
      case 4:
        command.value = push_to_nearest_limit(virtual_drone);
        break;
      case 5: {  // a time stamp that is stale, in the future, or not a number
        for (int k = 0; k < 5; ++k) command.value[k] = uniform(random_, -0.5, 0.5);
        static constexpr std::array<double, 5> kOffsets{-0.2999, -0.3001, -10.0, 5.0, kNaN};
        command.time = t + kOffsets[static_cast<std::size_t>(uniform_int(random_, 0, 4))];
        break;
      }
      default:  // the drones pushed at full command into a wall or the gimbal stop, held
        command.value = push_to_nearest_limit(virtual_drone);
        held_ = true;
        held_value_ = command.value;
        break;
    }
    return command;
  }

 private:
  Vector5 push_to_nearest_limit(const core::VirtualDrone& virtual_drone) {
    Vector5 value = Vector5::Zero();
    for (int k = 0; k < 3; ++k) {
      const double to_lo = virtual_drone.position[k] - safety_.flight_lo[k];
      const double to_hi = safety_.flight_hi[k] - virtual_drone.position[k];
      value[k] = to_lo < to_hi ? -1e3 : 1e3;
    }
    value[3] = chance(random_, 0.5) ? 1e3 : -1e3;
    value[4] = virtual_drone.pitch - safety_.pitch_min < safety_.pitch_max - virtual_drone.pitch ? -1e3 : 1e3;
    return value;
  }

  Random random_;
  core::SafetyParams safety_;
  bool held_ = false;
  Vector5 held_value_ = Vector5::Zero();
};

SimulationConfig random_mission(Random& random, int num_drones) {
  SimulationConfig config;
  core::GridSpec& grid = config.grid;
  grid.lo = Vector3(-2.0, -2.0, 0.4);
  grid.hi = Vector3(2.0, 2.0, 1.2);
  grid.cell_size = chance(random, 0.5) ? 0.8 : 0.4;
  grid.num_yaw_bins = uniform_int(random, 2, 5);
  grid.num_pitch_bins = uniform_int(random, 1, 3);
  config.coverage.evaluation.threads = 1;
  config.coverage.importance.initial = uniform(random, 0.0, 1.0);

  static constexpr std::array<core::StealthMode, 4> kModes{
      core::StealthMode::Off, core::StealthMode::Paper, core::StealthMode::Exact, core::StealthMode::Exact};
  config.mode = kModes[static_cast<std::size_t>(uniform_int(random, 0, 3))];

  core::SafetyParams& safety = config.controller.safety;
  safety.flight_lo = Vector3(-2.0, -2.0, 2.0);
  safety.flight_hi = Vector3(2.0, 2.0, 2.4);
  if (chance(random, 0.3)) {  // a narrower gimbal range
    safety.pitch_min = uniform(random, 0.05, 0.8);
    safety.pitch_max = uniform(random, safety.pitch_min + 0.05, kPi / 2.0);
  }
  static constexpr std::array<double, 4> kInputLimits{0.05, 0.05, 0.5, 1e-3};
  safety.input_limit = kInputLimits[static_cast<std::size_t>(uniform_int(random, 0, 3))];
  static constexpr std::array<double, 5> kSteps{0.05, 0.05, 0.05, 0.2, 1.0};
  config.dt = kSteps[static_cast<std::size_t>(uniform_int(random, 0, 4))];
  safety.barrier_gain = uniform(random, 0.1, 1.0) / config.dt;  // a_f·dt ≤ 1 (the config's rule)

  const bool coincident = chance(random, 0.05);  // every drone on the same pose
  for (int i = 0; i < num_drones; ++i) {
    if (coincident && i > 0) {
      config.initial_poses.push_back(config.initial_poses.front());
      continue;
    }
    Vector5 pose;
    for (int k = 0; k < 3; ++k) pose[k] = near_limit(random, safety.flight_lo[k], safety.flight_hi[k]);
    pose[3] = near_limit(random, -kPi + 1e-12, kPi);
    pose[4] = near_limit(random, safety.pitch_min, safety.pitch_max);
    config.initial_poses.push_back(pose);
  }
  return config;
}

bool record_is_finite(const StepRecord& r) {
  const core::ControlDecision& d = r.decision;
  return std::isfinite(r.cost) && std::isfinite(r.cost_rate) && r.state.allFinite() &&
         r.average.position.allFinite() && r.average.axis.allFinite() &&
         std::isfinite(r.average.axis_sum_norm) && r.virtual_drone.position.allFinite() &&
         std::isfinite(r.virtual_drone.yaw) && std::isfinite(r.virtual_drone.pitch) &&
         r.human_command.allFinite() && d.human_input.allFinite() && d.autonomous_input.allFinite() &&
         d.slacks.allFinite() && std::isfinite(d.kkt_residual) && std::isfinite(r.position_deviation) &&
         std::isfinite(r.axis_deviation) && std::isfinite(r.axis_drift) &&
         std::isfinite(r.restoration_residual);
}

struct Figures {
  long missions = 0, steps = 0;
  long deadman = 0, saturated = 0, human_clipped = 0;
  std::map<std::string, long> flagged;  // "outcome / qp status of the hard solve" → steps
  long virtual_pitch_above_max = 0;     // steps that began with θ̄v > pitch_max (the average's range is wider)
  // Over the steps flagged optimal: paper and exact (position), exact (axis).
  long stealth_steps = 0;
  double max_position_error = 0.0;
  long position_misses = 0;  // ‖p̄ − p̄_v‖ > 1e−9, not flagged
  std::string first_position_miss;
  double max_axis_error = 0.0;  // where the record's restoration residual is ≤ 1e−9
  long axis_reseated = 0;       // the virtual drone took the swarm's axis after the restoration
  double max_axis_reseat = 0.0;  // the largest such jump
  long restoration_misses = 0;  // ∠(ō, ō_v) > 1e−9, shown by the record's restoration residual
  double max_restoration_miss = 0.0;
  std::string first_restoration_miss;
};

// The controller accepts an answer that misses its box or the stealth rows by up to 1e−6 (m/s,
// rad/s; controller.cpp kInputTolerance) and then clamps it into the box, so on each step flagged
// optimal ‖p̄ − p̄_v‖ may grow by dt·2√3·1e−6 (1e−6 per axis from the clamp, 1e−6/n from the rows).
constexpr double kAcceptedInputMiss = 1e-6;

// One mission: checks every step and adds to the figures.
void run_mission(std::uint64_t seed, int num_drones, int num_steps, Figures& figures) {
  Random random(seed);
  const SimulationConfig config = random_mission(random, num_drones);
  const core::SafetyParams& safety = config.controller.safety;
  Simulation simulation(config, std::make_unique<AdversarialInput>(seed ^ 0x5eedu, safety));
  const std::string where = "seed " + std::to_string(seed) + ", n = " + std::to_string(num_drones);
  double position_bound = kStealthTolerance;

  for (int k = 0; k < num_steps; ++k) {
    const StepRecord& r = simulation.step();
    const std::string at = where + ", step " + std::to_string(k);
    ++figures.steps;
    figures.deadman += r.deadman;
    figures.saturated += r.command_saturated;
    figures.human_clipped += r.decision.human_clipped;

    ASSERT_TRUE(record_is_finite(r)) << at;
    for (float phi : simulation.importance().values) ASSERT_TRUE(phi >= 0.0f && phi <= 1.0f) << at;
    ASSERT_LE(r.decision.autonomous_input.cwiseAbs().maxCoeff(), safety.input_limit + kSafetyTolerance) << at;
    ASSERT_LE(r.human_command.head<3>().cwiseAbs().maxCoeff(), config.command_limits.linear + kSafetyTolerance) << at;
    ASSERT_LE(std::abs(r.human_command[3]), config.command_limits.angular + kSafetyTolerance) << at;
    // The average of cameras inside the gimbal limits can look down more steeply than pitch_max
    // (two cameras at pitch_max facing each other average to straight down): the virtual drone's
    // range is the average's, and nothing turns it faster than the operator may.
    ASSERT_LE(std::abs(r.human_command[4]), config.command_limits.angular + kSafetyTolerance) << at;
    const core::PitchRange virtual_pitch = core::average_pitch_range(safety, num_drones);
    ASSERT_GE(r.virtual_drone.pitch, virtual_pitch.min - kSafetyTolerance) << at;
    ASSERT_LE(r.virtual_drone.pitch, virtual_pitch.max + kSafetyTolerance) << at;
    figures.virtual_pitch_above_max += r.virtual_drone.pitch > safety.pitch_max;

    const core::Swarm& swarm = simulation.swarm();
    ASSERT_TRUE(swarm.state().allFinite()) << at;
    for (Index i = 0; i < swarm.size(); ++i) {
      const Vector3 p = swarm.position(i);
      ASSERT_TRUE((p.array() >= safety.flight_lo.array() - kSafetyTolerance).all() &&
                  (p.array() <= safety.flight_hi.array() + kSafetyTolerance).all())
          << at << ": drone " << i << " left P at " << p.transpose();
      ASSERT_GE(swarm.pitch(i), safety.pitch_min - kSafetyTolerance) << at << ": drone " << i;
      ASSERT_LE(swarm.pitch(i), safety.pitch_max + kSafetyTolerance) << at << ": drone " << i;
      ASSERT_GT(swarm.yaw(i), -kPi) << at << ": drone " << i;
      ASSERT_LE(swarm.yaw(i), kPi) << at << ": drone " << i;
    }
    const core::VirtualDrone& virtual_drone = simulation.virtual_drone();
    ASSERT_TRUE((virtual_drone.position.array() >= safety.flight_lo.array() - kSafetyTolerance).all() &&
                (virtual_drone.position.array() <= safety.flight_hi.array() + kSafetyTolerance).all())
        << at << ": the virtual drone left P";

    const core::ControlOutcome outcome = r.decision.outcome;
    if (outcome != core::ControlOutcome::Optimal) {
      ++figures.flagged[std::string(core::to_string(outcome)) + " / " + qp::to_string(r.decision.qp_status)];
      // Stealth was given up: the virtual drone now shows the drones' real average.
      position_bound = kStealthTolerance;
      continue;
    }
    if (config.mode == core::StealthMode::Off) continue;
    ++figures.stealth_steps;
    const core::AveragePose average = core::average_pose(swarm);
    ASSERT_FALSE(average.degenerate) << at << ": pitches above 0 cannot cancel out";
    const double position_error = (average.position - virtual_drone.position).norm();
    position_bound += config.dt * 2.0 * std::sqrt(3.0) * kAcceptedInputMiss;
    ASSERT_LE(position_error, position_bound) << at;
    figures.max_position_error = std::max(figures.max_position_error, position_error);
    if (position_error > kStealthTolerance && figures.position_misses++ == 0) figures.first_position_miss = at;

    if (config.mode != core::StealthMode::Exact) continue;
    const double axis_error = angle(average.axis, virtual_drone.axis());
    // Whatever the restoration left is in the record. Beyond rounding (1e-12 rad) the virtual drone
    // takes the swarm's axis (sim::Simulation::step), so ō_v then equals ō, and the record flags
    // the jump. The restoration never widens the gap the Euler step left, so neither the residual
    // nor the jump exceeds that gap, recomputed here from the step's inputs.
    Vector euler_state = r.state + config.dt * r.decision.total_input();
    Vector3 euler_axis_sum = Vector3::Zero();
    for (Index i = 0; i < swarm.size(); ++i) {
      euler_axis_sum += core::optical_axis(euler_state[core::kDroneDofs * i + 3], euler_state[core::kDroneDofs * i + 4]);
    }
    const double euler_gap =
        angle(euler_axis_sum, core::advance_virtual_drone(r.virtual_drone, r.u_h_applied, config.dt).axis());
    ASSERT_LE(r.restoration_residual, euler_gap + 1e-12) << at << ": the restoration widened the gap";
    if (r.restoration_residual <= 1e-12) {
      ASSERT_NEAR(r.restoration_residual, axis_error, 1e-12) << at;
      ASSERT_EQ(r.axis_reseat, 0.0) << at << ": a re-seat flagged without one";
    } else {
      ASSERT_LE(axis_error, kStealthTolerance) << at << ": the virtual drone did not take the swarm's axis";
      ASSERT_LE(r.axis_reseat, euler_gap + kStealthTolerance) << at << ": the virtual drone jumped further than the gap";
      figures.axis_reseated += r.axis_reseat > 0.0;
      figures.max_axis_reseat = std::max(figures.max_axis_reseat, r.axis_reseat);
    }
    if (r.restoration_residual > kStealthTolerance) {
      if (figures.restoration_misses++ == 0) figures.first_restoration_miss = at;
      figures.max_restoration_miss = std::max(figures.max_restoration_miss, r.restoration_residual);
    } else {
      figures.max_axis_error = std::max(figures.max_axis_error, axis_error);
    }
  }
  ++figures.missions;
}

TEST(RandomMissions, SafetyFinitenessAndStealthHoldAtEveryStep) {
  Figures figures;
  constexpr std::uint64_t kMissions = 3000;
  for (std::uint64_t seed = 1; seed <= kMissions && !::testing::Test::HasFatalFailure(); ++seed) {
    Random random(seed * 0x9e3779b97f4a7c15u);
    const int num_drones = seed % 100 == 0 ? 32 : uniform_int(random, 1, 8);
    run_mission(seed, num_drones, num_drones == 32 ? 10 : 25, figures);
  }
  EXPECT_EQ(figures.missions, static_cast<long>(kMissions));
  EXPECT_GT(figures.stealth_steps, figures.steps / 4) << "the stealth properties were exercised";
  EXPECT_GT(figures.deadman, 0);
  EXPECT_GT(figures.human_clipped, 0);
  // u_h' = 0, U_a = 0 is safe and stealthy wherever every drone and the virtual drone are inside
  // their ranges, as they are here at every step: the hard problem is never infeasible, so a
  // flagged step would be a failure of the solver or of the answer check.
  EXPECT_TRUE(figures.flagged.empty()) << "steps were relaxed or fell back";

  std::cout << "random missions: " << figures.missions << " missions, " << figures.steps << " steps ("
            << figures.stealth_steps << " optimal under paper/exact); deadman " << figures.deadman
            << ", saturated " << figures.saturated << ", human clipped " << figures.human_clipped
            << "\n  flagged (outcome / qp status of the hard solve):";
  for (const auto& [reason, count] : figures.flagged) std::cout << " " << reason << " " << count << ";";
  std::cout << "\n  optimal steps: max ‖p̄ − p̄_v‖ = " << figures.max_position_error << " m, "
            << figures.position_misses << " above 1e-9 (first: "
            << (figures.position_misses ? figures.first_position_miss : "none") << ")"
            << "\n  exact, optimal: max ∠(ō, ō_v) = " << figures.max_axis_error
            << " rad where the restoration residual is ≤ 1e-9; " << figures.restoration_misses
            << " steps with a residual above 1e-9 (max " << figures.max_restoration_miss << " rad, first: "
            << (figures.restoration_misses ? figures.first_restoration_miss : "none") << "); the virtual drone took"
            << " the swarm's axis at " << figures.axis_reseated << " steps (largest jump " << figures.max_axis_reseat << " rad)"
            << "\n  virtual pitch above pitch_max (inside the average's range) at " << figures.virtual_pitch_above_max
            << " steps\n";
}

}  // namespace
}  // namespace stealthcov::sim
