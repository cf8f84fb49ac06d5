#include "stealthcov/recon/stereo_matching.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "opencv.hpp"

namespace stealthcov::recon {
namespace {

// OpenCV puts pixel centres at integer coordinates, CameraIntrinsics at half-integers.
cv::Matx33d opencv_camera_matrix(const CameraIntrinsics& k) {
  return {k.fx, 0, k.cx - 0.5, 0, k.fy, k.cy - 0.5, 0, 0, 1};
}

Eigen::Matrix3d to_eigen(const cv::Mat& m) {
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m.at<double>(r, c);
  return e;
}

bool inside(const Eigen::Vector2d& p, double width, double height) {
  return p.x() >= 0 && p.x() < width && p.y() >= 0 && p.y() < height;
}

}  // namespace

Eigen::Vector2d Rectification::canonical_from_original(bool source, const Eigen::Vector2d& pixel,
                                                       const CameraIntrinsics& k) const {
  const Eigen::Vector3d ray((pixel.x() - k.cx) / k.fx, (pixel.y() - k.cy) / k.fy, 1.0);
  const Eigen::Vector3d r = (source ? source_rotation : reference_rotation) * ray;
  Eigen::Vector2d rectified = focal * r.head<2>() / r.z() + principal_point;
  if (transposed) rectified = rectified.reverse().eval();
  if (mirrored) rectified.x() = width - rectified.x();
  return rectified;
}

Eigen::Vector2d Rectification::original_from_canonical(bool source, const Eigen::Vector2d& pixel,
                                                       const CameraIntrinsics& k) const {
  Eigen::Vector2d rectified = pixel;
  if (mirrored) rectified.x() = width - rectified.x();
  if (transposed) rectified = rectified.reverse().eval();
  const Eigen::Vector2d ratio = (rectified - principal_point) / focal;
  const Eigen::Vector3d c = (source ? source_rotation : reference_rotation).transpose() * ratio.homogeneous();
  return {k.fx * c.x() / c.z() + k.cx, k.fy * c.y() / c.z() + k.cy};
}

double Rectification::reference_depth(const Eigen::Vector2d& pixel, double disparity) const {
  Eigen::Vector2d rectified = pixel;
  if (mirrored) rectified.x() = width - rectified.x();
  if (transposed) rectified = rectified.reverse().eval();
  const double z = focal * baseline / disparity;
  const Eigen::Vector3d point = z * ((rectified - principal_point) / focal).homogeneous();
  return (reference_rotation.transpose() * point).z();
}

Rectification rectify(const CameraIntrinsics& intrinsics, const CameraPose& reference, const CameraPose& source) {
  const Eigen::Isometry3d source_from_reference = source.world_from_camera.inverse() * reference.world_from_camera;
  if (!(source_from_reference.translation().norm() > 1e-9)) {
    throw std::invalid_argument("rectify: the two camera centres coincide");
  }
  cv::Matx33d rotation;
  cv::Vec3d translation;
  for (int r = 0; r < 3; ++r) {
    translation[r] = source_from_reference.translation()[r];
    for (int c = 0; c < 3; ++c) rotation(r, c) = source_from_reference.linear()(r, c);
  }
  const cv::Matx33d k = opencv_camera_matrix(intrinsics);
  const cv::Size size(intrinsics.width, intrinsics.height);
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(k, cv::noArray(), k, cv::noArray(), size, rotation, translation, r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, -1, size);
  Rectification rect;
  rect.reference_rotation = to_eigen(r1);
  rect.source_rotation = to_eigen(r2);
  rect.focal = p1.at<double>(0, 0);
  rect.principal_point = {p1.at<double>(0, 2) + 0.5, p1.at<double>(1, 2) + 0.5};
  const double tx = p2.at<double>(0, 3), ty = p2.at<double>(1, 3);
  rect.transposed = std::abs(ty) > std::abs(tx);
  const double offset = (rect.transposed ? ty : tx) / rect.focal;  // source centre along the baseline axis, negated
  rect.baseline = std::abs(offset);
  rect.mirrored = offset > 0;
  rect.width = rect.transposed ? intrinsics.height : intrinsics.width;
  rect.height = rect.transposed ? intrinsics.width : intrinsics.height;
  return rect;
}

struct StereoMatcher::Buffers {
  cv::Ptr<cv::StereoSGBM> sgbm;
  cv::Mat map1, map2, rectified_ref, rectified_src, left, right, padded_left, padded_right, disparity;
  cv::Mat signal, mean, mean_square;
};

StereoMatcher::StereoMatcher(const MatchingParams& params, const DepthRangeParams& depth_range)
    : params_(params), depth_range_(depth_range), buffers_(std::make_unique<Buffers>()) {
  if (params.block_size < 1 || params.block_size % 2 == 0 || params.block_size > 11) {
    throw std::invalid_argument("StereoMatcher: block_size must be odd, in [1, 11]");
  }
  if (params.max_disparities < 16 || params.max_disparities % 16 != 0) {
    throw std::invalid_argument("StereoMatcher: max_disparities must be a positive multiple of 16");
  }
  const int block_area = params.block_size * params.block_size;
  const int p1 = params.p1 > 0 ? params.p1 : 8 * block_area;
  const int p2 = params.p2 > 0 ? params.p2 : 32 * block_area;
  if (p2 <= p1) throw std::invalid_argument("StereoMatcher: p2 must exceed p1");
  buffers_->sgbm = cv::StereoSGBM::create(0, 16, params.block_size, p1, p2, params.left_right_tolerance,
                                          params.pre_filter_cap, params.uniqueness, params.speckle_window,
                                          params.speckle_range, cv::StereoSGBM::MODE_SGBM_3WAY);
}

StereoMatcher::~StereoMatcher() = default;

MatchStatistics StereoMatcher::match(const CameraImage& reference, const CameraImage& source, const DepthPrior& prior,
                                     std::vector<float>& depth) {
  const CameraIntrinsics& k = reference.intrinsics;
  Buffers& b = *buffers_;
  const Rectification rect = rectify(k, reference.pose, source.pose);
  const cv::Size size(k.width, k.height);
  const cv::Matx33d camera = opencv_camera_matrix(k);

  // Rectify, then turn the pair into a horizontal rig with the reference on the left.
  auto rectify_image = [&](const CameraImage& image, const Eigen::Matrix3d& rotation, cv::Mat& out) {
    cv::Matx33d r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = rotation(i, j);
    const cv::Matx33d projection(rect.focal, 0, rect.principal_point.x() - 0.5, 0, rect.focal,
                                 rect.principal_point.y() - 0.5, 0, 0, 1);
    cv::initUndistortRectifyMap(camera, cv::noArray(), r, projection, size, CV_16SC2, b.map1, b.map2);
    const cv::Mat grey(k.height, k.width, CV_8U, const_cast<std::uint8_t*>(image.grey.data()));
    cv::remap(grey, out, b.map1, b.map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    if (rect.transposed) cv::transpose(out, out);
    if (rect.mirrored) cv::flip(out, out, 1);
  };
  rectify_image(reference, rect.reference_rotation, b.left);
  rectify_image(source, rect.source_rotation, b.right);

  // Disparity range: the prior's nearest and farthest points in the rectified reference frame.
  const Eigen::Isometry3d reference_from_world = reference.pose.world_from_camera.inverse();
  double lowest = std::numeric_limits<double>::infinity(), highest = 0;
  auto disparity_of = [&](const Eigen::Vector3d& world) {
    const double z = (rect.reference_rotation * (reference_from_world * world)).z();
    return z > 0 ? rect.focal * rect.baseline / z : std::numeric_limits<double>::quiet_NaN();
  };
  for (std::size_t r = 0; r < prior.nearest.size(); ++r) {
    const double near = disparity_of(prior.nearest[r]), far = disparity_of(prior.farthest[r]);
    if (std::isfinite(near)) highest = std::max(highest, near);
    if (std::isfinite(far)) lowest = std::min(lowest, far);
  }
  MatchStatistics stats;
  depth.assign(std::size_t(k.width) * std::size_t(k.height), 0.0f);
  if (!(highest > 0) || !std::isfinite(lowest)) return stats;
  stats.min_disparity = std::max(0, int(std::floor(lowest)) - 1);
  stats.num_disparities =
      std::clamp((int(std::ceil(highest)) + 2 - stats.min_disparity + 15) / 16 * 16, 16, params_.max_disparities);
  // SGBM leaves the first min_disparity + num_disparities columns of its left image unmatched;
  // reference columns left of min_disparity cannot match inside the source anyway.
  const int pad = stats.num_disparities;

  cv::copyMakeBorder(b.left, b.padded_left, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::copyMakeBorder(b.right, b.padded_right, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  b.sgbm->setMinDisparity(stats.min_disparity);
  b.sgbm->setNumDisparities(stats.num_disparities);
  b.sgbm->compute(b.padded_left, b.padded_right, b.disparity);

  // Texture: the local variance of the reference less the sensor noise's.
  b.left.convertTo(b.signal, CV_32F);
  const cv::Size window(params_.block_size, params_.block_size);
  cv::boxFilter(b.signal, b.mean, CV_32F, window);
  cv::sqrBoxFilter(b.signal, b.mean_square, CV_32F, window);
  const auto min_variance = float(params_.texture_threshold * params_.texture_threshold +
                                  params_.noise_sigma * params_.noise_sigma);

  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector2d c = rect.canonical_from_original(false, {u + 0.5, v + 0.5}, k);
      if (!inside(c, rect.width, rect.height)) continue;
      const int x = int(c.x()), y = int(c.y());
      const float m = b.mean.at<float>(y, x);
      if (b.mean_square.at<float>(y, x) - m * m < min_variance) continue;
      const short fixed = b.disparity.at<short>(y, x + pad);
      if (fixed < 16 * stats.min_disparity) continue;  // SGBM's mark for "no match"
      const double d = fixed / 16.0;
      // The match must lie inside the source image, not in the padding or the black border of
      // its rectified image.
      if (!inside(rect.original_from_canonical(true, {c.x() - d, c.y()}, k), k.width, k.height)) continue;
      const double z = rect.reference_depth(c, d);
      if (z < depth_range_.min_depth || z > depth_range_.max_depth) continue;
      // Along the rectified axis depth is focal·baseline/d, so δz = z·δd/d (near enough off it).
      if (params_.max_depth_error > 0 && z * MatchingParams::kDisparityUncertainty > params_.max_depth_error * d) continue;
      depth[std::size_t(v) * std::size_t(k.width) + std::size_t(u)] = float(z);
      ++stats.pixels_with_depth;
    }
  }
  return stats;
}

}  // namespace stealthcov::recon
