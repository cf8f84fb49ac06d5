#include "stealthcov/operators/patch_operator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::operators {
namespace {

// Keeps the target pose this far inside P and inside the pitch limits, so that the barriers that
// clip the virtual drone's command near the limits never stop it short of the pose.
constexpr double kPoseMargin = 0.05;       // m
constexpr double kPitchMargin = 0.02;      // rad
constexpr double kStraightBelow = 1e-6;    // m of horizontal offset under which yaw is kept

double pose_distance(const core::VirtualDrone& virtual_drone, const ViewPose& pose) {
  return (virtual_drone.position - pose.position).norm();
}

double angle_error(const core::VirtualDrone& virtual_drone, const ViewPose& pose) {
  return std::max(std::abs(core::wrap_angle(pose.yaw - virtual_drone.yaw)),
                  std::abs(pose.pitch - virtual_drone.pitch));
}

const ScoredPatch* find(const std::vector<ScoredPatch>& patches, const PatchKey& key) {
  const auto found = std::find_if(patches.begin(), patches.end(),
                                  [&key](const ScoredPatch& patch) { return patch.key == key; });
  return found == patches.end() ? nullptr : &*found;
}

}  // namespace

PatchKey patch_key(const Vector3& point, const Vector3& normal, double patch_size, int object) {
  Index axis = 0;
  normal.cwiseAbs().maxCoeff(&axis);
  return {.ix = static_cast<int>(std::floor(point.x() / patch_size)),
          .iy = static_cast<int>(std::floor(point.y() / patch_size)),
          .iz = static_cast<int>(std::floor(point.z() / patch_size)),
          .facing = static_cast<int>(2 * axis + (normal[axis] < 0 ? 1 : 0)),
          .object = object};
}

ViewPose viewing_pose(const ScoredPatch& patch, double distance, const core::SafetyParams& flight,
                      double current_yaw) {
  ViewPose pose;
  const Vector3 margin = Vector3::Constant(kPoseMargin).cwiseMin(0.5 * (flight.flight_hi - flight.flight_lo));
  pose.position = (patch.centre + distance * patch.normal)
                      .cwiseMax(flight.flight_lo + margin)
                      .cwiseMin(flight.flight_hi - margin);
  const Vector3 to_patch = patch.centre - pose.position;
  const double horizontal = to_patch.head<2>().norm();
  pose.yaw = horizontal > kStraightBelow ? std::atan2(to_patch.y(), to_patch.x()) : current_yaw;
  const double pitch_margin = std::min(kPitchMargin, 0.25 * (flight.pitch_max - flight.pitch_min));
  pose.pitch = std::clamp(std::atan2(-to_patch.z(), horizontal), flight.pitch_min + pitch_margin,
                          flight.pitch_max - pitch_margin);
  return pose;
}

Vector5 pilot_command(const core::VirtualDrone& virtual_drone, const ViewPose& target, const PilotParams& pilot) {
  Vector5 command;
  const Vector3 error = target.position - virtual_drone.position;
  for (int k = 0; k < 3; ++k) {
    command[k] = std::clamp(pilot.position_gain * error[k], -pilot.limits.linear, pilot.limits.linear);
  }
  const double yaw_error = core::wrap_angle(target.yaw - virtual_drone.yaw);
  const double pitch_error = target.pitch - virtual_drone.pitch;
  command[3] = std::clamp(pilot.angle_gain * yaw_error, -pilot.limits.angular, pilot.limits.angular);
  command[4] = std::clamp(pilot.angle_gain * pitch_error, -pilot.limits.angular, pilot.limits.angular);
  return command;
}

PatchOperator::PatchOperator(const PatchOperatorParams& params, PatchScorer scorer)
    : params_(params), scorer_(std::move(scorer)) {
  if (!scorer_) throw std::invalid_argument("PatchOperator: no scorer");
  if (!(params.command_period > 0) || !(params.rescore_period > 0)) {
    throw std::invalid_argument("PatchOperator: command and rescore periods must be positive");
  }
  next_command_ = params.start_time;
  next_rescore_ = params.start_time;
}

