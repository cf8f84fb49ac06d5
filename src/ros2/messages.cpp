#include "stealthcov/ros2/messages.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::ros2 {
namespace {

using Pose = geometry_msgs::msg::dds_::Pose_;

template <class PointMessage>
void set_point(PointMessage& message, const Vector3& point) {
  message.x(point.x());
  message.y(point.y());
  message.z(point.z());
}

void set_quaternion(geometry_msgs::msg::dds_::Quaternion_& message, const Eigen::Quaterniond& rotation) {
  message.x(rotation.x());
  message.y(rotation.y());
  message.z(rotation.z());
  message.w(rotation.w());
}

Time ros_time_ns(long long nanoseconds) {
  Time time;
  time.sec(static_cast<std::int32_t>(nanoseconds / 1'000'000'000));
  time.nanosec(static_cast<std::uint32_t>(nanoseconds % 1'000'000'000));
  return time;
}

Pose camera_pose(const Vector3& position, double yaw, double pitch) {
  Pose pose;
  set_point(pose.position(), position);
  set_quaternion(pose.orientation(), camera_orientation(yaw, pitch));
  return pose;
}

// The average's camera pose; none where the cameras cancel out (no axis).
std::optional<Pose> camera_pose(const core::AveragePose& average) {
  if (average.degenerate) return std::nullopt;
  const Vector2 angles = core::axis_angles(average.axis);
  return camera_pose(average.position, angles[0], angles[1]);
}

Pose camera_pose(const core::VirtualDrone& virtual_drone) {
  return camera_pose(virtual_drone.position, virtual_drone.yaw, virtual_drone.pitch);
}

std_msgs::msg::dds_::Header_ header(const Time& stamp, const std::string& frame) {
  std_msgs::msg::dds_::Header_ header;
  header.stamp(stamp);
  header.frame_id(frame);
  return header;
}

PoseStamped stamped_pose(const Time& stamp, const Pose& pose) {
  PoseStamped message;
  message.header(header(stamp, kWorldFrame));
  message.pose(pose);
  return message;
}

TransformStamped transform(const Time& stamp, const std::string& parent, const std::string& child,
                           const Vector3& translation, const Eigen::Quaterniond& rotation) {
  TransformStamped message;
  message.header(header(stamp, parent));
  message.child_frame_id(child);
  set_point(message.transform().translation(), translation);
  set_quaternion(message.transform().rotation(), rotation);
  return message;
}

// The transform from `map` to a frame at `pose`.
TransformStamped transform(const Time& stamp, const std::string& child, const Pose& pose) {
  TransformStamped message;
  message.header(header(stamp, kWorldFrame));
  message.child_frame_id(child);
  message.transform().translation().x(pose.position().x());
  message.transform().translation().y(pose.position().y());
  message.transform().translation().z(pose.position().z());
  message.transform().rotation(pose.orientation());
  return message;
}

}  // namespace

std::string drone_frame(Index drone) { return "drone" + std::to_string(drone); }
std::string camera_optical_frame(Index drone) { return drone_frame(drone) + "/camera_optical"; }

Eigen::Quaterniond camera_orientation(double yaw, double pitch) {
  return drone_orientation(yaw) * Eigen::Quaterniond(Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()));
}

Eigen::Quaterniond drone_orientation(double yaw) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
}

Eigen::Quaterniond camera_optical_orientation(double pitch) {
  // The optical axes in a camera frame that looks along x (y left, z up): x right = −y,
  // y down = −z, z forward = x.
  Eigen::Matrix3d optical_in_camera;
  optical_in_camera << 0, 0, 1,
                       -1, 0, 0,
                       0, -1, 0;
  return Eigen::Quaterniond(Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) * optical_in_camera);
}

Time ros_time(double seconds) { return ros_time_ns(std::llround(seconds * 1e9)); }

Time ros_time(std::chrono::system_clock::time_point time) {
  return ros_time_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(time.time_since_epoch()).count());
}

double seconds(const Time& time) { return time.sec() + 1e-9 * time.nanosec(); }

std::optional<PoseStamped> pose_message(const Time& stamp, const core::AveragePose& average) {
  const std::optional<Pose> pose = camera_pose(average);
  if (!pose) return std::nullopt;
  return stamped_pose(stamp, *pose);
}

PoseStamped pose_message(const Time& stamp, const core::VirtualDrone& virtual_drone) {
  return stamped_pose(stamp, camera_pose(virtual_drone));
}

PoseArray drones_message(const Time& stamp, const core::Swarm& swarm) {
  PoseArray message;
  message.header(header(stamp, kWorldFrame));
  message.poses().reserve(static_cast<std::size_t>(swarm.size()));
  for (Index i = 0; i < swarm.size(); ++i) {
    message.poses().push_back(camera_pose(swarm.position(i), swarm.yaw(i), swarm.pitch(i)));
  }
  return message;
}

TFMessage tf_message(const Time& stamp, const core::Swarm& swarm, const core::AveragePose& average,
                     const core::VirtualDrone& virtual_drone) {
  TFMessage message;
  std::vector<TransformStamped>& transforms = message.transforms();
  transforms.reserve(static_cast<std::size_t>(2 * swarm.size() + 2));
  for (Index i = 0; i < swarm.size(); ++i) {
    transforms.push_back(
        transform(stamp, kWorldFrame, drone_frame(i), swarm.position(i), drone_orientation(swarm.yaw(i))));
    transforms.push_back(transform(stamp, drone_frame(i), camera_optical_frame(i), Vector3::Zero(),
                                   camera_optical_orientation(swarm.pitch(i))));
  }
  if (const std::optional<Pose> pose = camera_pose(average)) {
    transforms.push_back(transform(stamp, kAverageFrame, *pose));
  }
  transforms.push_back(transform(stamp, kVirtualFrame, camera_pose(virtual_drone)));
  return message;
}

