#include "stealthcov/recon/stereo_image.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "opencv.hpp"

namespace stealthcov::recon {

ImageFormation::ImageFormation(const ImageFormationParams& params) : params_(params) {
  if (!(params.noise_sigma >= 0.0) || !std::isfinite(params.noise_sigma) || !(params.blur_sigma >= 0.0) ||
      !std::isfinite(params.blur_sigma)) {
    throw std::invalid_argument("ImageFormation: noise_sigma and blur_sigma must be finite and >= 0");
  }
}

CameraImage ImageFormation::form(const CameraIntrinsics& intrinsics, const CameraPose& pose,
                                 std::span<const std::uint8_t> rgb) {
  const std::size_t pixels = std::size_t(intrinsics.width) * std::size_t(intrinsics.height);
  if (rgb.size() != 3 * pixels) {
    throw std::invalid_argument("ImageFormation::form: " + std::to_string(rgb.size()) + " RGB bytes for a " +
                                std::to_string(intrinsics.width) + "x" + std::to_string(intrinsics.height) +
                                " image");
  }
  CameraImage image{.intrinsics = intrinsics, .pose = pose, .rgb = {rgb.begin(), rgb.end()}};
  const cv::Mat colour(intrinsics.height, intrinsics.width, CV_8UC3, const_cast<std::uint8_t*>(rgb.data()));
  cv::Mat luminance;
  cv::cvtColor(colour, luminance, cv::COLOR_RGB2GRAY);
  cv::Mat signal;
  luminance.convertTo(signal, CV_32F);
  if (params_.blur_sigma > 0.0) cv::GaussianBlur(signal, signal, cv::Size(), params_.blur_sigma);

  std::mt19937_64 generator(params_.seed * 0x9E3779B97F4A7C15ull + images_++);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(params_.noise_sigma));
  image.grey.resize(pixels);
  const auto* value = signal.ptr<float>();
  for (std::size_t p = 0; p < pixels; ++p) {
    const float noisy = value[p] + (params_.noise_sigma > 0.0 ? noise(generator) : 0.0f);
    image.grey[p] = static_cast<std::uint8_t>(std::clamp(std::lround(noisy), 0l, 255l));
  }
  return image;
}

}  // namespace stealthcov::recon
