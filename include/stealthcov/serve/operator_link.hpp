#pragma once
// The live operator: who holds control (one connection at a time), the holder's latest command,
// and the operator input the simulation reads it through. The network thread writes, the mission
// thread reads; every member is behind one mutex.
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <ostream>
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
  // holder, with seq above the lease's last and finite values; stored saturated and raw.
  Verdict command(ConnectionId connection, const std::string& client, long long seq,
                  const Vector5& value, WallClock::time_point received);
  // After the mission's end no command is accepted any more.
  void close();

  LeaseState lease() const;

  // The holder's latest command while it is fresh at `now` (younger than the deadman timeout).
  struct FreshCommand {
    Vector5 raw;        // as received: the simulation's gate saturates and flags it
    Vector5 saturated;  // as applied
    long generation;    // counts accepted commands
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
  Vector5 raw_ = Vector5::Zero(), saturated_ = Vector5::Zero();
  WallClock::time_point received_;
  long generation_ = 0;
  bool closed_ = false;
};

// What the simulation sees of the live operator: the holder's command, stamped with the current
// simulation time while it is fresh in wall time, and nothing otherwise, so that the simulation's
// own gate applies it or flags the deadman. Writes commands.csv as it goes.
class LiveInput final : public sim::OperatorInput {
 public:
  // commands: the stream of commands.csv (header written here), replayable by ReplayInput.
  LiveInput(const OperatorLink& link, std::ostream& commands);

  std::optional<sim::HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) override;

  // OperatorLink::FreshCommand::generation of the last command handed to the simulation.
  long applied_generation() const { return applied_generation_; }

 private:
  void write_row(double t, const Vector5& value);

  const OperatorLink& link_;
  std::ostream& commands_;
  long applied_generation_ = 0;
  double logged_time_ = 0.0;
  bool live_row_ = false;  // the last row is a live command (not the zero that ended one)
};

}  // namespace stealthcov::serve
