#include "stealthcov/recon/stereo_pairs.hpp"

#include <algorithm>
#include <cmath>

namespace stealthcov::recon {
namespace {

// Whether the image of the other camera's centre (the epipole) lies inside this camera's image.
// The epipole is defined whatever side of the camera the centre lies on: motion straight
// backwards is as degenerate as motion straight forwards.
bool epipole_inside(const CameraIntrinsics& k, const CameraPose& camera, const Eigen::Vector3d& other_centre) {
  const Eigen::Vector3d e = camera.world_from_camera.inverse() * other_centre;
  if (std::abs(e.z()) < 1e-12) return false;  // epipole at infinity: the ideal sideways pair
  const double u = k.fx * e.x() / e.z() + k.cx, v = k.fy * e.y() / e.z() + k.cy;
  return u >= 0 && u <= k.width && v >= 0 && v <= k.height;
}

double fraction_seen(const CameraIntrinsics& k, const CameraPose& camera, const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0;
  const Eigen::Isometry3d camera_from_world = camera.world_from_camera.inverse();
  std::size_t seen = 0;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d c = camera_from_world * p;
    if (c.z() <= 0) continue;
    const double u = k.fx * c.x() / c.z() + k.cx, v = k.fy * c.y() / c.z() + k.cy;
    seen += u >= 0 && u < k.width && v >= 0 && v < k.height;
  }
  return double(seen) / double(points.size());
}

}  // namespace

const char* to_string(PairVerdict verdict) {
  switch (verdict) {
    case PairVerdict::accepted: return "accepted";
    case PairVerdict::baseline_too_short: return "baseline_too_short";
    case PairVerdict::baseline_too_long: return "baseline_too_long";
    case PairVerdict::rotation_too_large: return "rotation_too_large";
    case PairVerdict::epipole_in_image: return "epipole_in_image";
    case PairVerdict::too_little_overlap: return "too_little_overlap";
  }
  return "unknown";
}

PairAssessment assess_pair(const CameraIntrinsics& intrinsics, const CameraPose& reference, const CameraPose& source,
                           const DepthPrior& prior, const PairSelectionParams& params) {
  PairAssessment a;
  const Eigen::Vector3d ref_centre = reference.world_from_camera.translation();
  const Eigen::Vector3d src_centre = source.world_from_camera.translation();
  a.ratio = prior.median_depth > 0 ? (src_centre - ref_centre).norm() / prior.median_depth : 0;
  a.rotation = rotation_between(reference, source);
  a.overlap = fraction_seen(intrinsics, source, prior.expected);
  a.cost = std::abs(std::log(std::max(a.ratio, 1e-12) / params.target_ratio)) + a.rotation / params.max_rotation;
  if (a.ratio < params.min_ratio) {
    a.verdict = PairVerdict::baseline_too_short;
  } else if (a.ratio > params.max_ratio) {
    a.verdict = PairVerdict::baseline_too_long;
  } else if (a.rotation > params.max_rotation) {
    a.verdict = PairVerdict::rotation_too_large;
  } else if (epipole_inside(intrinsics, reference, src_centre) || epipole_inside(intrinsics, source, ref_centre)) {
    a.verdict = PairVerdict::epipole_in_image;
  } else if (a.overlap < params.min_overlap) {
    a.verdict = PairVerdict::too_little_overlap;
  }
  return a;
}

std::vector<const Keyframe*> select_sources(const KeyframeBuffer& buffer, const Keyframe& reference,
                                            const DepthPrior& prior, const PairSelectionParams& params) {
  std::vector<std::pair<double, const Keyframe*>> candidates;
  for (const Keyframe& k : buffer.keyframes()) {
    if (k.id == reference.id) continue;
    const PairAssessment a = assess_pair(reference.image.intrinsics, reference.image.pose, k.image.pose, prior, params);
    if (a.accepted()) candidates.emplace_back(a.cost, &k);
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const auto& x, const auto& y) { return x.first < y.first || (x.first == y.first && x.second->id > y.second->id); });
  std::vector<const Keyframe*> sources;
  for (const auto& [cost, keyframe] : candidates) {
    if (int(sources.size()) == params.max_sources) break;
    sources.push_back(keyframe);
  }
  return sources;
}

}  // namespace stealthcov::recon
