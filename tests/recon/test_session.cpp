// A short run with reconstruction through run::run_scenario, and the config's reconstruction keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "stealthcov/io/config.hpp"
#include "stealthcov/run/scenario_runner.hpp"
#include "stealthcov/recon/session.hpp"
#include "../support/short_room.hpp"

namespace stealthcov {
namespace {

namespace fs = std::filesystem;

const std::string kScenario = test_support::short_room_scenario("paper_room.yaml");

io::ScenarioConfig parse(const std::string& text, const std::vector<io::Override>& overrides = {}) {
  return io::parse_scenario(YAML::Load(text), "test.yaml", STEALTHCOV_SCENE_DIR, overrides);
}

TEST(ReconstructionSession, ShortRunWritesEveryOutput) {
  const io::ScenarioConfig config = parse(kScenario);
  const fs::path dir = fs::temp_directory_path() / "stealthcov_recon_session_test";
  fs::remove_all(dir);
  run::run_scenario(config, dir);

  for (const char* name : {"summary.json", "timeseries.csv", "mesh.ply", "scene.ply", "observable_gt.ply",
                           "recon_metrics.csv", "model_view0.png", "model_view1.png", "model_view2.png",
                           "scene_view0.png", "scene_view1.png", "scene_view2.png", "model_error_view0.png",
                           "model_error_view2.png", "scene_error_view0.png", "scene_error_view2.png"}) {
    EXPECT_TRUE(fs::is_regular_file(dir / name) && fs::file_size(dir / name) > 0) << name;
  }

  // Evaluations at t = 2 and 4 and at the end.
  std::ifstream csv(dir / "recon_metrics.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("t,frames,accuracy_m,", 0), 0u) << line;
  EXPECT_NE(line.find(",floater_area_m2,floater_fraction,"), std::string::npos) << line;
  EXPECT_NE(line.find(",wardrobe_top_recall_5cm,wardrobe_top_floater_area_m2"), std::string::npos) << line;
  int rows = 0;
  while (std::getline(csv, line)) rows += !line.empty();
  EXPECT_EQ(rows, 3);

  std::ifstream summary_file(dir / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(summary_file);
  ASSERT_TRUE(summary.contains("reconstruction"));
  const nlohmann::json& recon = summary["reconstruction"];
  for (const char* key : {"f_score_5cm", "f_score_2cm", "precision_5cm", "recall_5cm", "accuracy_m",
                          "completeness_m", "chamfer_m", "render_ms_median", "integrate_ms_median",
                          "extract_ms_median", "observable_gt_points", "frames", "model_area_m2",
                          "floater_area_m2", "floater_fraction"}) {
    ASSERT_TRUE(recon.contains(key) && recon[key].is_number()) << key;
    EXPECT_TRUE(std::isfinite(recon[key].get<double>())) << key;
  }
  EXPECT_EQ(recon["frames"].get<int>(), 5 * 3);  // captures at t = 1..5, three drones each
  EXPECT_GT(recon["observable_gt_points"].get<int>(), 0);
  for (const char* key : {"f_score_5cm", "f_score_2cm", "precision_5cm", "recall_5cm"}) {
    EXPECT_GE(recon[key].get<double>(), 0.0) << key;
    EXPECT_LE(recon[key].get<double>(), 1.0) << key;
  }
  EXPECT_GT(recon["f_score_5cm"].get<double>(), 0.0);
  EXPECT_TRUE(recon["per_object"].is_array() && !recon["per_object"].empty());
  ASSERT_TRUE(recon["per_region"].is_array());
  EXPECT_EQ(recon["per_region"].size(), 4u);  // the scene file's regions
  EXPECT_EQ(summary["parameters"]["reconstruction"]["materials"], "textured");
  EXPECT_TRUE(summary["parameters"]["reconstruction"]["enabled"].get<bool>());
  fs::remove_all(dir);
}

// Noise-free views from all around the room, fused, reach F@5cm ≥ 0.99 against the observable
// ground truth: what every camera in P could see is what the pipeline reconstructs. The views reach
// P's edges and the gimbal's least pitch, as the observability lattice does: parts of the
// wardrobe (its top, 1.86 m, and its back towards the wall) are observable only from there.
TEST(ReconstructionSession, NoiseFreeViewsAllAroundTheRoomReconstructIt) {
  const io::ScenarioConfig config = parse(kScenario);
  recon::ReconstructionConfig recon_config = config.reconstruction;
  recon_config.noise = recon::DepthNoiseMode::none;
  const core::SafetyParams& flight = config.simulation.controller.safety;
  recon::ReconstructionSession session(recon_config, flight, config.simulation.grid);
  std::vector<Vector5> poses;
  for (double x : {-4.0, -2.0, 0.0, 2.0, 4.0}) {
    for (double y : {-4.0, -2.0, 0.0, 2.0, 4.0}) {
      for (int heading = 0; heading < 6; ++heading) {
        for (double pitch : {0.1, 0.7, 1.3}) {
          poses.push_back((Vector5() << x, y, 2.2, -std::numbers::pi + (heading + 0.5) * std::numbers::pi / 3.0, pitch).finished());
        }
      }
    }
  }
  ASSERT_TRUE(session.maybe_capture(1.0, core::Swarm::from_poses(poses)));
  const fs::path dir = fs::temp_directory_path() / "stealthcov_recon_all_views_test";
  fs::remove_all(dir);
  const nlohmann::json result = session.finish(dir);
  EXPECT_EQ(result["frames"].get<std::size_t>(), poses.size());
  EXPECT_GE(result["f_score_5cm"].get<double>(), 0.99) << result.dump();
  EXPECT_GE(result["recall_5cm"].get<double>(), 0.99);
  EXPECT_GE(result["precision_5cm"].get<double>(), 0.99);
  fs::remove_all(dir);
}

// The image observer (the ROS 2 bridge's camera topics) gets each capture's rendered views, one
// per drone in drone order, at the capture's time, in both modes; nothing between captures.
TEST(ReconstructionSession, ImageObserverGetsEachCapturesViews) {
  for (const char* mode : {"depth", "rgb_stereo"}) {
    const io::ScenarioConfig config = parse(kScenario, {io::parse_override(std::string("reconstruction.mode=") + mode)});
    recon::ReconstructionSession session(config.reconstruction, config.simulation.controller.safety,
                                         config.simulation.grid);
    std::vector<std::pair<double, std::vector<recon::CapturedView>>> captured;
    session.set_image_observer(
        [&](double t, const std::vector<recon::CapturedView>& views) { captured.emplace_back(t, views); });
    const core::Swarm swarm = core::Swarm::from_poses(config.simulation.initial_poses);
    EXPECT_FALSE(session.maybe_capture(0.5, swarm));
    EXPECT_TRUE(session.maybe_capture(1.0, swarm));
    EXPECT_FALSE(session.maybe_capture(1.5, swarm));
    ASSERT_EQ(captured.size(), 1u) << mode;
    EXPECT_EQ(captured[0].first, 1.0) << mode;
    const std::vector<recon::CapturedView>& views = captured[0].second;
    ASSERT_EQ(static_cast<Index>(views.size()), swarm.size()) << mode;
    for (std::size_t i = 0; i < views.size(); ++i) {
      EXPECT_EQ(views[i].drone, static_cast<int>(i)) << mode;
      EXPECT_EQ(views[i].intrinsics.width, config.reconstruction.width) << mode;
      EXPECT_EQ(views[i].intrinsics.height, config.reconstruction.height) << mode;
      ASSERT_EQ(views[i].rgb.size(), 3u * config.reconstruction.width * config.reconstruction.height) << mode;
      EXPECT_TRUE(std::ranges::any_of(views[i].rgb, [](std::uint8_t value) { return value != 0; }))
          << mode << ": drone " << i << "'s view is black";
    }
    EXPECT_NE(views[0].rgb, views[1].rgb) << mode << ": two drones' cameras gave one picture";
  }
}

void expect_rejected(const std::string& key, const std::string& value) {
  try {
    parse(kScenario, {io::parse_override(key + "=" + value)});
    ADD_FAILURE() << "accepted " << key << " = " << value;
  } catch (const io::ConfigError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(value), std::string::npos) << message;
  }
}

TEST(ReconstructionSession, OcclusionRuleAndMeshLeastWeightApplyToStereoDepthOnly) {
  for (const char* mode : {"depth", "rgb_stereo"}) {
    const io::ScenarioConfig config =
        parse(kScenario, {io::parse_override(std::string("reconstruction.mode=") + mode),
                          io::parse_override("reconstruction.fusion.reject_occluded=true"),
                          io::parse_override("reconstruction.fusion.mesh_min_weight=3")});
    const recon::ReconstructionSession session(config.reconstruction, config.simulation.controller.safety,
                                        config.simulation.grid);
    const bool stereo = std::string(mode) == "rgb_stereo";
    EXPECT_EQ(session.fusion().config().reject_occluded, stereo) << mode;
    EXPECT_EQ(session.fusion().config().mesh_min_weight, stereo ? 3.0 : 1.0) << mode;
  }
}

TEST(ReconstructionConfig, BadKeysAndValuesAreRejectedNamingTheKey) {
  const io::ScenarioConfig config = parse(kScenario);
  EXPECT_TRUE(config.reconstruction.enabled);
  EXPECT_EQ(config.reconstruction.noise, recon::DepthNoiseMode::none);
  EXPECT_DOUBLE_EQ(config.reconstruction.metrics_period, 2.0);
  EXPECT_DOUBLE_EQ(config.reconstruction.fusion.voxel_length, 0.02);
  EXPECT_FALSE(parse("drones: {initial: [[0, 0, 2.2, 0, 1.2]]}").reconstruction.enabled);

  expect_rejected("reconstruction.capture_period", "0");
  expect_rejected("reconstruction.camera.width", "4.5");
  expect_rejected("reconstruction.camera.hfov_deg", "180");
  expect_rejected("reconstruction.noise.model", "gaussian");
  expect_rejected("reconstruction.fusion.truncation", "0.01");
  expect_rejected("reconstruction.observable.spacing", "-1");
  expect_rejected("reconstruction.sample_density", "0");
  expect_rejected("reconstruction.scene", "missing.yaml");
  expect_rejected("reconstruction.colour", "3");
  expect_rejected("reconstruction.fusion.voxels", "0.02");
  expect_rejected("reconstruction.materials", "glossy");
  EXPECT_EQ(parse(kScenario, {io::parse_override("reconstruction.materials=flat_furniture")}).reconstruction.materials,
            recon::SceneMaterials::flat_furniture);
}

TEST(ReconstructionConfig, StereoKeysAreReadAndBadValuesRejectedNamingTheKey) {
  EXPECT_EQ(parse(kScenario).reconstruction.mode, recon::ReconstructionMode::depth);
  const io::ScenarioConfig config = parse(
      kScenario, {io::parse_override("reconstruction.mode=rgb_stereo"),
                  io::parse_override("reconstruction.stereo={noise_sigma: 2, keyframe: {rotation_deg: 10}, "
                                     "pairs: {target_ratio: 0.1, sources: 1}, sgbm: {block_size: 7, max_disparities: 64}, "
                                     "surface: {max_incidence_deg: 70, drop_unsupported: true, window: 7, min_fill: 0.6}}")});
  const recon::ReconstructionConfig& rc = config.reconstruction;
  EXPECT_EQ(rc.mode, recon::ReconstructionMode::rgb_stereo);
  EXPECT_DOUBLE_EQ(rc.stereo.image.noise_sigma, 2.0);
  EXPECT_NEAR(rc.stereo.keyframes.min_rotation, 10.0 * std::numbers::pi / 180.0, 1e-12);
  EXPECT_DOUBLE_EQ(rc.stereo.keyframes.min_translation, 0.05);
  EXPECT_DOUBLE_EQ(rc.stereo.pairs.target_ratio, 0.1);
  EXPECT_EQ(rc.stereo.pairs.max_sources, 1);
  EXPECT_EQ(rc.stereo.matching.block_size, 7);
  EXPECT_EQ(rc.stereo.matching.max_disparities, 64);
  EXPECT_NEAR(rc.stereo.max_incidence, 70.0 * std::numbers::pi / 180.0, 1e-12);
  EXPECT_TRUE(rc.stereo.drop_unsupported);
  EXPECT_EQ(rc.stereo.surface.window, 7);
  EXPECT_DOUBLE_EQ(rc.stereo.surface.min_fill, 0.6);
  EXPECT_DOUBLE_EQ(parse(kScenario).reconstruction.stereo.max_incidence, std::numbers::pi / 2);  // off

  expect_rejected("reconstruction.mode", "stereo");
  expect_rejected("reconstruction.stereo.noise_sigma", "-1");
  expect_rejected("reconstruction.stereo.keyframe.translation", "0");
  expect_rejected("reconstruction.stereo.keyframe.history", "1");
  expect_rejected("reconstruction.stereo.pairs.target_ratio", "0.5");  // above max_ratio
  expect_rejected("reconstruction.stereo.pairs.sources", "3");
  expect_rejected("reconstruction.stereo.pairs.min_overlap", "1.5");
  expect_rejected("reconstruction.stereo.min_depth", "5");  // beyond fusion.depth_max
  expect_rejected("reconstruction.stereo.sgbm.block_size", "4");
  expect_rejected("reconstruction.stereo.sgbm.max_disparities", "100");
  expect_rejected("reconstruction.stereo.sgbm.p2", "10");
  expect_rejected("reconstruction.stereo.consistency", "0");
  expect_rejected("reconstruction.stereo.sgbm.window", "5");
  expect_rejected("reconstruction.stereo.surface.max_incidence_deg", "0");
  expect_rejected("reconstruction.stereo.surface.max_incidence_deg", "95");
  expect_rejected("reconstruction.stereo.surface.window", "8");
  expect_rejected("reconstruction.stereo.surface.window", "1");
  expect_rejected("reconstruction.stereo.surface.min_fill", "0");
}

}  // namespace
}  // namespace stealthcov
