#include "stealthcov/recon/stereo_incidence.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include "opencv.hpp"

namespace stealthcov::recon {

std::vector<float> incidence_angles(const std::vector<float>& depth, const CameraIntrinsics& k,
                                    const IncidenceParams& params) {
  if (depth.size() != std::size_t(k.width) * std::size_t(k.height)) {
    throw std::invalid_argument("incidence_angles: the depth map's size does not match the intrinsics");
  }
  if (params.window < 3 || params.window % 2 == 0) {
    throw std::invalid_argument("incidence_angles: the window must be an odd number of pixels, at least 3");
  }
  // Per pixel with a depth: 1, x, y, x², xy, y², w, xw, yw with (x, y) its ray's coordinates and w
  // its inverse depth; summed over each window, they give the least-squares plane w = α + βx + γy.
  // The image is fitted in strips of rows, each with the half window of rows around it: a strip's
  // sums need nothing outside it, so strips run in parallel, and their size is fixed, so the result
  // does not depend on the thread count.
  enum { kCount, kX, kY, kXX, kXY, kYY, kW, kXW, kYW, kTerms };
  constexpr int kStripRows = 16;
  const int half = params.window / 2;
  const cv::Size window(params.window, params.window);
  // A full window's spread of x and y: the determinant of its centred moments is the reference for
  // "too near a line".
  const double side_moment = (double(params.window) * params.window - 1) / 12.0;
  const double full = double(params.window) * params.window;
  const double full_determinant = (full * side_moment / (k.fx * k.fx)) * (full * side_moment / (k.fy * k.fy));
  std::vector<float> angles(depth.size(), -1.0f);
  const int strips = (k.height + kStripRows - 1) / kStripRows;
  tbb::parallel_for(0, strips, [&](int strip) {
    const int first = strip * kStripRows, last = std::min(k.height, first + kStripRows);
    const int top = std::max(0, first - half), bottom = std::min(k.height, last + half);
    std::array<cv::Mat, kTerms> terms;
    for (cv::Mat& t : terms) t = cv::Mat::zeros(bottom - top, k.width, CV_64F);
    for (int v = top; v < bottom; ++v) {
      const double y = (v + 0.5 - k.cy) / k.fy;
      std::array<double*, kTerms> row;
      for (int t = 0; t < kTerms; ++t) row[std::size_t(t)] = terms[std::size_t(t)].ptr<double>(v - top);
      for (int u = 0; u < k.width; ++u) {
        const float z = depth[std::size_t(v) * std::size_t(k.width) + std::size_t(u)];
        if (!(z > 0) || !std::isfinite(z)) continue;
        const double x = (u + 0.5 - k.cx) / k.fx, w = 1.0 / z;
        const std::array<double, kTerms> values = {1, x, y, x * x, x * y, y * y, w, x * w, y * w};
        for (int t = 0; t < kTerms; ++t) row[std::size_t(t)][u] = values[std::size_t(t)];
      }
    }
    // Zeros outside the strip's rows are wrong only for the halo's own rows, which are not judged.
    for (cv::Mat& t : terms) {
      cv::boxFilter(t, t, CV_64F, window, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
    }
    for (int v = first; v < last; ++v) {
      const double y = (v + 0.5 - k.cy) / k.fy;
      std::array<const double*, kTerms> row;
      for (int t = 0; t < kTerms; ++t) row[std::size_t(t)] = terms[std::size_t(t)].ptr<double>(v - top);
      for (int u = 0; u < k.width; ++u) {
        const std::size_t p = std::size_t(v) * std::size_t(k.width) + std::size_t(u);
        if (!(depth[p] > 0) || !std::isfinite(depth[p])) continue;
        auto sum = [&](int t) { return row[std::size_t(t)][u]; };
        const double n = sum(kCount);
        if (n < params.min_fill * full) continue;
        const double mx = sum(kX) / n, my = sum(kY) / n, mw = sum(kW) / n;
        const double cxx = sum(kXX) - n * mx * mx, cxy = sum(kXY) - n * mx * my, cyy = sum(kYY) - n * my * my;
        const double cxw = sum(kXW) - n * mx * mw, cyw = sum(kYW) - n * my * mw;
        const double determinant = cxx * cyy - cxy * cxy;
        if (!(determinant > 0.1 * full_determinant)) continue;
        const double beta = (cyy * cxw - cxy * cyw) / determinant, gamma = (cxx * cyw - cxy * cxw) / determinant;
        const double alpha = mw - beta * mx - gamma * my;
        const double x = (u + 0.5 - k.cx) / k.fx;
        const double normal_norm = std::sqrt(alpha * alpha + beta * beta + gamma * gamma);
        const double ray_norm = std::sqrt(x * x + y * y + 1);
        const double cosine = std::abs(alpha + beta * x + gamma * y) / (normal_norm * ray_norm);
        angles[p] = float(std::acos(std::min(1.0, cosine)));
      }
    }
  });
  return angles;
}

}  // namespace stealthcov::recon
