// Scoring the paper room's artefacts: the regions over its objects, the wardrobe top in the
// observable ground truth, and the flat-furniture ablation.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stealthcov/recon/metrics.hpp"
#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/session.hpp"

namespace stealthcov::recon {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

const fs::path kRoom = fs::path(STEALTHCOV_SCENE_DIR) / "paper_room.yaml";

const Region& region_named(const Scene& scene, const std::string& name) {
  const auto it = std::find_if(scene.regions().begin(), scene.regions().end(),
                               [&](const Region& r) { return r.name == name; });
  if (it == scene.regions().end()) throw std::runtime_error("no region " + name);
  return *it;
}

// World point of (x, y) in the frame of an object at `origin` turned by yaw_deg, at height z.
Vector3d in_object_frame(const Vector3d& origin, double yaw_deg, double x, double y, double z) {
  const double yaw = yaw_deg * std::numbers::pi / 180.0;
  return {origin.x() + std::cos(yaw) * x - std::sin(yaw) * y, origin.y() + std::sin(yaw) * x + std::cos(yaw) * y, z};
}

// The regions are the footprints of the objects' boxes in their own frames (sofa_2 turned by −90°,
// the table by 12°), grown by the 0.1 m margin, between the file's heights.
TEST(SceneRegions, PaperRoomRegionsTurnWithTheirObjects) {
  const Scene scene = Scene::from_yaml(kRoom);
  ASSERT_EQ(scene.regions().size(), 4u);

  // sofa_2: arms reach x = ±1.3, back and arms y = ±0.45 in its frame.
  const Region& sofa_2 = region_named(scene, "over_sofa_2");
  const Vector3d sofa_2_origin(-2.2, 0.4, 0);
  for (const auto& [x, y, inside] : std::vector<std::tuple<double, double, bool>>{
           {1.39, 0, true}, {1.41, 0, false}, {0, 0.54, true}, {0, -0.56, false}, {-1.39, -0.54, true}}) {
    EXPECT_EQ(sofa_2.contains(in_object_frame(sofa_2_origin, -90, x, y, 0.5)), inside) << x << ", " << y;
  }
  EXPECT_TRUE(sofa_2.contains(in_object_frame(sofa_2_origin, -90, 0, 0, 1.34)));
  EXPECT_FALSE(sofa_2.contains(in_object_frame(sofa_2_origin, -90, 0, 0, 1.36)));

  // The table top is 1.6 m × 0.9 m: x = ±0.8, y = ±0.45.
  const Region& table = region_named(scene, "over_table");
  const Vector3d table_origin(0.4, 0.3, 0);
  EXPECT_TRUE(table.contains(in_object_frame(table_origin, 12, 0.89, 0.54, 1.0)));
  EXPECT_FALSE(table.contains(in_object_frame(table_origin, 12, 0.91, 0, 1.0)));
  EXPECT_FALSE(table.contains(in_object_frame(table_origin, 12, 0, 0.56, 1.0)));
  // In the world axes the turned corner reaches beyond the unturned footprint.
  const Vector3d corner = in_object_frame(table_origin, 12, 0.85, 0.5, 0.5);
  EXPECT_GT(corner.y() - table_origin.y(), 0.55);
  EXPECT_TRUE(table.contains(corner));

  const Region& top = region_named(scene, "wardrobe_top");
  EXPECT_TRUE(top.contains(Vector3d(2.6, 3.55, 1.86)));
  EXPECT_FALSE(top.contains(Vector3d(2.6, 3.55, 1.6)));
  EXPECT_TRUE(top.contains(Vector3d(2.6 + 0.71, 3.55 - 0.41, 2.3)));  // cornice ±0.62, −0.33..0.31
  EXPECT_FALSE(top.contains(Vector3d(2.6 + 0.73, 3.55, 2.0)));
}

// Writes the paper room with `regions_yaml` appended to its objects instead of its own regions.
std::string room_text() {
  std::ifstream in(kRoom);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path write_scene(const std::string& text) {
  const fs::path path = fs::temp_directory_path() / "stealthcov_regions_test.yaml";
  std::ofstream(path) << text;
  return path;
}

fs::path room_with_regions(const std::string& regions_yaml) {
  const std::string text = room_text();
  return write_scene(text.substr(0, text.find("\nregions:")) + "\nregions:\n" + regions_yaml + "\n");
}
void expect_scene_error(const fs::path& path, const std::string& key, const std::string& value) {
  try {
    load_scene_config(path);
    ADD_FAILURE() << "accepted " << path;
  } catch (const std::runtime_error& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(value), std::string::npos) << message;
  }
  fs::remove(path);
}

TEST(SceneRegions, BadRegionsAreRejectedNamingFileKeyAndValue) {
  const auto with_regions = [](const std::string& yaml) { return room_with_regions(yaml); };
  expect_scene_error(with_regions("  - {name: a, object: piano, margin: 0.1, z: [0, 1]}"), "regions[0].object", "piano");
  expect_scene_error(with_regions("  - {name: a, object: table, margin: 0.1, z: [1, 0.5]}"), "regions[0].z", "[1, 0.5]");
  expect_scene_error(with_regions("  - {name: a, object: table, margin: -1, z: [0, 1]}"), "regions[0].margin", "-1");
  expect_scene_error(with_regions("  - {name: a, object: table, margin: 0.1, z: [0, 1], colour: red}"),
                     "regions[0].colour", "red");
  expect_scene_error(with_regions("  - {name: a, object: table, margin: 0.1, z: [0, 1]}\n"
                                  "  - {name: a, object: sofa_1, margin: 0.1, z: [0, 1]}"),
                     "regions[1].name", "a");
  std::string text = room_text();
  text.replace(text.find("scored: false"), 13, "scored: maybe");
  expect_scene_error(write_scene(text), "objects[1].scored", "maybe");
  const fs::path fine = room_with_regions("  - {name: a, object: table, margin: 0, z: [0, 1]}");
  EXPECT_EQ(Scene::from_yaml(fine).regions().size(), 1u);
  fs::remove(fine);
}

bool on_wardrobe_top(const SurfaceSamples& samples, std::size_t i, int wardrobe) {
  return samples.object[i] == wardrobe && samples.normals[i].z() > 0.9 && samples.points[i].z() > 1.85;
}

// The wardrobe's top (1.86 m, above Q's 1.2 m) is part of the observable ground truth, and a model
// without it loses recall exactly there. The model is the room without the cornice and the body's
// top face: a top point then lies 4 cm above the body's side walls, so it is recalled at 5 cm only
// within 3 cm of their rim (body 1.2 m × 0.6 m inside the 1.24 m × 0.64 m cornice top), and the
// recall of the top is 1 − (1.14 · 0.54) / (1.24 · 0.64) = 0.224.
TEST(WardrobeTop, IsObservableAndAModelWithoutItLosesRecallThere) {
  const ReconstructionConfig config{.enabled = true, .scene = kRoom};
  const ReconstructionSession session(config, core::SafetyParams{}, core::GridSpec{});
  const Scene& scene = session.scene();
  const int wardrobe = scene.object_id("wardrobe");
  const SurfaceSamples& observable = session.observable_ground_truth();

  const SurfaceSamples all = sample_surface(scene.mesh(), config.sample_density, MetricsConfig{}.seed);
  std::size_t top_samples = 0, top_observable = 0;
  for (std::size_t i = 0; i < all.size(); ++i) top_samples += on_wardrobe_top(all, i, wardrobe);
  for (std::size_t i = 0; i < observable.size(); ++i) top_observable += on_wardrobe_top(observable, i, wardrobe);
  EXPECT_NEAR(double(top_samples), 1.24 * 0.64 * config.sample_density, 4 * std::sqrt(1.24 * 0.64 * 2500));
  EXPECT_EQ(top_observable, top_samples);
  // The walls are `scored: false` in the scene file; every other object is scored.
  std::vector<int> per_object(scene.mesh().object_names.size(), 0);
  for (int object : observable.object) ++per_object[object];
  for (std::size_t o = 0; o < per_object.size(); ++o) {
    EXPECT_EQ(per_object[o] > 0, scene.scored(int(o))) << scene.mesh().object_names[o];
  }
  EXPECT_FALSE(scene.scored(scene.object_id("walls")));

  LabelledMesh without_top = scene.mesh();
  without_top.triangles.clear();
  without_top.triangle_object.clear();
  for (std::size_t t = 0; t < scene.mesh().triangles.size(); ++t) {
    const Eigen::Vector3i& tri = scene.mesh().triangles[t];
    const bool above = std::min({scene.mesh().vertices[tri[0]].z(), scene.mesh().vertices[tri[1]].z(),
                                 scene.mesh().vertices[tri[2]].z()}) > 1.819f;
    if (scene.mesh().triangle_object[t] == wardrobe && above) continue;
    without_top.triangles.push_back(tri);
    without_top.triangle_object.push_back(scene.mesh().triangle_object[t]);
  }
  ASSERT_EQ(scene.mesh().triangles.size() - without_top.triangles.size(), 14u);  // cornice and body top

  const MetricsConfig metrics{.points_per_m2 = config.sample_density, .regions = scene.regions()};
  const ReconMetrics full = evaluate_reconstruction(scene.mesh(), scene.mesh(), observable, metrics);
  const ReconMetrics cut = evaluate_reconstruction(without_top, scene.mesh(), observable, metrics);

  std::size_t top_recalled = 0;
  const std::vector<NearestTriangle> to_cut = TriangleBvh(without_top).nearest(observable.points);
  for (std::size_t i = 0; i < observable.size(); ++i) {
    top_recalled += on_wardrobe_top(observable, i, wardrobe) && to_cut[i].distance <= 0.05;
  }
  const double expected = 1 - (1.14 * 0.54) / (1.24 * 0.64);
  EXPECT_NEAR(double(top_recalled) / double(top_observable), expected, 0.03);

  const auto region = [](const ReconMetrics& m, const std::string& name) {
    return *std::find_if(m.regions.begin(), m.regions.end(), [&](const RegionMetrics& r) { return r.name == name; });
  };
  EXPECT_EQ(region(full, "wardrobe_top").recall_5cm, 1.0);
  EXPECT_EQ(full.objects[wardrobe].recall_5cm, 1.0);
  // Every other sample of the region and of the wardrobe is recalled: the cornice's sides lie within
  // 5 cm of the body's (its front top edge at exactly 5 cm, hence a few samples of slack).
  const std::size_t top_missed = top_observable - top_recalled;
  const RegionMetrics top = region(cut, "wardrobe_top");
  EXPECT_NEAR((1 - top.recall_5cm) * double(top.gt_samples), double(top_missed), 5.0);
  const ObjectMetrics& object = cut.objects[wardrobe];
  EXPECT_NEAR((1 - object.recall_5cm) * double(object.gt_samples), double(top_missed), 5.0);
  for (const char* other : {"over_sofa_1", "over_sofa_2", "over_table"}) {
    EXPECT_EQ(region(cut, other).recall_5cm, region(full, other).recall_5cm) << other;
  }
  EXPECT_EQ(cut.floaters.floater_area_m2, 0.0);
}

// What accuracy and floaters are measured against: every face a camera in P can see. Left out: the
// floor slab's underside and edges, the walls' outer faces, the tops hidden under other boxes (the
// wardrobe's body under its cornice); kept: the walls' inner faces and the wardrobe's top.
TEST(ObservableSurface, PaperRoomLeavesOutTheFacesNoCameraInPSees) {
  const ReconstructionConfig config{.enabled = true, .scene = kRoom};
  const ReconstructionSession session(config, core::SafetyParams{}, core::GridSpec{});
  const Scene& scene = session.scene();
  const LabelledMesh& surface = session.observable_surface();
  const int floor = scene.object_id("floor"), walls = scene.object_id("walls"), wardrobe = scene.object_id("wardrobe");
  int floor_tops = 0, inner_wall_faces = 0, wardrobe_tops_at_1_86 = 0;
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = surface.triangles[t];
    const Eigen::Vector3f a = surface.vertices[tri[0]], b = surface.vertices[tri[1]], c = surface.vertices[tri[2]];
    const Eigen::Vector3f normal = (b - a).cross(c - a).normalized();
    const Eigen::Vector3f centroid = (a + b + c) / 3;
    const int object = surface.triangle_object[t];
    if (object == floor) {
      EXPECT_GT(normal.z(), 0.999f) << "a floor face that is not its top";
      ++floor_tops;
    } else if (object == walls && std::abs(normal.z()) < 0.5f) {
      EXPECT_LT(normal.head<2>().dot(centroid.head<2>()), 0.0f) << "a wall's outer face";
      ++inner_wall_faces;
    } else if (object == wardrobe && normal.z() > 0.999f) {
      // The body's top (1.82 m) lies against the cornice (1.82–1.86 m); the doors' tops (1.80 m)
      // show through the 2 cm gap below the cornice's edge.
      EXPECT_FALSE(centroid.z() > 1.81f && centroid.z() < 1.85f) << "the wardrobe body's top, under the cornice";
      wardrobe_tops_at_1_86 += centroid.z() > 1.85f;
    }
  }
  EXPECT_EQ(floor_tops, 2);
  EXPECT_EQ(inner_wall_faces, 4 * 2);
  EXPECT_EQ(wardrobe_tops_at_1_86, 2);
  EXPECT_LT(surface.triangles.size(), scene.mesh().triangles.size());
}

