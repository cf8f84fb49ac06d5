// `serve --ros2` against Cyclone DDS end to end: a Cyclone node publishes /cmd_vel to the live
// mission and watches /stealthcov/average_pose move as commanded and stop after the deadman.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "../support/csv_rows.hpp"
#include "cyclone_peer.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/serve/server.hpp"

namespace stealthcov::serve {
namespace {

using namespace std::chrono_literals;
using ros2::test::CyclonePeer;
using ros2::test::PeerPose;
using ros2::test::test_domain;
using ros2::test::wait_until;

long long system_ns() {
  const auto since_epoch = std::chrono::system_clock::now().time_since_epoch();
  return std::chrono::duration_cast<std::chrono::nanoseconds>(since_epoch).count();
}

TEST(Ros2Serve, CmdVelMovesTheAverageAndTheDeadmanStopsIt) {
  const int domain = test_domain();
  ASSERT_EQ(setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1), 0);
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int writer = cyclone.twist_writer("rt/cmd_vel");
  const int clock_reader = cyclone.clock_reader("rt/clock", true);  // would match any /clock writer
  ASSERT_GT(reader, 0);
  ASSERT_GT(writer, 0);
  ASSERT_GT(clock_reader, 0);

  // 8 s of mission at the wall clock's pace; /cmd_vel drives it during the first seconds only.
  constexpr double kDuration = 8.0, kSpeed = 0.2;
  const std::filesystem::path out_dir =
      std::filesystem::temp_directory_path() / ("stealthcov_ros2_serve_" + std::to_string(getpid()));
  std::filesystem::remove_all(out_dir);
  const io::ScenarioConfig config = io::load_scenario(
      std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml",
      {{"reconstruction.enabled", "false"}, {"scenario.duration", std::to_string(kDuration)}, {"ros2.enabled", "true"}});
  LiveServer server(config, ServeOptions{.listen = "127.0.0.1:0", .out_dir = out_dir, .web_root = default_web_root()});
  const long long started_ns = system_ns();
  server.start();
  ASSERT_TRUE(wait_until([&] { return cyclone.matched_writers(reader) >= 1 && cyclone.matched_readers(writer) >= 1; }, 10s))
      << "discovery did not match the mission's bridge in 10 s";
  // At speed 1 time is real: no /clock (its writer would have been announced before the poses').
  EXPECT_EQ(cyclone.matched_writers(clock_reader), 0) << "serve --speed 1 publishes /clock";
  std::map<long long, PeerPose> received;
  const auto take_poses = [&] {
    for (PeerPose& pose : cyclone.take(reader)) received[pose.stamp_ns()] = pose;
  };
  ASSERT_TRUE(wait_until([&] { take_poses(); return !received.empty(); }, 10s)) << "no average pose in 10 s";
  const double standing_x = received.rbegin()->second.position[0];
  // 1.5 s of 20 Hz forward commands, then silence; meanwhile the wall time from the first
  // command to the first pose that moved.
  const auto sending_from = std::chrono::steady_clock::now();
  std::optional<double> response_ms;
  for (int k = 0; k < 30; ++k) {
    ASSERT_TRUE(cyclone.write_twist(writer, {kSpeed, 0.0, 0.0}, {0.0, 0.0, 0.0}));
    const auto next = sending_from + (k + 1) * 50ms;
    while (std::chrono::steady_clock::now() < next) {
      take_poses();
      if (!response_ms && received.rbegin()->second.position[0] > standing_x + 1e-9) {
        response_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - sending_from).count();
      }
      std::this_thread::sleep_for(2ms);
    }
  }
  const double sending_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - sending_from).count() - 0.05;
  const long long last_sent_ns = system_ns() - 50'000'000;
  ASSERT_TRUE(response_ms) << "no pose moved while /cmd_vel was sent";
  RecordProperty("cmd_vel_to_moved_pose_ms", std::to_string(*response_ms));
  ASSERT_TRUE(wait_until([&] { return server.mission_finished() || server.mission_failed(); }, 20s))
      << "the mission did not end in 20 s";
  server.stop();
  take_poses();
  const long long stopped_ns = system_ns();

  ASSERT_GE(received.size(), 2u);
  const double first_x = received.begin()->second.position[0];
  const double last_x = received.rbegin()->second.position[0];
  RecordProperty("moved_m", std::to_string(last_x - first_x));
  RecordProperty("sending_s", std::to_string(sending_s));
  // The average moves at 0.2 m/s while the commands come and for at most the deadman timeout
  // (0.3 s) after the last; nothing else moves it (margins for the steps' 0.05 s grid).
  EXPECT_GT(last_x - first_x, kSpeed * (sending_s - 0.1)) << "the average did not move as /cmd_vel commanded";
  EXPECT_LT(last_x - first_x, kSpeed * (sending_s + 0.3 + 0.1)) << "the deadman did not stop the average";
  // At speed 1 the stamps are the system clock's (ROS 2's own time), taken while the mission ran.
  EXPECT_GE(received.begin()->first, started_ns);
  EXPECT_LE(received.rbegin()->first, stopped_ns);
  // From the deadman on (0.3 s after the last command, a step's margin) the average stands still.
  const PeerPose& last = received.rbegin()->second;
  int still_poses = 0;
  for (const auto& [stamp, pose] : received) {
    if (stamp < last_sent_ns + 400'000'000) continue;
    ++still_poses;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(pose.position[k], last.position[k], 1e-9) << "the average moved at " << stamp << " ns, after the deadman";
    }
  }
  EXPECT_GT(still_poses, 10) << "hardly a pose arrived after the deadman";
  // The commands went through the page's path: commands.csv holds them and the zero that ended them.
  const auto rows = test_support::csv_rows(out_dir / "commands.csv");
  ASSERT_GE(rows.size(), 2u);
  EXPECT_EQ(std::stod(rows.front().at("vx")), kSpeed);
  EXPECT_EQ(std::stod(rows.back().at("vx")), 0.0);
  // No page held the lease: no /cmd_vel was refused, and summary.json says so.
  std::ifstream summary_file(out_dir / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(summary_file);
  EXPECT_EQ(summary.at("cmd_vel_refused"), 0) << summary.dump();
  std::filesystem::remove_all(out_dir);
}

