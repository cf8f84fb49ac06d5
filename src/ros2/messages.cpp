#include "stealthcov/ros2/messages.hpp"

#include <cmath>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::ros2 {
namespace {

PoseStamped stamped_pose(double time, const Vector3& position, double yaw, double pitch) {
  PoseStamped message;
  message.header().stamp(ros_time(time));
  message.header().frame_id(kWorldFrame);
  message.pose().position().x(position.x());
  message.pose().position().y(position.y());
  message.pose().position().z(position.z());
  const Eigen::Quaterniond orientation = camera_orientation(yaw, pitch);
  message.pose().orientation().x(orientation.x());
  message.pose().orientation().y(orientation.y());
  message.pose().orientation().z(orientation.z());
  message.pose().orientation().w(orientation.w());
  return message;
}

}  // namespace

Eigen::Quaterniond camera_orientation(double yaw, double pitch) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()));
}

Time ros_time(double seconds) {
  const auto nanoseconds = static_cast<long long>(std::llround(seconds * 1e9));
  Time time;
  time.sec(static_cast<std::int32_t>(nanoseconds / 1'000'000'000));
  time.nanosec(static_cast<std::uint32_t>(nanoseconds % 1'000'000'000));
  return time;
}

double seconds(const Time& time) { return time.sec() + 1e-9 * time.nanosec(); }

std::optional<PoseStamped> pose_message(double time, const core::AveragePose& average) {
  if (average.degenerate) return std::nullopt;
  const Vector2 angles = core::axis_angles(average.axis);
  return stamped_pose(time, average.position, angles[0], angles[1]);
}

PoseStamped pose_message(double time, const core::VirtualDrone& virtual_drone) {
  return stamped_pose(time, virtual_drone.position, virtual_drone.yaw, virtual_drone.pitch);
}

Vector5 operator_command(const Twist& twist) {
  Vector5 command;
  command << twist.linear().x(), twist.linear().y(), twist.linear().z(), twist.angular().z(), twist.angular().y();
  return command;
}

}  // namespace stealthcov::ros2
