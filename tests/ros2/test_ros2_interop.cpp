// The bridge against an independent DDS: a Cyclone DDS participant in this process
// (cyclone_peer.hpp) subscribes to the bridge's topics over UDP on loopback, as a ROS 2 node on
// rmw_cyclonedds would, from a bridge in this process and from `stealthcov run --ros2` as a child.
// Every wait is bounded.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "../support/csv_rows.hpp"
#include "../support/run_program.hpp"
#include "cyclone_peer.hpp"
#include "geometry_msgs/msg/PoseStampedPubSubTypes.h"
#include "stealthcov/core/geometry.hpp"
#include "stealthcov/ros2/bridge.hpp"

namespace stealthcov::ros2 {
namespace {

using namespace std::chrono_literals;
using test::CyclonePeer;
using test::PeerPose;
using test::test_domain;
using test::wait_until;

long long stamp_ns(const Time& time) { return time.sec() * 1'000'000'000LL + time.nanosec(); }
long long stamp_ns(const PoseStamped& pose) { return stamp_ns(pose.header().stamp()); }

PeerPose peer_pose(const PoseStamped& message) {
  const auto& pose = message.pose();
  return {.sec = message.header().stamp().sec(),
          .nanosec = message.header().stamp().nanosec(),
          .frame_id = message.header().frame_id(),
          .position = {pose.position().x(), pose.position().y(), pose.position().z()},
          .orientation = {pose.orientation().x(), pose.orientation().y(), pose.orientation().z(), pose.orientation().w()}};
}

void expect_same_pose(const PeerPose& received, const PoseStamped& sent, const std::string& what) {
  const PeerPose expected = peer_pose(sent);
  EXPECT_EQ(received.frame_id, expected.frame_id) << what;
  EXPECT_EQ(received.position, expected.position) << what;
  EXPECT_EQ(received.orientation, expected.orientation) << what;
}

TEST(Ros2Interop, CycloneReceivesTheBridgesPosesAsHanded) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int average_reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int virtual_reader = cyclone.pose_reader("rt/stealthcov/virtual_pose");
  ASSERT_GT(average_reader, 0);
  ASSERT_GT(virtual_reader, 0);
  // A volatile writer drops what it writes before the match: wait for it on both sides.
  for (const char* topic : {"/stealthcov/average_pose", "/stealthcov/virtual_pose"}) {
    ASSERT_TRUE(bridge.wait_for_subscribers(topic, 1, 10s)) << "the bridge's writer of " << topic << " found no Cyclone reader in 10 s";
  }
  ASSERT_TRUE(wait_until(
      [&] { return cyclone.matched_writers(average_reader) >= 1 && cyclone.matched_writers(virtual_reader) >= 1; }, 10s))
      << "Cyclone's readers found no bridge writer in 10 s";

  // A mission's worth of poses: the average turns and climbs, the virtual drone lags it.
  std::map<long long, PoseStamped> sent_average, sent_virtual;
  constexpr int kSteps = 60;
  for (int k = 0; k < kSteps; ++k) {
    const double time = 0.05 * (k + 1);
    const core::AveragePose average{.position = Vector3(0.1 * k, -0.05 * k, 2.0 + 0.01 * k),
                                    .axis = core::optical_axis(0.1 * k - 3.0, 0.3 + 0.01 * k)};
    const core::VirtualDrone virtual_drone{.position = Vector3(0.1 * k - 0.2, 0.0, 2.0), .yaw = -0.02 * k, .pitch = 0.9};
    const core::Swarm swarm = core::Swarm::from_poses({Vector5(0.1 * k, -0.05 * k, 2.0, 0.1 * k - 3.0, 0.3)});
    bridge.publish(time, swarm.state(), average, virtual_drone);
    const PoseStamped average_message = *pose_message(ros_time(time), average);
    const PoseStamped virtual_message = pose_message(ros_time(time), virtual_drone);
    sent_average[stamp_ns(average_message)] = average_message;
    sent_virtual[stamp_ns(virtual_message)] = virtual_message;
    std::this_thread::sleep_for(2ms);
  }
  // Latest wins: the bridge may skip a pose a newer one replaced, never the last.
  std::map<long long, PeerPose> received_average, received_virtual;
  const long long last = sent_average.rbegin()->first;
  ASSERT_TRUE(wait_until(
      [&] {
        for (PeerPose& pose : cyclone.take(average_reader)) received_average[pose.stamp_ns()] = pose;
        for (PeerPose& pose : cyclone.take(virtual_reader)) received_virtual[pose.stamp_ns()] = pose;
        return received_average.contains(last) && received_virtual.contains(last);
      },
      10s))
      << "the last pose did not arrive in 10 s (" << received_average.size() << " average and "
      << received_virtual.size() << " virtual poses did)";

  const BridgeCounts counts = bridge.counts();
  EXPECT_EQ(counts.handed, kSteps);
  EXPECT_EQ(counts.published + counts.superseded, kSteps);
  EXPECT_EQ(static_cast<long>(received_average.size()), counts.published);
  EXPECT_EQ(static_cast<long>(received_virtual.size()), counts.published);
  for (const auto& [stamp, pose] : received_average) {
    ASSERT_TRUE(sent_average.contains(stamp)) << "average pose at " << stamp << " ns was never handed over";
    expect_same_pose(pose, sent_average.at(stamp), "average pose at " + std::to_string(stamp) + " ns");
  }
  for (const auto& [stamp, pose] : received_virtual) {
    ASSERT_TRUE(sent_virtual.contains(stamp)) << "virtual pose at " << stamp << " ns was never handed over";
    expect_same_pose(pose, sent_virtual.at(stamp), "virtual pose at " + std::to_string(stamp) + " ns");
  }
}

// A reader asking for more than the bridge offers (transient local of a volatile writer) must not
// match, while one with ROS 2's default QoS does.
TEST(Ros2Interop, ReaderAskingForTransientLocalDoesNotMatch) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int default_reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int latched_reader = cyclone.pose_reader("rt/stealthcov/virtual_pose", true);
  ASSERT_TRUE(wait_until([&] { return cyclone.matched_writers(default_reader) >= 1; }, 10s))
      << "discovery found no bridge writer in 10 s";
  ASSERT_TRUE(wait_until([&] { return cyclone.incompatible_qos_count(latched_reader) >= 1; }, 10s))
      << "the transient-local reader was never told of an incompatible writer";
  EXPECT_EQ(cyclone.matched_writers(latched_reader), 0);
}

// /cmd_vel from Cyclone reaches the bridge's subscriber as the operator commands it maps to.
TEST(Ros2Interop, CycloneCmdVelReachesTheBridgeAsOperatorCommands) {
  const int domain = test_domain();
  std::mutex mutex;
  std::vector<Vector5> commands;
  Bridge bridge(BridgeOptions{.domain_id = domain, .on_cmd_vel = [&](const Vector5& command) {
                                std::lock_guard lock(mutex);
                                commands.push_back(command);
                              }});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int writer = cyclone.twist_writer("rt/cmd_vel");
  ASSERT_GT(writer, 0);
  ASSERT_TRUE(bridge.wait_for_cmd_vel_publishers(1, 10s)) << "the bridge's /cmd_vel reader found no Cyclone writer in 10 s";
  ASSERT_TRUE(wait_until([&] { return cyclone.matched_readers(writer) >= 1; }, 10s))
      << "Cyclone's /cmd_vel writer found no bridge reader in 10 s";
  std::vector<Vector5> sent;
  for (int k = 0; k < 5; ++k) {
    const double a = 0.01 * (k + 1);
    ASSERT_TRUE(cyclone.write_twist(writer, {a, -2 * a, 3 * a}, {7.0, a / 2, -a}));
    Vector5 expected;
    expected << a, -2 * a, 3 * a, -a, a / 2;  // angular.z → yaw rate, angular.y → pitch rate; roll dropped
    sent.push_back(expected);
  }
  ASSERT_TRUE(wait_until(
      [&] {
        std::lock_guard lock(mutex);
        return commands.size() >= sent.size();
      },
      10s))
      << "not every /cmd_vel message arrived in 10 s";
  std::lock_guard lock(mutex);
  EXPECT_EQ(commands, sent);
}

// One message as Fast DDS serializes it and as Cyclone DDS does, two implementations written apart.
TEST(Ros2Interop, FastDdsAndCycloneSerializeAPoseToTheSameBytes) {
  const core::AveragePose average{.position = Vector3(1.25, -0.5, 2.2), .axis = core::optical_axis(0.7, 1.1)};
  PoseStamped message = *pose_message(ros_time(12.5), average);
  geometry_msgs::msg::dds_::PoseStamped_PubSubType fast_type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(fast_type.getSerializedSizeProvider(&message)());
  ASSERT_TRUE(fast_type.serialize(&message, &payload));
  const std::vector<unsigned char> fast_bytes(payload.data, payload.data + payload.length);

  CyclonePeer cyclone(test_domain());
  ASSERT_TRUE(cyclone.ok());
  const std::vector<unsigned char> cyclone_bytes = cyclone.serialized(peer_pose(message));
  ASSERT_FALSE(cyclone_bytes.empty()) << "Cyclone did not serialize the pose";
  // The encapsulation header: plain CDR (XCDR1), little endian.
  ASSERT_GE(fast_bytes.size(), 4u);
  EXPECT_EQ(fast_bytes[0], 0x00);
  EXPECT_EQ(fast_bytes[1], 0x01);
  EXPECT_EQ(fast_bytes, cyclone_bytes);
}

// The real program: `stealthcov run --ros2` hands every step's average pose to the bridge (a batch
// run outpaces DDS, so latest wins skips many); each one the peer receives is that step's row of
// timeseries.csv, and the last step's arrives.
TEST(Ros2Interop, CycloneSeesTheAveragePoseOfEachStepOfARun) {
  const int domain = test_domain();
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  ASSERT_GT(reader, 0);

  const std::filesystem::path out_dir =
      std::filesystem::temp_directory_path() / ("stealthcov_ros2_run_" + std::to_string(getpid()));
  std::filesystem::remove_all(out_dir);
  ASSERT_EQ(setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1), 0);
  // 12000 steps of the circle (about a second of wall time), so that discovery matches early on.
  const std::string arguments = std::string(STEALTHCOV_SOURCE_DIR) +
                                "/configs/live_small.yaml --ros2 --out " + out_dir.string() +
                                " --set scenario.duration=600 --set reconstruction.enabled=false"
                                " --set operator.input.type=circle --set operator.input.omega=0.2"
                                " --set output.plots=false --set recording.mcap=false";
  std::string output;
  ASSERT_EQ(test_support::run_program("run " + arguments, output), 0) << output;
  // What arrived while the run went on waits in the reader (it keeps every sample).
  std::map<long long, PeerPose> received;
  ASSERT_TRUE(wait_until(
      [&] {
        for (PeerPose& pose : cyclone.take(reader)) received[pose.stamp_ns()] = pose;
        return !received.empty();
      },
      10s))
      << "no average pose arrived";

