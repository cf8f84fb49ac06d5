// The stereo pipeline of reconstruction.mode: rgb_stereo (stereo*.hpp): rectification, matching
// on a textured plane, pair selection, keyframes, and depth accuracy per object in the paper room.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/stereo.hpp"

namespace sr = stealthcov::recon;

namespace {

constexpr double kPi = std::numbers::pi;
const std::filesystem::path kRoomYaml = std::filesystem::path(STEALTHCOV_SCENE_DIR) / "paper_room.yaml";

// A camera at `position` looking along `forward`, its image x axis along `right` (made orthogonal).
sr::CameraPose look(const Eigen::Vector3d& position, const Eigen::Vector3d& forward, const Eigen::Vector3d& right) {
  const Eigen::Vector3d z = forward.normalized();
  const Eigen::Vector3d x = (right - right.dot(z) * z).normalized();
  sr::CameraPose pose;
  pose.world_from_camera.linear() << x, z.cross(x), z;
  pose.world_from_camera.translation() = position;
  return pose;
}

sr::CameraPose moved(const sr::CameraPose& pose, const Eigen::Vector3d& camera_offset,
                     const Eigen::AngleAxisd& camera_turn = Eigen::AngleAxisd(0, Eigen::Vector3d::UnitX())) {
  sr::CameraPose out = pose;
  out.world_from_camera.translation() += pose.world_from_camera.linear() * camera_offset;
  out.world_from_camera.linear() = pose.world_from_camera.linear() * camera_turn.toRotationMatrix();
  return out;
}

// A 12 m square fabric-textured slab whose top face is the plane z = 0.
sr::Scene textured_plane() {
  sr::SceneConfig config;
  config.furniture_min = {-10, -10};
  config.furniture_max = {10, 10};
  config.materials.push_back({.name = "speckle", .texture = sr::TextureKind::fabric, .color = {0.9f, 0.8f, 0.7f},
                              .color2 = {0.2f, 0.2f, 0.25f}, .scale = 0.04f});
  sr::SceneObjectConfig plane{.name = "plane", .kind = sr::ObjectKind::structure};
  plane.boxes.push_back({.centre = {0, 0, -0.05}, .size = {12, 12, 0.1}, .material = "speckle"});
  config.objects.push_back(plane);
  return sr::Scene::from_config(config);
}

sr::DepthPrior flight_geometry_prior(const sr::CameraIntrinsics& k, const sr::CameraPose& pose) {
  const sr::ModelDepthPrior prior{sr::DepthRangeParams{}};
  return prior.estimate(k, pose);
}

// The median and the 95th percentile of |values|.
std::pair<double, double> median_and_p95(std::vector<double> values) {
  for (double& v : values) v = std::abs(v);
  std::sort(values.begin(), values.end());
  return {values[values.size() / 2], values[values.size() * 95 / 100]};
}

}  // namespace

// --- rectification ----------------------------------------------------------------------------

struct RectificationCase {
  std::string name;
  Eigen::Vector3d offset;  // source centre in the reference camera frame
  Eigen::AngleAxisd turn;  // source orientation relative to the reference
  bool transposed, mirrored;
};
void PrintTo(const RectificationCase& c, std::ostream* out) { *out << c.name; }

class RectificationRoundTrip : public ::testing::TestWithParam<RectificationCase> {};

// Points seen by both cameras land on one canonical row, the reference to the right of the
// source by the disparity focal·baseline/depth, whose depth is the point's; the maps invert.
TEST_P(RectificationRoundTrip, RowsAlignDisparityGivesDepthAndMapsInvert) {
  const RectificationCase& c = GetParam();
  const sr::CameraIntrinsics k = sr::default_intrinsics();
  const sr::CameraPose reference = look({0.3, -0.2, 2.2}, {0.2, 0.3, -1.0}, {1, 0, 0});
  const sr::CameraPose source = moved(reference, c.offset, c.turn);
  const sr::Rectification rect = sr::rectify(k, reference, source);
  EXPECT_EQ(rect.transposed, c.transposed);
  EXPECT_EQ(rect.mirrored, c.mirrored);
  EXPECT_NEAR(rect.baseline, c.offset.norm(), 1e-9);

  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> pixel(0.1, 0.9), depth(1.0, 4.0);
  int checked = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector2d ref_pixel(pixel(rng) * k.width, pixel(rng) * k.height);
    const double z = depth(rng);
    const Eigen::Vector3d world =
        reference.world_from_camera * Eigen::Vector3d(z * (ref_pixel.x() - k.cx) / k.fx, z * (ref_pixel.y() - k.cy) / k.fy, z);
    const Eigen::Vector3d in_source = source.world_from_camera.inverse() * world;
    if (in_source.z() <= 0.1) continue;
    const Eigen::Vector2d src_pixel(k.fx * in_source.x() / in_source.z() + k.cx, k.fy * in_source.y() / in_source.z() + k.cy);
    const Eigen::Vector2d a = rect.canonical_from_original(false, ref_pixel, k);
    const Eigen::Vector2d b = rect.canonical_from_original(true, src_pixel, k);
    EXPECT_NEAR(a.y(), b.y(), 1e-6) << c.name;
    const double disparity = a.x() - b.x();
    ASSERT_GT(disparity, 0) << c.name;
    EXPECT_NEAR(rect.reference_depth(a, disparity), z, 1e-6 * z) << c.name;
    EXPECT_LT((rect.original_from_canonical(false, a, k) - ref_pixel).norm(), 1e-6) << c.name;
    EXPECT_LT((rect.original_from_canonical(true, b, k) - src_pixel).norm(), 1e-6) << c.name;
    ++checked;
  }
  EXPECT_GT(checked, 300) << c.name;
}

