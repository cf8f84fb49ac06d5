// E-circle (SPEC section 10; the paper's Figs. 6-7): the operator flies the swarm's average around
// a circle of 1 m while the drones cover the room; in `exact` mode the average follows the virtual
// drone to 1e-9 m although every drone moves on its own. Prints the deviations every 30 s.
#include <algorithm>
#include <cstdio>
#include <memory>

#include <stealthcov/stealthcov.hpp>

int main(int argc, char** argv) {
  using namespace stealthcov;
  const double duration = argc > 1 ? std::atof(argv[1]) : 120.0;  // s (the paper runs 300)
  constexpr double kHalfPi = 1.5707963267948966;

  sim::SimulationConfig config;
  config.mode = core::StealthMode::Exact;
  config.initial_poses = {Vector5{1.0, 0.0, 2.2, 0.0, kHalfPi},
                          Vector5{-0.5, 0.8660254037844386, 2.2, 2.0943951023931953, kHalfPi},
                          Vector5{-0.5, -0.8660254037844386, 2.2, -2.0943951023931953, kHalfPi}};
  sim::Simulation simulation(config, std::make_unique<sim::CircleInput>(0.05));

  double worst_position = 0.0, worst_axis = 0.0;
  long not_optimal = 0;
  while (simulation.time() < duration) {
    const sim::StepRecord& step = simulation.step();
    worst_position = std::max(worst_position, step.position_deviation);
    worst_axis = std::max(worst_axis, step.axis_deviation);
    if (step.decision.outcome != core::ControlOutcome::Optimal) ++not_optimal;
    if (simulation.steps() % 600 == 0) {
      std::printf("t = %5.1f s  J = %.4f  |p_bar - p_bar_v| = %.1e m  angle(o_bar, o_bar_v) = %.1e rad\n",
                  simulation.time(), step.cost, step.position_deviation, step.axis_deviation);
    }
  }
  std::printf("max |p_bar - p_bar_v| = %.2e m, max angle = %.2e rad, steps not optimal: %ld of %ld\n",
              worst_position, worst_axis, not_optimal, simulation.steps());
  return worst_position < 1e-9 && worst_axis < 1e-9 ? 0 : 1;
}
