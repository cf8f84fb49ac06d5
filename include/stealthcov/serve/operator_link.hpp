#pragma once
// The live operator: who holds control (one connection at a time), the holder's latest command,
// and the operator input the simulation reads it through. The network thread writes, the mission
// thread reads; every member is behind one mutex.
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include "stealthcov/sim/operator_input.hpp"

namespace stealthcov::serve {

using WallClock = std::chrono::steady_clock;
using ConnectionId = std::uint64_t;

// The answer to a control request or a command: accepted, or refused with the reason.
struct Verdict {
  bool accepted = false;
  std::string reason;  // the refusal, or what happened when accepted
};

struct LeaseState {
  std::optional<std::string> holder;  // the client id the holder chose
  long long last_seq = 0;             // of the current lease; 0 before its first command
};

class OperatorLink {
 public:
  explicit OperatorLink(const sim::CommandLimits& limits) : limits_(limits) {}

  // Control is taken by a connection under the client id it chose, and released only by that
  // connection with that id.
  Verdict take(ConnectionId connection, const std::string& client);
  Verdict release(ConnectionId connection, const std::string& client);
  void disconnect(ConnectionId connection);  // frees control if this connection holds it
  // A command (v, w) with sequence number seq, received at `received`. Accepted only from the
  // holder, with seq above the lease's last and finite values; stored as received (the
  // simulation's gate saturates it).
  Verdict command(ConnectionId connection, const std::string& client, long long seq,
                  const Vector5& value, WallClock::time_point received);
  // After the mission's end no command is accepted any more.
  void close();

  LeaseState lease() const;

  // The holder's latest command while it is fresh at `now` (younger than the deadman timeout).
  struct FreshCommand {
    Vector5 value;      // as received: the simulation's gate saturates and flags it
    long generation;    // counts accepted commands
    long long seq;      // as sent
  };
  std::optional<FreshCommand> fresh_command(WallClock::time_point now) const;

  const sim::CommandLimits& limits() const { return limits_; }

 private:
  const sim::CommandLimits limits_;
  mutable std::mutex mutex_;
  std::optional<ConnectionId> holder_connection_;
  std::string holder_client_;
  long long last_seq_ = 0;
  bool has_command_ = false;  // of the current lease
  Vector5 latest_ = Vector5::Zero();
  WallClock::time_point received_;
  long generation_ = 0;
  bool closed_ = false;
};

// What the simulation sees of the live operator: the holder's command, stamped with the current
// simulation time while it is fresh, and nothing otherwise, so that the simulation's own gate
// applies it or flags the deadman. Fresh means younger than the deadman timeout in wall time and,
// from the step that first applied it, in mission time at the requested speed: a mission that
// catches up after a stall does not carry a command further than the operator's pace would.
class Ros2ControlSource;

class LiveInput final : public sim::OperatorInput {
 public:
  // speed: mission seconds per wall second; cmd_vel: ROS 2's /cmd_vel where it is a source too.
  LiveInput(const OperatorLink& link, double speed, const Ros2ControlSource* cmd_vel = nullptr);

  std::optional<sim::HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) override;
  // With /cmd_vel: `cmd_vel_refused`, its commands refused (a page held the lease, or a value was
  // not finite).
  sim::OperatorRecords records() const override;

  // The command the last call of latest() handed to the simulation; null when it handed none.
  const std::optional<OperatorLink::FreshCommand>& applied() const { return applied_; }

 private:
  const OperatorLink& link_;
  const Ros2ControlSource* cmd_vel_;
  double mission_deadman_;             // s of mission time
  long first_applied_generation_ = 0;  // of the command whose first step is below
  double first_applied_time_ = 0.0;
  std::optional<OperatorLink::FreshCommand> applied_;
};

}  // namespace stealthcov::serve
