// /cmd_vel as a control source: the lease it shares with the page, without DDS (explicit times).
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "stealthcov/serve/ros2_control.hpp"

namespace stealthcov::serve {
namespace {

using namespace std::chrono_literals;

const sim::CommandLimits kLimits{.linear = 0.5, .angular = 0.15, .deadman_timeout = 0.3};

TEST(Ros2Control, TakesAFreeLeaseAndItsCommandsReachTheSimulation) {
  OperatorLink link(kLimits);
  Ros2ControlSource source(link);
  const WallClock::time_point t0 = WallClock::now();
  source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.05), t0);
  EXPECT_EQ(link.lease().holder, Ros2ControlSource::kClient);
  const auto fresh = link.fresh_command(t0 + 100ms);
  ASSERT_TRUE(fresh);
  EXPECT_EQ(fresh->value, Vector5(0.1, 0.0, 0.0, 0.0, 0.05));
  source.command(Vector5(0.2, 0.0, 0.0, 0.0, 0.0), t0 + 50ms);
  EXPECT_EQ(link.fresh_command(t0 + 100ms)->value[0], 0.2) << "the newer command replaces the older";
  EXPECT_EQ(source.refused(), 0);
  // The deadman: 0.3 s without a message and the simulation gets nothing.
  EXPECT_FALSE(link.fresh_command(t0 + 50ms + 301ms));
}

TEST(Ros2Control, IsRefusedAndCountedWhileAPageHoldsTheLease) {
  OperatorLink link(kLimits);
  Ros2ControlSource source(link);
  ASSERT_TRUE(link.take(1, "page").accepted);
  const WallClock::time_point t0 = WallClock::now();
  source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.0), t0);
  source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.0), t0 + 10ms);
  EXPECT_EQ(source.refused(), 2);
  EXPECT_EQ(link.lease().holder, "page");
  EXPECT_FALSE(link.fresh_command(t0 + 20ms));
  // Once the page lets go, /cmd_vel takes over.
  ASSERT_TRUE(link.release(1, "page").accepted);
  source.command(Vector5(0.3, 0.0, 0.0, 0.0, 0.0), t0 + 30ms);
  EXPECT_EQ(link.lease().holder, Ros2ControlSource::kClient);
  EXPECT_EQ(source.refused(), 2);
}

// The count reaches summary.json through the live operator's records (a run's counts).
TEST(Ros2Control, TheLiveOperatorReportsTheRefusedCount) {
  OperatorLink link(kLimits);
  Ros2ControlSource source(link);
  const LiveInput with_cmd_vel(link, 1.0, &source);
  const LiveInput page_only(link, 1.0);
  EXPECT_EQ(with_cmd_vel.records().counts, (std::map<std::string, long>{{"cmd_vel_refused", 0}}));
  ASSERT_TRUE(link.take(1, "page").accepted);
  const WallClock::time_point t0 = WallClock::now();
  for (int k = 0; k < 3; ++k) source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.0), t0 + k * 10ms);
  EXPECT_EQ(with_cmd_vel.records().count("cmd_vel_refused"), 3);
  // Accepted commands are not counted.
  ASSERT_TRUE(link.release(1, "page").accepted);
  source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.0), t0 + 50ms);
  EXPECT_EQ(with_cmd_vel.records().count("cmd_vel_refused"), 3);
  EXPECT_TRUE(page_only.records().counts.empty()) << "a mission without ROS 2 reports no /cmd_vel count";
}

TEST(Ros2Control, LetsTheLeaseGoAfterTheDeadmanSoAPageCanTakeIt) {
  OperatorLink link(kLimits);
  Ros2ControlSource source(link);
  const WallClock::time_point t0 = WallClock::now();
  source.command(Vector5(0.1, 0.0, 0.0, 0.0, 0.0), t0);
  EXPECT_FALSE(link.take(1, "page").accepted) << "a page took the lease /cmd_vel holds";
  source.release_if_silent(t0 + 200ms);
  EXPECT_EQ(link.lease().holder, Ros2ControlSource::kClient) << "released while still sending";
  source.release_if_silent(t0 + 301ms);
  EXPECT_FALSE(link.lease().holder);
  EXPECT_TRUE(link.take(1, "page").accepted);
  // Releasing never takes a page's lease away.
  source.release_if_silent(t0 + 10s);
  EXPECT_EQ(link.lease().holder, "page");
}

TEST(Ros2Control, ANonFiniteCommandIsRefused) {
  OperatorLink link(kLimits);
  Ros2ControlSource source(link);
  const WallClock::time_point t0 = WallClock::now();
  source.command(Vector5(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 0.0, 0.0), t0);
  EXPECT_EQ(source.refused(), 1);
  EXPECT_FALSE(link.fresh_command(t0));
}

}  // namespace
}  // namespace stealthcov::serve
