#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance_map.hpp"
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

// A grid not centred on the origin and not square, so that a swapped axis or a wrong corner shows.
core::GridSpec importance_grid_spec() {
  core::GridSpec spec;
  spec.lo = Vector3(-1.0, 0.5, 0.4);
  spec.hi = Vector3(1.0, 1.7, 0.8);  // 10 × 6 columns of 2 heights
  spec.cell_size = 0.2;
  spec.num_yaw_bins = 3;
  spec.num_pitch_bins = 2;
  return spec;
}

TEST(Ros2Messages, ImportanceGridPutsAHighColumnAtItsRowAndColumn) {
  const core::CellGrid grid(importance_grid_spec());
  ASSERT_EQ(grid.nx(), 10);
  ASSERT_EQ(grid.ny(), 6);
  core::ImportanceField phi(grid.num_cells(), 0.2);
  // Column (ix, iy) = (7, 4), centre (0.5, 1.4): every cell of it at φ = 1, so its mean is 1.
  const int high_x = 7, high_y = 4;
  for (int iz = 0; iz < grid.nz(); ++iz) {
    const std::int64_t first = grid.position_index(high_x, high_y, iz) * grid.num_directions();
    std::fill_n(phi.values.begin() + first, grid.num_directions(), 1.0f);
  }
  const core::PlanarImportance map = core::project_importance_xy(grid, phi);
  const OccupancyGrid message = importance_message(ros_time(3.0), map, 0.4, largest_importance(map));

  EXPECT_EQ(message.header().frame_id(), "map");
  EXPECT_EQ(message.header().stamp().sec(), 3);
  EXPECT_FLOAT_EQ(message.info().resolution(), 0.2f);
  EXPECT_EQ(message.info().width(), 10u);
  EXPECT_EQ(message.info().height(), 6u);
  EXPECT_DOUBLE_EQ(message.info().origin().position().x(), -1.0);
  EXPECT_DOUBLE_EQ(message.info().origin().position().y(), 0.5);
  EXPECT_DOUBLE_EQ(message.info().origin().position().z(), 0.4);
  EXPECT_DOUBLE_EQ(message.info().origin().orientation().w(), 1.0);
  EXPECT_DOUBLE_EQ(message.info().origin().orientation().z(), 0.0);
  ASSERT_EQ(message.data().size(), 60u);
  for (std::uint32_t row = 0; row < 6; ++row) {
    for (std::uint32_t column = 0; column < 10; ++column) {
      const int value = message.data()[row * 10 + column];
      // ROS's cell (row, column) spans origin + [column, column + 1) · resolution in x: the high
      // column's centre must fall in it.
      const double x = -1.0 + (column + 0.5) * 0.2, y = 0.5 + (row + 0.5) * 0.2;
      if (std::abs(x - 0.5) < 0.1 && std::abs(y - 1.4) < 0.1) {
        EXPECT_EQ(value, 100) << "row " << row << " column " << column;
      } else {
        EXPECT_EQ(value, 20) << "row " << row << " column " << column;  // 0.2 of the largest
      }
    }
  }
  EXPECT_EQ(message.data()[high_y * 10 + high_x], 100);
}

TEST(Ros2Messages, ImportanceGridStaysInZeroToHundred) {
  core::PlanarImportance map{.nx = 4, .ny = 2, .cell_size = 0.5, .values = {0.0f, 0.5f, 1.0f, 2.0f, -0.1f, 0.004f, 0.006f, 1.99f}};
  // Against a larger φ seen before: the page's running maximum, not this map's.
  const OccupancyGrid against_earlier = importance_message(ros_time(0.0), map, 0.0, 4.0f);
  const std::vector<std::int8_t> expected_earlier{0, 13, 25, 50, 0, 0, 0, 50};
  EXPECT_EQ(against_earlier.data(), expected_earlier);
  // φ above the largest given is clamped, and nothing is -1: every cell lies in the grid.
  const OccupancyGrid clamped = importance_message(ros_time(0.0), map, 0.0, 1.0f);
  const std::vector<std::int8_t> expected_clamped{0, 50, 100, 100, 0, 0, 1, 100};
  EXPECT_EQ(clamped.data(), expected_clamped);
  // Nothing above 0 seen yet: all 0.
  const OccupancyGrid none = importance_message(ros_time(0.0), map, 0.0, 0.0f);
  EXPECT_EQ(none.data(), std::vector<std::int8_t>(8, 0));
  EXPECT_FLOAT_EQ(largest_importance(map), 2.0f);
  // Only a φ that is not finite (never made by a run) is unknown.
  map.values[1] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(importance_message(ros_time(0.0), map, 0.0, 1.0f).data()[1], -1);
  EXPECT_FLOAT_EQ(largest_importance(map), 2.0f);
}

