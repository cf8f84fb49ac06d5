// The bridge against an independent DDS: a Cyclone DDS participant in this process
// (cyclone_peer.hpp) subscribes to the bridge's topics over UDP on loopback, as a ROS 2 node on
// rmw_cyclonedds would, from a bridge in this process and from `stealthcov run --ros2` as a child.
// Every wait is bounded.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>
#include <nlohmann/json.hpp>

#include "../support/csv_rows.hpp"
#include "../support/run_program.hpp"
#include "cyclone_peer.hpp"
#include "geometry_msgs/msg/PoseStampedPubSubTypes.h"
#include "nav_msgs/msg/OccupancyGridPubSubTypes.h"
#include "stealthcov/core/geometry.hpp"
#include "stealthcov/ros2/bridge.hpp"
#include "tf2_msgs/msg/TFMessagePubSubTypes.h"

namespace stealthcov::ros2 {
namespace {

using namespace std::chrono_literals;
using test::CyclonePeer;
using test::PeerCameraInfo;
using test::PeerGrid;
using test::PeerImage;
using test::PeerMarker;
using test::PeerPose;
using test::PeerPoseArray;
using test::PeerTf;
using test::PeerTransform;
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

// A mission's worth of steps: three drones turn and climb, the virtual drone lags their average.
struct HandedStep {
  double time;
  core::Swarm swarm;
  core::AveragePose average;
  core::VirtualDrone virtual_drone;
};

HandedStep handed_step(int k) {
  const core::Swarm swarm = core::Swarm::from_poses({Vector5(0.1 * k, -0.05 * k, 2.0 + 0.01 * k, 0.1 * k - 3.0, 0.3),
                                                     Vector5(1.0, 0.02 * k, 2.2, 1.0 - 0.05 * k, 0.3 + 0.02 * k),
                                                     Vector5(-1.0, 0.5, 2.4, 2.5, 1.5)});
  return {.time = 0.05 * (k + 1),
          .swarm = swarm,
          .average = core::average_pose(swarm),
          .virtual_drone = {.position = Vector3(0.1 * k - 0.2, 0.0, 2.0), .yaw = -0.02 * k, .pitch = 0.9}};
}

PeerTf peer_tf(const TFMessage& message) {
  PeerTf tf;
  for (const TransformStamped& transform : message.transforms()) {
    const auto& t = transform.transform().translation();
    const auto& q = transform.transform().rotation();
    tf.push_back({.sec = transform.header().stamp().sec(),
                  .nanosec = transform.header().stamp().nanosec(),
                  .frame_id = transform.header().frame_id(),
                  .child_frame_id = transform.child_frame_id(),
                  .translation = {t.x(), t.y(), t.z()},
                  .rotation = {q.x(), q.y(), q.z(), q.w()}});
  }
  return tf;
}

void expect_same_tf(const PeerTf& received, const PeerTf& sent, const std::string& what) {
  ASSERT_EQ(received.size(), sent.size()) << what;
  for (std::size_t k = 0; k < sent.size(); ++k) {
    EXPECT_EQ(received[k].stamp_ns(), sent[k].stamp_ns()) << what << ", transform " << k;
    EXPECT_EQ(received[k].frame_id, sent[k].frame_id) << what << ", transform " << k;
    EXPECT_EQ(received[k].child_frame_id, sent[k].child_frame_id) << what << ", transform " << k;
    EXPECT_EQ(received[k].translation, sent[k].translation) << what << ", " << sent[k].child_frame_id;
    EXPECT_EQ(received[k].rotation, sent[k].rotation) << what << ", " << sent[k].child_frame_id;
  }
}

// A received message's stamp (−1 for an empty sequence, which the bridge never sends).
long long stamp_of(const PeerPose& pose) { return pose.stamp_ns(); }
long long stamp_of(const PeerTf& tf) { return tf.empty() ? -1 : tf.front().stamp_ns(); }
long long stamp_of(const PeerPoseArray& poses) { return poses.empty() ? -1 : poses.front().stamp_ns(); }

template <class Sample>
void keep_by_stamp(std::map<long long, Sample>& kept, std::vector<Sample> taken) {
  for (Sample& sample : taken) kept[stamp_of(sample)] = std::move(sample);
}

TEST(Ros2Interop, CycloneReceivesEveryTopicOfTheStepsAsHanded) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int average_reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int virtual_reader = cyclone.pose_reader("rt/stealthcov/virtual_pose");
  const int tf_reader = cyclone.tf_reader("rt/tf");
  const int drones_reader = cyclone.pose_array_reader("rt/stealthcov/drones");
  const int clock_reader = cyclone.clock_reader("rt/clock", true);  // /clock is best effort
  for (int reader : {average_reader, virtual_reader, tf_reader, drones_reader, clock_reader}) ASSERT_GT(reader, 0);
  // A volatile writer drops what it writes before the match: wait for it on both sides.
  for (const char* topic :
       {"/stealthcov/average_pose", "/stealthcov/virtual_pose", "/tf", "/stealthcov/drones", "/clock"}) {
    ASSERT_TRUE(bridge.wait_for_subscribers(topic, 1, 10s))
        << "the bridge's writer of " << topic << " found no Cyclone reader in 10 s";
  }
  ASSERT_TRUE(wait_until(
      [&] {
        for (int reader : {average_reader, virtual_reader, tf_reader, drones_reader, clock_reader}) {
          if (cyclone.matched_writers(reader) < 1) return false;
        }
        return true;
      },
      10s))
      << "Cyclone's readers found no bridge writer in 10 s";

