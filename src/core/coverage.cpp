#include "stealthcov/core/coverage.hpp"

#include <cmath>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
CoverageEvaluator::CoverageEvaluator(const CellGrid& grid, const CoverageParams& params)
    : grid_(grid), params_(params) {}

void CoverageEvaluator::view_position(const Vector3& cell_center, const Vector3& viewer,
                                      const Vector3& axis, double inv_two_s1, double inv_two_s3,
                                      ViewerAtPosition& out) const {
  const Vector3 r = cell_center - viewer;
  out.dist = r.norm();
  if (out.dist < kMinViewDistance) {
    out.r_hat.setZero();
    out.c1 = out.rho = out.position_factor = 0.0;
    return;
  }
  out.r_hat = r / out.dist;
  out.c1 = axis.dot(out.r_hat);
  out.rho = out.dist - params_.sensing.distance;
  const double gap = 1.0 - out.c1;
  out.position_factor = std::exp(-gap * gap * inv_two_s1 - out.rho * out.rho * inv_two_s3);
}

void CoverageEvaluator::evaluate(const Swarm& swarm, const AveragePose& average,
                                 ImportanceField& phi, double advance_dt, CoverageEvaluation& out) {
  const SensingParams& sensing = params_.sensing;
  const double delta = params_.importance.delta;
  const bool best_observer = params_.importance.observer == ObserverRule::Best;
  const auto n = static_cast<std::size_t>(swarm.size());
  const int num_directions = grid_.num_directions();
  const double m = static_cast<double>(grid_.num_cells());

  const double inv_two_s1 = 1.0 / (2.0 * sensing.sigma_axis * sensing.sigma_axis);
  const double inv_two_s2 = 1.0 / (2.0 * sensing.sigma_direction * sensing.sigma_direction);
  const double inv_two_s3 = 1.0 / (2.0 * sensing.sigma_distance * sensing.sigma_distance);
  const double inv_two_sb1 = 1.0 / (2.0 * sensing.sigma_bar_axis * sensing.sigma_bar_axis);
  const double inv_two_sb2 =
      1.0 / (2.0 * sensing.sigma_bar_direction * sensing.sigma_bar_direction);
  const double inv_s2 = 2.0 * inv_two_s2;
  const bool advance = advance_dt > 0.0;

  drone_views_.resize(n);
  f1_.resize(n);
  direction_factor_.resize(n);
  direction_moment_.resize(n);
  sums_.assign(n, DroneSums{});
  axes_.resize(n);
  positions_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    axes_[i] = swarm.axis(static_cast<Index>(i));
    positions_[i] = swarm.position(static_cast<Index>(i));
  }
  std::vector<DroneSums>& sums = sums_;
  const std::vector<Vector3>& axes = axes_;
  const std::vector<Vector3>& positions = positions_;

  float* phi_cell = phi.values.data();
  for (std::int64_t position = 0; position < grid_.num_positions(); ++position) {
    const Vector3 center = grid_.position_center(position);
    for (std::size_t i = 0; i < n; ++i) {
      view_position(center, positions[i], axes[i], inv_two_s1, inv_two_s3, drone_views_[i]);
      direction_factor_[i] = 0.0;
      direction_moment_[i].setZero();
    }
    ViewerAtPosition virtual_view{};
    if (!average.degenerate) {
      // f2 has no distance term: a zero distance weight leaves only the axis factor.
      view_position(center, average.position, average.axis, inv_two_sb1, 0.0, virtual_view);
    }

    for (int b = 0; b < num_directions; ++b, ++phi_cell) {
      const Vector3& d = grid_.direction(b);
      std::size_t best = 0, worst = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const ViewerAtPosition& view = drone_views_[i];
        const double gap = 1.0 + d.dot(view.r_hat);  // 1 − c2
        f1_[i] = view.position_factor * std::exp(-gap * gap * inv_two_s2);
        if (f1_[i] > f1_[best]) best = i;
        if (f1_[i] < f1_[worst]) worst = i;
      }
      double f2 = 0.0;
      if (virtual_view.position_factor > 0.0) {
        const double gap = 1.0 + d.dot(virtual_view.r_hat);
        f2 = virtual_view.position_factor * std::exp(-gap * gap * inv_two_sb2);
      }
      const double k = f2 - f1_[best_observer ? best : worst];
      const double phi_value = *phi_cell;
      const double phi_rate = importance_rate(delta, k, phi_value);

      DroneSums& owner = sums[best];
      ++owner.cells;
      owner.phi += phi_value;
      owner.phi_rate += phi_rate;
      owner.k2_phi_rate += k * k * phi_rate;
      const double weighted_f1 = (1.5 * k * k + k - 2.0 * k * phi_value) * f1_[best];
      direction_factor_[best] += weighted_f1;
      direction_moment_[best] += (weighted_f1 * (1.0 + d.dot(drone_views_[best].r_hat)) * inv_s2) * d;

      if (advance) *phi_cell = static_cast<float>(importance_step(delta, k, phi_value, advance_dt));
    }

    for (std::size_t i = 0; i < n; ++i) {
      const ViewerAtPosition& view = drone_views_[i];
      if (direction_factor_[i] == 0.0 && direction_moment_[i].isZero()) continue;
      // Σ_b w f1 ∇f1 = S0·[(1−c1)/σ1² ∂c1/∂p − ρ/σ3² ∂ρ/∂p] + Π S1/‖r‖, and S0·(1−c1)/σ1² ∂c1/∂θ.
      const Vector3 projected_axis = axes[i] - view.r_hat * view.r_hat.dot(axes[i]);
      const Vector3 projected_moment =
          direction_moment_[i] - view.r_hat * view.r_hat.dot(direction_moment_[i]);
      const double axis_weight = (1.0 - view.c1) * 2.0 * inv_two_s1;
      const double distance_weight = view.rho * 2.0 * inv_two_s3;
      Vector5& gradient = sums[i].weighted_gradient;
      gradient.head<3>() += direction_factor_[i] * (-axis_weight / view.dist * projected_axis +
                                                     distance_weight * view.r_hat) +
                            projected_moment / view.dist;
      const Eigen::RowVector2d dc1_dtheta =
          view.r_hat.transpose() * optical_axis_jacobian(swarm.yaw(static_cast<Index>(i)),
                                                         swarm.pitch(static_cast<Index>(i)));
      gradient.tail<2>() += direction_factor_[i] * axis_weight * dc1_dtheta.transpose();
    }
  }

  const PerformanceParams& performance = params_.performance;
  out.drones.resize(n);
  out.cost = 0.0;
  out.cost_rate = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const DroneSums& s = sums[i];
    DroneCoverage& drone = out.drones[i];
    drone.cells = s.cells;
    drone.cost = s.phi / m;
    drone.importance_decay = -s.phi_rate / m;
    drone.b = drone.importance_decay - static_cast<double>(s.cells) * performance.gamma / m;
    drone.beta = (delta / m) * s.weighted_gradient;
    drone.c = -(delta / m) * s.k2_phi_rate - performance.alpha_gain * drone.b;
    out.cost += drone.cost;
    out.cost_rate += s.phi_rate / m;
  }
}

}  // namespace stealthcov::core
