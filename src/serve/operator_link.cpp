#include "stealthcov/serve/operator_link.hpp"

#include "stealthcov/serve/ros2_control.hpp"

namespace stealthcov::serve {

Verdict OperatorLink::take(ConnectionId connection, const std::string& client) {
  std::lock_guard lock(mutex_);
  if (closed_) return {false, "the mission has finished"};
  if (client.empty()) return {false, "a control request needs a non-empty \"client\""};
  if (holder_connection_ == connection) {
    if (client != holder_client_) return {false, "you already hold control as " + holder_client_};
    return {true, "you already hold control"};
  }
  if (holder_connection_) return {false, "control is held by " + holder_client_};
  holder_connection_ = connection;
  holder_client_ = client;
  last_seq_ = 0;
  has_command_ = false;
  return {true, "control taken by " + client};
}

Verdict OperatorLink::release(ConnectionId connection, const std::string& client) {
  std::lock_guard lock(mutex_);
  if (holder_connection_ != connection) return {false, "you do not hold control"};
  if (client != holder_client_) {
    return {false, "release refused: \"client\" is '" + client + "', the lease is '" + holder_client_ + "'"};
  }
  holder_connection_.reset();
  has_command_ = false;
  return {true, "control released by " + holder_client_};
}

void OperatorLink::disconnect(ConnectionId connection) {
  std::lock_guard lock(mutex_);
  if (holder_connection_ != connection) return;
  holder_connection_.reset();
  has_command_ = false;
}

Verdict OperatorLink::command(ConnectionId connection, const std::string& client, long long seq,
                              const Vector5& value, WallClock::time_point received) {
  std::lock_guard lock(mutex_);
  if (closed_) return {false, "the mission has finished"};
  if (!holder_connection_) return {false, "command refused: nobody holds control (take it first)"};
  if (holder_connection_ != connection) return {false, "command refused: control is held by " + holder_client_};
  if (client != holder_client_) {
    return {false, "command refused: \"client\" is '" + client + "', the lease is '" + holder_client_ + "'"};
  }
  if (seq <= last_seq_) {
    return {false, "command refused: seq " + std::to_string(seq) + " is not above the last accepted " +
                       std::to_string(last_seq_)};
  }
  if (!value.allFinite()) return {false, "command refused: a value is not finite"};
  last_seq_ = seq;
  has_command_ = true;
  latest_ = value;
  received_ = received;
  ++generation_;
  // The simulation's gate saturates it; the reply only tells the operator that it will.
  return {true, sim::saturate_command(value, limits_) != value ? "command accepted, saturated" : "command accepted"};
}

void OperatorLink::close() {
  std::lock_guard lock(mutex_);
  closed_ = true;
  holder_connection_.reset();
  has_command_ = false;
}

LeaseState OperatorLink::lease() const {
  std::lock_guard lock(mutex_);
  LeaseState state;
  if (holder_connection_) {
    state.holder = holder_client_;
    state.last_seq = last_seq_;
  }
  return state;
}

std::optional<OperatorLink::FreshCommand> OperatorLink::fresh_command(WallClock::time_point now) const {
  std::lock_guard lock(mutex_);
  if (!holder_connection_ || !has_command_) return std::nullopt;
  if (std::chrono::duration<double>(now - received_).count() > limits_.deadman_timeout) return std::nullopt;
  return FreshCommand{latest_, generation_, last_seq_};
}

LiveInput::LiveInput(const OperatorLink& link, double speed, const Ros2ControlSource* cmd_vel)
    : link_(link), cmd_vel_(cmd_vel), mission_deadman_(link.limits().deadman_timeout * speed) {}

std::optional<sim::HumanCommand> LiveInput::latest(double t, const core::VirtualDrone&) {
  applied_ = link_.fresh_command(WallClock::now());
  if (applied_ && applied_->generation != first_applied_generation_) {
    first_applied_generation_ = applied_->generation;
    first_applied_time_ = t;
  }
  if (applied_ && t - first_applied_time_ > mission_deadman_) applied_.reset();
  if (!applied_) return std::nullopt;
  return sim::HumanCommand{t, applied_->value};
}

sim::OperatorRecords LiveInput::records() const {
  sim::OperatorRecords records;
  if (cmd_vel_ != nullptr) records.counts["cmd_vel_refused"] = cmd_vel_->refused();
  return records;
}

}  // namespace stealthcov::serve
