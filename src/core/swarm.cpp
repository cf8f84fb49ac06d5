#include "stealthcov/core/swarm.hpp"

#include <cassert>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {

Swarm Swarm::from_poses(const std::vector<Vector5>& poses) {
  Vector state(kDroneDofs * static_cast<Index>(poses.size()));
  for (std::size_t i = 0; i < poses.size(); ++i) {
    state.segment<kDroneDofs>(kDroneDofs * static_cast<Index>(i)) = poses[i];
  }
  return Swarm(std::move(state));
}

Vector3 Swarm::axis(Index i) const { return optical_axis(yaw(i), pitch(i)); }

AveragePose average_pose(const Swarm& swarm) {
  AveragePose average;
  Vector3 axis_sum = Vector3::Zero();
  for (Index i = 0; i < swarm.size(); ++i) {
    average.position += swarm.position(i);
    axis_sum += swarm.axis(i);
  }
  average.position /= static_cast<double>(swarm.size());
  average.axis_sum_norm = axis_sum.norm();
  average.degenerate = average.axis_sum_norm < kDegenerateAxisSum;
  if (!average.degenerate) average.axis = axis_sum / average.axis_sum_norm;
  return average;
}

Matrix average_axis_jacobian(const Swarm& swarm, const AveragePose& average) {
  Matrix jacobian;
  average_axis_jacobian(swarm, average, jacobian);
  return jacobian;
}

void average_axis_jacobian(const Swarm& swarm, const AveragePose& average, Matrix& jacobian) {
  assert(!average.degenerate);
  const Matrix3 tangent_projector =
      (Matrix3::Identity() - average.axis * average.axis.transpose()) / average.axis_sum_norm;
  jacobian.resize(3, 2 * swarm.size());
  for (Index i = 0; i < swarm.size(); ++i) {
    jacobian.block<3, 2>(0, 2 * i) =
        tangent_projector * optical_axis_jacobian(swarm.yaw(i), swarm.pitch(i));
  }
}

}  // namespace stealthcov::core
