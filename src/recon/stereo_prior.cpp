#include "stealthcov/recon/stereo_prior.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stealthcov/recon/fusion.hpp"

namespace stealthcov::recon {
namespace {

constexpr int kRaysAcross = 16, kRaysDown = 12;

double median_of(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + std::ptrdiff_t(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

ModelDepthPrior::ModelDepthPrior(const DepthRangeParams& params, const TsdfFusion* model)
    : params_(params), model_(model) {
  if (!(params.min_depth > 0) || !(params.max_depth > params.min_depth) ||
      !(params.min_model_coverage >= 0 && params.min_model_coverage <= 1) || !(params.model_margin >= 0)) {
    throw std::invalid_argument("ModelDepthPrior: need 0 < min_depth < max_depth, coverage in [0, 1], margin >= 0");
  }
}

double ModelDepthPrior::first_surface(const Eigen::Vector3d& origin, const Eigen::Vector3d& ray) const {
  // Steps of half the truncation distance cannot jump the ±truncation band around a surface.
  const double step = 0.5 * model_->config().sdf_trunc / ray.norm();
  double previous_t = 0, previous_tsdf = 0;
  bool previous_in_front = false;
  TsdfFusion::Reader model(*model_);
  for (double t = params_.min_depth; t <= params_.max_depth; t += step) {
    const VoxelObservation voxel = model.at(origin + t * ray);
    if (voxel.weight <= 0) {
      previous_in_front = false;
      continue;
    }
    if (voxel.tsdf <= 0 && previous_in_front) {
      return previous_t + (t - previous_t) * previous_tsdf / (previous_tsdf - voxel.tsdf);
    }
    previous_in_front = voxel.tsdf > 0;
    previous_t = t;
    previous_tsdf = voxel.tsdf;
  }
  return 0;
}

DepthPrior ModelDepthPrior::estimate(const CameraIntrinsics& intrinsics, const CameraPose& pose) const {
  const Eigen::Matrix3d rotation = pose.world_from_camera.linear();
  const Eigen::Vector3d origin = pose.world_from_camera.translation();
  // Rays with unit z in the camera frame, so that a ray parameter is a z-depth.
  std::vector<Eigen::Vector3d> rays;
  for (int j = 0; j < kRaysDown; ++j) {
    for (int i = 0; i < kRaysAcross; ++i) {
      const double u = (i + 0.5) * intrinsics.width / kRaysAcross, v = (j + 0.5) * intrinsics.height / kRaysDown;
      rays.push_back(rotation * Eigen::Vector3d((u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1));
    }
  }
  const double lo = params_.min_depth, hi = params_.max_depth;
  // The flight geometry: where the ray meets the floor plane, the whole range where it does not.
  std::vector<double> expected(rays.size());
  for (std::size_t k = 0; k < rays.size(); ++k) {
    expected[k] = rays[k].z() < 0 ? std::clamp(-origin.z() / rays[k].z(), lo, hi) : hi;
  }
  std::vector<double> nearest(rays.size(), lo), farthest(rays.size(), hi);

  DepthPrior prior;
  if (model_) {
    std::vector<double> surface(rays.size()), model_depths;
    for (std::size_t k = 0; k < rays.size(); ++k) {
      surface[k] = first_surface(origin, rays[k]);
      if (surface[k] > 0) model_depths.push_back(surface[k]);
    }
    prior.model_coverage = double(model_depths.size()) / double(rays.size());
    if (prior.model_coverage >= params_.min_model_coverage && !model_depths.empty()) {
      prior.from_model = true;
      const auto [min_it, max_it] = std::minmax_element(model_depths.begin(), model_depths.end());
      const double model_near = std::max(lo, *min_it * (1 - params_.model_margin));
      const double model_far = std::min(hi, *max_it * (1 + params_.model_margin));
      const double model_median = median_of(model_depths);
      for (std::size_t k = 0; k < rays.size(); ++k) {
        expected[k] = surface[k] > 0 ? surface[k] : model_median;
        nearest[k] = model_near;
        farthest[k] = model_far;
      }
    }
  }
  for (std::size_t k = 0; k < rays.size(); ++k) {
    prior.nearest.push_back(origin + nearest[k] * rays[k]);
    prior.expected.push_back(origin + expected[k] * rays[k]);
    prior.farthest.push_back(origin + farthest[k] * rays[k]);
  }
  prior.median_depth = median_of(expected);
  return prior;
}

}  // namespace stealthcov::recon