// Median over an object's pixels of the grey-level variance in the 3×3 window around each pixel,
// counting only windows that lie wholly on that object.
double median_local_variance(const RenderOutput& view, int object) {
  const int w = view.frame.intrinsics.width, h = view.frame.intrinsics.height;
  const auto grey = [&](int u, int v) {
    const std::uint8_t* p = &view.frame.rgb[3 * (std::size_t(v) * w + u)];
    return (double(p[0]) + p[1] + p[2]) / 3.0;
  };
  std::vector<double> variances;
  for (int v = 1; v + 1 < h; ++v) {
    for (int u = 1; u + 1 < w; ++u) {
      bool inside = true;
      double sum = 0, squares = 0;
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          inside = inside && view.object[std::size_t(v + dv) * w + u + du] == object;
          const double g = grey(u + du, v + dv);
          sum += g;
          squares += g * g;
        }
      }
      if (inside) variances.push_back(squares / 9 - (sum / 9) * (sum / 9));
    }
  }
  if (variances.empty()) return NAN;
  std::nth_element(variances.begin(), variances.begin() + variances.size() / 2, variances.end());
  return variances[variances.size() / 2];
}

// The ablation without texture: what stereo matches on (local image variance) is gone on the
// furniture and stays on the floor; the geometry, hence every depth image, is unchanged.
TEST(FlatFurniture, FurnitureImagesLoseTheirTextureAndDepthIsUnchanged) {
  const SceneConfig textured_config = load_scene_config(kRoom);
  const Scene textured = Scene::from_config(textured_config);
  const Scene flat = Scene::from_config(with_flat_furniture(textured_config));
  ASSERT_EQ(flat.mesh().vertices, textured.mesh().vertices);
  const RayTracer textured_tracer(textured), flat_tracer(flat);
  Renderer textured_renderer(textured_tracer), flat_renderer(flat_tracer);
  std::map<std::string, int> views;
  // Over the table towards sofa_2 and the wardrobe, and back towards sofa_1.
  for (const CameraPose& pose : {CameraPose::from_drone_state({0.4, -1.0, 2.2}, std::numbers::pi / 2, 0.84),
                                 CameraPose::from_drone_state({1.0, 1.8, 2.2}, 1.0, 0.5),
                                 CameraPose::from_drone_state({0.3, 0.5, 2.2}, -std::numbers::pi / 2, 0.9)}) {
    const RenderOutput& a = textured_renderer.render(pose);
    const RenderOutput& b = flat_renderer.render(pose);
    EXPECT_EQ(a.frame.depth, b.frame.depth);
    for (const std::string name : {"floor", "wardrobe", "table", "sofa_1", "sofa_2"}) {
      const int object = textured.object_id(name);
      const double textured_variance = median_local_variance(a, object);
      const double flat_variance = median_local_variance(b, object);
      if (std::isnan(textured_variance)) continue;  // not in this view
      ++views[name];
      // Measured: furniture 16–119 textured, ≤ 0.03 flat (shading alone varies); the floor's tiles 2–3.
      if (name == "floor") {
        EXPECT_EQ(flat_variance, textured_variance);
      } else {
        EXPECT_GT(textured_variance, 4.0) << name;
        EXPECT_LT(flat_variance, 0.25) << name;
      }
    }
  }
  for (const char* name : {"wardrobe", "table", "sofa_1", "sofa_2"}) EXPECT_GT(views[name], 0) << name;
}

}  // namespace
}  // namespace stealthcov::recon