  const auto rows = test_support::csv_rows(out_dir / "timeseries.csv");
  ASSERT_EQ(rows.size(), 12000u);
  RecordProperty("poses_received", static_cast<int>(received.size()));
  std::map<long long, const std::map<std::string, std::string>*> row_at;
  for (const auto& row : rows) row_at[stamp_ns(ros_time(std::stod(row.at("t"))))] = &row;
  EXPECT_TRUE(received.contains(row_at.rbegin()->first)) << "the last step's pose did not arrive";
  for (const auto& [stamp, pose] : received) {
    ASSERT_TRUE(row_at.contains(stamp)) << "a pose at " << stamp << " ns, a time no step of the run had";
    const auto& row = *row_at.at(stamp);
    const std::string what = "the average pose at t = " + row.at("t");
    EXPECT_EQ(pose.frame_id, "map") << what;
    EXPECT_EQ(pose.position, (std::array<double, 3>{std::stod(row.at("pbar_x")), std::stod(row.at("pbar_y")),
                                                   std::stod(row.at("pbar_z"))}))
        << what;
    const Eigen::Quaterniond orientation(pose.orientation[3], pose.orientation[0], pose.orientation[1],
                                         pose.orientation[2]);
    const Vector3 axis(std::stod(row.at("obar_x")), std::stod(row.at("obar_y")), std::stod(row.at("obar_z")));
    EXPECT_LT((orientation * Vector3::UnitX() - axis).norm(), 1e-12) << what;
  }
  // The circle moved the average: the poses received are not all one.
  EXPECT_NE(received.begin()->second.position, received.rbegin()->second.position);
  std::filesystem::remove_all(out_dir);
}

}  // namespace
}  // namespace stealthcov::ros2
