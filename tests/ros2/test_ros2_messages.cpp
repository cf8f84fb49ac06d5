#include <gtest/gtest.h>

#include <cstdlib>
#include <numbers>
#include <random>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/safety.hpp"
#include "stealthcov/ros2/bridge.hpp"
#include "stealthcov/ros2/messages.hpp"

namespace stealthcov::ros2 {
namespace {

Eigen::Quaterniond orientation_of(const PoseStamped& message) {
  const auto& q = message.pose().orientation();
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
}

// The camera frame ROS expects of a pose: x along the optical axis, no roll (its y axis stays
// horizontal), unit quaternion.
TEST(Ros2Messages, OrientationTurnsXOntoTheOpticalAxisWithoutRoll) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> yaw(-3.1, 3.1), pitch(0.05, 1.55);
  for (int trial = 0; trial < 200; ++trial) {
    const double h = yaw(rng), v = pitch(rng);
    const Eigen::Quaterniond q = camera_orientation(h, v);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    const Eigen::Matrix3d rotation = q.toRotationMatrix();
    EXPECT_LT((rotation.col(0) - core::optical_axis(h, v)).norm(), 1e-12) << "yaw " << h << " pitch " << v;
    EXPECT_NEAR(rotation.col(1).z(), 0.0, 1e-12) << "the camera's y axis tilts: a roll";
    EXPECT_GT(rotation.col(2).z(), 0.0) << "the camera's z axis points down: upside down";
  }
}

TEST(Ros2Messages, AveragePoseIsItsPositionAndAxisInTheMapFrame) {
  core::AveragePose average{.position = Vector3(1.5, -2.0, 2.2), .axis = Vector3(1.0, 2.0, -2.0) / 3.0};
  const std::optional<PoseStamped> message = pose_message(ros_time(12.25), average);
  ASSERT_TRUE(message);
  EXPECT_EQ(message->header().frame_id(), "map");
  EXPECT_EQ(message->header().stamp().sec(), 12);
  EXPECT_EQ(message->header().stamp().nanosec(), 250'000'000u);
  EXPECT_DOUBLE_EQ(message->pose().position().x(), 1.5);
  EXPECT_DOUBLE_EQ(message->pose().position().y(), -2.0);
  EXPECT_DOUBLE_EQ(message->pose().position().z(), 2.2);
  EXPECT_LT((orientation_of(*message) * Vector3::UnitX() - average.axis).norm(), 1e-12);
}

TEST(Ros2Messages, AverageWithoutAnAxisIsNotPublished) {
  core::AveragePose average{.degenerate = true};
  EXPECT_FALSE(pose_message(ros_time(1.0), average));
}

TEST(Ros2Messages, VirtualDroneKeepsItsAngles) {
  core::VirtualDrone drone{.position = Vector3(0.5, 0.25, 3.0), .yaw = -2.5, .pitch = 0.7};
  const PoseStamped message = pose_message(ros_time(0.1), drone);
  EXPECT_EQ(message.header().frame_id(), "map");
  EXPECT_EQ(message.header().stamp().sec(), 0);
  EXPECT_EQ(message.header().stamp().nanosec(), 100'000'000u);
  EXPECT_DOUBLE_EQ(message.pose().position().z(), 3.0);
  EXPECT_LT((orientation_of(message) * Vector3::UnitX() - drone.axis()).norm(), 1e-12);
}

Eigen::Quaterniond rotation_of(const TransformStamped& transform) {
  const auto& q = transform.transform().rotation();
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
}

Vector3 translation_of(const TransformStamped& transform) {
  const auto& t = transform.transform().translation();
  return Vector3(t.x(), t.y(), t.z());
}

// A swarm of three drones spread over yaw and over the gimbal's range, its ends included.
core::Swarm three_drones() {
  const core::SafetyParams gimbal;  // its default gimbal limits
  return core::Swarm::from_poses({Vector5(1.0, 0.0, 2.2, 0.0, gimbal.pitch_min), Vector5(-0.5, 0.866, 2.0, 2.094, 0.9),
                                  Vector5(-0.5, -0.866, 2.4, -2.094, gimbal.pitch_max)});
}

// map → drone<i> → drone<i>/camera_optical composed: the optical frame sits at the drone, its z
// axis is the drone's optical axis (SPEC 1), its x axis points right and stays horizontal (no
// roll), its y axis points down; drone<i> itself only turns by the yaw (its z axis is up).
TEST(Ros2Messages, TfChainPutsTheOpticalFrameOnTheOpticalAxisWithoutRoll) {
  const core::SafetyParams gimbal;  // its default gimbal limits
  std::vector<double> pitches = {gimbal.pitch_min, gimbal.pitch_max, 0.3, 0.7, 1.2};
  std::vector<double> yaws = {-std::numbers::pi + 1e-9, -2.0, -0.4, 0.0, 0.4, 1.5, 3.0, std::numbers::pi};
  for (double yaw : yaws) {
    for (double pitch : pitches) {
      const core::Swarm swarm = core::Swarm::from_poses({Vector5(0.5, -1.5, 2.0, yaw, pitch)});
      const core::AveragePose average = core::average_pose(swarm);
      const TFMessage message = tf_message(ros_time(3.0), swarm, average, core::VirtualDrone::from_average(average));
      ASSERT_GE(message.transforms().size(), 2u);
      const TransformStamped& body = message.transforms()[0];
      const TransformStamped& camera = message.transforms()[1];
      ASSERT_EQ(body.header().frame_id(), "map");
      ASSERT_EQ(body.child_frame_id(), "drone0");
      ASSERT_EQ(camera.header().frame_id(), "drone0");
      ASSERT_EQ(camera.child_frame_id(), "drone0/camera_optical");
      const Eigen::Isometry3d map_to_body = Eigen::Translation3d(translation_of(body)) * rotation_of(body);
      const Eigen::Isometry3d body_to_camera = Eigen::Translation3d(translation_of(camera)) * rotation_of(camera);
      const Eigen::Isometry3d map_to_camera = map_to_body * body_to_camera;
      const Eigen::Matrix3d axes = map_to_camera.rotation();
      const std::string where = "yaw " + std::to_string(yaw) + " pitch " + std::to_string(pitch);
      EXPECT_NEAR(rotation_of(body).norm(), 1.0, 1e-12) << where;
      EXPECT_NEAR(rotation_of(camera).norm(), 1.0, 1e-12) << where;
      EXPECT_LT((map_to_camera.translation() - swarm.position(0)).norm(), 1e-12) << where;
      EXPECT_LT((axes.col(2) - core::optical_axis(yaw, pitch)).norm(), 1e-12) << where;
      EXPECT_NEAR(axes.col(0).z(), 0.0, 1e-12) << where << ": the optical x axis tilts (a roll)";
      // Right of the view: the horizontal heading turned a quarter clockwise (seen from above).
      const Vector3 heading(std::cos(yaw), std::sin(yaw), 0.0);
      EXPECT_LT((axes.col(0) - Vector3(std::sin(yaw), -std::cos(yaw), 0.0)).norm(), 1e-12) << where;
      EXPECT_LE(axes.col(1).z(), 1e-12) << where << ": the optical y axis points up";
      EXPECT_NEAR(axes.determinant(), 1.0, 1e-12) << where;
      const Eigen::Matrix3d body_axes = rotation_of(body).toRotationMatrix();
      EXPECT_LT((body_axes.col(2) - Vector3::UnitZ()).norm(), 1e-12) << where;
      EXPECT_LT((body_axes.col(0) - heading).norm(), 1e-12) << where;
    }
  }
}

// One TFMessage holds the whole tree at one stamp: per drone its body and its camera, then the
// average and the virtual drone, whose rotations are those of their PoseStamped.
TEST(Ros2Messages, TfMessageHoldsEveryFrameOfTheTreeAtOneStamp) {
  const core::Swarm swarm = three_drones();
  const core::AveragePose average = core::average_pose(swarm);
  const core::VirtualDrone virtual_drone{.position = Vector3(0.1, 0.2, 2.3), .yaw = 0.5, .pitch = 0.8};
  const Time stamp = ros_time(42.125);
  const TFMessage message = tf_message(stamp, swarm, average, virtual_drone);
  ASSERT_EQ(message.transforms().size(), 8u);
  for (Index i = 0; i < 3; ++i) {
    const TransformStamped& body = message.transforms()[2 * i];
    const TransformStamped& camera = message.transforms()[2 * i + 1];
    EXPECT_EQ(body.header().frame_id(), "map");
    EXPECT_EQ(body.child_frame_id(), "drone" + std::to_string(i));
    EXPECT_EQ(translation_of(body), swarm.position(i));
    EXPECT_EQ(camera.header().frame_id(), "drone" + std::to_string(i));
    EXPECT_EQ(camera.child_frame_id(), "drone" + std::to_string(i) + "/camera_optical");
    EXPECT_EQ(translation_of(camera), Vector3::Zero());
  }
  const TransformStamped& average_frame = message.transforms()[6];
  const TransformStamped& virtual_frame = message.transforms()[7];
  EXPECT_EQ(average_frame.header().frame_id(), "map");
  EXPECT_EQ(average_frame.child_frame_id(), "average");
  EXPECT_EQ(translation_of(average_frame), average.position);
  EXPECT_LT((rotation_of(average_frame) * Vector3::UnitX() - average.axis).norm(), 1e-12);
  EXPECT_EQ(virtual_frame.header().frame_id(), "map");
  EXPECT_EQ(virtual_frame.child_frame_id(), "virtual");
  EXPECT_EQ(translation_of(virtual_frame), virtual_drone.position);
  EXPECT_EQ(rotation_of(virtual_frame).coeffs(), orientation_of(pose_message(stamp, virtual_drone)).coeffs());
  for (const TransformStamped& transform : message.transforms()) {
    EXPECT_EQ(transform.header().stamp(), stamp) << transform.child_frame_id();
  }
}

TEST(Ros2Messages, TfLeavesOutAnAverageWithoutAnAxis) {
  const core::Swarm swarm = three_drones();
  const core::AveragePose average{.degenerate = true};
  const TFMessage message = tf_message(ros_time(1.0), swarm, average, core::VirtualDrone{});
  ASSERT_EQ(message.transforms().size(), 7u);
  for (const TransformStamped& transform : message.transforms()) EXPECT_NE(transform.child_frame_id(), "average");
  EXPECT_EQ(message.transforms().back().child_frame_id(), "virtual");
}

// /stealthcov/drones: each drone's camera pose, in drone order, with average_pose's convention
// (x along the optical axis, no roll).
TEST(Ros2Messages, DronesArePoseArrayOfEachCameraInTheMapFrame) {
  const core::Swarm swarm = three_drones();
  const PoseArray message = drones_message(ros_time(7.5), swarm);
  EXPECT_EQ(message.header().frame_id(), "map");
  EXPECT_EQ(message.header().stamp(), ros_time(7.5));
  ASSERT_EQ(message.poses().size(), 3u);
  for (Index i = 0; i < 3; ++i) {
    const auto& pose = message.poses()[static_cast<std::size_t>(i)];
    EXPECT_EQ(Vector3(pose.position().x(), pose.position().y(), pose.position().z()), swarm.position(i));
    const auto& q = pose.orientation();
    const Eigen::Matrix3d axes = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).toRotationMatrix();
    EXPECT_LT((axes.col(0) - swarm.axis(i)).norm(), 1e-12) << "drone " << i;
    EXPECT_NEAR(axes.col(1).z(), 0.0, 1e-12) << "drone " << i << " rolls";
  }
  // The convention is average_pose's: one drone's array entry is its swarm's average pose.
  const core::Swarm one = core::Swarm::from_poses({Vector5(0.3, 0.4, 2.0, -1.0, 0.6)});
  const auto single = drones_message(ros_time(0.0), one).poses().front().orientation();
  const auto average = pose_message(ros_time(0.0), core::average_pose(one))->pose().orientation();
  EXPECT_NEAR(Eigen::Quaterniond(single.w(), single.x(), single.y(), single.z())
                  .angularDistance(Eigen::Quaterniond(average.w(), average.x(), average.y(), average.z())),
              0.0, 1e-12);
}

