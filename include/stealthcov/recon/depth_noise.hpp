#pragma once
// Depth sensor noise of Nguyen, Izadi and Lovell (2012), "Modeling Kinect sensor noise for improved
// 3D reconstruction and tracking", with dropouts at grazing angles.
#include <cstdint>
#include <numbers>
#include <span>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

enum class DepthNoiseMode {
  none,        // the output is the input depth, bit for bit
  nguyen2012,  // axial and lateral noise plus grazing-angle dropouts
};

struct DepthNoiseParams {
  DepthNoiseMode mode = DepthNoiseMode::nguyen2012;
  bool axial = true;    // add N(0, σ_z²) to each depth
  bool lateral = true;  // read each pixel's depth from a position jittered by N(0, σ_L²) pixels
  double dropout_angle = 80.0 * std::numbers::pi / 180.0;  // θ above this gives no measurement; in (0, π/2)
  std::uint64_t seed = 0;
};

// θ is the angle between the pixel ray and the surface normal.
//
// Deterministic: image row v of the k-th frame passed to apply() draws from its own std::mt19937_64
// seeded from (seed, k, v), so the rows run in parallel and a sequence of frames is reproducible
// from the seed whatever the thread count. Every pixel draws three normals whatever it shows.
//
// Lateral noise resamples the clean depth image: pixel (u, v) takes the depth, angle and validity
// of pixel (round(u + σ_L·n_u), round(v + σ_L·n_v)), clamped to the image, with σ_L evaluated at
// (u, v) and n_u, n_v standard normal. Nearest-neighbour resampling moves depth edges by whole
// pixels without inventing depths between foreground and background. Axial noise and the dropout
// test then use the depth and angle of the resampled pixel.
class DepthNoise {
 public:
  explicit DepthNoise(const DepthNoiseParams& params);

  // noisy_depth = noise applied to depth (z-depth in metres, 0 = no measurement); cos_incidence is
  // cos θ per pixel. All spans hold width × height values; noisy_depth must not alias depth.
  // Noisy depths that would be ≤ 0 become 0.
  void apply(const CameraIntrinsics& intrinsics, std::span<const float> depth, std::span<const float> cos_incidence,
             std::span<float> noisy_depth);

  const DepthNoiseParams& params() const { return params_; }

  static double axial_sigma(double z, double theta);  // metres
  static double lateral_sigma_px(double theta);      // pixels

 private:
  DepthNoiseParams params_;
  std::uint64_t frame_ = 0;  // frames noised so far
};

}  // namespace stealthcov::recon