  std::map<long long, PoseStamped> sent_average, sent_virtual;
  std::map<long long, PeerTf> sent_tf;
  std::map<long long, PoseArray> sent_drones;
  constexpr int kSteps = 60;
  for (int k = 0; k < kSteps; ++k) {
    const HandedStep step = handed_step(k);
    bridge.publish(step.time, step.swarm.state(), step.average, step.virtual_drone);
    const Time stamp = ros_time(step.time);
    sent_average[stamp_ns(stamp)] = *pose_message(stamp, step.average);
    sent_virtual[stamp_ns(stamp)] = pose_message(stamp, step.virtual_drone);
    sent_tf[stamp_ns(stamp)] = peer_tf(tf_message(stamp, step.swarm, step.average, step.virtual_drone));
    sent_drones[stamp_ns(stamp)] = drones_message(stamp, step.swarm);
    std::this_thread::sleep_for(2ms);
  }
  // Latest wins: the bridge may skip a step a newer one replaced, never the last.
  std::map<long long, PeerPose> received_average, received_virtual;
  std::map<long long, PeerTf> received_tf;
  std::map<long long, PeerPoseArray> received_drones;
  std::vector<long long> received_clock;
  const long long last = sent_average.rbegin()->first;
  ASSERT_TRUE(wait_until(
      [&] {
        keep_by_stamp(received_average, cyclone.take(average_reader));
        keep_by_stamp(received_virtual, cyclone.take(virtual_reader));
        keep_by_stamp(received_tf, cyclone.take_tf(tf_reader));
        keep_by_stamp(received_drones, cyclone.take_pose_arrays(drones_reader));
        for (long long clock : cyclone.take_clock_ns(clock_reader)) received_clock.push_back(clock);
        return received_average.contains(last) && received_virtual.contains(last) && received_tf.contains(last) &&
               received_drones.contains(last) && !received_clock.empty();
      },
      10s))
      << "the last step did not arrive on every topic in 10 s (" << received_average.size() << " average poses, "
      << received_virtual.size() << " virtual poses, " << received_tf.size() << " /tf and " << received_drones.size()
      << " /stealthcov/drones messages and " << received_clock.size() << " clocks did)";

  const BridgeCounts counts = bridge.counts();
  EXPECT_EQ(counts.handed, kSteps);
  EXPECT_EQ(counts.published + counts.superseded, kSteps);
  EXPECT_EQ(static_cast<long>(received_average.size()), counts.published);
  EXPECT_EQ(static_cast<long>(received_virtual.size()), counts.published);
  EXPECT_EQ(static_cast<long>(received_tf.size()), counts.published);
  EXPECT_EQ(static_cast<long>(received_drones.size()), counts.published);
  for (const auto& [stamp, pose] : received_average) {
    ASSERT_TRUE(sent_average.contains(stamp)) << "average pose at " << stamp << " ns was never handed over";
    expect_same_pose(pose, sent_average.at(stamp), "average pose at " + std::to_string(stamp) + " ns");
  }
  for (const auto& [stamp, pose] : received_virtual) {
    ASSERT_TRUE(sent_virtual.contains(stamp)) << "virtual pose at " << stamp << " ns was never handed over";
    expect_same_pose(pose, sent_virtual.at(stamp), "virtual pose at " + std::to_string(stamp) + " ns");
  }
  for (const auto& [stamp, tf] : received_tf) {
    ASSERT_TRUE(sent_tf.contains(stamp)) << "/tf at " << stamp << " ns was never handed over";
    // Three drones' body and camera, the average and the virtual drone.
    ASSERT_EQ(tf.size(), 8u) << "/tf at " << stamp << " ns";
    expect_same_tf(tf, sent_tf.at(stamp), "/tf at " + std::to_string(stamp) + " ns");
  }
  for (const auto& [stamp, poses] : received_drones) {
    ASSERT_TRUE(sent_drones.contains(stamp)) << "/stealthcov/drones at " << stamp << " ns was never handed over";
    const PoseArray& sent = sent_drones.at(stamp);
    ASSERT_EQ(poses.size(), 3u);
    for (std::size_t i = 0; i < poses.size(); ++i) {
      PoseStamped expected;
      expected.header(sent.header());
      expected.pose(sent.poses()[i]);
      EXPECT_EQ(poses[i].stamp_ns(), stamp);
      expect_same_pose(poses[i], expected, "drone " + std::to_string(i) + " at " + std::to_string(stamp) + " ns");
    }
  }
  // /clock is mission time: each one received is a step's, written before that step's messages.
  for (long long clock : received_clock) EXPECT_TRUE(sent_average.contains(clock)) << "a /clock of " << clock << " ns";
}

// serve at speed 1: the stamps are the system clock when the step was handed over, and there is
// no /clock (a ROS 2 node on its own clock needs none).
TEST(Ros2Interop, SystemClockStampsComeWithoutAClockTopic) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain, .stamps = StampClock::System});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  // Best effort: this reader would match any /clock writer.
  const int clock_reader = cyclone.clock_reader("rt/clock", true);
  const int average_reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int tf_reader = cyclone.tf_reader("rt/tf");
  ASSERT_GT(clock_reader, 0);
  ASSERT_GT(average_reader, 0);
  ASSERT_GT(tf_reader, 0);
  ASSERT_TRUE(bridge.wait_for_subscribers("/stealthcov/average_pose", 1, 10s));
  ASSERT_TRUE(bridge.wait_for_subscribers("/tf", 1, 10s));
  ASSERT_TRUE(wait_until(
      [&] { return cyclone.matched_writers(average_reader) >= 1 && cyclone.matched_writers(tf_reader) >= 1; }, 10s))
      << "Cyclone's readers found no bridge writer in 10 s";
  // A /clock writer would have been announced before the pose writers (it is created first).
  EXPECT_EQ(cyclone.matched_writers(clock_reader), 0) << "a /clock writer with system-clock stamps";
  EXPECT_FALSE(bridge.wait_for_subscribers("/clock", 1, 0ms));

  const HandedStep step = handed_step(5);
  const auto before = std::chrono::system_clock::now();
  bridge.publish(step.time, step.swarm.state(), step.average, step.virtual_drone);
  const auto after = std::chrono::system_clock::now();
  std::vector<PeerPose> poses;
  std::vector<PeerTf> tfs;
  ASSERT_TRUE(wait_until(
      [&] {
        for (PeerPose& pose : cyclone.take(average_reader)) poses.push_back(pose);
        for (PeerTf& tf : cyclone.take_tf(tf_reader)) tfs.push_back(tf);
        return !poses.empty() && !tfs.empty();
      },
      10s))
      << "the step did not arrive in 10 s";
  const long long before_ns = stamp_ns(ros_time(before)), after_ns = stamp_ns(ros_time(after));
  EXPECT_GE(poses.front().stamp_ns(), before_ns);
  EXPECT_LE(poses.front().stamp_ns(), after_ns);
  for (const PeerTransform& transform : tfs.front()) EXPECT_EQ(transform.stamp_ns(), poses.front().stamp_ns());
  EXPECT_TRUE(cyclone.take_clock_ns(clock_reader).empty());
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

