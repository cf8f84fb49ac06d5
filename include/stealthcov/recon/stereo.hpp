#pragma once
// The rgb_stereo capture path: drones' images → keyframes → up to two sources per new reference
// keyframe → two-view depth per source → the two depth maps made consistent → a depth frame in
// the reference view for the TSDF fusion. Only images and poses enter it (CameraImage has no
// depth); the expected depth comes from the current model or the flight geometry.
#include <cstddef>
#include <numbers>
#include <vector>

#include "stealthcov/recon/stereo_image.hpp"
#include "stealthcov/recon/stereo_incidence.hpp"
#include "stealthcov/recon/stereo_keyframes.hpp"
#include "stealthcov/recon/stereo_matching.hpp"
#include "stealthcov/recon/stereo_pairs.hpp"
#include "stealthcov/recon/stereo_prior.hpp"
#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

struct StereoConfig {
  ImageFormationParams image;
  KeyframeParams keyframes;
  PairSelectionParams pairs;
  DepthRangeParams depth_range;
  MatchingParams matching;
  // Where two sources both give a depth, they must agree within this fraction of the nearer one
  // (else the pixel is a hole); where only one does, its depth is kept.
  double consistency = 0.03;
  // The combined depth is then kept only on a surface that faces the camera: a depth whose plane
  // (stereo_incidence.hpp) meets its ray at more than max_incidence radians is dropped (π/2: none
  // is), and with drop_unsupported so is a depth around which too few depths fix a plane.
  IncidenceParams surface;
  double max_incidence = std::numbers::pi / 2;
  bool drop_unsupported = false;
};

struct StereoStatistics {
  long images = 0;            // offered
  long keyframes = 0;         // kept as keyframes
  long references_fused = 0;  // keyframes that had a source and gave a depth frame
  long model_priors = 0;      // of those, with the disparity range from the model
  long pairs_matched = 0;
  long pixels_with_depth = 0;  // over the depth frames given out
  long pixels_inconsistent = 0;  // both sources matched but disagreed
  long pixels_grazing = 0;       // dropped for their incidence angle
  long pixels_unsupported = 0;   // dropped for too few depths around them
};

// Not thread-safe.
class StereoPipeline {
 public:
  explicit StereoPipeline(const StereoConfig& config);

  // The images of one capture (image i from drone i, all at `time`): each becomes a keyframe if
  // its drone moved enough; then each new keyframe is matched against up to two sources. Returns
  // one depth frame (the stereo depth, the image's colour) per new keyframe that had a source.
  std::vector<RgbdFrame> process(double time, std::vector<CameraImage> images, const ModelDepthPrior& prior);

  const StereoStatistics& statistics() const { return stats_; }
  // Milliseconds per depth frame given out: rectification and matching of its sources and their
  // combination.
  const std::vector<double>& match_ms() const { return match_ms_; }
  const KeyframeBuffer& keyframes() const { return buffer_; }
  const StereoConfig& config() const { return config_; }

 private:
  StereoConfig config_;
  KeyframeBuffer buffer_;
  StereoMatcher matcher_, second_matcher_;  // one per source, so that both can run at once
  std::vector<float> first_, second_;  // depth from each source, reused
  StereoStatistics stats_;
  std::vector<double> match_ms_;
};

// The surface rule of StereoConfig applied to a depth map; counts what it drops in stats.
void keep_depths_on_facing_surfaces(std::vector<float>& depth, const CameraIntrinsics& intrinsics,
                                    const StereoConfig& config, StereoStatistics& stats);

// Both sources' depth maps combined as StereoConfig::consistency says; returns the pixels that
// disagreed. first is overwritten with the result.
long combine_sources(std::vector<float>& first, const std::vector<float>& second, double consistency);

}  // namespace stealthcov::recon
