#pragma once
// Operator models for the human-in-the-loop mission: a stand-in for the person of the paper's
// second experiment, who looks at the live model, picks the part that looks worst and steers the
// drones' average pose (the virtual drone) to view it, through the same command limits and
// deadman as a person.
#include <functional>
#include <map>
#include <optional>
#include <tuple>
#include <vector>

#include "stealthcov/core/safety.hpp"
#include "stealthcov/core/stealth.hpp"
#include "stealthcov/sim/operator_input.hpp"

namespace stealthcov::operators {

// A patch of surface: the samples of one object in one cube of the patch lattice whose normals
// point mostly along the same signed axis (`facing`: 0..5 = +x, −x, +y, −y, +z, −z).
struct PatchKey {
  int ix = 0, iy = 0, iz = 0, facing = 0, object = -1;
  auto operator<=>(const PatchKey&) const = default;
};

struct ScoredPatch {
  PatchKey key;
  Vector3 centre = Vector3::Zero();  // mean position of its samples
  Vector3 normal = Vector3::UnitZ(); // mean normal, unit
  double area = 0.0;                 // m²
  double badness = 0.0;              // [0, 1]: 1 = missing or wrong, 0 = as good as it gets
};

// The lattice cube and facing of a point with its normal.
PatchKey patch_key(const Vector3& point, const Vector3& normal, double patch_size, int object);

// Current scores of every patch the scorer knows, at time t.
using PatchScorer = std::function<std::vector<ScoredPatch>(double t)>;

// A pose of the virtual drone: position and camera angles.
struct ViewPose {
  Vector3 position = Vector3::Zero();
  double yaw = 0.0, pitch = 0.0;
};

// The pose that views a patch: `distance` out along its normal, clamped into P shrunk by margin,
// the camera aimed at the patch centre with the pitch clamped into [pitch_min, pitch_max] (shrunk
// by margin_angle). A patch straight below keeps current_yaw.
ViewPose viewing_pose(const ScoredPatch& patch, double distance, const core::SafetyParams& flight,
                      double current_yaw);

struct PilotParams {
  double position_gain = 0.5;  // 1/s
  double angle_gain = 0.5;     // 1/s
  sim::CommandLimits limits;   // the command saturates at limits.linear and limits.angular
};

// Saturated proportional feedback from the virtual drone toward target (yaw error wrapped).
Vector5 pilot_command(const core::VirtualDrone& virtual_drone, const ViewPose& target, const PilotParams& pilot);

struct PatchOperatorParams {
  double start_time = 600.0;      // s: hands off before (the paper's operator joins at 600 s)
  double view_distance = 1.0;     // m, D of the sensing model
  double rescore_period = 20.0;   // s between looks at the model
  double dwell_timeout = 90.0;    // s at a patch before moving on, improved or not
  double travel_timeout = 60.0;   // s to reach a patch's pose before giving it up
  double improvement = 0.5;       // done when badness ≤ improvement × its badness when chosen
  double min_badness = 0.02;      // patches better than this are never chosen
  double revisit_cooldown = 300;  // s before a finished patch may be chosen again
  double arrive_distance = 0.1;   // m and
  double arrive_angle = 0.05;     // rad from the pose counts as arrived
  double command_period = 0.1;    // s between commands: a person's rate on the stick
  PilotParams pilot;
  core::SafetyParams flight;      // P and the pitch limits the target pose must respect
};

// What the operator did, one entry per chosen patch.
struct PatchVisit {
  double chosen_at = 0.0, arrived_at = -1.0, left_at = -1.0;  // -1: not (yet)
  ScoredPatch patch;                                           // as scored when chosen
  double badness_when_left = -1.0;
  ViewPose pose;
};

// Repeatedly: score the patches, pick the worst weighted by area (among those not finished
// recently), fly the virtual drone to its viewing pose, dwell until it improves or a timeout.
// Commands are issued every command_period and held in between, so the simulation's deadman gate
// sees them age exactly as a person's.
class PatchOperator final : public sim::OperatorInput {
 public:
  PatchOperator(const PatchOperatorParams& params, PatchScorer scorer);

  std::optional<sim::HumanCommand> latest(double t, const core::VirtualDrone& virtual_drone) override;

  const std::vector<PatchVisit>& visits() const { return visits_; }
  // `operator_visits` (the number of patches chosen) and operator_visits.csv, one row per visit.
  sim::OperatorRecords records() const override;
  const PatchOperatorParams& params() const { return params_; }

 private:
  void rescore(double t, const core::VirtualDrone& virtual_drone);
  bool choose(double t, const core::VirtualDrone& virtual_drone);

  PatchOperatorParams params_;
  PatchScorer scorer_;
  std::vector<ScoredPatch> patches_;
  std::map<PatchKey, double> cooldown_until_;
  std::vector<PatchVisit> visits_;
  bool has_target_ = false;  // the last visit is under way
  double next_command_ = 0.0, next_rescore_ = 0.0;
  sim::HumanCommand last_;
};

}  // namespace stealthcov::operators