sim::OperatorRecords PatchOperator::records() const {
  sim::OperatorRecords records;
  records.counts["operator_visits"] = static_cast<long>(visits_.size());
  sim::OperatorRecords::Table& table = records.tables["operator_visits.csv"];
  table.columns = {"chosen_at", "arrived_at", "left_at", "object", "centre_x", "centre_y", "centre_z",
                   "normal_x", "normal_y", "normal_z", "area_m2", "badness_chosen", "badness_left",
                   "pose_x", "pose_y", "pose_z", "pose_yaw", "pose_pitch"};
  for (const PatchVisit& v : visits_) {
    const ScoredPatch& p = v.patch;
    table.rows.push_back({v.chosen_at, v.arrived_at, v.left_at, static_cast<double>(p.key.object), p.centre.x(), p.centre.y(),
                          p.centre.z(), p.normal.x(), p.normal.y(), p.normal.z(), p.area, p.badness,
                          v.badness_when_left, v.pose.position.x(), v.pose.position.y(), v.pose.position.z(),
                          v.pose.yaw, v.pose.pitch});
  }
  return records;
}

std::optional<sim::HumanCommand> PatchOperator::latest(double t, const core::VirtualDrone& virtual_drone) {
  // Hands off (but present) before the start: a zero command, fresh at every step.
  if (t < params_.start_time) return sim::HumanCommand{t, Vector5::Zero()};
  if (t + 1e-9 < next_command_) return last_;
  next_command_ = t + params_.command_period;

  if (t + 1e-9 >= next_rescore_) {
    next_rescore_ = t + params_.rescore_period;
    rescore(t, virtual_drone);
  }
  Vector5 command = Vector5::Zero();
  if (has_target_) {
    PatchVisit& visit = visits_.back();
    if (visit.arrived_at < 0 && pose_distance(virtual_drone, visit.pose) <= params_.arrive_distance &&
        angle_error(virtual_drone, visit.pose) <= params_.arrive_angle) {
      visit.arrived_at = t;
    }
    command = pilot_command(virtual_drone, visit.pose, params_.pilot);
  }
  last_ = {t, command};
  return last_;
}

void PatchOperator::rescore(double t, const core::VirtualDrone& virtual_drone) {
  patches_ = scorer_(t);
  if (has_target_) {
    PatchVisit& visit = visits_.back();
    const ScoredPatch* now = find(patches_, visit.patch.key);
    const double badness = now ? now->badness : 0.0;  // a patch that is gone needs nothing more
    const bool improved = badness <= params_.improvement * visit.patch.badness;
    const bool dwelt = visit.arrived_at >= 0 && t - visit.arrived_at >= params_.dwell_timeout;
    const bool unreachable = visit.arrived_at < 0 && t - visit.chosen_at >= params_.travel_timeout;
    if (improved || dwelt || unreachable) {
      visit.left_at = t;
      visit.badness_when_left = badness;
      cooldown_until_[visit.patch.key] = t + params_.revisit_cooldown;
      has_target_ = false;
    }
  }
  if (!has_target_) has_target_ = choose(t, virtual_drone);
}

bool PatchOperator::choose(double t, const core::VirtualDrone& virtual_drone) {
  const ScoredPatch* worst = nullptr;
  double worst_priority = 0.0;
  for (const ScoredPatch& patch : patches_) {
    if (patch.badness <= params_.min_badness) continue;
    const auto cooling = cooldown_until_.find(patch.key);
    if (cooling != cooldown_until_.end() && t < cooling->second) continue;
    const double priority = patch.area * patch.badness;
    if (priority > worst_priority) {
      worst_priority = priority;
      worst = &patch;
    }
  }
  if (!worst) return false;
  visits_.push_back({.chosen_at = t,
                     .patch = *worst,
                     .pose = viewing_pose(*worst, params_.view_distance, params_.flight, virtual_drone.yaw)});
  return true;
}

}  // namespace stealthcov::operators
