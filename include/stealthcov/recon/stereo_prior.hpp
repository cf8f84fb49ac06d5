#pragma once
// The depth a reference view is expected to see, which sets the disparity range the matcher
// searches and the baseline a source needs. It comes from what the drones know, never from the
// ground truth: the current model (rays marched through the live TSDF volume to its first
// zero crossing) where it covers the view, otherwise the flight geometry (the camera's height above
// the floor plane z = 0 and the configured depth bounds).
#include <vector>

#include <Eigen/Core>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

class TsdfFusion;

struct DepthRangeParams {
  double min_depth = 0.5;  // metres, nearest z-depth the matcher looks for
  double max_depth = 4.0;  // metres, farthest
  // The model sets the range once its mesh covers this fraction of the view's sample rays.
  double min_model_coverage = 0.5;
  double model_margin = 0.25;  // the model's depths widened by this fraction on either side
};

// The expectation along a coarse lattice of the reference view's pixel rays: for each ray the
// world points at its nearest, expected and farthest depth.
struct DepthPrior {
  double median_depth = 0;  // of the expected points, z-depth in metres
  double model_coverage = 0;  // fraction of the rays that hit the model
  bool from_model = false;
  std::vector<Eigen::Vector3d> nearest, expected, farthest;
};

class ModelDepthPrior {
 public:
  // model: the volume to cast rays into (it must outlive this), or null for the flight geometry
  // alone. Throws std::invalid_argument unless 0 < min_depth < max_depth.
  explicit ModelDepthPrior(const DepthRangeParams& params, const TsdfFusion* model = nullptr);

  DepthPrior estimate(const CameraIntrinsics& intrinsics, const CameraPose& pose) const;

  const DepthRangeParams& params() const { return params_; }

 private:
  // Ray parameter of the model's first surface along origin + t·ray, t in [min_depth, max_depth],
  // or 0 where the ray meets none.
  double first_surface(const Eigen::Vector3d& origin, const Eigen::Vector3d& ray) const;

  DepthRangeParams params_;
  const TsdfFusion* model_;
};

}  // namespace stealthcov::recon
