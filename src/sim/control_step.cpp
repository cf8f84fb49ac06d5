#include "stealthcov/sim/control_step.hpp"

#include <chrono>

#include "stealthcov/core/safety.hpp"

namespace stealthcov::sim {
namespace {

using Clock = std::chrono::steady_clock;

double elapsed_ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

}  // namespace

ControlStep::ControlStep(const core::CellGrid& grid, const core::CoverageParams& coverage,
                         const core::ControllerParams& controller, const CommandLimits& limits)
    : evaluator_(grid, coverage), controller_(controller), limits_(limits) {}

ControlStepData ControlStep::create_data(Index num_drones) const {
  ControlStepData data{.controller = controller_.create_data(num_drones)};
  data.coverage.drones.resize(static_cast<std::size_t>(num_drones));
  return data;
}

void ControlStep::compute(ControlStepData& data, double t, const core::Swarm& swarm,
                          const core::VirtualDrone& virtual_drone,
                          const std::optional<HumanCommand>& latest, core::ImportanceField& phi,
                          double advance_dt, core::StealthMode mode) {
  data.gated = gate_command(latest, t, limits_);
  data.human_command = core::safe_virtual_command(virtual_drone, data.gated.value, controller_.params().safety,
                                                 swarm.size());
  data.average = core::average_pose(swarm);
  auto phase_start = Clock::now();
  evaluator_.evaluate(swarm, data.average, phi, advance_dt, data.coverage);
  data.coverage_ms = elapsed_ms(phase_start);
  phase_start = Clock::now();
  controller_.compute(data.controller, swarm, data.average, virtual_drone, data.human_command,
                      data.coverage, mode);
  data.control_ms = elapsed_ms(phase_start);
}

}  // namespace stealthcov::sim
