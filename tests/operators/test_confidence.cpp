// The confidence model's cues on synthetic depth frames: a floor seen from one or from many
// directions, and a wrong match floating above it. No scene is involved: the frames are built by
// hand and fused, as an operator's view of the volume would be.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "stealthcov/operators/patch_scoring.hpp"

namespace stealthcov::operators {
namespace {

// A horizontal square, centre (x, y, z), edge `size`.
struct Square {
  Vector3 centre;
  double size;
};

constexpr double kFloorHalfEdge = 1.5;  // the floor is [-1.5, 1.5]² at z = 0

recon::CameraIntrinsics camera() {
  return recon::CameraIntrinsics::from_horizontal_fov(160, 120, 87.0 * std::numbers::pi / 180.0);
}

// A camera at `position` aimed at `target`.
recon::CameraPose looking_at(const Vector3& position, const Vector3& target) {
  const Vector3 to = target - position;
  return recon::CameraPose::from_drone_state(position, std::atan2(to.y(), to.x()),
                                             std::atan2(-to.z(), to.head<2>().norm()));
}

// The exact depth of the floor from pose; where `floater` is given, its pixels see it instead
// (a wrong match in front of the floor).
recon::RgbdFrame floor_view(const recon::CameraPose& pose, const std::optional<Square>& floater = {}) {
  const recon::CameraIntrinsics k = camera();
  recon::RgbdFrame frame{.intrinsics = k, .pose = pose};
  frame.depth.assign(std::size_t(k.width) * k.height, 0.0f);
  frame.rgb.assign(3 * frame.depth.size(), 128);
  const Vector3 origin = pose.world_from_camera.translation();
  // The ray of a pixel, scaled so that its camera-frame z is 1: the parameter is the z-depth.
  const auto depth_to_plane = [&](const Vector3& ray, double height) {
    return ray.z() < 0 ? (height - origin.z()) / ray.z() : -1.0;
  };
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Vector3 ray = pose.world_from_camera.linear() *
                          Vector3((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0);
      float& depth = frame.depth[std::size_t(v) * k.width + u];
      const double to_floor = depth_to_plane(ray, 0.0);
      const Vector3 on_floor = origin + to_floor * ray;
      if (to_floor > 0 && on_floor.head<2>().cwiseAbs().maxCoeff() <= kFloorHalfEdge) depth = float(to_floor);
      if (!floater) continue;
      const double to_floater = depth_to_plane(ray, floater->centre.z());
      const Vector3 on_floater = origin + to_floater * ray;
      if (to_floater > 0 && (on_floater - floater->centre).head<2>().cwiseAbs().maxCoeff() <= floater->size / 2) {
        depth = float(to_floater);
      }
    }
  }
  return frame;
}

// Cameras 1.5 m up, 1 m from the floor's centre, aimed at it: from one heading or from `count` around.
std::vector<recon::CameraPose> around(int count, bool spread) {
  std::vector<recon::CameraPose> poses;
  for (int k = 0; k < count; ++k) {
    const double heading = spread ? 2 * std::numbers::pi * k / count : 0.0;
    poses.push_back(looking_at(Vector3(std::cos(heading), std::sin(heading), 1.5), Vector3::Zero()));
  }
  return poses;
}

recon::TsdfFusion fused(const std::vector<recon::RgbdFrame>& frames, bool carve_free_space = true) {
  recon::TsdfFusion fusion(
      {.voxel_length = 0.02, .sdf_trunc = 0.06, .depth_max = 4.0, .carve_free_space = carve_free_space});
  for (const recon::RgbdFrame& frame : frames) fusion.integrate(frame);
  return fusion;
}

void expect_cues_in_range(const std::vector<PatchConfidence>& judged) {
  for (const PatchConfidence& j : judged) {
    for (const double cue : {j.support, j.free_space, j.spread, j.fragment, j.patch.badness}) {
      EXPECT_TRUE(cue >= 0.0 && cue <= 1.0) << cue << " at " << j.patch.centre.transpose();
    }
    EXPECT_GT(j.patch.area, 0.0);
    EXPECT_NEAR(j.patch.normal.norm(), 1.0, 1e-9);
  }
}

double badness(const PatchConfidence& j) { return j.patch.badness; }
double support(const PatchConfidence& j) { return j.support; }
double free_space(const PatchConfidence& j) { return j.free_space; }
double spread(const PatchConfidence& j) { return j.spread; }
double fragment(const PatchConfidence& j) { return j.fragment; }

// Area-weighted mean of a cue over the upward floor patches within 0.4 m of the centre.
double central_floor_mean(const std::vector<PatchConfidence>& judged, double (*cue)(const PatchConfidence&)) {
  double area = 0, sum = 0;
  for (const PatchConfidence& j : judged) {
    if (j.patch.centre.head<2>().norm() > 0.4 || std::abs(j.patch.centre.z()) > 0.05 || j.patch.normal.z() < 0.9) {
      continue;
    }
    area += j.patch.area;
    sum += j.patch.area * cue(j);
  }
  EXPECT_GT(area, 0.3) << "the centre of the floor is in the model";
  return sum / area;
}

// What the confidence model reads: each fused frame's pose and every 8th pixel's depth, as given
// (beyond depth_max too: such a view still saw free space up to there), the last kViewHistory only.
TEST(Confidence, TheVolumeKeepsTheLastFusedViewsCoarsely) {
  recon::RgbdFrame frame = floor_view(around(1, false)[0]);
  frame.depth[std::size_t(4 + 8 * 2) * 160 + 4 + 8 * 3] = 9.0f;  // sample (3, 2), beyond depth_max
  frame.depth[std::size_t(4 + 8 * 5) * 160 + 4 + 8 * 1] = std::numeric_limits<float>::quiet_NaN();
  const recon::TsdfFusion fusion = fused({frame});
  ASSERT_EQ(fusion.views().size(), 1u);
  const recon::FusedView& view = fusion.views().front();
  EXPECT_TRUE(view.pose.world_from_camera.isApprox(frame.pose.world_from_camera));
  ASSERT_EQ(view.columns, 20);
  ASSERT_EQ(view.rows, 15);
  for (int j = 0; j < view.rows; ++j) {
    for (int i = 0; i < view.columns; ++i) {
      const float given = frame.depth[std::size_t(4 + 8 * j) * 160 + 4 + 8 * i];
      EXPECT_EQ(view.sample(i, j), std::isfinite(given) ? given : 0.0f) << i << ", " << j;
    }
  }
  EXPECT_EQ(view.sample(3, 2), 9.0f);
  EXPECT_EQ(view.sample(-1, 0), 0.0f);
  EXPECT_EQ(view.sample(20, 0), 0.0f);

  // A bounded history: the oldest view goes first.
  recon::RgbdFrame tiny{.intrinsics = recon::CameraIntrinsics::from_horizontal_fov(16, 16, 1.5)};
  tiny.depth.assign(16 * 16, 0.0f);
  tiny.rgb.assign(3 * 16 * 16, 0);
  recon::TsdfFusion many;
  for (std::size_t k = 0; k <= recon::TsdfFusion::kViewHistory; ++k) {
    tiny.pose.world_from_camera.translation().x() = double(k);
    many.integrate(tiny);
  }
  ASSERT_EQ(many.views().size(), recon::TsdfFusion::kViewHistory);
  EXPECT_EQ(many.views().front().pose.world_from_camera.translation().x(), 1.0);
  many.reset();
  EXPECT_TRUE(many.views().empty());
}

TEST(Confidence, AnEmptyVolumeOrOneWithoutDepthHasNothingToJudge) {
  recon::TsdfFusion empty;
  EXPECT_TRUE(judge_model(empty).empty());
  recon::RgbdFrame holes = floor_view(around(1, false)[0]);
  std::fill(holes.depth.begin(), holes.depth.end(), 0.0f);
  const recon::TsdfFusion only_holes = fused({holes});
  EXPECT_TRUE(judge_model(only_holes).empty());
  EXPECT_EQ(only_holes.views().size(), 1u) << "the view is kept all the same";
}

// Eight views of the floor from one heading and eight from headings around it: the same TSDF weight
// at the centre, but only the spread views agree on it from different directions.
TEST(Confidence, AFloorSeenFromOneDirectionScoresWorseThanTheSameFloorSeenFromAround) {
  std::vector<recon::RgbdFrame> one_direction, from_around;
  for (const recon::CameraPose& pose : around(8, false)) one_direction.push_back(floor_view(pose));
  for (const recon::CameraPose& pose : around(8, true)) from_around.push_back(floor_view(pose));
  const std::vector<PatchConfidence> narrow = judge_model(fused(one_direction));
  const std::vector<PatchConfidence> wide = judge_model(fused(from_around));
  expect_cues_in_range(narrow);
  expect_cues_in_range(wide);

  EXPECT_NEAR(central_floor_mean(narrow, support), central_floor_mean(wide, support),
              0.01)
      << "as often seen";
  EXPECT_GT(central_floor_mean(narrow, spread), 0.95)
      << "one camera: its directions from a 40 cm patch's probes differ by 13° at most";
  EXPECT_LT(central_floor_mean(wide, spread), 0.01)
      << "headings all around at 56° of elevation: |mean direction| 0.83";
  for (const auto* judged : {&narrow, &wide}) {
    EXPECT_LT(central_floor_mean(*judged, free_space), 0.01) << "exact depth: no view sees past it";
    EXPECT_EQ(central_floor_mean(*judged, fragment), 0.0) << "one 9 m² piece";
  }
  EXPECT_GT(central_floor_mean(narrow, badness), central_floor_mean(wide, badness) + 0.1);
}

// Area-weighted mean of a cue over the patches more than 0.3 m above the floor.
double floating_mean(const std::vector<PatchConfidence>& judged, double (*cue)(const PatchConfidence&)) {
  double area = 0, sum = 0;
  for (const PatchConfidence& j : judged) {
    if (j.patch.centre.z() < 0.3) continue;
    area += j.patch.area;
    sum += j.patch.area * cue(j);
  }
  EXPECT_GT(area, 0.01) << "the floater is in the model";
  return sum / area;
}

// One frame with a wrong match 0.5 m above the floor, then eight views from around that see the
// floor through it. A TSDF without carving keeps it (no later depth lands near it; with carving
// these views erase it, test Fusion.ViewsThatSeeThroughAFloaterCarveItAway), the confidence model
// flags it.
TEST(Confidence, AFloaterThatLaterViewsSeeThroughScoresWorseThanTheFloorBelowIt) {
  const std::vector<recon::CameraPose> poses = around(8, true);
  std::vector<recon::RgbdFrame> frames{floor_view(poses[0], Square{.centre = Vector3(0, 0, 0.5), .size = 0.16})};
  for (const recon::CameraPose& pose : poses) frames.push_back(floor_view(pose));
  const recon::TsdfFusion fusion = fused(frames, /*carve_free_space=*/false);
  const std::vector<PatchConfidence> judged = judge_model(fusion);
  expect_cues_in_range(judged);
  EXPECT_GT(floating_mean(judged, free_space), 0.8) << "eight of its nine views saw through it";
  EXPECT_GT(floating_mean(judged, fragment), 0.8) << "a piece of about 0.03 m²";
  EXPECT_LT(central_floor_mean(judged, free_space), 0.05);
  EXPECT_GT(floating_mean(judged, badness), central_floor_mean(judged, badness) + 0.1);

  // Free space alone (no fragment cue, no support cue) still tells them apart.
  const std::vector<PatchConfidence> free_space_only =
      judge_model(fusion, {.saturation_weight = 1e-9, .full_spread = 1e-9, .fragment_area = 1e-9});
  expect_cues_in_range(free_space_only);
  EXPECT_GT(floating_mean(free_space_only, badness), 0.8);
  EXPECT_LT(central_floor_mean(free_space_only, badness), 0.05);
}

}  // namespace
}  // namespace stealthcov::operators
