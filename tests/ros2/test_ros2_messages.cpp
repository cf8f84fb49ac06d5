#include <gtest/gtest.h>

#include <cstdlib>
#include <numbers>
#include <random>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"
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
  const std::optional<PoseStamped> message = pose_message(12.25, average);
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
  EXPECT_FALSE(pose_message(1.0, average));
}

TEST(Ros2Messages, VirtualDroneKeepsItsAngles) {
  core::VirtualDrone drone{.position = Vector3(0.5, 0.25, 3.0), .yaw = -2.5, .pitch = 0.7};
  const PoseStamped message = pose_message(0.1, drone);
  EXPECT_EQ(message.header().frame_id(), "map");
  EXPECT_EQ(message.header().stamp().sec(), 0);
  EXPECT_EQ(message.header().stamp().nanosec(), 100'000'000u);
  EXPECT_DOUBLE_EQ(message.pose().position().z(), 3.0);
  EXPECT_LT((orientation_of(message) * Vector3::UnitX() - drone.axis()).norm(), 1e-12);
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
