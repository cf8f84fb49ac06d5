#include "stealthcov/sim/operator_input.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::sim {

std::optional<HumanCommand> CircleInput::latest(double t, const core::VirtualDrone&) {
  Vector5 value;
  value << -omega_ * std::sin(omega_ * t), omega_ * std::cos(omega_ * t), 0.0, angular_rate_;
  return HumanCommand{t, value};
}

WaypointInput::WaypointInput(std::vector<Waypoint> waypoints) : waypoints_(std::move(waypoints)) {
  for (std::size_t k = 1; k < waypoints_.size(); ++k) {
    if (!(waypoints_[k].time > waypoints_[k - 1].time)) {
      throw std::invalid_argument("waypoint times must increase strictly (waypoint " +
                                  std::to_string(k) + ")");
    }
  }
}

std::optional<HumanCommand> WaypointInput::latest(double t, const core::VirtualDrone&) {
  Vector5 value = Vector5::Zero();
  const auto after = std::upper_bound(waypoints_.begin(), waypoints_.end(), t,
                                      [](double time, const Waypoint& w) { return time < w.time; });
  if (after != waypoints_.begin() && after != waypoints_.end()) {
    const Waypoint& from = *(after - 1);
    const Waypoint& to = *after;
    Vector5 change = to.pose - from.pose;
    change[3] = core::wrap_angle(change[3]);
    value = change / (to.time - from.time);
  }
  return HumanCommand{t, value};
}

ReplayInput::ReplayInput(std::vector<HumanCommand> commands) : commands_(std::move(commands)) {
  for (std::size_t k = 1; k < commands_.size(); ++k) {
    if (commands_[k].time < commands_[k - 1].time) {
      throw std::invalid_argument("replayed command times must not decrease (row " +
                                  std::to_string(k + 1) + ")");
    }
  }
}

std::optional<HumanCommand> ReplayInput::latest(double t, const core::VirtualDrone&) {
  // Simulation time only moves forward, so a cursor suffices.
  while (next_ < commands_.size() && commands_[next_].time <= t) ++next_;
  if (next_ == 0) return std::nullopt;
  return commands_[next_ - 1];
}

GatedCommand gate_command(const std::optional<HumanCommand>& latest, double t,
                          const CommandLimits& limits) {
  GatedCommand gated;
  if (!latest || t - latest->time > limits.deadman_timeout || !latest->value.allFinite()) {
    gated.deadman = true;
    return gated;
  }
  gated.value = saturate_command(latest->value, limits);
  gated.saturated = gated.value != latest->value;
  return gated;
}

Vector5 saturate_command(const Vector5& value, const CommandLimits& limits) {
  Vector5 saturated;
  for (int k = 0; k < 5; ++k) {
    const double limit = k < 3 ? limits.linear : limits.angular;
    saturated[k] = std::clamp(value[k], -limit, limit);
  }
  return saturated;
}

}  // namespace stealthcov::sim
