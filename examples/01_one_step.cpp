// One controller step from a state: three drones over the paper's room, nothing observed yet
// (φ = 1 everywhere), the operator pushing the swarm's average along +x. Prints what the step did.
#include <cstdio>
#include <memory>

#include <stealthcov/stealthcov.hpp>

int main() {
  using namespace stealthcov;
  sim::SimulationConfig config;  // every default is the paper's: grid, sensing, γ, P, u_max
  config.initial_poses = {Vector5{1.0, 0.0, 2.2, 0.0, 1.2},
                          Vector5{-0.5, 0.87, 2.2, 2.1, 1.2},
                          Vector5{-0.5, -0.87, 2.2, -2.1, 1.2}};
  // Ask for a fast decay of J (γ, 100 times the paper's), so that the performance rows bind and the
  // QP must move the drones; with the paper's γ a fresh room needs no autonomous input at first.
  config.coverage.performance.gamma = 4e-2;
  Vector5 push_x = Vector5::Zero();
  push_x[0] = 0.1;  // m/s
  sim::Simulation simulation(config, std::make_unique<sim::ConstantInput>(push_x));

  const sim::StepRecord& step = simulation.step();
  std::printf("cells m = %lld, J = %.6f, dJ/dt = %.3e\n", static_cast<long long>(simulation.grid().num_cells()),
              step.cost, step.cost_rate);
  std::printf("outcome: %s, QP iterations %d\n", core::to_string(step.decision.outcome), step.decision.qp_iterations);
  for (Index i = 0; i < simulation.swarm().size(); ++i) {
    const Vector5 u = step.decision.autonomous_input.segment<5>(5 * i);
    std::printf("drone %lld: u_a = [% .4f % .4f % .4f % .4f % .4f]\n", static_cast<long long>(i), u[0], u[1], u[2],
                u[3], u[4]);
  }
  std::printf("average moved by %.4f m in x; |p_bar - p_bar_v| = %.2e m\n",
              simulation.virtual_drone().position.x() - step.virtual_drone.position.x(), step.position_deviation);
  return step.decision.outcome == core::ControlOutcome::Fallback ? 1 : 0;
}
