#pragma once
// The keyframe buffer of the stereo pipeline: one buffer over all drones (two drones' images are a
// stereo pair as much as two images of one drone: every pose is known), a new keyframe for a drone
// when its camera has moved far enough since that drone's last keyframe, the oldest dropped first.
#include <deque>
#include <optional>
#include <vector>

#include "stealthcov/recon/stereo_image.hpp"

namespace stealthcov::recon {

struct KeyframeParams {
  double min_translation = 0.05;  // metres of camera motion that make a new keyframe ...
  double min_rotation = 5.0 * 0.017453292519943295;  // ... or radians of camera rotation
  int max_keyframes = 64;                            // history bound over all drones
};

struct Keyframe {
  long id = 0;  // 0, 1, 2, ... in the order the keyframes were made
  int drone = 0;
  double time = 0;
  CameraImage image;
};

// Angle (radians) of the rotation between two camera orientations.
double rotation_between(const CameraPose& a, const CameraPose& b);

class KeyframeBuffer {
 public:
  // Throws std::invalid_argument for non-positive thresholds or bound.
  explicit KeyframeBuffer(const KeyframeParams& params);

  // Keeps the image as a keyframe when the drone has none yet or has moved at least
  // min_translation or min_rotation since its last one; returns the new keyframe's id.
  std::optional<long> offer(int drone, double time, CameraImage image);

  const std::deque<Keyframe>& keyframes() const { return keyframes_; }
  const Keyframe* find(long id) const;  // null once dropped
  const KeyframeParams& params() const { return params_; }

 private:
  KeyframeParams params_;
  std::deque<Keyframe> keyframes_;  // oldest first
  std::vector<std::optional<CameraPose>> last_pose_;  // per drone, its last keyframe's pose
  long next_id_ = 0;
};

}  // namespace stealthcov::recon
