#include "stealthcov/recon/stereo.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <tbb/parallel_invoke.h>

namespace stealthcov::recon {

long combine_sources(std::vector<float>& first, const std::vector<float>& second, double consistency) {
  if (first.size() != second.size()) throw std::invalid_argument("combine_sources: depth maps differ in size");
  long inconsistent = 0;
  for (std::size_t p = 0; p < first.size(); ++p) {
    const float a = first[p], b = second[p];
    if (b <= 0) continue;
    if (a <= 0) {
      first[p] = b;
    } else if (std::abs(a - b) <= consistency * std::min(a, b)) {
      first[p] = 0.5f * (a + b);
    } else {
      first[p] = 0;
      ++inconsistent;
    }
  }
  return inconsistent;
}

void keep_depths_on_facing_surfaces(std::vector<float>& depth, const CameraIntrinsics& intrinsics,
                                    const StereoConfig& config, StereoStatistics& stats) {
  if (!(config.max_incidence < std::numbers::pi / 2) && !config.drop_unsupported) return;
  const std::vector<float> angles = incidence_angles(depth, intrinsics, config.surface);
  for (std::size_t p = 0; p < depth.size(); ++p) {
    if (!(depth[p] > 0)) continue;
    if (angles[p] > config.max_incidence) {
      depth[p] = 0;
      ++stats.pixels_grazing;
    } else if (angles[p] < 0 && config.drop_unsupported) {
      depth[p] = 0;
      ++stats.pixels_unsupported;
    }
  }
}

StereoPipeline::StereoPipeline(const StereoConfig& config)
    : config_(config),
      buffer_(config.keyframes),
      matcher_(config.matching, config.depth_range),
      second_matcher_(config.matching, config.depth_range) {
  if (!(config.consistency > 0)) throw std::invalid_argument("StereoPipeline: consistency must be positive");
  if (!(config.max_incidence > 0 && config.max_incidence <= std::numbers::pi / 2)) {
    throw std::invalid_argument("StereoPipeline: max_incidence must lie in (0, π/2]");
  }
  if (config.pairs.max_sources < 1 || config.pairs.max_sources > 2) {
    throw std::invalid_argument("StereoPipeline: one or two sources per reference");
  }
}

std::vector<RgbdFrame> StereoPipeline::process(double time, std::vector<CameraImage> images,
                                               const ModelDepthPrior& prior) {
  std::vector<long> new_keyframes;
  for (std::size_t i = 0; i < images.size(); ++i) {
    ++stats_.images;
    if (const auto id = buffer_.offer(int(i), time, std::move(images[i]))) new_keyframes.push_back(*id);
  }
  stats_.keyframes += long(new_keyframes.size());

  std::vector<RgbdFrame> frames;
  for (const long id : new_keyframes) {
    const Keyframe* reference = buffer_.find(id);
    if (!reference) continue;  // dropped by the history bound within this capture
    const auto start = std::chrono::steady_clock::now();
    const CameraImage& image = reference->image;
    const DepthPrior expected = prior.estimate(image.intrinsics, image.pose);
    const std::vector<const Keyframe*> sources = select_sources(buffer_, *reference, expected, config_.pairs);
    if (sources.empty()) continue;
    if (sources.size() > 1) {
      // The two pairs share nothing but their inputs; their serial parts (rectification, speckle
      // filter, triangulation) overlap when a core is free.
      tbb::parallel_invoke([&] { matcher_.match(image, sources[0]->image, expected, first_); },
                           [&] { second_matcher_.match(image, sources[1]->image, expected, second_); });
      stats_.pixels_inconsistent += combine_sources(first_, second_, config_.consistency);
    } else {
      matcher_.match(image, sources[0]->image, expected, first_);
    }
    keep_depths_on_facing_surfaces(first_, image.intrinsics, config_, stats_);
    stats_.pairs_matched += long(sources.size());
    ++stats_.references_fused;
    stats_.model_priors += expected.from_model;
    stats_.pixels_with_depth += std::count_if(first_.begin(), first_.end(), [](float z) { return z > 0; });
    frames.push_back({.intrinsics = image.intrinsics, .pose = image.pose, .depth = first_, .rgb = image.rgb});
    match_ms_.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  return frames;
}

}  // namespace stealthcov::recon
