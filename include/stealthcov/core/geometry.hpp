#pragma once
// Camera geometry of SPEC section 1: optical axis, its derivatives, angle helpers.
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

// o(θ) = [cos θv cos θh, cos θv sin θh, −sin θv]; θv is the pitch measured downward.
inline Vector3 optical_axis(double yaw, double pitch) {
  const double cv = std::cos(pitch);
  return {cv * std::cos(yaw), cv * std::sin(yaw), -std::sin(pitch)};
}

// Columns ∂o/∂θh and ∂o/∂θv.
inline Matrix32 optical_axis_jacobian(double yaw, double pitch) {
  const double cv = std::cos(pitch), sv = std::sin(pitch);
  const double ch = std::cos(yaw), sh = std::sin(yaw);
  Matrix32 jac;
  jac << -cv * sh, -sv * ch,  //
      cv * ch, -sv * sh,      //
      0.0, -cv;
  return jac;
}

// Cell target direction d(φh, φv) = [cos φv cos φh, cos φv sin φh, sin φv].
inline Vector3 target_direction(double phi_h, double phi_v) {
  const double cv = std::cos(phi_v);
  return {cv * std::cos(phi_h), cv * std::sin(phi_h), std::sin(phi_v)};
}

// Wraps an angle to (−π, π].
inline double wrap_angle(double angle) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  double wrapped = std::remainder(angle, two_pi);  // in [−π, π]
  if (wrapped <= -std::numbers::pi) wrapped += two_pi;
  return wrapped;
}

// The angle between two vectors, accurate down to rounding (arccos is not, below ~1e−8).
inline double angle_between(const Vector3& a, const Vector3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Yaw and pitch of a unit axis: the inverse of optical_axis (yaw 0 where the axis is vertical).
inline Vector2 axis_angles(const Vector3& axis) {
  const double horizontal = std::hypot(axis.x(), axis.y());
  const double yaw = horizontal > 0.0 ? std::atan2(axis.y(), axis.x()) : 0.0;
  return {yaw, std::atan2(-axis.z(), horizontal)};
}

}  // namespace stealthcov::core