Clock clock_message(const Time& now) {
  Clock message;
  message.clock(now);
  return message;
}

OccupancyGrid importance_message(const Time& stamp, const core::PlanarImportance& importance, double z,
                                 float largest) {
  OccupancyGrid message;
  message.header(header(stamp, kWorldFrame));
  nav_msgs::msg::dds_::MapMetaData_& info = message.info();
  info.map_load_time(stamp);
  info.resolution(static_cast<float>(importance.cell_size));
  info.width(static_cast<std::uint32_t>(importance.nx));
  info.height(static_cast<std::uint32_t>(importance.ny));
  set_point(info.origin().position(), Vector3(importance.origin.x(), importance.origin.y(), z));
  set_quaternion(info.origin().orientation(), Eigen::Quaterniond::Identity());
  std::vector<std::int8_t>& data = message.data();
  data.reserve(importance.values.size());
  // PlanarImportance is row-major from the origin with x along a row, as ROS's grid.
  for (const float phi : importance.values) {
    if (!std::isfinite(phi)) {
      data.push_back(-1);
    } else {
      const double fraction = largest > 0.0f ? std::clamp(double(phi) / largest, 0.0, 1.0) : 0.0;
      data.push_back(static_cast<std::int8_t>(std::lround(100.0 * fraction)));
    }
  }
  return message;
}

float largest_importance(const core::PlanarImportance& importance) {
  float largest = 0.0f;
  for (const float phi : importance.values) {
    if (std::isfinite(phi)) largest = std::max(largest, phi);
  }
  return largest;
}

Image image_message(const Time& stamp, Index drone, const recon::CameraIntrinsics& intrinsics,
                    std::span<const std::uint8_t> rgb) {
  const std::size_t row_bytes = 3 * static_cast<std::size_t>(intrinsics.width);
  if (rgb.size() != row_bytes * static_cast<std::size_t>(intrinsics.height)) {
    throw std::invalid_argument("image_message: " + std::to_string(rgb.size()) + " bytes are not an rgb8 image of " +
                                std::to_string(intrinsics.width) + " x " + std::to_string(intrinsics.height));
  }
  Image message;
  message.header(header(stamp, camera_optical_frame(drone)));
  message.height(static_cast<std::uint32_t>(intrinsics.height));
  message.width(static_cast<std::uint32_t>(intrinsics.width));
  message.encoding("rgb8");
  message.is_bigendian(0);
  message.step(static_cast<std::uint32_t>(row_bytes));
  message.data().assign(rgb.begin(), rgb.end());
  return message;
}

CameraInfo camera_info_message(const Time& stamp, Index drone, const recon::CameraIntrinsics& intrinsics) {
  CameraInfo message;
  message.header(header(stamp, camera_optical_frame(drone)));
  message.height(static_cast<std::uint32_t>(intrinsics.height));
  message.width(static_cast<std::uint32_t>(intrinsics.width));
  message.distortion_model("plumb_bob");
  message.d().assign(5, 0.0);
  const double cx = intrinsics.cx - 0.5, cy = intrinsics.cy - 0.5;
  message.k({intrinsics.fx, 0.0, cx, 0.0, intrinsics.fy, cy, 0.0, 0.0, 1.0});
  message.r({1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0});
  message.p({intrinsics.fx, 0.0, cx, 0.0, 0.0, intrinsics.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0});
  return message;
}

Marker model_marker(const Time& stamp, const recon::LabelledMesh& mesh) {
  const bool coloured = !mesh.vertex_colors.empty();
  if (coloured && mesh.vertex_colors.size() != mesh.vertices.size()) {
    throw std::invalid_argument("model_marker: the mesh has " + std::to_string(mesh.vertex_colors.size()) +
                                " colours for " + std::to_string(mesh.vertices.size()) + " vertices");
  }
  Marker message;
  message.header(header(stamp, kWorldFrame));
  message.ns(kModelMarkerNamespace);
  message.id(kModelMarkerId);
  message.type(kMarkerTriangleList);
  message.action(kMarkerAdd);
  set_quaternion(message.pose().orientation(), Eigen::Quaterniond::Identity());
  set_point(message.scale(), Vector3::Ones());
  message.color().r(1.0f), message.color().g(1.0f), message.color().b(1.0f), message.color().a(1.0f);
  message.points().reserve(3 * mesh.triangles.size());
  if (coloured) message.colors().reserve(3 * mesh.triangles.size());
  for (const Eigen::Vector3i& triangle : mesh.triangles) {
    for (int corner = 0; corner < 3; ++corner) {
      const int vertex = triangle[corner];
      if (vertex < 0 || static_cast<std::size_t>(vertex) >= mesh.vertices.size()) {
        throw std::invalid_argument("model_marker: a triangle names vertex " + std::to_string(vertex) + " of " +
                                    std::to_string(mesh.vertices.size()));
      }
      geometry_msgs::msg::dds_::Point_& point = message.points().emplace_back();
      set_point(point, mesh.vertices[vertex].cast<double>());
      if (coloured) {
        const Eigen::Vector3f& c = mesh.vertex_colors[vertex];
        std_msgs::msg::dds_::ColorRGBA_& colour = message.colors().emplace_back();
        colour.r(c.x()), colour.g(c.y()), colour.b(c.z()), colour.a(1.0f);
      }
    }
  }
  return message;
}

Vector5 operator_command(const Twist& twist) {
  Vector5 command;
  command << twist.linear().x(), twist.linear().y(), twist.linear().z(), twist.angular().z(), twist.angular().y();
  return command;
}

}  // namespace stealthcov::ros2