// A TFMessage (a sequence of structs holding strings of several lengths, so every alignment rule
// of CDR is at work) as Fast DDS and as Cyclone DDS serialize it.
TEST(Ros2Interop, FastDdsAndCycloneSerializeATfMessageToTheSameBytes) {
  const HandedStep step = handed_step(7);
  TFMessage message = tf_message(ros_time(12.5), step.swarm, step.average, step.virtual_drone);
  tf2_msgs::msg::dds_::TFMessage_PubSubType fast_type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(fast_type.getSerializedSizeProvider(&message)());
  ASSERT_TRUE(fast_type.serialize(&message, &payload));
  const std::vector<unsigned char> fast_bytes(payload.data, payload.data + payload.length);

  CyclonePeer cyclone(test_domain());
  ASSERT_TRUE(cyclone.ok());
  const std::vector<unsigned char> cyclone_bytes = cyclone.serialized(peer_tf(message));
  ASSERT_FALSE(cyclone_bytes.empty()) << "Cyclone did not serialize the TFMessage";
  ASSERT_GE(fast_bytes.size(), 8u);
  EXPECT_EQ(fast_bytes[0], 0x00);  // plain CDR (XCDR1), little endian
  EXPECT_EQ(fast_bytes[1], 0x01);
  EXPECT_EQ(fast_bytes[4], 8u);  // the sequence's length: 8 transforms
  EXPECT_EQ(fast_bytes, cyclone_bytes);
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

PeerGrid peer_grid(const OccupancyGrid& message) {
  const auto& info = message.info();
  const auto& q = info.origin().orientation();
  return {.sec = message.header().stamp().sec(),
          .nanosec = message.header().stamp().nanosec(),
          .frame_id = message.header().frame_id(),
          .load_sec = info.map_load_time().sec(),
          .load_nanosec = info.map_load_time().nanosec(),
          .resolution = info.resolution(),
          .width = info.width(),
          .height = info.height(),
          .origin = {info.origin().position().x(), info.origin().position().y(), info.origin().position().z()},
          .orientation = {q.x(), q.y(), q.z(), q.w()},
          .data = message.data()};
}

void expect_same_grid(const PeerGrid& received, const OccupancyGrid& sent, const std::string& what) {
  const PeerGrid expected = peer_grid(sent);
  EXPECT_EQ(received.stamp_ns(), expected.stamp_ns()) << what;
  EXPECT_EQ(received.frame_id, expected.frame_id) << what;
  EXPECT_EQ(received.resolution, expected.resolution) << what;
  EXPECT_EQ(received.width, expected.width) << what;
  EXPECT_EQ(received.height, expected.height) << what;
  EXPECT_EQ(received.origin, expected.origin) << what;
  EXPECT_EQ(received.orientation, expected.orientation) << what;
  EXPECT_EQ(received.data, expected.data) << what;
}

// A φ map of 7 × 5 cells (odd, so that the int8 data ends off CDR's alignment) with a ramp in x
// and a peak at (ix, iy) = (5, 3).
core::PlanarImportance handed_importance(float peak) {
  core::PlanarImportance map{.nx = 7, .ny = 5, .cell_size = 0.25, .origin = Vector2(-0.75, 1.5)};
  for (int iy = 0; iy < map.ny; ++iy) {
    for (int ix = 0; ix < map.nx; ++ix) map.values.push_back(0.1f * static_cast<float>(ix));
  }
  map.values[3 * 7 + 5] = peak;
  return map;
}

// Waits for the match on both sides of one of the bridge's topics.
void expect_matched(const Bridge& bridge, const CyclonePeer& cyclone, const std::string& topic, int reader) {
  ASSERT_GT(reader, 0) << topic;
  ASSERT_TRUE(bridge.wait_for_subscribers(topic, 1, 10s)) << "the bridge's writer of " << topic
                                                          << " found no Cyclone reader in 10 s";
  ASSERT_TRUE(wait_until([&] { return cyclone.matched_writers(reader) >= 1; }, 10s))
      << "Cyclone's reader of " << topic << " found no bridge writer in 10 s";
}

// /stealthcov/importance: each map as handed over, scaled against the largest φ of every map so
// far (as the live page colours it), not only its own.
TEST(Ros2Interop, CycloneReceivesTheImportanceGridAsHanded) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.grid_reader("rt/stealthcov/importance");
  expect_matched(bridge, cyclone, "/stealthcov/importance", reader);

  std::vector<PeerGrid> received;
  const auto hand_over_and_receive = [&](double time, float peak) {
    bridge.publish_importance(time, handed_importance(peak), 0.4);
    ASSERT_TRUE(wait_until(
        [&] {
          for (PeerGrid& grid : cyclone.take_grids(reader)) received.push_back(std::move(grid));
          return !received.empty() && received.back().stamp_ns() == stamp_ns(ros_time(time));
        },
        10s))
        << "the map at " << time << " s did not arrive in 10 s";
  };
  hand_over_and_receive(1.0, 2.0f);
  hand_over_and_receive(2.0, 1.0f);  // a lower peak: still scaled against 2
  ASSERT_EQ(received.size(), 2u);
  expect_same_grid(received[0], importance_message(ros_time(1.0), handed_importance(2.0f), 0.4, 2.0f), "first map");
  expect_same_grid(received[1], importance_message(ros_time(2.0), handed_importance(1.0f), 0.4, 2.0f), "second map");
  EXPECT_EQ(received[0].data[3 * 7 + 5], 100);
  EXPECT_EQ(received[1].data[3 * 7 + 5], 50);
  EXPECT_EQ(received[1].data[6], 30);  // (ix, iy) = (6, 0): φ = 0.6 of the largest 2
  EXPECT_EQ(received[1].frame_id, "map");
  EXPECT_EQ(received[1].origin, (std::array<double, 3>{-0.75, 1.5, 0.4}));
  EXPECT_EQ(received[1].orientation, (std::array<double, 4>{0, 0, 0, 1}));
  EXPECT_EQ(bridge.counts().maps_published, 2);
}