TEST(Ros2Messages, ClockIsTheStampItIsGiven) {
  EXPECT_EQ(clock_message(ros_time(299.95)).clock(), ros_time(299.95));
}

TEST(Ros2Messages, SystemClockStampsAreTheNanosecondsSinceTheEpoch) {
  const auto now = std::chrono::system_clock::time_point(std::chrono::nanoseconds(1'765'000'000'123'456'789LL));
  const Time stamp = ros_time(now);
  EXPECT_EQ(stamp.sec(), 1'765'000'000);
  EXPECT_EQ(stamp.nanosec(), 123'456'789u);
}

TEST(Ros2Messages, TimeRoundsToNanosecondsAndBack) {
  for (double t : {0.0, 1e-9, 0.999999999, 1.0, 299.95, 86400.5}) {
    const Time time = ros_time(t);
    EXPECT_LT(time.nanosec(), 1'000'000'000u);
    EXPECT_NEAR(seconds(time), t, 1e-9) << t;
  }
}

TEST(Ros2Messages, CmdVelMapsOntoTheOperatorCommand) {
  Twist twist;
  twist.linear().x(0.1);
  twist.linear().y(-0.2);
  twist.linear().z(0.3);
  twist.angular().x(9.0);  // roll: no counterpart
  twist.angular().y(0.04);
  twist.angular().z(-0.05);
  Vector5 expected;
  expected << 0.1, -0.2, 0.3, -0.05, 0.04;
  EXPECT_EQ(operator_command(twist), expected);
}

// The signs ROS gives angular rates: angular.z turns the pose about the map's z axis, angular.y
// about the camera's own y axis. The command moves (yaw, pitch) by its rates; the orientation
// that results must be the one the Twist's rotation makes.
TEST(Ros2Messages, CmdVelRatesTurnThePoseAsRosTurnsIt) {
  const double yaw = 0.8, pitch = 0.6, dt = 0.01;
  for (bool about_z : {true, false}) {
    Twist twist;
    if (about_z) {
      twist.angular().z(0.3);
    } else {
      twist.angular().y(0.3);
    }
    const Vector5 u = operator_command(twist);
    const Eigen::Quaterniond moved = camera_orientation(yaw + dt * u[3], pitch + dt * u[4]);
    const Eigen::Quaterniond start = camera_orientation(yaw, pitch);
    const Eigen::Quaterniond expected =
        about_z ? Eigen::AngleAxisd(dt * 0.3, Vector3::UnitZ()) * start   // a turn in the world frame
                : start * Eigen::AngleAxisd(dt * 0.3, Vector3::UnitY());  // a turn in the body frame
    EXPECT_NEAR(moved.angularDistance(expected), 0.0, 1e-12) << (about_z ? "angular.z" : "angular.y");
  }
  // Positive angular.y tilts the camera down: θv grows and the optical axis sinks.
  Twist down;
  down.angular().y(0.3);
  EXPECT_GT(operator_command(down)[4], 0.0);
  EXPECT_LT(core::optical_axis(yaw, pitch + 0.01).z(), core::optical_axis(yaw, pitch).z());
}

TEST(Ros2Bridge, DomainIdComesFromRosDomainIdOrIsZero) {
  ASSERT_EQ(unsetenv("ROS_DOMAIN_ID"), 0);
  EXPECT_EQ(domain_id_from_environment(), 0);
  for (const char* good : {"0", "42", "232"}) {
    ASSERT_EQ(setenv("ROS_DOMAIN_ID", good, 1), 0);
    EXPECT_EQ(domain_id_from_environment(), std::atoi(good));
  }
  for (const char* bad : {"233", "-1", "7x", "x", " 3", "99999999999"}) {
    ASSERT_EQ(setenv("ROS_DOMAIN_ID", bad, 1), 0);
    try {
      domain_id_from_environment();
      ADD_FAILURE() << "accepted ROS_DOMAIN_ID=" << bad;
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find(std::string("ROS_DOMAIN_ID=") + bad), std::string::npos) << error.what();
    }
  }
  ASSERT_EQ(unsetenv("ROS_DOMAIN_ID"), 0);
}

}  // namespace
}  // namespace stealthcov::ros2
