#pragma once
// Scripted operator inputs and the command gate (deadman and saturation) every command passes.
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "stealthcov/core/stealth.hpp"
#include "stealthcov/fwd.hpp"

namespace stealthcov::sim {

// u_h = (vx, vy, vz, ωh, ωv) issued at `time`.
struct HumanCommand {
  double time = 0.0;
  Vector5 value = Vector5::Zero();
};

// What an operator model keeps of its run, for the run's writer to file: counts (summary keys)
// and tables (CSV files, by file name), whose cells are numbers or text.
struct OperatorRecords {
  using Cell = std::variant<double, std::string>;
  struct Table {
    std::vector<std::string> columns;
    std::vector<std::vector<Cell>> rows;
  };
  std::map<std::string, long> counts;
  std::map<std::string, Table> tables;

  // The count named key, 0 when the operator keeps none.
  long count(const std::string& key) const {
    const auto found = counts.find(key);
    return found == counts.end() ? 0 : found->second;
  }
};

// A source of operator commands: the latest command issued at or before t, if any. The operator
// sees the virtual drone (the average pose it steers), as a person sees it on the display.
class OperatorInput {
 public:
  virtual ~OperatorInput() = default;
  virtual std::optional<HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) = 0;
  // What this operator keeps of the run so far (nothing, unless it is a model that decides).
  virtual OperatorRecords records() const { return {}; }
};

class ZeroInput final : public OperatorInput {
 public:
  std::optional<HumanCommand> latest(double t, const core::VirtualDrone&) override { return HumanCommand{t, Vector5::Zero()}; }
};

class ConstantInput final : public OperatorInput {
 public:
  explicit ConstantInput(const Vector5& value) : value_(value) {}
  std::optional<HumanCommand> latest(double t, const core::VirtualDrone&) override { return HumanCommand{t, value_}; }

 private:
  Vector5 value_;
};

// E-circle: u_h = [−ω sin ωt, ω cos ωt, 0, 0, 0] (a circle of radius 1 m), plus an optional
// constant angular part (ωh, ωv).
class CircleInput final : public OperatorInput {
 public:
  CircleInput(double angular_frequency, const Vector2& angular_rate = Vector2::Zero())
      : omega_(angular_frequency), angular_rate_(angular_rate) {}
  std::optional<HumanCommand> latest(double t, const core::VirtualDrone&) override;

 private:
  double omega_;
  Vector2 angular_rate_;
};

// A piecewise-linear path of the virtual drone through timed poses (t, x, y, z, yaw, pitch):
// the command is the slope of the current segment (yaw differences wrapped), zero outside.
struct Waypoint {
  double time = 0.0;
  Vector5 pose = Vector5::Zero();
};

class WaypointInput final : public OperatorInput {
 public:
  explicit WaypointInput(std::vector<Waypoint> waypoints);  // times strictly increasing
  std::optional<HumanCommand> latest(double t, const core::VirtualDrone&) override;

 private:
  std::vector<Waypoint> waypoints_;
};

// Replay of recorded commands (rows sorted by time): zero-order hold of the latest row, which
// the deadman zeroes once it is older than the timeout, exactly as for a live operator.
class ReplayInput final : public OperatorInput {
 public:
  explicit ReplayInput(std::vector<HumanCommand> commands);  // times non-decreasing
  std::optional<HumanCommand> latest(double t, const core::VirtualDrone&) override;

 private:
  std::vector<HumanCommand> commands_;
  std::size_t next_ = 0;
};

struct CommandLimits {
  double linear = 0.5;            // |v_k| ≤ linear
  double angular = 0.15;          // |ω_k| ≤ angular
  double deadman_timeout = 0.3;   // s
};

// Step 1 of SPEC section 8: the deadman and the per-component saturation.
struct GatedCommand {
  Vector5 value = Vector5::Zero();
  bool deadman = false;    // no fresh command: u_h = 0
  bool saturated = false;  // a component was limited
};

GatedCommand gate_command(const std::optional<HumanCommand>& latest, double t,
                          const CommandLimits& limits);

// The per-component saturation of the gate, the one place the command is saturated.
Vector5 saturate_command(const Vector5& value, const CommandLimits& limits);

}  // namespace stealthcov::sim