// Each drone's camera: image and camera info with one stamp and the drone's optical frame, as
// handed over; best effort, so the capture is handed over again until one arrives whole.
TEST(Ros2Interop, CycloneReceivesEachDronesImageAndCameraInfo) {
  const int domain = test_domain();
  constexpr int kDrones = 2;
  Bridge bridge(BridgeOptions{.domain_id = domain, .cameras = kDrones});
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  std::vector<int> image_readers, info_readers;
  for (int i = 0; i < kDrones; ++i) {
    const std::string prefix = "/drone" + std::to_string(i) + "/camera/";
    image_readers.push_back(cyclone.image_reader("rt" + prefix + "image_raw"));
    info_readers.push_back(cyclone.camera_info_reader("rt" + prefix + "camera_info"));
    expect_matched(bridge, cyclone, prefix + "image_raw", image_readers.back());
    expect_matched(bridge, cyclone, prefix + "camera_info", info_readers.back());
  }
  // The default camera: 230 400 bytes an image, which DDS sends in fragments.
  const recon::CameraIntrinsics intrinsics = recon::CameraIntrinsics::from_horizontal_fov(320, 240, 1.5);
  std::vector<recon::CapturedView> views;
  for (int i = 0; i < kDrones; ++i) {
    recon::CapturedView& view = views.emplace_back(recon::CapturedView{.drone = i, .intrinsics = intrinsics});
    view.rgb.resize(3 * 320 * 240);
    for (std::size_t k = 0; k < view.rgb.size(); ++k) view.rgb[k] = static_cast<std::uint8_t>(k * 7 + 101 * i);
  }
  std::vector<std::vector<PeerImage>> images(kDrones);
  std::vector<std::vector<PeerCameraInfo>> infos(kDrones);
  // The first image of each drone whose capture's camera info arrived too.
  const auto paired = [&](int i) {
    return std::ranges::find_if(images[i], [&](const PeerImage& image) {
      return std::ranges::find(infos[i], image.stamp_ns(), &PeerCameraInfo::stamp_ns) != infos[i].end();
    });
  };
  const auto every_drone_received = [&] {
    for (int i = 0; i < kDrones; ++i) {
      for (PeerImage& image : cyclone.take_images(image_readers[i])) images[i].push_back(std::move(image));
      for (PeerCameraInfo& info : cyclone.take_camera_infos(info_readers[i])) infos[i].push_back(std::move(info));
      if (paired(i) == images[i].end()) return false;
    }
    return true;
  };
  bool received = false;
  for (int capture = 1; capture <= 100 && !received; ++capture) {
    bridge.publish_images(capture, views);
    received = wait_until(every_drone_received, 100ms);
  }
  ASSERT_TRUE(received) << "no capture's image and camera info arrived for every drone in 100 hand-overs";
  for (int i = 0; i < kDrones; ++i) {
    const std::string what = "drone " + std::to_string(i);
    const PeerImage& image = *paired(i);
    const Image sent_image = image_message(ros_time(0.0), i, intrinsics, views[i].rgb);
    EXPECT_EQ(image.frame_id, "drone" + std::to_string(i) + "/camera_optical") << what;
    EXPECT_EQ(image.encoding, "rgb8") << what;
    EXPECT_EQ(image.width, 320u) << what;
    EXPECT_EQ(image.height, 240u) << what;
    EXPECT_EQ(image.step, 960u) << what;
    EXPECT_EQ(image.is_bigendian, 0) << what;
    EXPECT_TRUE(image.data == sent_image.data()) << what << ": the pixels differ";
    // The stamp is a capture's (mission time, whole seconds here).
    EXPECT_EQ(image.nanosec, 0u) << what;
    EXPECT_GE(image.sec, 1) << what;
    const CameraInfo sent_info = camera_info_message(ros_time(image.sec), i, intrinsics);
    const auto info = std::ranges::find(infos[i], image.stamp_ns(), &PeerCameraInfo::stamp_ns);
    EXPECT_EQ(info->frame_id, image.frame_id) << what;
    EXPECT_EQ(info->width, 320u) << what;
    EXPECT_EQ(info->height, 240u) << what;
    EXPECT_EQ(info->distortion_model, "plumb_bob") << what;
    EXPECT_EQ(info->d, sent_info.d()) << what;
    EXPECT_EQ(info->k, sent_info.k()) << what;
    EXPECT_EQ(info->r, sent_info.r()) << what;
    EXPECT_EQ(info->p, sent_info.p()) << what;
    EXPECT_DOUBLE_EQ(info->k[2], intrinsics.cx - 0.5) << what;
  }
}

