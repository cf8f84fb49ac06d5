#pragma once
// Steps 1–3 of SPEC section 8 in one place: gate the operator's command, keep the virtual drone
// safe, evaluate coverage at the state and decide the inputs. The simulator (and through it the
// batch and live missions) and the `step` command all decide through it. It lives in sim, not
// core, because the gate (deadman, saturation) and the wall-time split of a step are the
// simulator's: core knows no operator and no clock.
#include <optional>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/coverage.hpp"
#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance.hpp"
#include "stealthcov/sim/operator_input.hpp"

namespace stealthcov::sim {

// What a control step decided and what from; created once per swarm size by
// ControlStep::create_data and reused, so that a warm step allocates nothing.
struct ControlStepData {
  GatedCommand gated;                       // u_h after the deadman and the saturation
  Vector5 human_command = Vector5::Zero();  // and after the virtual drone's safety clip
  core::AveragePose average;                // ḡ at the state
  core::CoverageEvaluation coverage;        // J, J̇ and the performance rows at the state
  core::ControllerData controller;          // the decision: controller.decision
  double coverage_ms = 0.0, control_ms = 0.0;  // wall time of the coverage pass and of the QPs

  const core::ControlDecision& decision() const { return controller.decision; }
};

// The model: the coverage evaluator on a grid, the controller and the command limits.
class ControlStep {
 public:
  ControlStep(const core::CellGrid& grid, const core::CoverageParams& coverage,
              const core::ControllerParams& controller, const CommandLimits& limits);

  ControlStepData create_data(Index num_drones) const;

  // The decision at time t from the swarm, the virtual drone and the operator's latest command
  // (before the gate). φ is advanced by advance_dt with k frozen at this state in the same pass
  // (0: left as it is); the figures are those of the state before.
  void compute(ControlStepData& data, double t, const core::Swarm& swarm,
               const core::VirtualDrone& virtual_drone, const std::optional<HumanCommand>& latest,
               core::ImportanceField& phi, double advance_dt, core::StealthMode mode);

  const core::StealthController& controller() const { return controller_; }
  const CommandLimits& limits() const { return limits_; }

 private:
  core::CoverageEvaluator evaluator_;
  core::StealthController controller_;
  CommandLimits limits_;
};

}  // namespace stealthcov::sim
