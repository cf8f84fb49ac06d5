#pragma once
// Types shared by the reconstruction layer: meshes with object labels, pinhole cameras, frames.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace stealthcov::recon {

// A triangle mesh in world coordinates (metres, z up), each triangle labelled with the object it
// belongs to (index into object_names).
struct LabelledMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> vertex_colors;  // RGB in [0,1]; empty or one per vertex
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> triangle_object;  // one per triangle
  std::vector<std::string> object_names;
};

// A box in its own frame, e.g. the air over one object, turned with it: p lies in the region when
// frame_from_world · p lies in box.
struct Region {
  std::string name;
  Eigen::Isometry3d frame_from_world = Eigen::Isometry3d::Identity();
  Eigen::AlignedBox3d box;

  bool contains(const Eigen::Vector3d& p) const { return box.contains(frame_from_world * p); }
};

// Pinhole intrinsics; pixel (u, v) has its centre at (u + 0.5, v + 0.5).
struct CameraIntrinsics {
  int width = 320;
  int height = 240;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  static CameraIntrinsics from_horizontal_fov(int width, int height, double hfov_rad);
};

// Camera pose: world_from_camera maps camera coordinates (x right, y down, z forward along the
// optical axis) to world coordinates.
struct CameraPose {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();

  // The camera of a drone state (x, y, z, yaw, pitch) of SPEC section 1: optical axis
  // o = [cos θv cos θh, cos θv sin θh, −sin θv], no roll (image x axis horizontal).
  static CameraPose from_drone_state(const Eigen::Vector3d& position, double yaw, double pitch);
};

// One rendered view. depth[v * width + u] is the z-depth in metres along the optical axis
// (0 where there is no valid measurement); rgb is 8-bit, row-major, 3 bytes per pixel.
struct RgbdFrame {
  CameraIntrinsics intrinsics;
  CameraPose pose;
  std::vector<float> depth;
  std::vector<std::uint8_t> rgb;
};

// One drone's rendered colour view of a capture, as the reconstruction hands it out (the ROS 2
// bridge's camera topics): rgb is 8-bit, row-major, 3 bytes per pixel, top row first.
struct CapturedView {
  int drone = 0;
  CameraIntrinsics intrinsics;
  std::vector<std::uint8_t> rgb;
};

}  // namespace stealthcov::recon
