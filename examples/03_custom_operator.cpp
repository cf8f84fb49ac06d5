// A user's own operator input: anything that answers "what is the latest command at time t?",
// seeing the virtual drone (the average pose it steers) as a person sees it on a display. This
// one flies the average to a goal point with a saturated proportional law, then lets go; the
// simulation's own gate saturates its commands and zeroes stale ones (the deadman).
#include <cstdio>
#include <memory>

#include <stealthcov/stealthcov.hpp>

namespace {

using namespace stealthcov;

class GoToPoint final : public sim::OperatorInput {
 public:
  explicit GoToPoint(const Vector3& goal) : goal_(goal) {}

  std::optional<sim::HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) override {
    const Vector3 error = goal_ - virtual_drone.position;
    if (error.norm() < 0.01) return std::nullopt;  // arrived: no command, so the deadman stops the average
    Vector5 command = Vector5::Zero();
    command.head<3>() = 0.5 * error;  // the gate limits each component to operator.max_linear
    return sim::HumanCommand{t, command};
  }

 private:
  Vector3 goal_;
};

}  // namespace

int main() {
  sim::SimulationConfig config;
  config.initial_poses = {Vector5{1.0, 0.0, 2.2, 0.0, 1.2}, Vector5{-1.0, 0.0, 2.2, 3.1, 1.2}};
  const Vector3 goal{1.5, -1.0, 2.3};
  sim::Simulation simulation(config, std::make_unique<GoToPoint>(goal));

  while (simulation.time() < 20.0) {
    const sim::StepRecord& step = simulation.step();
    if (simulation.steps() % 100 == 0) {
      const Vector3& p = step.virtual_drone.position;
      std::printf("t = %4.1f s  virtual drone (%.3f, %.3f, %.3f)  deadman %s  |p_bar - p_bar_v| = %.1e m\n",
                  simulation.time(), p.x(), p.y(), p.z(), step.deadman ? "on " : "off", step.position_deviation);
    }
  }
  const double miss = (simulation.virtual_drone().position - goal).norm();
  std::printf("distance to the goal: %.4f m\n", miss);
  return miss < 0.02 ? 0 : 1;
}
