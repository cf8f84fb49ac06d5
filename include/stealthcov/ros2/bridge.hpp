#pragma once
// The ROS 2 bridge: a Fast DDS participant that follows ROS 2's conventions (topic `/a/b` is DDS
// topic `rt/a/b`, XCDR1, ROS 2's default QoS), so that `ros2 topic echo`, RViz2 and any ROS 2 node
// in the same domain see the swarm. It publishes `/stealthcov/average_pose` and
// `/stealthcov/virtual_pose` (geometry_msgs/PoseStamped, frame `map`; reliable, volatile, keep
// last 10). The caller hands poses over through a latest-wins slot that a thread of the bridge's
// own writes out, so a slow or stalled peer never holds up the mission. Where asked, it subscribes
// `/cmd_vel` (geometry_msgs/Twist, the same QoS) and hands each command on.
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "stealthcov/ros2/messages.hpp"

namespace stealthcov::ros2 {

struct BridgeOptions {
  int domain_id = 0;  // the DDS domain, ROS_DOMAIN_ID
  // Discovery on this machine only (UDPv4 on 127.0.0.1, no multicast, the initial peers on
  // loopback), as ROS 2 Jazzy's ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST or Humble's
  // ROS_LOCALHOST_ONLY=1 does.
  // Where set, `/cmd_vel` is subscribed and each message's operator_command handed to this, on a
  // thread of Fast DDS's.
  std::function<void(const Vector5& command)> on_cmd_vel;
};

// ROS_DOMAIN_ID from the environment (0 where unset); throws std::runtime_error naming the
// variable and its value where it is not an integer in [0, 232].
int domain_id_from_environment();

// Counts of the hand-off, for the run's summary and for tests.
struct BridgeCounts {
  long handed = 0;      // steps handed over
  long published = 0;   // steps written to DDS
  long superseded = 0;  // steps replaced by a newer one before the bridge's thread took them
  long no_average = 0;  // steps whose average had no axis (average pose not published)
};

class Bridge {
 public:
  explicit Bridge(const BridgeOptions& options);
  ~Bridge();  // writes what was handed over last, then leaves the domain
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  // The poses at mission time `time`, to publish; never blocks on DDS.
  void publish(double time, const core::AveragePose& average, const core::VirtualDrone& virtual_drone);

  // Waits up to `timeout` until each pose topic has at least `subscribers` matched readers.
  bool wait_for_subscribers(int subscribers, std::chrono::milliseconds timeout) const;
  // Waits up to `timeout` until `/cmd_vel` has at least `publishers` matched writers (false
  // without the subscription).
  bool wait_for_cmd_vel_publishers(int publishers, std::chrono::milliseconds timeout) const;

  BridgeCounts counts() const;

 private:
  struct Participant;  // the Fast DDS entities
  struct Poses {
    std::optional<PoseStamped> average;
    PoseStamped virtual_drone;
  };

  void write_loop();

  std::unique_ptr<Participant> participant_;
  mutable std::mutex mutex_;
  std::condition_variable handed_over_;
  std::optional<Poses> pending_;  // latest wins
  bool stopping_ = false;
  BridgeCounts counts_;
  std::thread writer_;
};

}  // namespace stealthcov::ros2