// At any other speed time is simulated: /clock carries mission time, and so do the stamps.
TEST(Ros2Serve, AtAnotherSpeedStampsAreMissionTimeOnClock) {
  const int domain = test_domain();
  ASSERT_EQ(setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1), 0);
  CyclonePeer cyclone(domain);
  ASSERT_TRUE(cyclone.ok()) << "Cyclone DDS could not join domain " << domain;
  const int reader = cyclone.pose_reader("rt/stealthcov/average_pose");
  const int clock_reader = cyclone.clock_reader("rt/clock", true);
  ASSERT_GT(reader, 0);
  ASSERT_GT(clock_reader, 0);

  // 12 s of mission at 4 times the wall clock's pace.
  constexpr double kDuration = 12.0;
  const std::filesystem::path out_dir =
      std::filesystem::temp_directory_path() / ("stealthcov_ros2_serve_fast_" + std::to_string(getpid()));
  std::filesystem::remove_all(out_dir);
  const io::ScenarioConfig config = io::load_scenario(
      std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml",
      {{"reconstruction.enabled", "false"}, {"scenario.duration", std::to_string(kDuration)}, {"ros2.enabled", "true"}});
  LiveServer server(config, ServeOptions{.listen = "127.0.0.1:0", .speed = 4.0, .out_dir = out_dir,
                                         .web_root = default_web_root()});
  server.start();
  ASSERT_TRUE(wait_until(
      [&] { return cyclone.matched_writers(reader) >= 1 && cyclone.matched_writers(clock_reader) >= 1; }, 10s))
      << "discovery did not match the mission's /stealthcov/average_pose and /clock in 10 s";
  std::vector<long long> pose_stamps, clocks;
  const auto take = [&] {
    for (const PeerPose& pose : cyclone.take(reader)) pose_stamps.push_back(pose.stamp_ns());
    for (long long clock : cyclone.take_clock_ns(clock_reader)) clocks.push_back(clock);
  };
  ASSERT_TRUE(wait_until([&] { take(); return server.mission_finished() || server.mission_failed(); }, 20s))
      << "the mission did not end in 20 s";
  server.stop();
  take();
  ASSERT_FALSE(pose_stamps.empty());
  ASSERT_FALSE(clocks.empty());
  // Mission time: a step's time k·dt within the mission, not the system clock.
  const auto step_ns = std::llround(config.simulation.dt * 1e9);
  for (const std::vector<long long>* stamps : {&pose_stamps, &clocks}) {
    for (long long stamp : *stamps) {
      EXPECT_GE(stamp, 0);
      EXPECT_LE(stamp, std::llround(kDuration * 1e9));
      EXPECT_EQ(stamp % step_ns, 0) << stamp << " ns is no step's time";
    }
  }
  std::filesystem::remove_all(out_dir);
}

}  // namespace
}  // namespace stealthcov::serve
