#include "stealthcov/sim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/safety.hpp"

namespace stealthcov::sim {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kRestorationTolerance = 1e-12;  // rad: more than rounding left after the restoration
constexpr double kNadirHorizontal = 1e-6;        // |ō_xy| below which the axis has no yaw to speak of

double elapsed_ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

}  // namespace

Deviations deviations(const core::AveragePose& average, const core::VirtualDrone& virtual_drone,
                      const Vector3& initial_axis) {
  return {(average.position - virtual_drone.position).norm(),
          core::angle_between(average.axis, virtual_drone.axis()),
          core::angle_between(average.axis, initial_axis)};
}

Simulation::Simulation(const SimulationConfig& config, std::unique_ptr<OperatorInput> input)
    : config_(config),
      input_(std::move(input)),
      grid_(config.grid),
      control_step_(grid_, config.coverage, config.controller, config.command_limits),
      swarm_(core::Swarm::from_poses(config.initial_poses)),
      importance_(grid_.num_cells(), config.coverage.importance.initial),
      control_(control_step_.create_data(std::max<Index>(swarm_.size(), 1))),
      restoration_(swarm_.size()) {
  if (config.initial_poses.empty()) throw std::invalid_argument("the swarm needs at least one drone");
  const core::AveragePose average = core::average_pose(swarm_);
  if (average.degenerate) {
    throw std::invalid_argument("the initial cameras cancel out: the average axis is undefined");
  }
  virtual_drone_ = core::VirtualDrone::from_average(average);
  initial_axis_ = average.axis;
}

Deviations Simulation::current_deviations() const {
  return deviations(core::average_pose(swarm_), virtual_drone_, initial_axis_);
}

const StepRecord& Simulation::step() {
  const double t = time();
  const double dt = config_.dt;
  const core::SafetyParams& safety = config_.controller.safety;
  StepRecord& record = record_;

  record.time = t;
  record.state = swarm_.state();
  record.virtual_drone = virtual_drone_;
  control_step_.compute(control_, t, swarm_, virtual_drone_, input_->latest(t, virtual_drone_),
                        importance_, dt, config_.mode);
  record.deadman = control_.gated.deadman;
  record.command_saturated = control_.gated.saturated;
  record.human_command = control_.human_command;
  record.average = control_.average;
  const Deviations now = deviations(record.average, virtual_drone_, initial_axis_);
  record.position_deviation = now.position;
  record.axis_deviation = now.axis;
  record.axis_drift = now.drift;
  record.coverage_ms = control_.coverage_ms;
  record.cost = control_.coverage.cost;
  record.cost_rate = control_.coverage.cost_rate;
  record.decision = control_.decision();
  record.control_ms = control_.control_ms;
  const auto phase_start = Clock::now();

  Vector& g = swarm_.state();
  g += dt * (record.decision.human_input + record.decision.autonomous_input);
  for (Index i = 0; i < swarm_.size(); ++i) {
    g[core::kDroneDofs * i + 3] = core::wrap_angle(g[core::kDroneDofs * i + 3]);
  }

  const bool stealth_held = config_.mode == core::StealthMode::Off ||
                            record.decision.outcome == core::ControlOutcome::Optimal;
  const core::AveragePose achieved = core::average_pose(swarm_);
  record.u_h_applied = record.decision.applied_command;
  if (stealth_held || achieved.degenerate) {
    virtual_drone_ = core::advance_virtual_drone(virtual_drone_, record.u_h_applied, dt);
  } else {
    // Stealth was given up this step: show the operator where the drones really are.
    virtual_drone_ = core::VirtualDrone::from_average(achieved);
  }
  record.restoration_residual = 0.0;
  record.axis_reseat = 0.0;
  if (config_.mode == core::StealthMode::Exact && stealth_held) {
    const core::StealthParams& stealth = config_.controller.stealth;
    record.restoration_residual =
        core::restore_average_axis(swarm_, virtual_drone_.axis(), safety.pitch_min,
                                   safety.pitch_max, stealth.restoration_iterations,
                                   stealth.rank_tolerance, restoration_);
    // Where the swarm cannot reach the virtual axis (cameras at a gimbal limit) or the Euler step
    // left more than the restoration's iterations remove (large dt), the first-order QP leaves an
    // O(dt²) gap; the virtual drone then takes the swarm's axis, as it is kept inside P: the
    // operator is never shown an axis the drones cannot have, and the gap never accumulates. The
    // restoration never widens the gap, so the jump is at most what the Euler step left.
    const core::AveragePose restored = core::average_pose(swarm_);
    if (record.restoration_residual > kRestorationTolerance && !restored.degenerate) {
      const Vector3 integrated_axis = virtual_drone_.axis();
      const Vector2 angles = core::axis_angles(restored.axis);
      // Near the nadir the yaw is the operator's heading, not the axis': keep it.
      if (restored.axis.head<2>().norm() > kNadirHorizontal) virtual_drone_.yaw = angles[0];
      virtual_drone_.pitch = angles[1];
      record.axis_reseat = core::angle_between(integrated_axis, virtual_drone_.axis());
    }
  }
  record.integrate_ms = elapsed_ms(phase_start);
  ++steps_;
  return record;
}

}  // namespace stealthcov::sim
