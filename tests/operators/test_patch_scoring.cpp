// The two ways an operator model judges the live model, on the paper's room with noise-free views.
#include <gtest/gtest.h>

#include <numbers>

#include "stealthcov/core/swarm.hpp"
#include "stealthcov/operators/patch_scoring.hpp"

namespace stealthcov::operators {
namespace {

recon::ReconstructionConfig room_config() {
  recon::ReconstructionConfig config;
  config.enabled = true;
  config.scene = std::filesystem::path(STEALTHCOV_SCENE_DIR) / "paper_room.yaml";
  config.width = 160;
  config.height = 120;
  config.noise = recon::DepthNoiseMode::none;
  config.fusion.voxel_length = 0.04;
  config.fusion.sdf_trunc = 0.12;
  config.observable_spacing = 1.0;
  config.sample_density = 400;
  return config;
}

// Views of the half of the room with x > 0 only, from several headings.
core::Swarm east_half_views() {
  std::vector<Vector5> poses;
  for (double x : {1.0, 2.5, 3.5}) {
    for (double y : {-3.0, -1.0, 1.0, 3.0}) {
      for (double yaw : {-1.2, 0.0, 1.2}) poses.push_back((Vector5() << x, y, 2.2, yaw, 1.2).finished());
    }
  }
  return core::Swarm::from_poses(poses);
}

class PatchScoring : public ::testing::Test {
 protected:
  PatchScoring() : session_(room_config(), core::SafetyParams{}, core::GridSpec{}) {}
  recon::ReconstructionSession session_;
};

TEST_F(PatchScoring, OracleFindsEverythingMissingBeforeTheFirstViewAndTheUnseenHalfAfter) {
  const PatchScorer oracle = oracle_scorer(session_, {.patch_size = 0.4});
  const std::vector<ScoredPatch> before = oracle(0.0);
  ASSERT_FALSE(before.empty());
  double area = 0;
  for (const ScoredPatch& patch : before) {
    EXPECT_EQ(patch.badness, 1.0);
    area += patch.area;
    EXPECT_NEAR(patch.normal.norm(), 1.0, 1e-12);
  }
  EXPECT_NEAR(area, double(session_.observable_ground_truth().size()) / 400.0, 1e-9);

  ASSERT_TRUE(session_.maybe_capture(1.0, east_half_views()));
  const std::vector<ScoredPatch> after = oracle(1.0);
  ASSERT_EQ(after.size(), before.size()) << "the ground truth's patches do not change";
  double east = 0, west = 0;
  long east_count = 0, west_count = 0;
  for (const ScoredPatch& patch : after) {
    if (patch.centre.x() > 1.5) east += patch.badness, ++east_count;
    if (patch.centre.x() < -1.5) west += patch.badness, ++west_count;
  }
  ASSERT_GT(east_count, 0);
  ASSERT_GT(west_count, 0);
  EXPECT_LT(east / east_count, 0.3) << "the seen side is mostly good";
  EXPECT_GT(west / west_count, 0.95) << "the unseen side is still missing";
}

TEST_F(PatchScoring, ConfidenceSeesOnlyTheModelWithNormalsTowardItsObservedSide) {
  const PatchScorer confidence = confidence_scorer(session_.fusion(), {.patch_size = 0.4, .saturation_weight = 30});
  EXPECT_TRUE(confidence(0.0).empty()) << "no model, nothing to judge";
  ASSERT_TRUE(session_.maybe_capture(1.0, east_half_views()));
  const std::vector<ScoredPatch> once = confidence(1.0);
  ASSERT_FALSE(once.empty());
  long floor_patches = 0;
  for (const ScoredPatch& patch : once) {
    EXPECT_GT(patch.area, 0.0);
    EXPECT_GT(patch.badness, 0.0);
    EXPECT_LE(patch.badness, 1.0);
    EXPECT_GT(patch.centre.x(), -1.0) << "only what was seen (the nearest cameras see 1.6 m behind them)";
    // Pieces of floor (slivers of a few cm² where the floor meets furniture or walls aside).
    if (patch.centre.z() < 0.05 && patch.area > 0.01 && std::abs(patch.normal.z()) > 0.5) {
      ++floor_patches;
      EXPECT_GT(patch.normal.z(), 0.9) << "the floor faces up, the side the cameras saw, at "
                                       << patch.centre.transpose() << ", area " << patch.area;
    }
  }
  EXPECT_GT(floor_patches, 10);
  // Seen again, the same surface is better known.
  ASSERT_TRUE(session_.maybe_capture(2.0, east_half_views()));
  const std::vector<ScoredPatch> twice = confidence(2.0);
  double badness_once = 0, badness_twice = 0;
  for (const ScoredPatch& patch : once) badness_once += patch.area * patch.badness;
  for (const ScoredPatch& patch : twice) badness_twice += patch.area * patch.badness;
  EXPECT_LT(badness_twice, badness_once);
}

// The confidence model is given the volume only; the same frames fused without any scene, truth
// or session give the same judgement.
TEST_F(PatchScoring, ConfidenceJudgesTheSameFramesFusedWithoutTheSceneIdentically) {
  const core::Swarm views = east_half_views();
  ASSERT_TRUE(session_.maybe_capture(1.0, views));
  const recon::ReconstructionConfig config = room_config();
  const recon::Scene scene = recon::Scene::from_config(recon::load_scene_config(config.scene));
  const recon::RayTracer tracer(scene);
  recon::Renderer renderer(tracer, recon::CameraIntrinsics::from_horizontal_fov(
                                       config.width, config.height, config.hfov_deg * std::numbers::pi / 180.0));
  recon::TsdfFusion alone(config.fusion);
  for (Index i = 0; i < views.size(); ++i) {
    alone.integrate(
        renderer.render(recon::CameraPose::from_drone_state(views.position(i), views.yaw(i), views.pitch(i))).frame);
  }
  const std::vector<PatchConfidence> in_session = judge_model(session_.fusion());
  const std::vector<PatchConfidence> without_scene = judge_model(alone);
  ASSERT_FALSE(in_session.empty());
  ASSERT_EQ(in_session.size(), without_scene.size());
  long floaters = 0;
  for (std::size_t k = 0; k < in_session.size(); ++k) {
    EXPECT_EQ(in_session[k].patch.key, without_scene[k].patch.key);
    EXPECT_EQ(in_session[k].patch.badness, without_scene[k].patch.badness);
    floaters += in_session[k].free_space > 0.5;
  }
  // Exact depth seen from 36 views: the views that reach a surface confirm it, almost never see past it.
  EXPECT_LT(double(floaters), 0.02 * double(in_session.size()));
}

}  // namespace
}  // namespace stealthcov::operators
