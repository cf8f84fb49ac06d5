#include "stealthcov/recon/depth_noise.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace stealthcov::recon {
namespace {

double incidence_angle(float cos_incidence) { return std::acos(std::clamp(cos_incidence, 0.0f, 1.0f)); }

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace

DepthNoise::DepthNoise(const DepthNoiseParams& params) : params_(params) {
  if (!(params.dropout_angle > 0.0 && params.dropout_angle < 0.5 * std::numbers::pi)) {
    throw std::invalid_argument("DepthNoise: dropout_angle must lie in (0, pi/2)");
  }
}

double DepthNoise::axial_sigma(double z, double theta) {
  const double ratio = theta / (0.5 * std::numbers::pi - theta);
  return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4) + 0.0001 / std::sqrt(z) * ratio * ratio;
}

double DepthNoise::lateral_sigma_px(double theta) { return 0.8 + 0.035 * theta / (0.5 * std::numbers::pi - theta); }

void DepthNoise::apply(const CameraIntrinsics& intrinsics, std::span<const float> depth,
                       std::span<const float> cos_incidence, std::span<float> noisy_depth) {
  const int width = intrinsics.width, height = intrinsics.height;
  const auto pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (depth.size() != pixels || cos_incidence.size() != pixels || noisy_depth.size() != pixels) {
    throw std::invalid_argument("DepthNoise::apply: buffers must hold width × height values");
  }
  if (depth.data() == noisy_depth.data()) throw std::invalid_argument("DepthNoise::apply: noisy_depth aliases depth");
  if (params_.mode == DepthNoiseMode::none) {
    std::copy(depth.begin(), depth.end(), noisy_depth.begin());
    return;
  }

  const std::uint64_t frame_seed = splitmix64(splitmix64(params_.seed) + frame_++);
  tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
    for (int v = rows.begin(); v != rows.end(); ++v) {
      std::mt19937_64 rng(splitmix64(frame_seed + static_cast<std::uint64_t>(v)));
      std::normal_distribution<float> normal;
      for (int u = 0; u < width; ++u) {
        const std::size_t pixel = static_cast<std::size_t>(v) * static_cast<std::size_t>(width) + static_cast<std::size_t>(u);
        const float n_u = normal(rng), n_v = normal(rng), n_z = normal(rng);
        std::size_t source = pixel;
        if (params_.lateral) {
          // Misses (θ = π/2) and grazing pixels use σ_L at the dropout angle instead of a divergent one.
          const double sigma = lateral_sigma_px(std::min(incidence_angle(cos_incidence[pixel]), params_.dropout_angle));
          const auto su = std::clamp(std::lround(u + sigma * n_u), 0L, static_cast<long>(width - 1));
          const auto sv = std::clamp(std::lround(v + sigma * n_v), 0L, static_cast<long>(height - 1));
          source = static_cast<std::size_t>(sv) * static_cast<std::size_t>(width) + static_cast<std::size_t>(su);
        }
        const double z = depth[source];
        const double theta = incidence_angle(cos_incidence[source]);
        if (!(z > 0.0) || theta > params_.dropout_angle) {
          noisy_depth[pixel] = 0.0f;
          continue;
        }
        const double noisy = params_.axial ? z + axial_sigma(z, theta) * n_z : z;
        noisy_depth[pixel] = noisy > 0.0 ? static_cast<float>(noisy) : 0.0f;
      }
    }
  });
}

}  // namespace stealthcov::recon
