#include "stealthcov/core/stealth.hpp"

#include <limits>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

Index numerical_rank(const Vector& singular_values, double rank_tolerance) {
  if (singular_values.size() == 0 || !(singular_values[0] > 0.0)) return 0;
  Index rank = 0;
  while (rank < singular_values.size() &&
         singular_values[rank] > rank_tolerance * singular_values[0]) {
    ++rank;
  }
  return rank;
}

}  // namespace

Matrix orientation_basis(const Matrix& axis_jacobian, double rank_tolerance) {
  const Matrix e = axis_jacobian.transpose();
  Eigen::JacobiSVD<Matrix> svd(e, Eigen::ComputeThinU);
  const Index rank = numerical_rank(svd.singularValues(), rank_tolerance);
  return svd.matrixU().leftCols(rank);
}

DeletedColumnProjector deleted_column_projector(const Matrix& axis_jacobian, int deleted_column) {
  const Matrix e = axis_jacobian.transpose();
  Matrix w(e.rows(), 2);
  for (int column = 0, kept = 0; column < 3; ++column) {
    if (column != deleted_column) w.col(kept++) = e.col(column);
  }
  const Matrix gram = w.transpose() * w;
  Eigen::JacobiSVD<Matrix> gram_svd(gram);
  const Vector& sv = gram_svd.singularValues();
  DeletedColumnProjector result;
  result.gram_condition =
      sv[1] > 0.0 ? sv[0] / sv[1] : std::numeric_limits<double>::infinity();
  result.projector = Matrix::Identity(e.rows(), e.rows()) - w * gram.inverse() * w.transpose();
  return result;
}

Matrix truncated_pseudo_inverse(const Matrix& a, double rank_tolerance) {
  Eigen::JacobiSVD<Matrix> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Index rank = numerical_rank(svd.singularValues(), rank_tolerance);
  const Vector inverse_values = svd.singularValues().head(rank).cwiseInverse();
  return svd.matrixV().leftCols(rank) * inverse_values.asDiagonal() *
         svd.matrixU().leftCols(rank).transpose();
}

VirtualDrone VirtualDrone::from_average(const AveragePose& average) {
  const Vector2 angles = axis_angles(average.axis);
  return {average.position, angles[0], angles[1]};
}

Vector3 VirtualDrone::axis() const { return optical_axis(yaw, pitch); }

Vector exact_angular_human_input(const Matrix& axis_jacobian, const VirtualDrone& virtual_drone,
                                 const Vector2& angular_rate, double rank_tolerance) {
  const Index n = axis_jacobian.cols() / 2;
  Vector uniform = angular_rate.replicate(n, 1);
  const Vector3 wanted = optical_axis_jacobian(virtual_drone.yaw, virtual_drone.pitch) * angular_rate;
  const Vector3 achieved = axis_jacobian * uniform;
  return uniform + truncated_pseudo_inverse(axis_jacobian, rank_tolerance) * (wanted - achieved);
}

double restore_average_axis(Swarm& swarm, const Vector3& target_axis, double pitch_min,
                            double pitch_max, int iterations, double rank_tolerance) {
  const Index n = swarm.size();
  AveragePose average = average_pose(swarm);
  for (int iteration = 0; iteration < iterations && !average.degenerate; ++iteration) {
    const Vector3 error = target_axis - average.axis;
    if (angle_between(average.axis, target_axis) == 0.0) break;
    Matrix jacobian = average_axis_jacobian(swarm, average);
    Vector correction;
    // Leave out the pitch of any drone the correction would push past a limit, and solve again.
    for (Index attempt = 0; attempt <= n; ++attempt) {
      correction = truncated_pseudo_inverse(jacobian, rank_tolerance) * error;
      bool clipped = false;
      for (Index i = 0; i < n; ++i) {
        const double pitch = swarm.pitch(i) + correction[2 * i + 1];
        if ((pitch < pitch_min || pitch > pitch_max) && !jacobian.col(2 * i + 1).isZero()) {
          jacobian.col(2 * i + 1).setZero();
          clipped = true;
        }
      }
      if (!clipped) break;
    }
    for (Index i = 0; i < n; ++i) {
      Vector& g = swarm.state();
      g[kDroneDofs * i + 3] = wrap_angle(g[kDroneDofs * i + 3] + correction[2 * i]);
      if (!jacobian.col(2 * i + 1).isZero()) g[kDroneDofs * i + 4] += correction[2 * i + 1];
    }
    average = average_pose(swarm);
  }
  return average.degenerate ? std::numeric_limits<double>::infinity()
                            : angle_between(average.axis, target_axis);
}

}  // namespace stealthcov::core
