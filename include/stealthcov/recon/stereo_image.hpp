#pragma once
// Image formation for the stereo pipeline: the renderer's RGB of the textured scene, turned into
// the grey image a camera would deliver (optional optical blur, then seeded sensor noise).
//
// CameraImage carries no depth: whatever the stereo pipeline knows of the geometry it measures
// from these images and their poses. The renderer's depth goes to the scorer only.
#include <cstdint>
#include <span>
#include <vector>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

// One camera image as the stereo pipeline sees it. grey[v * width + u] is 8-bit luminance, rgb
// (3 bytes per pixel, row-major) the colour the model is painted with.
struct CameraImage {
  CameraIntrinsics intrinsics;
  CameraPose pose;
  std::vector<std::uint8_t> grey;
  std::vector<std::uint8_t> rgb;
};

struct ImageFormationParams {
  double noise_sigma = 3.0;  // grey levels, standard deviation of the additive Gaussian sensor noise
  double blur_sigma = 0.0;   // pixels, Gaussian optical blur before the noise; 0 = none
  std::uint64_t seed = 0;
};

// Deterministic: the k-th image formed draws its noise from a generator seeded from (seed, k).
class ImageFormation {
 public:
  // Throws std::invalid_argument for a negative or non-finite sigma.
  explicit ImageFormation(const ImageFormationParams& params);

  // rgb holds width × height × 3 bytes of the intrinsics; throws std::invalid_argument otherwise.
  CameraImage form(const CameraIntrinsics& intrinsics, const CameraPose& pose, std::span<const std::uint8_t> rgb);

  const ImageFormationParams& params() const { return params_; }

 private:
  ImageFormationParams params_;
  std::uint64_t images_ = 0;  // images formed so far
};

}  // namespace stealthcov::recon
