#include "stealthcov/recon/stereo_keyframes.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stealthcov::recon {

double rotation_between(const CameraPose& a, const CameraPose& b) {
  const Eigen::Matrix3d relative = a.world_from_camera.linear().transpose() * b.world_from_camera.linear();
  return Eigen::AngleAxisd(relative).angle();
}

KeyframeBuffer::KeyframeBuffer(const KeyframeParams& params) : params_(params) {
  if (!(params.min_translation > 0) || !(params.min_rotation > 0) || params.max_keyframes < 2) {
    throw std::invalid_argument("KeyframeBuffer: thresholds must be positive and the bound at least 2");
  }
}

std::optional<long> KeyframeBuffer::offer(int drone, double time, CameraImage image) {
  if (drone < 0) throw std::invalid_argument("KeyframeBuffer::offer: negative drone index");
  if (std::size_t(drone) >= last_pose_.size()) last_pose_.resize(std::size_t(drone) + 1);
  std::optional<CameraPose>& last = last_pose_[std::size_t(drone)];
  if (last) {
    const double moved =
        (image.pose.world_from_camera.translation() - last->world_from_camera.translation()).norm();
    if (moved < params_.min_translation && rotation_between(*last, image.pose) < params_.min_rotation) {
      return std::nullopt;
    }
  }
  last = image.pose;
  if (keyframes_.size() == std::size_t(params_.max_keyframes)) keyframes_.pop_front();
  keyframes_.push_back({.id = next_id_, .drone = drone, .time = time, .image = std::move(image)});
  return next_id_++;
}

const Keyframe* KeyframeBuffer::find(long id) const {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), id,
                                   [](const Keyframe& k, long wanted) { return k.id < wanted; });
  return it != keyframes_.end() && it->id == id ? &*it : nullptr;
}

}  // namespace stealthcov::recon