// Captures handed over faster than the bridge writes them: each image is either written or
// dropped and counted, never lost or written twice, and the newest capture is always written.
TEST(Ros2Interop, EveryImageHandedOverIsWrittenOrCountedAsDropped) {
  constexpr int kDrones = 3, kCaptures = 200;
  Bridge bridge(BridgeOptions{.domain_id = test_domain(), .cameras = kDrones});
  const recon::CameraIntrinsics intrinsics = recon::CameraIntrinsics::from_horizontal_fov(320, 240, 1.5);
  std::vector<recon::CapturedView> views;
  for (int i = 0; i < kDrones; ++i) {
    views.push_back({.drone = i, .intrinsics = intrinsics, .rgb = std::vector<std::uint8_t>(3 * 320 * 240, 7)});
  }
  for (int capture = 0; capture < kCaptures; ++capture) bridge.publish_images(capture, views);
  ASSERT_TRUE(wait_until(
      [&] {
        const BridgeCounts counts = bridge.counts();
        return counts.images_published + counts.images_dropped == kDrones * kCaptures;
      },
      10s))
      << "images went missing: " << bridge.counts().images_published << " written and "
      << bridge.counts().images_dropped << " dropped of " << kDrones * kCaptures;
  const BridgeCounts counts = bridge.counts();
  RecordProperty("images_dropped", static_cast<int>(counts.images_dropped));
  EXPECT_GE(counts.images_published, kDrones) << "not even the last capture was written";
  EXPECT_EQ(counts.images_dropped % kDrones, 0) << "a capture was dropped in part";
}

