#pragma once
// Two-view depth for a reference image from one source image with OpenCV: stereoRectify for the
// pair's relative pose, initUndistortRectifyMap + remap, then StereoSGBM (3-way) on the pair
// turned so that the reference is the left image of a horizontal rig (transposed for a vertical
// baseline, mirrored when the reference is on the right), padded on the left by the disparity
// count so that no reference column that can match is lost. Matches are kept only where SGBM's
// left–right check, uniqueness test and speckle filter pass and the reference has texture; each
// kept reference pixel is triangulated along its own ray. Rejected pixels are holes (depth 0).
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "stealthcov/recon/stereo_image.hpp"
#include "stealthcov/recon/stereo_prior.hpp"

namespace stealthcov::recon {

// Image coordinates here are continuous, pixel (u, v) covering [u, u+1) × [v, v+1) as in
// CameraIntrinsics. The canonical frame is the rectified image, transposed when the baseline is
// vertical and mirrored when the reference is on the right; in it a scene point seen at (x, y) in
// the reference is seen at (x − d, y) in the source, with disparity d = focal · baseline / depth > 0.
struct Rectification {
  Eigen::Matrix3d reference_rotation;  // rectified-reference frame from reference camera frame
  Eigen::Matrix3d source_rotation;     // rectified-source frame from source camera frame
  double focal = 0;                    // pixels, of both rectified cameras
  Eigen::Vector2d principal_point = Eigen::Vector2d::Zero();  // rectified, before turning
  double baseline = 0;                 // metres
  bool transposed = false;             // vertical baseline
  bool mirrored = false;               // reference on the right (or below)
  int width = 0, height = 0;           // of the canonical images

  // From a pixel of the original reference (or source) image to the canonical frame, and back.
  Eigen::Vector2d canonical_from_original(bool source, const Eigen::Vector2d& pixel, const CameraIntrinsics& k) const;
  Eigen::Vector2d original_from_canonical(bool source, const Eigen::Vector2d& pixel, const CameraIntrinsics& k) const;
  // Depth along the optical axis of the reference camera of the point seen at canonical
  // reference pixel `pixel` with disparity d.
  double reference_depth(const Eigen::Vector2d& pixel, double disparity) const;
};

// Throws std::invalid_argument when the two camera centres coincide.
Rectification rectify(const CameraIntrinsics& intrinsics, const CameraPose& reference, const CameraPose& source);

struct MatchingParams {
  int block_size = 5;         // odd, SGBM window
  int p1 = 0, p2 = 0;         // SGBM smoothness penalties; 0: 8·block² and 32·block²
  int uniqueness = 10;        // percent margin of the best cost over the second best
  int speckle_window = 100;   // pixels; smaller regions of similar disparity are removed
  int speckle_range = 2;      // disparity variation within a speckle region
  int left_right_tolerance = 1;  // pixels, SGBM's disp12MaxDiff
  int pre_filter_cap = 63;
  int max_disparities = 128;  // cap on the searched range (a multiple of 16)
  // Grey levels: the least standard deviation of the noise-free image over the SGBM window
  // (estimated as sqrt(variance − noise_sigma²)) for a reference pixel to be matched.
  double texture_threshold = 2.0;
  double noise_sigma = 3.0;   // grey levels, the sensor noise of the images
  // Metres: a depth whose error for kDisparityUncertainty of disparity would exceed this is
  // dropped (0: none is). The fusion's truncation bounds it from above: a sample farther than the
  // truncation behind the true surface marks that surface free, and one behind a surface no view
  // sees through (below the floor) stays in the model for good.
  double max_depth_error = 0.0;
  static constexpr double kDisparityUncertainty = 0.25;  // pixels, SGBM's sub-pixel error on texture
};

struct MatchStatistics {
  int min_disparity = 0, num_disparities = 0;
  long pixels_with_depth = 0;
};

// Reuses its buffers between pairs. Not thread-safe.
class StereoMatcher {
 public:
  // Throws std::invalid_argument for parameters SGBM does not accept.
  StereoMatcher(const MatchingParams& params, const DepthRangeParams& depth_range);
  ~StereoMatcher();
  StereoMatcher(const StereoMatcher&) = delete;
  StereoMatcher& operator=(const StereoMatcher&) = delete;

  // depth (resized to the reference's pixel count): z-depth of each reference pixel in metres, 0
  // where there is no trusted match. The prior sets the disparity range. Both images share the
  // intrinsics.
  MatchStatistics match(const CameraImage& reference, const CameraImage& source, const DepthPrior& prior,
                        std::vector<float>& depth);

  const MatchingParams& params() const { return params_; }

 private:
  struct Buffers;
  MatchingParams params_;
  DepthRangeParams depth_range_;
  std::unique_ptr<Buffers> buffers_;
};

}  // namespace stealthcov::recon