INSTANTIATE_TEST_SUITE_P(
    Pairs, RectificationRoundTrip,
    ::testing::Values(
        RectificationCase{"sideways", {0.25, 0, 0}, Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()), false, false},
        RectificationCase{"vertical", {0, 0.25, 0.02}, Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()), true, false},
        RectificationCase{"rotated", {0.2, 0.08, -0.05}, Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()),
                          false, false},
        RectificationCase{"flipped", {-0.25, 0.03, 0}, Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()), false, true},
        RectificationCase{"vertical_flipped", {0.02, -0.25, 0}, Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()), true,
                          true}),
    [](const auto& info) { return info.param.name; });

// --- matching on a textured plane ---------------------------------------------------------------

class TexturedPlanePair : public ::testing::TestWithParam<RectificationCase> {};

// A camera 2 m above a textured plane and a source at baseline/depth 0.12 in the case's
// direction: SGBM's disparity is within 1 px of the true one nearly everywhere, and the depth
// within the error that a quarter pixel of disparity gives at the median.
TEST_P(TexturedPlanePair, DisparityWithinAPixelAndDepthWithinItsExpectedError) {
  const RectificationCase& c = GetParam();
  const sr::Scene scene = textured_plane();
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const sr::CameraIntrinsics k = renderer.intrinsics();
  const sr::CameraPose reference = look({0, 0, 2.0}, {0, 0, -1}, {1, 0, 0});
  const sr::CameraPose source = moved(reference, c.offset, c.turn);
  sr::ImageFormation formation(sr::ImageFormationParams{.noise_sigma = 3, .seed = 1});
  const sr::CameraImage ref_image = formation.form(k, reference, renderer.render(reference).frame.rgb);
  const std::vector<float> truth = renderer.render(reference).frame.depth;
  const sr::CameraImage src_image = formation.form(k, source, renderer.render(source).frame.rgb);

  sr::StereoMatcher matcher(sr::MatchingParams{}, sr::DepthRangeParams{});
  std::vector<float> depth;
  const sr::MatchStatistics stats = matcher.match(ref_image, src_image, flight_geometry_prior(k, reference), depth);
  const sr::Rectification rect = sr::rectify(k, reference, source);

  std::vector<double> disparity_error, depth_error;
  for (std::size_t p = 0; p < depth.size(); ++p) {
    if (depth[p] <= 0) continue;
    ASSERT_GT(truth[p], 0);
    // Disparity ∝ 1/depth along a pixel's ray: the error in disparity of the estimate.
    const double true_disparity = rect.focal * rect.baseline / truth[p];
    disparity_error.push_back(true_disparity * (truth[p] / depth[p] - 1.0));
    depth_error.push_back(depth[p] - truth[p]);
  }
  const double valid = double(depth_error.size()) / double(depth.size());
  EXPECT_GT(valid, 0.6) << c.name << ": " << stats.pixels_with_depth << " pixels";
  ASSERT_FALSE(depth_error.empty());
  const auto [median_disparity, p95_disparity] = median_and_p95(disparity_error);
  EXPECT_LT(p95_disparity, 1.0) << c.name;
  const double z = 2.0;
  const double quarter_pixel_error = z * z / (rect.focal * rect.baseline) * 0.25;
  EXPECT_LT(median_and_p95(depth_error).first, quarter_pixel_error) << c.name;
  EXPECT_LT(median_disparity, 0.25) << c.name;
}

INSTANTIATE_TEST_SUITE_P(
    Pairs, TexturedPlanePair,
    ::testing::Values(
        RectificationCase{"sideways", {0.24, 0, 0}, Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()), false, false},
        RectificationCase{"vertical", {0, 0.24, 0}, Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()), true, false},
        RectificationCase{"rotated", {0.2, 0.1, 0.03}, Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 3).normalized()),
                          false, false},
        RectificationCase{"flipped", {-0.24, 0, 0}, Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()), false, true}),
    [](const auto& info) { return info.param.name; });