// /stealthcov/model is latched (transient local, depth 1): a reader that joins after the last
// model was written still gets it, and only it.
TEST(Ros2Interop, ALateJoiningCycloneReaderGetsTheLastModel) {
  const int domain = test_domain();
  Bridge bridge(BridgeOptions{.domain_id = domain, .model = true});
  // A model of 2000 triangles (240 kB as a marker: sent in fragments), then a smaller one.
  recon::LabelledMesh first, last;
  for (int k = 0; k < 2000; ++k) {
    const float x = 0.01f * static_cast<float>(k);
    first.vertices.insert(first.vertices.end(), {{x, 0, 0}, {x, 1, 0}, {x, 0, 1}});
    first.vertex_colors.insert(first.vertex_colors.end(), {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}});
    first.triangles.push_back({3 * k, 3 * k + 1, 3 * k + 2});
  }
  last.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5f}};
  last.vertex_colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5f, 0.25f, 0.75f}};
  last.triangles = {{0, 1, 2}, {0, 2, 3}};
  bridge.publish_model(10.0, first);
  ASSERT_TRUE(wait_until([&] { return bridge.counts().models_published == 1; }, 10s));
  bridge.publish_model(20.0, last);
  ASSERT_TRUE(wait_until([&] { return bridge.counts().models_published == 2; }, 10s));

  CyclonePeer cyclone(domain);  // joins only now
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.marker_reader("rt/stealthcov/model", true);
  expect_matched(bridge, cyclone, "/stealthcov/model", reader);
  std::vector<PeerMarker> received;
  ASSERT_TRUE(wait_until(
      [&] {
        for (PeerMarker& marker : cyclone.take_markers(reader)) received.push_back(std::move(marker));
        return !received.empty();
      },
      10s))
      << "the late-joining reader got no model in 10 s";
  std::this_thread::sleep_for(200ms);  // anything more the writer's history held would arrive by now
  for (PeerMarker& marker : cyclone.take_markers(reader)) received.push_back(std::move(marker));
  ASSERT_EQ(received.size(), 1u) << "depth 1: only the last model is kept for late joiners";
  const PeerMarker& marker = received.front();
  const Marker sent = model_marker(ros_time(20.0), last);
  EXPECT_EQ(marker.sec, 20);
  EXPECT_EQ(marker.frame_id, "map");
  EXPECT_EQ(marker.ns, kModelMarkerNamespace);
  EXPECT_EQ(marker.id, kModelMarkerId);
  EXPECT_EQ(marker.type, 11);  // TRIANGLE_LIST
  EXPECT_EQ(marker.action, 0);  // ADD
  EXPECT_EQ(marker.scale, (std::array<double, 3>{1, 1, 1}));
  EXPECT_EQ(marker.position, (std::array<double, 3>{0, 0, 0}));
  EXPECT_EQ(marker.orientation, (std::array<double, 4>{0, 0, 0, 1}));
  EXPECT_EQ(marker.color, (std::array<float, 4>{1, 1, 1, 1}));
  EXPECT_TRUE(marker.unused_empty) << "a texture, mesh file, text or lifetime was sent";
  ASSERT_EQ(marker.points.size(), sent.points().size());
  ASSERT_EQ(marker.colors.size(), sent.colors().size());
  for (std::size_t k = 0; k < sent.points().size(); ++k) {
    const auto& point = sent.points()[k];
    const auto& colour = sent.colors()[k];
    EXPECT_EQ(marker.points[k], (std::array<double, 3>{point.x(), point.y(), point.z()})) << "point " << k;
    EXPECT_EQ(marker.colors[k], (std::array<float, 4>{colour.r(), colour.g(), colour.b(), colour.a()}))
        << "colour " << k;
  }
}

// An OccupancyGrid: nested structs of every width (int32, uint32, float, double) and an int8
// sequence of odd length, as Fast DDS and as Cyclone DDS serialize it.
TEST(Ros2Interop, FastDdsAndCycloneSerializeAnOccupancyGridToTheSameBytes) {
  OccupancyGrid message = importance_message(ros_time(12.5), handed_importance(2.0f), 0.4, 2.0f);
  nav_msgs::msg::dds_::OccupancyGrid_PubSubType fast_type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(fast_type.getSerializedSizeProvider(&message)());
  ASSERT_TRUE(fast_type.serialize(&message, &payload));
  const std::vector<unsigned char> fast_bytes(payload.data, payload.data + payload.length);

  CyclonePeer cyclone(test_domain());
  ASSERT_TRUE(cyclone.ok());
  const std::vector<unsigned char> cyclone_bytes = cyclone.serialized(peer_grid(message));
  ASSERT_FALSE(cyclone_bytes.empty()) << "Cyclone did not serialize the grid";
  ASSERT_GE(fast_bytes.size(), 4u);
  EXPECT_EQ(fast_bytes[0], 0x00);  // plain CDR (XCDR1), little endian
  EXPECT_EQ(fast_bytes[1], 0x01);
  // The body (after the 4-byte encapsulation header) is the same. Cyclone pads the payload to a
  // multiple of 4 bytes and says how many bytes it padded in the header's options (their two
  // lowest bits, as DDS-XTypes 7.6.3.1.2 lets a writer); Fast DDS sends the 139 bytes unpadded
  // with options 0. Readers ignore both (each implementation reads the other's grids:
  // CycloneReceivesTheImportanceGridAsHanded).
  const std::size_t padding = cyclone_bytes[3] & 0x3u;
  EXPECT_EQ(fast_bytes[2], 0x00);
  EXPECT_EQ(fast_bytes[3], 0x00);
  EXPECT_EQ(cyclone_bytes[2], 0x00);
  ASSERT_EQ(cyclone_bytes.size(), fast_bytes.size() + padding);
  EXPECT_EQ(cyclone_bytes.size() % 4, 0u);
  EXPECT_EQ(std::vector<unsigned char>(cyclone_bytes.begin() + 4, cyclone_bytes.end() - padding),
            std::vector<unsigned char>(fast_bytes.begin() + 4, fast_bytes.end()));
  for (std::size_t k = fast_bytes.size(); k < cyclone_bytes.size(); ++k) EXPECT_EQ(cyclone_bytes[k], 0) << k;
}

