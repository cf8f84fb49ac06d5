#pragma once
// The depth a reference view is expected to see, which sets the disparity range the matcher
// searches and the baseline a source needs. It comes from what the drones know, never from the
// ground truth: the current model (a ray cast of the mesh extracted from the TSDF) where it covers
// the view, otherwise the flight geometry (the camera's height above the floor plane z = 0 and the
// configured depth bounds).
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

class RayTracer;
class Scene;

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
  // Throws std::invalid_argument unless 0 < min_depth < max_depth.
  explicit ModelDepthPrior(const DepthRangeParams& params);
  ~ModelDepthPrior();
  ModelDepthPrior(const ModelDepthPrior&) = delete;
  ModelDepthPrior& operator=(const ModelDepthPrior&) = delete;

  // Ray casts use this mesh from now on (an empty one: none, the flight geometry only).
  void set_model(const LabelledMesh& model);
  bool has_model() const { return tracer_ != nullptr; }

  DepthPrior estimate(const CameraIntrinsics& intrinsics, const CameraPose& pose) const;

  const DepthRangeParams& params() const { return params_; }

 private:
  DepthRangeParams params_;
  std::unique_ptr<Scene> model_;
  std::unique_ptr<RayTracer> tracer_;
};

}  // namespace stealthcov::recon
