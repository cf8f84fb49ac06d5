#pragma once
// ROS 2's /cmd_vel as one more control source of the live mission, under the page's rules
// (operator_link.hpp): it takes the control lease when nobody holds it and keeps it while it sends;
// while a page holds the lease its commands are refused and counted; its commands go through the
// same link, so the same saturation, deadman and commands.csv apply. Once it has sent nothing for
// the deadman timeout it lets the lease go, so that a page can take it.
#include <limits>
#include <mutex>

#include "stealthcov/serve/operator_link.hpp"

namespace stealthcov::serve {

class Ros2ControlSource {
 public:
  // The lease's connection and client id: no page's connection has this id (the server counts
  // them from 1).
  static constexpr ConnectionId kConnection = std::numeric_limits<ConnectionId>::max();
  static constexpr const char* kClient = "ros2:/cmd_vel";

  explicit Ros2ControlSource(OperatorLink& link) : link_(link) {}

  // A /cmd_vel command received at `received` (on the bridge's thread).
  void command(const Vector5& value, WallClock::time_point received);
  // Lets the lease go where this source holds it and has been silent for the deadman timeout at
  // `now` (called by the mission after each step).
  void release_if_silent(WallClock::time_point now);
  // Commands refused: a page held the lease, or a value was not finite.
  long refused() const;

 private:
  OperatorLink& link_;
  mutable std::mutex mutex_;
  long long seq_ = 0;
  long refused_ = 0;
  WallClock::time_point last_received_;
};

}  // namespace stealthcov::serve
