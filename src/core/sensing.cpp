#include "stealthcov/core/sensing.hpp"

#include <cmath>
#include <limits>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

double squared_falloff(double cosine, double sigma) {
  const double gap = 1.0 - cosine;
  return gap * gap / (2.0 * sigma * sigma);
}

}  // namespace

double sensing_f1_exponent(const SensingParams& params, const Vector3& position, const Vector3& axis,
                           const Vector3& cell_center, const Vector3& cell_direction) {
  const Vector3 r = cell_center - position;
  const double dist = r.norm();
  if (dist < kMinViewDistance) return -std::numeric_limits<double>::infinity();
  const Vector3 r_hat = r / dist;
  const double rho = dist - params.distance;
  return -squared_falloff(axis.dot(r_hat), params.sigma_axis) -
         squared_falloff(-cell_direction.dot(r_hat), params.sigma_direction) -
         rho * rho / (2.0 * params.sigma_distance * params.sigma_distance);
}

double sensing_f1(const SensingParams& params, const Vector3& position, const Vector3& axis,
                  const Vector3& cell_center, const Vector3& cell_direction) {
  return std::exp(sensing_f1_exponent(params, position, axis, cell_center, cell_direction));
}

double sensing_f2(const SensingParams& params, const Vector3& position, const Vector3& axis,
                  const Vector3& cell_center, const Vector3& cell_direction) {
  const Vector3 r = cell_center - position;
  const double dist = r.norm();
  if (dist < kMinViewDistance) return 0.0;
  const Vector3 r_hat = r / dist;
  return std::exp(-squared_falloff(axis.dot(r_hat), params.sigma_bar_axis) -
                  squared_falloff(-cell_direction.dot(r_hat), params.sigma_bar_direction));
}

Vector5 sensing_f1_gradient(const SensingParams& params, const Vector5& pose,
                            const Vector3& cell_center, const Vector3& cell_direction) {
  const Vector3 position = pose.head<3>();
  const Vector3 axis = optical_axis(pose[3], pose[4]);
  const Vector3 r = cell_center - position;
  const double dist = r.norm();
  Vector5 gradient = Vector5::Zero();
  if (dist < kMinViewDistance) return gradient;
  const Vector3 r_hat = r / dist;
  const Matrix3 projector = Matrix3::Identity() - r_hat * r_hat.transpose();
  const double c1 = axis.dot(r_hat);
  const double c2 = -cell_direction.dot(r_hat);
  const double rho = dist - params.distance;
  const double f1 = sensing_f1(params, position, axis, cell_center, cell_direction);

  const double s1 = params.sigma_axis * params.sigma_axis;
  const double s2 = params.sigma_direction * params.sigma_direction;
  const double s3 = params.sigma_distance * params.sigma_distance;
  const Vector3 dc1_dp = -projector * axis / dist;
  const Vector3 dc2_dp = projector * cell_direction / dist;
  const Vector3 drho_dp = -r_hat;
  gradient.head<3>() = f1 * ((1.0 - c1) / s1 * dc1_dp + (1.0 - c2) / s2 * dc2_dp - rho / s3 * drho_dp);
  const Eigen::RowVector2d dc1_dtheta = r_hat.transpose() * optical_axis_jacobian(pose[3], pose[4]);
  gradient.tail<2>() = f1 * (1.0 - c1) / s1 * dc1_dtheta.transpose();
  return gradient;
}

}  // namespace stealthcov::core
