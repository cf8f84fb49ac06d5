#pragma once
// Which keyframes are good stereo sources for a reference keyframe. A source is scored around a
// target ratio of baseline to the reference's expected depth (DeepVideoMVS and SimpleRecon pick
// sources by pose distance in the same spirit) and rejected when its baseline is too short or too
// long for that depth, its orientation differs too much, its epipole falls inside either image
// (motion along the viewing direction: rectification degenerates there) or it sees too little of
// what the reference sees.
#include <vector>

#include "stealthcov/recon/stereo_keyframes.hpp"
#include "stealthcov/recon/stereo_prior.hpp"

namespace stealthcov::recon {

struct PairSelectionParams {
  double target_ratio = 0.12;  // baseline / expected depth of the best source
  double min_ratio = 0.05;     // below: rejected (depth too uncertain)
  double max_ratio = 0.3;      // above: rejected (views too different to match)
  double max_rotation = 25.0 * 0.017453292519943295;  // radians between the two orientations
  double min_overlap = 0.5;    // fraction of the reference's expected points the source sees
  int max_sources = 2;  // 1 or 2 (StereoPipeline combines at most two)
};

enum class PairVerdict { accepted, baseline_too_short, baseline_too_long, rotation_too_large, epipole_in_image, too_little_overlap };

const char* to_string(PairVerdict verdict);

struct PairAssessment {
  PairVerdict verdict = PairVerdict::accepted;
  double ratio = 0;     // baseline / prior.median_depth
  double rotation = 0;  // radians
  double overlap = 0;   // fraction of prior.expected inside the source image, in front of it
  double cost = 0;      // lower is better: |ln(ratio / target)| + rotation / max_rotation

  bool accepted() const { return verdict == PairVerdict::accepted; }
};

// Both cameras share the intrinsics; prior is the reference's (ModelDepthPrior::estimate).
PairAssessment assess_pair(const CameraIntrinsics& intrinsics, const CameraPose& reference, const CameraPose& source,
                           const DepthPrior& prior, const PairSelectionParams& params);

// Up to max_sources accepted keyframes of the buffer other than the reference, cheapest first.
std::vector<const Keyframe*> select_sources(const KeyframeBuffer& buffer, const Keyframe& reference,
                                            const DepthPrior& prior, const PairSelectionParams& params);

}  // namespace stealthcov::recon
