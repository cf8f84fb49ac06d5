#pragma once
// The simulator loop of SPEC section 8: it owns time, the drones, the virtual drone and φ.
#include <memory>
#include <vector>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/coverage.hpp"
#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/stealth.hpp"
#include "stealthcov/sim/control_step.hpp"
#include "stealthcov/sim/operator_input.hpp"

namespace stealthcov::sim {

struct SimulationConfig {
  core::GridSpec grid;
  core::CoverageParams coverage;
  core::ControllerParams controller;
  CommandLimits command_limits;
  core::StealthMode mode = core::StealthMode::Exact;
  double dt = 0.05;
  std::vector<Vector5> initial_poses;  // (x, y, z, yaw, pitch) per drone
};

// What happened over one step [t, t + dt): the state at t and the inputs applied after it.
struct StepRecord {
  double time = 0.0;
  double cost = 0.0;       // J(t)
  double cost_rate = 0.0;  // J̇(t) with the drones at rest
  Vector state;            // G(t), 5n
  core::AveragePose average;
  core::VirtualDrone virtual_drone;
  Vector5 human_command = Vector5::Zero();  // u_h after deadman, saturation and the virtual clip
  Vector5 u_h_applied = Vector5::Zero();    // u_h', the command the average followed (SPEC 7)
  bool deadman = false;
  bool command_saturated = false;
  core::ControlDecision decision;
  double position_deviation = 0.0;  // ‖p̄ − p̄_v‖
  double axis_deviation = 0.0;      // ∠(ō, ō_v)
  double axis_drift = 0.0;          // ∠(ō, ō(0))
  double restoration_residual = 0.0;  // ∠(ō, ō_v) after the restoration (exact mode), else 0
  // ∠ by which the virtual drone's axis was moved onto the swarm's where the restoration left more
  // than rounding (exact mode; at most what the Euler step left), else 0: a flagged step.
  double axis_reseat = 0.0;
  // Wall time of the step's parts: the coverage pass (f2, f1, partition, rows and the fused φ
  // update), the QP with its fallbacks, and the integration with restoration.
  double coverage_ms = 0.0, control_ms = 0.0, integrate_ms = 0.0;
};

// Deviations of a swarm's average from the virtual drone and from the initial axis.
struct Deviations {
  double position = 0.0, axis = 0.0, drift = 0.0;
};
Deviations deviations(const core::AveragePose& average, const core::VirtualDrone& virtual_drone,
                      const Vector3& initial_axis);

class Simulation {
 public:
  Simulation(const SimulationConfig& config, std::unique_ptr<OperatorInput> input);

  // Advances one step and returns its record. A warm step allocates nothing.
  const StepRecord& step();

  double time() const { return static_cast<double>(steps_) * config_.dt; }
  long steps() const { return steps_; }
  const SimulationConfig& config() const { return config_; }
  const core::CellGrid& grid() const { return grid_; }
  const core::Swarm& swarm() const { return swarm_; }
  const core::VirtualDrone& virtual_drone() const { return virtual_drone_; }
  const core::ImportanceField& importance() const { return importance_; }
  const Vector3& initial_axis() const { return initial_axis_; }
  const OperatorInput& input() const { return *input_; }
  Deviations current_deviations() const;

 private:
  SimulationConfig config_;
  std::unique_ptr<OperatorInput> input_;
  core::CellGrid grid_;
  ControlStep control_step_;
  core::Swarm swarm_;
  core::VirtualDrone virtual_drone_;
  core::ImportanceField importance_;
  ControlStepData control_;
  core::RestorationWorkspace restoration_;
  Vector3 initial_axis_;
  StepRecord record_;
  long steps_ = 0;
};

}  // namespace stealthcov::sim
