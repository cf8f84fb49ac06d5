#include "stealthcov/core/reference_coverage.hpp"

#include <cmath>

namespace stealthcov::core {

void evaluate_coverage_reference(const CellGrid& grid, const CoverageParams& params,
                                 const Swarm& swarm, const AveragePose& average,
                                 std::vector<double>& phi, double advance_dt,
                                 CoverageEvaluation& out) {
  const Index n = swarm.size();
  const double m = static_cast<double>(grid.num_cells());
  const double delta = params.importance.delta;
  std::vector<double> phi_sum(n, 0.0), rate_sum(n, 0.0), k2_rate_sum(n, 0.0);
  std::vector<std::int64_t> cells(n, 0);
  std::vector<Vector5> gradient(n, Vector5::Zero());
  std::vector<double> f1(n), exponent(n);

  std::int64_t j = 0;
  for (std::int64_t position = 0; position < grid.num_positions(); ++position) {
    const Vector3 q = grid.position_center(position);
    for (int b = 0; b < grid.num_directions(); ++b, ++j) {
      const Vector3& d = grid.direction(b);
      for (Index i = 0; i < n; ++i) {
        exponent[i] = sensing_f1_exponent(params.sensing, swarm.position(i), swarm.axis(i), q, d);
        f1[i] = std::exp(exponent[i]);
      }
      // The partition on the exponent, ties to the lowest index (SPEC section 4, errata E5).
      Index best = 0, worst = 0;
      for (Index i = 1; i < n; ++i) {
        if (exponent[i] > exponent[best]) best = i;
        if (f1[i] < f1[worst]) worst = i;
      }
      const double f2 =
          average.degenerate ? 0.0 : sensing_f2(params.sensing, average.position, average.axis, q, d);
      const double k =
          f2 - f1[params.importance.observer == ObserverRule::Best ? best : worst];
      const double phi_j = phi[static_cast<std::size_t>(j)];
      const double rate = importance_rate(delta, k, phi_j);
      ++cells[best];
      phi_sum[best] += phi_j;
      rate_sum[best] += rate;
      k2_rate_sum[best] += k * k * rate;
      const double w = 1.5 * k * k + k - 2.0 * k * phi_j;
      gradient[best] += w * sensing_f1_gradient(params.sensing, swarm.pose(best), q, d);
      if (advance_dt > 0.0) phi[static_cast<std::size_t>(j)] = importance_step(delta, k, phi_j, advance_dt);
    }
  }

  out.drones.assign(static_cast<std::size_t>(n), DroneCoverage{});
  out.cost = out.cost_rate = 0.0;
  for (Index i = 0; i < n; ++i) {
    DroneCoverage& drone = out.drones[static_cast<std::size_t>(i)];
    drone.cells = cells[i];
    drone.cost = phi_sum[i] / m;
    drone.importance_decay = -rate_sum[i] / m;
    drone.b = drone.importance_decay - static_cast<double>(cells[i]) * params.performance.gamma / m;
    drone.beta = (delta / m) * gradient[i];
    drone.c = -(delta / m) * k2_rate_sum[i] - params.performance.alpha_gain * drone.b;
    out.cost += drone.cost;
    out.cost_rate += rate_sum[i] / m;
  }
}

}  // namespace stealthcov::core
