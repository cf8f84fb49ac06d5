#include "stealthcov/recon/types.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::recon {

CameraIntrinsics CameraIntrinsics::from_horizontal_fov(int width, int height, double hfov_rad) {
  if (width <= 0 || height <= 0 || !(hfov_rad > 0.0 && hfov_rad < std::numbers::pi)) {
    throw std::invalid_argument("CameraIntrinsics::from_horizontal_fov: need width, height > 0 and 0 < hfov < pi");
  }
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = 0.5 * width / std::tan(0.5 * hfov_rad);
  k.fy = k.fx;  // square pixels
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;
  return k;
}

CameraPose CameraPose::from_drone_state(const Eigen::Vector3d& position, double yaw, double pitch) {
  const Eigen::Vector3d z_cam = core::optical_axis(yaw, pitch);
  // normalize(o × world_z) for cos(pitch) > 0; written out so that pitch = ±π/2 keeps the yaw.
  const Eigen::Vector3d x_cam(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d y_cam = z_cam.cross(x_cam);
  CameraPose pose;
  Eigen::Matrix3d r;
  r.col(0) = x_cam;
  r.col(1) = y_cam;
  r.col(2) = z_cam;
  pose.world_from_camera.linear() = r;
  pose.world_from_camera.translation() = position;
  return pose;
}

}  // namespace stealthcov::recon