TEST(Ros2Messages, CameraInfoIsThePinholeWithPixelCentresAtIntegers) {
  const recon::CameraIntrinsics intrinsics = recon::CameraIntrinsics::from_horizontal_fov(320, 240, 87.0 * std::numbers::pi / 180.0);
  const CameraInfo info = camera_info_message(ros_time(4.5), 2, intrinsics);
  EXPECT_EQ(info.header().frame_id(), "drone2/camera_optical");
  EXPECT_EQ(info.header().stamp().sec(), 4);
  EXPECT_EQ(info.header().stamp().nanosec(), 500'000'000u);
  EXPECT_EQ(info.width(), 320u);
  EXPECT_EQ(info.height(), 240u);
  EXPECT_EQ(info.distortion_model(), "plumb_bob");
  EXPECT_EQ(info.d(), std::vector<double>(5, 0.0));
  const auto& k = info.k();
  const double f = 160.0 / std::tan(0.5 * 87.0 * std::numbers::pi / 180.0);
  EXPECT_NEAR(k[0], f, 1e-9);
  EXPECT_NEAR(k[4], f, 1e-9);
  // The image's centre is between pixels 159 and 160: 159.5 with pixel centres at integers.
  EXPECT_DOUBLE_EQ(k[2], 159.5);
  EXPECT_DOUBLE_EQ(k[5], 119.5);
  EXPECT_EQ(k[1], 0.0);
  EXPECT_EQ(k[3], 0.0);
  EXPECT_EQ(k[6], 0.0);
  EXPECT_EQ(k[7], 0.0);
  EXPECT_EQ(k[8], 1.0);
  EXPECT_EQ(info.r(), (std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
  const std::array<double, 12> p_expected{k[0], 0, k[2], 0, 0, k[4], k[5], 0, 0, 0, 1, 0};
  EXPECT_EQ(info.p(), p_expected);
  // A point the project's camera puts at the centre of its pixel (u, v) = (37, 201), i.e. at
  // (37.5, 201.5) in its own coordinates, lands on (37, 201) through ROS's K.
  const Eigen::Vector3d point_in_camera((37.5 - intrinsics.cx) / intrinsics.fx * 2.0,
                                        (201.5 - intrinsics.cy) / intrinsics.fy * 2.0, 2.0);
  EXPECT_NEAR(k[0] * point_in_camera.x() / point_in_camera.z() + k[2], 37.0, 1e-9);
  EXPECT_NEAR(k[4] * point_in_camera.y() / point_in_camera.z() + k[5], 201.0, 1e-9);
}

TEST(Ros2Messages, ImageIsRgb8RowsOfThreeBytesAPixel) {
  recon::CameraIntrinsics intrinsics = recon::CameraIntrinsics::from_horizontal_fov(5, 3, 1.0);
  std::vector<std::uint8_t> rgb(45);
  for (std::size_t k = 0; k < rgb.size(); ++k) rgb[k] = static_cast<std::uint8_t>(k);
  const Image image = image_message(ros_time(1.0), 0, intrinsics, rgb);
  EXPECT_EQ(image.header().frame_id(), "drone0/camera_optical");
  EXPECT_EQ(image.encoding(), "rgb8");
  EXPECT_EQ(image.width(), 5u);
  EXPECT_EQ(image.height(), 3u);
  EXPECT_EQ(image.step(), 15u);
  EXPECT_EQ(image.is_bigendian(), 0);
  EXPECT_EQ(image.data(), rgb);
  rgb.pop_back();
  EXPECT_THROW(image_message(ros_time(1.0), 0, intrinsics, rgb), std::invalid_argument);
}

TEST(Ros2Messages, ModelIsATriangleListOfThreePointsPerTriangle) {
  recon::LabelledMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5f}};
  mesh.vertex_colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5f, 0.5f, 0.5f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  const Marker marker = model_marker(ros_time(60.0), mesh);
  EXPECT_EQ(marker.header().frame_id(), "map");
  EXPECT_EQ(marker.header().stamp().sec(), 60);
  EXPECT_EQ(marker.type(), 11);  // TRIANGLE_LIST
  EXPECT_EQ(marker.action(), 0);  // ADD
  EXPECT_EQ(marker.ns(), kModelMarkerNamespace);
  EXPECT_EQ(marker.id(), kModelMarkerId);
  EXPECT_DOUBLE_EQ(marker.scale().x(), 1.0);
  EXPECT_DOUBLE_EQ(marker.scale().y(), 1.0);
  EXPECT_DOUBLE_EQ(marker.scale().z(), 1.0);
  EXPECT_DOUBLE_EQ(marker.pose().orientation().w(), 1.0);
  EXPECT_DOUBLE_EQ(marker.pose().position().x(), 0.0);
  EXPECT_GT(marker.color().a(), 0.0f);  // RViz draws nothing of a transparent marker
  EXPECT_EQ(marker.lifetime().sec(), 0);  // forever
  ASSERT_EQ(marker.points().size(), 6u);
  ASSERT_EQ(marker.colors().size(), 6u);
  const int corners[6] = {0, 1, 2, 0, 2, 3};
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector3f& v = mesh.vertices[corners[k]];
    const Eigen::Vector3f& c = mesh.vertex_colors[corners[k]];
    EXPECT_DOUBLE_EQ(marker.points()[k].x(), v.x()) << k;
    EXPECT_DOUBLE_EQ(marker.points()[k].y(), v.y()) << k;
    EXPECT_DOUBLE_EQ(marker.points()[k].z(), v.z()) << k;
    EXPECT_FLOAT_EQ(marker.colors()[k].r(), c.x()) << k;
    EXPECT_FLOAT_EQ(marker.colors()[k].g(), c.y()) << k;
    EXPECT_FLOAT_EQ(marker.colors()[k].b(), c.z()) << k;
    EXPECT_FLOAT_EQ(marker.colors()[k].a(), 1.0f) << k;
  }
  mesh.vertex_colors.clear();
  EXPECT_TRUE(model_marker(ros_time(60.0), mesh).colors().empty());
  mesh.triangles.push_back({1, 2, 4});
  EXPECT_THROW(model_marker(ros_time(60.0), mesh), std::invalid_argument);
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