// The real program: `stealthcov run --ros2` hands every step to the bridge (a batch run outpaces
// DDS, so latest wins skips many); each average pose and /tf the peer receives is that step's row
// of timeseries.csv, the last step's arrives, and /clock is the steps' mission time.
TEST(Ros2Interop, CycloneSeesTheAveragePoseAndTfOfEachStepOfARun) {
  const int domain = test_domain();
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int tf_reader = cyclone.tf_reader("rt/tf");
  const int clock_reader = cyclone.clock_reader("rt/clock", true);
  const int grid_reader = cyclone.grid_reader("rt/stealthcov/importance");
  ASSERT_GT(reader, 0);
  ASSERT_GT(tf_reader, 0);
  ASSERT_GT(clock_reader, 0);
  ASSERT_GT(grid_reader, 0);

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
  std::map<long long, PeerTf> received_tf;
  std::vector<long long> received_clock;
  std::vector<PeerGrid> received_grids;
  ASSERT_TRUE(wait_until(
      [&] {
        keep_by_stamp(received, cyclone.take(reader));
        keep_by_stamp(received_tf, cyclone.take_tf(tf_reader));
        for (long long clock : cyclone.take_clock_ns(clock_reader)) received_clock.push_back(clock);
        for (PeerGrid& grid : cyclone.take_grids(grid_reader)) received_grids.push_back(std::move(grid));
        return !received.empty() && !received_tf.empty() && !received_clock.empty() && !received_grids.empty();
      },
      10s))
      << "no average pose, /tf, /clock or /stealthcov/importance arrived (" << received.size() << ", "
      << received_tf.size() << ", " << received_clock.size() << ", " << received_grids.size() << ")";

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

  // /tf: each drone's body at its position and yaw, its camera at its pitch, then average and virtual.
  RecordProperty("tf_received", static_cast<int>(received_tf.size()));
  EXPECT_TRUE(received_tf.contains(row_at.rbegin()->first)) << "the last step's /tf did not arrive";
  Index drones = 0;
  while (rows.front().contains("d" + std::to_string(drones) + "_x")) ++drones;
  ASSERT_GT(drones, 0);
  for (const auto& [stamp, tf] : received_tf) {
    ASSERT_TRUE(row_at.contains(stamp)) << "a /tf at " << stamp << " ns, a time no step of the run had";
    const auto& row = *row_at.at(stamp);
    const std::string what = "/tf at t = " + row.at("t");
    ASSERT_EQ(static_cast<Index>(tf.size()), 2 * drones + 2) << what;
    for (Index i = 0; i < drones; ++i) {
      const auto column = [&](const char* field) { return std::stod(row.at("d" + std::to_string(i) + "_" + field)); };
      const PeerTransform& body = tf[static_cast<std::size_t>(2 * i)];
      const PeerTransform& camera = tf[static_cast<std::size_t>(2 * i + 1)];
      EXPECT_EQ(body.frame_id, "map") << what;
      EXPECT_EQ(body.child_frame_id, drone_frame(i)) << what;
      EXPECT_EQ(body.translation, (std::array<double, 3>{column("x"), column("y"), column("z")})) << what;
      const auto rotation = [](const PeerTransform& transform) {
        const auto& [x, y, z, w] = transform.rotation;
        return Eigen::Quaterniond(w, x, y, z);
      };
      EXPECT_NEAR(rotation(body).angularDistance(drone_orientation(column("yaw"))), 0.0, 1e-12) << what;
      EXPECT_EQ(camera.frame_id, drone_frame(i)) << what;
      EXPECT_EQ(camera.child_frame_id, camera_optical_frame(i)) << what;
      EXPECT_NEAR(rotation(camera).angularDistance(camera_optical_orientation(column("pitch"))), 0.0, 1e-12) << what;
    }
    EXPECT_EQ(tf[static_cast<std::size_t>(2 * drones)].child_frame_id, "average") << what;
    EXPECT_EQ(tf.back().child_frame_id, "virtual") << what;
    EXPECT_EQ(tf.back().translation, (std::array<double, 3>{std::stod(row.at("pv_x")), std::stod(row.at("pv_y")),
                                                            std::stod(row.at("pv_z"))}))
        << what;
  }
  for (long long clock : received_clock) EXPECT_TRUE(row_at.contains(clock)) << "a /clock of " << clock << " ns";

  // φ on x–y once a second of mission time (the recording's /importance: at 1 s, 2 s, …), not
  // every step, stamped with the time φ has after the step.
  RecordProperty("grids_received", static_cast<int>(received_grids.size()));
  for (const PeerGrid& grid : received_grids) {
    const std::string what = "/stealthcov/importance at " + std::to_string(grid.stamp_ns()) + " ns";
    EXPECT_EQ(grid.stamp_ns() % 1'000'000'000LL, 0) << what;
    EXPECT_GT(grid.stamp_ns(), 0) << what;
    EXPECT_LE(grid.stamp_ns(), 600'000'000'000LL) << what << ": after the run's end";
    EXPECT_EQ(grid.frame_id, "map") << what;
    EXPECT_EQ(grid.data.size(), std::size_t{grid.width} * grid.height) << what;
    EXPECT_GT(grid.width, 0u) << what;
    EXPECT_TRUE(std::ranges::all_of(grid.data, [](std::int8_t value) { return value >= 0 && value <= 100; })) << what;
  }
  std::filesystem::remove_all(out_dir);
}

// `stealthcov run --ros2` with the reconstruction: each capture's views reach the camera topics
// (camera info from the configured camera, stamped at the capture's mission time) and the models
// reach /stealthcov/model; what the queue dropped is in summary.json.
TEST(Ros2Interop, ARunWithReconstructionPublishesTheCamerasAndTheModel) {
  const int domain = test_domain();
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  constexpr int kDrones = 3;  // live_small.yaml's
  std::vector<int> info_readers;
  for (int i = 0; i < kDrones; ++i) {
    info_readers.push_back(cyclone.camera_info_reader("rt/drone" + std::to_string(i) + "/camera/camera_info"));
    ASSERT_GT(info_readers.back(), 0);
  }
  const int image_reader = cyclone.image_reader("rt/drone1/camera/image_raw");
  const int model_reader = cyclone.marker_reader("rt/stealthcov/model", true);
  ASSERT_GT(image_reader, 0);
  ASSERT_GT(model_reader, 0);

  const std::filesystem::path out_dir =
      std::filesystem::temp_directory_path() / ("stealthcov_ros2_recon_" + std::to_string(getpid()));
  std::filesystem::remove_all(out_dir);
  ASSERT_EQ(setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1), 0);
  // The camera topics are volatile: only captures after discovery matched arrive. 60 captures keep
  // the run publishing for several wall seconds, past a discovery retry on a loaded machine (with
  // 20, a run beside two experiment processes once ended before any camera topic matched).
  const std::string arguments = std::string(STEALTHCOV_SOURCE_DIR) + "/configs/live_small.yaml --ros2 --out " +
                                out_dir.string() +
                                " --set scenario.duration=60 --set operator.input.type=circle"
                                " --set operator.input.omega=0.2 --set output.plots=false --set recording.mcap=false";
  std::string output;
  ASSERT_EQ(test_support::run_program("run " + arguments, output), 0) << output;

  std::vector<std::vector<PeerCameraInfo>> infos(kDrones);
  std::vector<PeerImage> images;
  std::vector<PeerMarker> models;
  ASSERT_TRUE(wait_until(
      [&] {
        bool every_drone = true;
        for (int i = 0; i < kDrones; ++i) {
          for (PeerCameraInfo& info : cyclone.take_camera_infos(info_readers[i])) infos[i].push_back(std::move(info));
          every_drone = every_drone && !infos[i].empty();
        }
        for (PeerImage& image : cyclone.take_images(image_reader)) images.push_back(std::move(image));
        for (PeerMarker& model : cyclone.take_markers(model_reader)) models.push_back(std::move(model));
        return every_drone && !images.empty() && !models.empty();
      },
      10s))
      << "not every camera topic and the model arrived (" << infos[0].size() << ", " << infos[1].size() << ", "
      << infos[2].size() << " camera infos, " << images.size() << " images, " << models.size() << " models)";

  const recon::CameraIntrinsics camera = recon::CameraIntrinsics::from_horizontal_fov(160, 120, 87.0 * std::numbers::pi / 180.0);
  for (int i = 0; i < kDrones; ++i) {
    for (const PeerCameraInfo& info : infos[i]) {
      const std::string what = "drone " + std::to_string(i) + "'s camera info at " + std::to_string(info.stamp_ns()) + " ns";
      EXPECT_EQ(info.frame_id, camera_optical_frame(i)) << what;
      EXPECT_EQ(info.stamp_ns() % 1'000'000'000LL, 0) << what << ": not a capture's time (every 1 s)";
      EXPECT_EQ(info.k, camera_info_message(ros_time(0.0), i, camera).k()) << what;
    }
  }
  for (const PeerImage& image : images) {
    EXPECT_EQ(image.frame_id, "drone1/camera_optical");
    EXPECT_EQ(image.width, 160u);
    EXPECT_EQ(image.height, 120u);
    EXPECT_EQ(image.data.size(), 3u * 160 * 120);
    EXPECT_EQ(image.stamp_ns() % 1'000'000'000LL, 0) << "an image at " << image.stamp_ns() << " ns";
  }
  const PeerMarker& model = models.back();
  EXPECT_EQ(model.frame_id, "map");
  EXPECT_EQ(model.type, 11);
  EXPECT_GT(model.points.size(), 0u);
  EXPECT_EQ(model.points.size() % 3, 0u);
  EXPECT_EQ(model.colors.size(), model.points.size());

  const nlohmann::json summary = nlohmann::json::parse(std::ifstream(out_dir / "summary.json"));
  ASSERT_TRUE(summary.contains("ros2_images_dropped")) << summary.dump();
  EXPECT_GE(summary.at("ros2_images_dropped").get<long>(), 0);
  std::filesystem::remove_all(out_dir);
}

}  // namespace
}  // namespace stealthcov::ros2
