#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "stealthcov/recon/depth_noise.hpp"
#include "stealthcov/recon/display_mesh.hpp"
#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/types.hpp"

namespace sr = stealthcov::recon;

namespace {

constexpr double kPi = std::numbers::pi;
const std::filesystem::path kRoomYaml = std::filesystem::path(STEALTHCOV_SCENE_DIR) / "paper_room.yaml";

sr::Scene box_scene(const Eigen::Vector3d& centre, const Eigen::Vector3d& size) {
  sr::SceneConfig config;
  sr::Material grey;
  grey.name = "grey";
  config.materials.push_back(grey);
  sr::SceneObjectConfig object;
  object.name = "box";
  object.kind = sr::ObjectKind::structure;
  object.boxes.push_back({centre, size, 0.0, "grey"});
  config.objects.push_back(object);
  return sr::Scene::from_config(config);
}

// Camera-frame direction (x/z, y/z, 1) through the centre of pixel (u, v), by the convention of
// types.hpp: pixel (u, v) spans [u, u+1] × [v, v+1].
Eigen::Vector3d pixel_ray(const sr::CameraIntrinsics& k, int u, int v) {
  return {(u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0};
}

std::filesystem::path temp_dir() {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("stealthcov_recon_test_" + std::to_string(::getpid()) + "_" +
                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::create_directories(dir);
  return dir;
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

// --- camera model ---------------------------------------------------------------------------

TEST(Camera, HorizontalFovIntrinsics) {
  const double hfov = 87.0 * kPi / 180.0;
  const sr::CameraIntrinsics k = sr::CameraIntrinsics::from_horizontal_fov(320, 240, hfov);
  EXPECT_EQ(k.width, 320);
  EXPECT_EQ(k.height, 240);
  EXPECT_NEAR(k.fx, 160.0 / std::tan(hfov / 2), 1e-12);
  EXPECT_DOUBLE_EQ(k.fy, k.fx);
  EXPECT_DOUBLE_EQ(k.cx, 160.0);
  EXPECT_DOUBLE_EQ(k.cy, 120.0);
  // A point on the edge of the horizontal field of view projects onto the image border.
  EXPECT_NEAR(k.fx * std::tan(hfov / 2) + k.cx, 320.0, 1e-9);
  EXPECT_NEAR(k.fx * std::tan(-hfov / 2) + k.cx, 0.0, 1e-9);
}

TEST(Camera, DroneStateAxes) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> yaw_dist(-kPi, kPi), pitch_dist(0.0, kPi / 2);
  std::vector<std::pair<double, double>> states = {{0.0, 0.0}, {0.3, kPi / 2}, {-2.0, kPi / 2}, {kPi, 0.0}};
  for (int i = 0; i < 200; ++i) states.emplace_back(yaw_dist(rng), pitch_dist(rng));
  for (const auto& [yaw, pitch] : states) {
    SCOPED_TRACE("yaw " + std::to_string(yaw) + " pitch " + std::to_string(pitch));
    const Eigen::Vector3d position(0.5, -1.0, 2.2);
    const sr::CameraPose pose = sr::CameraPose::from_drone_state(position, yaw, pitch);
    const Eigen::Matrix3d r = pose.world_from_camera.linear();
    const Eigen::Vector3d o(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), -std::sin(pitch));
    EXPECT_LT((r.col(2) - o).norm(), 1e-12);
    EXPECT_NEAR(r.col(0).z(), 0.0, 1e-15);  // no roll
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_LE(r.col(1).z(), 1e-15);  // image y points down (or horizontal when looking straight down)
    EXPECT_LT((pose.world_from_camera.translation() - position).norm(), 1e-15);
    // x is to the right of the view: the yaw direction turned clockwise seen from above.
    EXPECT_LT((r.col(0) - Eigen::Vector3d(std::sin(yaw), -std::cos(yaw), 0.0)).norm(), 1e-12);
    if (pitch < kPi / 2 - 1e-6) {
      EXPECT_LT((r.col(0) - o.cross(Eigen::Vector3d::UnitZ()).normalized()).norm(), 1e-9);
    }
  }
}

// A small square facing the camera, centred on a random world point: the pixels whose centres lie
// inside its hand-projected outline, and only those, see it.
TEST(Camera, HandProjectionMatchesRenderedPixels) {
  const sr::CameraIntrinsics k = sr::default_intrinsics();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 8; ++trial) {
    const sr::CameraPose pose = sr::CameraPose::from_drone_state(
        Eigen::Vector3d(-3 + 6 * unit(rng), -3 + 6 * unit(rng), 2.0 + 0.4 * unit(rng)), -kPi + 2 * kPi * unit(rng),
        kPi / 2 * unit(rng));
    const Eigen::Vector3d camera_point(-1.0 + 2.0 * unit(rng), -0.8 + 1.6 * unit(rng), 1.0 + 3.0 * unit(rng));
    const Eigen::Vector3d world_point = pose.world_from_camera * camera_point;
    const double half = 0.02 * camera_point.z();  // about 3.4 px

    const Eigen::Matrix3d r = pose.world_from_camera.linear();
    sr::LabelledMesh mesh;
    for (const auto& [a, b] : std::vector<std::pair<double, double>>{{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
      mesh.vertices.push_back((world_point + half * (a * r.col(0) + b * r.col(1))).cast<float>());
    }
    mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    mesh.triangle_object = {0, 0};
    mesh.object_names = {"plate"};
    const sr::Scene scene = sr::Scene::from_mesh(mesh);
    const sr::RayTracer tracer(scene);
    sr::Renderer renderer(tracer, k);
    const sr::RenderOutput& out = renderer.render(pose);

    // Hand projection of the world point.
    const Eigen::Vector3d pc = pose.world_from_camera.inverse() * world_point;
    const double uc = k.fx * pc.x() / pc.z() + k.cx, vc = k.fy * pc.y() / pc.z() + k.cy;
    const double half_u = k.fx * half / pc.z(), half_v = k.fy * half / pc.z();
    ASSERT_EQ(out.object[static_cast<int>(std::floor(vc)) * k.width + static_cast<int>(std::floor(uc))], 0);
    int hits = 0;
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const double du = std::abs(u + 0.5 - uc) - half_u, dv = std::abs(v + 0.5 - vc) - half_v;
        if (std::abs(du) < 1e-3 || std::abs(dv) < 1e-3) continue;  // pixel centre on the outline
        const bool inside = du < 0 && dv < 0;
        hits += inside;
        ASSERT_EQ(out.object[v * k.width + u], inside ? 0 : -1) << "trial " << trial << " pixel " << u << "," << v;
        if (inside) {
          ASSERT_NEAR(out.frame.depth[v * k.width + u], pc.z(), 1e-5);
        }
      }
    }
    EXPECT_GT(hits, 20);
  }
}

// --- rendering ------------------------------------------------------------------------------

TEST(Render, BoxFaceSeenHeadOnHasExactDepth) {
  // Camera looking along +y at the box face y = 2.5 (x in [-0.6, 0.4], z in [0.8, 1.6]).
  const sr::Scene scene = box_scene({-0.1, 3.0, 1.2}, {1.0, 1.0, 0.8});
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const Eigen::Vector3d eye(0.0, 0.0, 1.0);
  const sr::CameraPose pose = sr::CameraPose::from_drone_state(eye, kPi / 2, 0.0);
  const sr::RenderOutput& out = renderer.render(pose);
  const sr::CameraIntrinsics& k = out.frame.intrinsics;
  constexpr double kMargin = 1e-4;
  int hits = 0, misses = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d d = pose.world_from_camera.linear() * pixel_ray(k, u, v);
      const double t = (2.5 - eye.y()) / d.y();
      const Eigen::Vector3d p = eye + t * d;
      const double outside = std::max(std::abs(p.x() + 0.1) - 0.5, std::abs(p.z() - 1.2) - 0.4);
      const int i = v * k.width + u;
      if (outside < -kMargin) {
        ++hits;
        ASSERT_NEAR(out.frame.depth[i], 2.5, 1e-5) << u << "," << v;
        ASSERT_EQ(out.object[i], 0);
        ASSERT_GT(out.cos_incidence[i], 0.0f);
        ASSERT_NEAR(out.cos_incidence[i], 1.0 / d.norm(), 1e-5);
      } else if (outside > kMargin) {
        ++misses;
        ASSERT_EQ(out.frame.depth[i], 0.0f) << u << "," << v;
        ASSERT_EQ(out.object[i], -1);
        ASSERT_EQ(out.frame.rgb[3 * i], 0);
      }
    }
  }
  EXPECT_GT(hits, 3000);
  EXPECT_GT(misses, 30000);
}

TEST(Render, TiltedViewOfPlaneMatchesRayPlaneIntersection) {
  const sr::Scene scene = box_scene({0.0, 0.0, -0.05}, {20.0, 20.0, 0.1});  // top face z = 0
  const sr::RayTracer tracer(scene);
  const sr::CameraIntrinsics k = sr::CameraIntrinsics::from_horizontal_fov(200, 150, 1.3);
  sr::Renderer renderer(tracer, k);
  const Eigen::Vector3d eye(0.3, -0.2, 2.2);
  for (const auto& [yaw, pitch] : std::vector<std::pair<double, double>>{{0.7, 0.6}, {-2.4, 1.1}, {2.0, kPi / 2}}) {
    const sr::CameraPose pose = sr::CameraPose::from_drone_state(eye, yaw, pitch);
    const sr::RenderOutput& out = renderer.render(pose);
    int hits = 0;
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const Eigen::Vector3d d = pose.world_from_camera.linear() * pixel_ray(k, u, v);
        const double t = d.z() < 0 ? -eye.z() / d.z() : std::numeric_limits<double>::infinity();
        const Eigen::Vector3d p = eye + t * d;
        const double outside = std::max(std::abs(p.x()), std::abs(p.y())) - 10.0;
        const int i = v * k.width + u;
        if (outside < -1e-3) {
          ++hits;
          ASSERT_NEAR(out.frame.depth[i], t, 1e-5 * std::max(1.0, t)) << u << "," << v;
          ASSERT_NEAR(out.cos_incidence[i], -d.z() / d.norm(), 1e-5);
        } else if (outside > 1e-3) {
          ASSERT_EQ(out.frame.depth[i], 0.0f) << u << "," << v;
        }
      }
    }
    EXPECT_GT(hits, k.width * k.height / 3);
  }
}

TEST(Render, RayCastQueryReportsDistanceObjectAndNormal) {
  const sr::Scene scene = box_scene({3.0, 0.0, 0.0}, {1.0, 2.0, 2.0});  // x in [2.5, 3.5]
  const sr::RayTracer tracer(scene);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> spread(-1.5f, 1.5f);
  std::vector<Eigen::Vector3f> origins, directions;
  for (int i = 0; i < 1001; ++i) {  // not a multiple of the packet width
    origins.emplace_back(0.0f, spread(rng), spread(rng));
    directions.emplace_back(i % 2 ? 1.0f : 2.0f, 0.0f, 0.0f);  // unit and non-unit
  }
  origins.emplace_back(5.0f, 0.0f, 0.0f);  // from behind the box, looking back at it
  directions.emplace_back(-1.0f, 0.0f, 0.0f);
  origins.emplace_back(0.0f, 0.0f, 0.0f);  // away from the box
  directions.emplace_back(-1.0f, 0.0f, 0.0f);
  std::vector<sr::RayHit> hits(origins.size());
  tracer.intersect(origins, directions, hits);
  for (std::size_t i = 0; i < 1001; ++i) {
    const bool inside = std::abs(origins[i].y()) < 1.0f && std::abs(origins[i].z()) < 1.0f;
    const bool clear = std::abs(std::abs(origins[i].y()) - 1.0f) > 1e-4f && std::abs(std::abs(origins[i].z()) - 1.0f) > 1e-4f;
    if (!clear) continue;
    ASSERT_EQ(hits[i].hit(), inside) << i;
    if (inside) {
      ASSERT_NEAR(hits[i].distance, 2.5f / directions[i].x(), 1e-6f);
      ASSERT_EQ(hits[i].object, 0);
      ASSERT_LT((hits[i].normal - Eigen::Vector3f(-1, 0, 0)).norm(), 1e-6f);
      const Eigen::Vector3i& tri = scene.mesh().triangles[hits[i].triangle];
      for (int c = 0; c < 3; ++c) ASSERT_FLOAT_EQ(scene.mesh().vertices[tri[c]].x(), 2.5f);  // a front-face triangle
    } else {
      ASSERT_EQ(hits[i].object, -1);
      ASSERT_TRUE(std::isinf(hits[i].distance));
    }
  }
  EXPECT_NEAR(hits[1001].distance, 1.5f, 1e-6f);
  EXPECT_LT((hits[1001].normal - Eigen::Vector3f(1, 0, 0)).norm(), 1e-6f);
  EXPECT_FALSE(hits[1002].hit());

  // t_far stops short of the box.
  std::vector<sr::RayHit> short_hits(1);
  tracer.intersect(std::span(origins).first(1), std::span(directions).first(1), short_hits, 0.0f, 0.5f);
  EXPECT_FALSE(short_hits[0].hit());
}

// --- depth noise ----------------------------------------------------------------------------

namespace {

// Nguyen, Izadi and Lovell (2012), written out independently of the implementation.
double paper_axial_sigma(double z, double theta) {
  return 0.0012 + 0.0019 * std::pow(z - 0.4, 2) + 0.0001 / std::sqrt(z) * theta * theta / std::pow(kPi / 2 - theta, 2);
}
double paper_lateral_sigma_px(double theta) { return 0.8 + 0.035 * theta / (kPi / 2 - theta); }

}  // namespace

TEST(DepthNoise, FormulaValues) {
  EXPECT_NEAR(sr::DepthNoise::axial_sigma(0.4, 0.0), 0.0012, 1e-15);
  EXPECT_NEAR(sr::DepthNoise::axial_sigma(2.4, 0.0), 0.0012 + 0.0019 * 4.0, 1e-15);
  EXPECT_NEAR(sr::DepthNoise::axial_sigma(1.0, kPi / 4), 0.0012 + 0.0019 * 0.36 + 0.0001, 1e-15);
  EXPECT_NEAR(sr::DepthNoise::lateral_sigma_px(0.0), 0.8, 1e-15);
  EXPECT_NEAR(sr::DepthNoise::lateral_sigma_px(kPi / 4), 0.835, 1e-15);
  for (const double z : {0.5, 1.0, 2.0, 4.0}) {
    for (const double theta : {0.0, 0.3, 0.9, 1.3}) {
      EXPECT_NEAR(sr::DepthNoise::axial_sigma(z, theta), paper_axial_sigma(z, theta), 1e-12);
      EXPECT_NEAR(sr::DepthNoise::lateral_sigma_px(theta), paper_lateral_sigma_px(theta), 1e-12);
    }
  }
}

namespace {

// A wall whose near face passes through (distance, 0, 0) with its normal turned by `angle` from
// −x about world z; the camera sits at the origin looking along +x.
sr::Scene wall_scene(double distance, double angle) {
  sr::SceneConfig config;
  sr::Material plaster;
  plaster.name = "plaster";
  plaster.texture = sr::TextureKind::plaster;
  config.materials.push_back(plaster);
  sr::SceneObjectConfig wall;
  wall.name = "wall";
  wall.kind = sr::ObjectKind::structure;
  wall.origin = Eigen::Vector3d(distance, 0.0, 0.0) + 0.05 * Eigen::Vector3d(std::cos(angle), std::sin(angle), 0.0);
  wall.yaw = angle;
  wall.boxes.push_back({Eigen::Vector3d::Zero(), Eigen::Vector3d(0.1, 60.0, 60.0), 0.0, "plaster"});
  config.objects.push_back(wall);
  return sr::Scene::from_config(config);
}

double angle_of(float cos_incidence) { return std::acos(std::clamp(static_cast<double>(cos_incidence), 0.0, 1.0)); }

}  // namespace

// Residuals normalised by σ_z(z, θ) have unit standard deviation. Head-on walls run with lateral
// noise (z-depth is constant over a fronto-parallel wall, so resampling moves nothing but θ, and
// only pixels with θ < 25° count, where σ_z barely depends on θ); tilted walls without.
TEST(DepthNoise, AxialSpreadMatchesFormulaOnWalls) {
  const sr::CameraPose pose = sr::CameraPose::from_drone_state(Eigen::Vector3d::Zero(), 0.0, 0.0);
  struct View {
    double distance, angle_deg;
  };
  for (const View view : {View{0.8, 0}, View{1.5, 0}, View{2.5, 0}, View{3.5, 0}, View{2.0, 30}, View{1.5, 60},
                          View{2.0, 75}}) {
    SCOPED_TRACE("distance " + std::to_string(view.distance) + " angle " + std::to_string(view.angle_deg));
    const bool head_on = view.angle_deg == 0;
    const sr::Scene scene = wall_scene(view.distance, view.angle_deg * kPi / 180);
    const sr::RayTracer tracer(scene);
    sr::Renderer renderer(tracer);
    const sr::RenderOutput& out = renderer.render(pose);
    sr::DepthNoiseParams params;
    params.lateral = head_on;
    params.seed = 1234;
    sr::DepthNoise noise(params);
    std::vector<float> noisy(out.frame.depth.size());
    noise.apply(out.frame.intrinsics, out.frame.depth, out.cos_incidence, noisy);

    double sum = 0, sum_sq = 0, raw_sq = 0, sigma_sq = 0;
    int n = 0;
    for (std::size_t i = 0; i < noisy.size(); ++i) {
      const double z = out.frame.depth[i], theta = angle_of(out.cos_incidence[i]);
      if (z <= 0 || noisy[i] == 0.0f || (head_on && theta > 25 * kPi / 180)) continue;
      if (head_on) {
        ASSERT_NEAR(z, view.distance, 1e-5);
      }
      const double sigma = paper_axial_sigma(z, theta);
      const double r = (noisy[i] - z) / sigma;
      sum += r;
      sum_sq += r * r;
      raw_sq += (noisy[i] - z) * (noisy[i] - z);
      sigma_sq += sigma * sigma;
      ++n;
    }
    ASSERT_GE(n, 10000);
    const double mean = sum / n;
    const double std_dev = std::sqrt((sum_sq - n * mean * mean) / (n - 1));
    EXPECT_NEAR(mean, 0.0, 0.05);
    EXPECT_NEAR(std_dev, 1.0, 0.05);
    EXPECT_NEAR(std::sqrt(raw_sq / sigma_sq), 1.0, 0.05);  // the same in metres, pooled over pixels
  }
}

TEST(DepthNoise, NoneModeReturnsExactDepth) {
  const sr::Scene scene = wall_scene(2.0, 0.5);
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const sr::RenderOutput& out = renderer.render(sr::CameraPose::from_drone_state(Eigen::Vector3d::Zero(), 0.1, 0.2));
  sr::DepthNoiseParams params;
  params.mode = sr::DepthNoiseMode::none;
  sr::DepthNoise noise(params);
  std::vector<float> noisy(out.frame.depth.size(), -1.0f);
  noise.apply(out.frame.intrinsics, out.frame.depth, out.cos_incidence, noisy);
  EXPECT_EQ(std::memcmp(noisy.data(), out.frame.depth.data(), noisy.size() * sizeof(float)), 0);
}

TEST(DepthNoise, DropoutsOnlyAboveGrazingThreshold) {
  const sr::Scene scene = wall_scene(2.0, 70 * kPi / 180);
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const sr::RenderOutput& out = renderer.render(sr::CameraPose::from_drone_state(Eigen::Vector3d::Zero(), 0.0, 0.0));
  for (const double threshold_deg : {80.0, 72.0}) {
    sr::DepthNoiseParams params;
    params.lateral = false;
    params.dropout_angle = threshold_deg * kPi / 180;
    sr::DepthNoise noise(params);
    std::vector<float> noisy(out.frame.depth.size());
    noise.apply(out.frame.intrinsics, out.frame.depth, out.cos_incidence, noisy);
    int dropped = 0, kept = 0;
    for (std::size_t i = 0; i < noisy.size(); ++i) {
      if (out.frame.depth[i] <= 0) {
        ASSERT_EQ(noisy[i], 0.0f);
        continue;
      }
      const double theta = angle_of(out.cos_incidence[i]);
      if (std::abs(theta - params.dropout_angle) < 1e-6) continue;
      ASSERT_EQ(noisy[i] == 0.0f, theta > params.dropout_angle) << "pixel " << i << " theta " << theta;
      (noisy[i] == 0.0f ? dropped : kept)++;
    }
    EXPECT_GT(dropped, 1000);
    EXPECT_GT(kept, 1000);
  }
}

// Lateral noise on a synthetic ramp whose depth encodes the pixel: the resampling offsets follow
// round(σ_L · N(0, 1)) in u and in v.
TEST(DepthNoise, LateralJitterFollowsSigmaL) {
  const sr::CameraIntrinsics k = sr::default_intrinsics();
  const double theta = 30 * kPi / 180;
  std::vector<float> depth(k.width * k.height), cos_incidence(depth.size(), static_cast<float>(std::cos(theta)));
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) depth[v * k.width + u] = static_cast<float>(1.0 + 1e-4 * u + 1e-2 * v);
  }
  sr::DepthNoiseParams params;
  params.axial = false;
  params.seed = 99;
  sr::DepthNoise noise(params);
  std::vector<float> noisy(depth.size());
  noise.apply(k, depth, cos_incidence, noisy);

  const double sigma = paper_lateral_sigma_px(theta);
  double expected_var = 0;  // Var(round(σ n)), n ~ N(0, 1)
  for (int s = -8; s <= 8; ++s) {
    const double p = 0.5 * (std::erf((s + 0.5) / (sigma * std::sqrt(2.0))) - std::erf((s - 0.5) / (sigma * std::sqrt(2.0))));
    expected_var += s * s * p;
  }
  double sum_u = 0, sum_v = 0, sq_u = 0, sq_v = 0;
  int n = 0;
  for (int v = 10; v < k.height - 10; ++v) {
    for (int u = 10; u < k.width - 10; ++u) {
      const double residual = noisy[v * k.width + u] - depth[v * k.width + u];
      const double dv = std::round(residual / 1e-2);
      const double du = std::round((residual - 1e-2 * dv) / 1e-4);
      ASSERT_NEAR(residual, 1e-2 * dv + 1e-4 * du, 2e-6);
      sum_u += du;
      sum_v += dv;
      sq_u += du * du;
      sq_v += dv * dv;
      ++n;
    }
  }
  EXPECT_NEAR(sum_u / n, 0.0, 0.02);
  EXPECT_NEAR(sum_v / n, 0.0, 0.02);
  EXPECT_NEAR(sq_u / n / expected_var, 1.0, 0.05);
  EXPECT_NEAR(sq_v / n / expected_var, 1.0, 0.05);
}

TEST(DepthNoise, SeededAndDeterministic) {
  const sr::Scene scene = wall_scene(2.0, 0.3);
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const sr::RenderOutput& out = renderer.render(sr::CameraPose::from_drone_state(Eigen::Vector3d::Zero(), 0.0, 0.0));
  const auto run = [&](std::uint64_t seed, int frames) {
    sr::DepthNoiseParams params;
    params.seed = seed;
    sr::DepthNoise noise(params);
    std::vector<float> noisy(out.frame.depth.size());
    for (int f = 0; f < frames; ++f) noise.apply(out.frame.intrinsics, out.frame.depth, out.cos_incidence, noisy);
    return noisy;
  };
  EXPECT_EQ(run(5, 2), run(5, 2));
  EXPECT_NE(run(5, 2), run(6, 2));
  EXPECT_NE(run(5, 1), run(5, 2));  // the generator advances between frames
}

// --- scenes ---------------------------------------------------------------------------------

namespace {

// Each box's 8 vertices (emitted in config order) are its corners placed by the object pose and the
// box yaw.
void expect_box_corners(const sr::SceneConfig& config, const sr::LabelledMesh& mesh) {
  std::size_t first_vertex = 0;
  for (const auto& object : config.objects) {
    const Eigen::Matrix3d object_rotation = Eigen::AngleAxisd(object.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (const auto& box : object.boxes) {
      const Eigen::Matrix3d box_rotation = Eigen::AngleAxisd(box.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      ASSERT_LE(first_vertex + 8, mesh.vertices.size());
      for (const double sx : {-0.5, 0.5}) {
        for (const double sy : {-0.5, 0.5}) {
          for (const double sz : {-0.5, 0.5}) {
            const Eigen::Vector3d corner =
                object.origin + object_rotation * (box.centre + box_rotation * Eigen::Vector3d(sx, sy, sz).cwiseProduct(box.size));
            const bool found = std::any_of(mesh.vertices.begin() + first_vertex, mesh.vertices.begin() + first_vertex + 8,
                                           [&](const Eigen::Vector3f& p) { return (p.cast<double>() - corner).norm() < 1e-5; });
            ASSERT_TRUE(found) << object.name << " corner " << corner.transpose();
          }
        }
      }
      first_vertex += 8;
    }
  }
  EXPECT_EQ(first_vertex, mesh.vertices.size());
}

}  // namespace

TEST(Scene, BoxPoseComposesObjectAndBoxYaw) {
  sr::SceneConfig config;
  sr::Material wood;
  wood.name = "wood";
  wood.texture = sr::TextureKind::wood;
  config.materials.push_back(wood);
  sr::SceneObjectConfig object;
  object.name = "crate";
  object.origin = {1.0, -2.0, 0.0};
  object.yaw = 0.4;
  object.boxes.push_back({{0.5, 0.2, 0.3}, {0.6, 0.4, 0.6}, 0.7, "wood"});
  object.boxes.push_back({{-0.5, 0.0, 0.1}, {0.2, 0.2, 0.2}, 0.0, "wood"});
  config.objects.push_back(object);
  const sr::Scene scene = sr::Scene::from_config(config);
  expect_box_corners(config, scene.mesh());
  EXPECT_EQ(scene.mesh().triangles.size(), 24u);
  config.objects[0].boxes[1].material = "steel";
  EXPECT_THROW(sr::Scene::from_config(config), std::runtime_error);
}

// --- the paper room -------------------------------------------------------------------------

TEST(Room, LabelsGeometryAndLimits) {
  const sr::SceneConfig config = sr::load_scene_config(kRoomYaml);
  const sr::Scene scene = sr::Scene::from_config(config);
  const sr::LabelledMesh& mesh = scene.mesh();

  const std::vector<std::string> names = {"floor", "walls", "wardrobe", "table", "sofa_1", "sofa_2"};
  EXPECT_EQ(mesh.object_names, names);
  std::size_t boxes = 0;
  for (const auto& object : config.objects) boxes += object.boxes.size();
  EXPECT_EQ(mesh.triangles.size(), 12 * boxes);
  ASSERT_EQ(mesh.triangle_object.size(), mesh.triangles.size());
  std::vector<int> per_object(names.size(), 0);
  for (const int object : mesh.triangle_object) {
    ASSERT_GE(object, 0);
    ASSERT_LT(object, static_cast<int>(names.size()));
    ++per_object[object];
  }
  for (std::size_t o = 0; o < names.size(); ++o) EXPECT_GT(per_object[o], 0) << names[o];
  EXPECT_EQ(per_object[scene.object_id("walls")], 4 * 12);

  expect_box_corners(config, mesh);

  // Furniture inside Q's footprint and below 1.9 m; walls outside the ±4.5 m room; floor top at 0.
  Eigen::Vector3f wall_max = Eigen::Vector3f::Constant(-1e9f);
  float furniture_top = 0, floor_top = -1e9f, wall_inner = 1e9f;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const std::string& name = names[mesh.triangle_object[t]];
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3f& p = mesh.vertices[mesh.triangles[t][c]];
      if (name == "floor") {
        floor_top = std::max(floor_top, p.z());
      } else if (name == "walls") {
        wall_max = wall_max.cwiseMax(p);
        wall_inner = std::min(wall_inner, std::max(std::abs(p.x()), std::abs(p.y())));
      } else {
        ASSERT_LE(std::abs(p.x()), 4.0f) << name;
        ASSERT_LE(std::abs(p.y()), 4.0f) << name;
        ASSERT_GE(p.z(), -1e-6f) << name;
        furniture_top = std::max(furniture_top, p.z());
      }
    }
  }
  EXPECT_LT(furniture_top, 1.9f);
  EXPECT_GT(furniture_top, 1.2f);  // the wardrobe rises above Q
  EXPECT_FLOAT_EQ(floor_top, 0.0f);
  EXPECT_NEAR(wall_max.z(), 2.8f, 1e-6f);
  EXPECT_NEAR(wall_inner, 4.5f, 1e-5f);

  // Every object is a union of closed, consistently outward-wound boxes: each directed edge occurs
  // once and its reverse once, and the enclosed volume is positive.
  for (std::size_t o = 0; o < names.size(); ++o) {
    std::map<std::pair<int, int>, int> directed;
    double volume = 0;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      if (mesh.triangle_object[t] != static_cast<int>(o)) continue;
      const Eigen::Vector3i& tri = mesh.triangles[t];
      for (int c = 0; c < 3; ++c) ++directed[{tri[c], tri[(c + 1) % 3]}];
      volume += mesh.vertices[tri[0]].cast<double>().dot(mesh.vertices[tri[1]].cast<double>().cross(mesh.vertices[tri[2]].cast<double>())) / 6;
    }
    for (const auto& [edge, count] : directed) {
      ASSERT_EQ(count, 1) << names[o];
      ASSERT_EQ(directed.count({edge.second, edge.first}), 1u) << names[o];
    }
    double box_volume = 0;
    for (const auto& box : config.objects[o].boxes) box_volume += box.size.prod();
    EXPECT_NEAR(volume, box_volume, 1e-4 * box_volume) << names[o];
  }
}

TEST(Room, RenderedViewLooksTextured) {
  const sr::Scene scene = sr::Scene::from_yaml(kRoomYaml);
  const sr::RayTracer tracer(scene);
  sr::Renderer renderer(tracer);
  const sr::RenderOutput& out = renderer.render(sr::CameraPose::from_drone_state({-3.5, -3.5, 2.2}, kPi / 4, 0.6));
  std::set<int> seen;
  int hits = 0;
  double floor_sum = 0, floor_sq = 0;
  int floor_n = 0;
  for (std::size_t i = 0; i < out.object.size(); ++i) {
    if (out.object[i] < 0) continue;
    ++hits;
    seen.insert(out.object[i]);
    if (out.object[i] == scene.object_id("floor")) {
      const double luma = 0.299 * out.frame.rgb[3 * i] + 0.587 * out.frame.rgb[3 * i + 1] + 0.114 * out.frame.rgb[3 * i + 2];
      floor_sum += luma;
      floor_sq += luma * luma;
      ++floor_n;
    }
  }
  EXPECT_GT(hits, static_cast<int>(out.object.size() * 9 / 10));
  EXPECT_GE(seen.size(), 5u);
  ASSERT_GT(floor_n, 1000);
  const double floor_mean = floor_sum / floor_n;
  EXPECT_GT(floor_mean, 60.0);
  EXPECT_GT(std::sqrt(floor_sq / floor_n - floor_mean * floor_mean), 5.0);  // tiles, not a flat colour
}

TEST(Room, TexturedPlyRoundTripThroughOpen3d) {
  const sr::Scene scene = sr::Scene::from_yaml(kRoomYaml);
  const double max_edge = 0.3;
  const sr::LabelledMesh textured = scene.textured_mesh(max_edge);
  ASSERT_EQ(textured.vertex_colors.size(), textured.vertices.size());
  ASSERT_EQ(textured.triangle_object.size(), textured.triangles.size());
  EXPECT_GT(textured.triangles.size(), 10 * scene.mesh().triangles.size());

  // Bisection keeps the surface: same area per object, no edge longer than max_edge.
  const auto areas = [](const sr::LabelledMesh& m) {
    std::vector<double> area(m.object_names.size(), 0.0);
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
      const Eigen::Vector3d a = m.vertices[m.triangles[t][0]].cast<double>();
      const Eigen::Vector3d b = m.vertices[m.triangles[t][1]].cast<double>();
      const Eigen::Vector3d c = m.vertices[m.triangles[t][2]].cast<double>();
      area[m.triangle_object[t]] += 0.5 * (b - a).cross(c - a).norm();
    }
    return area;
  };
  const std::vector<double> before = areas(scene.mesh()), after = areas(textured);
  for (std::size_t o = 0; o < before.size(); ++o) EXPECT_NEAR(after[o], before[o], 1e-4 * before[o]);
  for (const Eigen::Vector3i& tri : textured.triangles) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_LE((textured.vertices[tri[c]] - textured.vertices[tri[(c + 1) % 3]]).norm(), max_edge + 1e-5);
    }
  }

  const std::filesystem::path path = temp_dir() / "room.ply";
  sr::write_ply(textured, path);
  const sr::Scene loaded = sr::Scene::from_mesh_file(path);
  EXPECT_EQ(loaded.mesh().vertices.size(), textured.vertices.size());
  EXPECT_EQ(loaded.mesh().triangles.size(), textured.triangles.size());
  EXPECT_EQ(loaded.mesh().object_names, std::vector<std::string>{"room"});
  ASSERT_EQ(loaded.mesh().vertex_colors.size(), textured.vertex_colors.size());
  for (std::size_t i = 0; i < textured.vertices.size(); i += 97) {
    ASSERT_LT((loaded.mesh().vertices[i] - textured.vertices[i]).norm(), 1e-6f);
    ASSERT_LT((loaded.mesh().vertex_colors[i] - textured.vertex_colors[i]).cwiseAbs().maxCoeff(), 1.0f / 255 + 1e-6f);
  }
  std::filesystem::remove_all(path.parent_path());
}

// The display copy is coarser but stays on the surface, with a colour per vertex.
TEST(Room, DisplayMeshIsCoarserAndStaysOnTheSurface) {
  const sr::Scene scene = sr::Scene::from_yaml(kRoomYaml);
  const sr::LabelledMesh fine = scene.textured_mesh(0.05);
  const sr::LabelledMesh coarse = sr::simplify_for_display(fine, 0.15);
  ASSERT_FALSE(coarse.triangles.empty());
  EXPECT_LT(coarse.triangles.size(), fine.triangles.size() / 4);
  ASSERT_EQ(coarse.vertex_colors.size(), coarse.vertices.size());
  EXPECT_EQ(coarse.triangle_object, std::vector<int>(coarse.triangles.size(), 0));
  EXPECT_EQ(coarse.object_names, fine.object_names);
  // Vertex clustering moves a vertex at most to its cell's mean: within a cell diagonal of the surface.
  const sr::RayTracer tracer(scene);
  for (std::size_t i = 0; i < coarse.vertices.size(); i += 53) {
    std::vector<Eigen::Vector3f> origins, directions;
    for (const Eigen::Vector3f& d : {Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitZ()}) {
      origins.push_back(coarse.vertices[i] - 0.2f * d);
      directions.push_back(d);
    }
    std::vector<sr::RayHit> hits(3);
    tracer.intersect(origins, directions, hits, 0.0f, 0.4f);
    EXPECT_TRUE(hits[0].hit() || hits[1].hit() || hits[2].hit()) << "vertex " << i << " far from every surface";
  }
  EXPECT_THROW(sr::simplify_for_display(fine, 0.0), std::invalid_argument);
  EXPECT_TRUE(sr::simplify_for_display(sr::LabelledMesh{}, 0.1).triangles.empty());
}

TEST(Room, ObjMeshLoadsAsOneObject) {
  const std::filesystem::path path = temp_dir() / "tetra.obj";
  std::ofstream(path) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  const sr::Scene scene = sr::Scene::from_mesh_file(path);
  EXPECT_EQ(scene.mesh().vertices.size(), 4u);
  EXPECT_EQ(scene.mesh().triangles.size(), 4u);
  EXPECT_EQ(scene.mesh().object_names, std::vector<std::string>{"tetra"});
  EXPECT_EQ(scene.mesh().triangle_object, std::vector<int>(4, 0));

  const sr::RayTracer tracer(scene);
  std::vector<Eigen::Vector3f> origins{{0.2f, 0.2f, 5.0f}}, directions{{0.0f, 0.0f, -1.0f}};
  std::vector<sr::RayHit> hits(1);
  tracer.intersect(origins, directions, hits);
  ASSERT_TRUE(hits[0].hit());
  EXPECT_NEAR(hits[0].distance, 5.0f - 0.6f, 1e-5f);  // the face x + y + z = 1
  EXPECT_THROW(sr::Scene::from_mesh_file(temp_dir() / "missing.ply"), std::runtime_error);
  std::filesystem::remove_all(path.parent_path());
}

// --- scene configuration errors ---------------------------------------------------------------

namespace {

// Loads paper_room.yaml with `from` replaced by `to` and returns the error message ("" if none).
std::string config_error(const std::string& from, const std::string& to) {
  std::string text = read_text(kRoomYaml);
  const std::size_t at = text.find(from);
  if (at == std::string::npos) return "test bug: '" + from + "' not in the YAML";
  text.replace(at, from.size(), to);
  const std::filesystem::path path = temp_dir() / "broken_room.yaml";
  std::ofstream(path) << text;
  try {
    sr::load_scene_config(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

void expect_mentions(const std::string& message, const std::vector<std::string>& parts) {
  ASSERT_FALSE(message.empty()) << "no error; expected one about " << parts.at(1);
  for (const std::string& part : parts) EXPECT_NE(message.find(part), std::string::npos) << message << "\n lacks: " << part;
}

}  // namespace

TEST(SceneConfig, PaperRoomLoads) {
  const sr::SceneConfig config = sr::load_scene_config(kRoomYaml);
  EXPECT_EQ(config.objects.size(), 6u);
  EXPECT_DOUBLE_EQ(config.max_furniture_top, 1.9);
  EXPECT_EQ(config.objects[3].name, "table");
  EXPECT_NEAR(config.objects[3].yaw, 12 * kPi / 180, 1e-12);
  EXPECT_EQ(config.objects[3].kind, sr::ObjectKind::furniture);
}

TEST(SceneConfig, ErrorsNameFileKeyAndValue) {
  const std::string file = (temp_dir() / "broken_room.yaml").string();
  expect_mentions(config_error("max_furniture_top: 1.9", "max_furniture_top: 1.9\nceiling_height: 2.8"),
                  {file, "ceiling_height", "2.8", "unknown key"});
  expect_mentions(config_error("max_furniture_top: 1.9", "max_furniture_top: high"), {file, "max_furniture_top", "high"});
  expect_mentions(config_error("max_furniture_top: 1.9", "max_furniture_top: -3"), {file, "max_furniture_top", "-3"});
  expect_mentions(config_error("size: [1.6, 0.9, 0.04]", "size: [1.6, -0.9, 0.04]"),
                  {file, "objects[3].boxes[0].size", "[1.6, -0.9, 0.04]"});
  expect_mentions(config_error("size: [1.6, 0.9, 0.04]", "size: [1.6, 0.9]"), {file, "objects[3].boxes[0].size", "[1.6, 0.9]"});
  expect_mentions(config_error("size: [1.6, 0.9, 0.04]", "size: [1.6, wide, 0.04]"), {file, "objects[3].boxes[0].size[1]", "wide"});
  expect_mentions(config_error("material: walnut}           # top", "material: teak}"),
                  {file, "objects[3].boxes[0].material", "teak"});
  expect_mentions(config_error("color: [0.80, 0.76, 0.70]", "color: [0.80, 1.76, 0.70]"),
                  {file, "materials.floor_tiles.color", "[0.80, 1.76, 0.70]"});
  expect_mentions(config_error("texture: tiles", "texture: marble"), {file, "materials.floor_tiles.texture", "marble"});
  expect_mentions(config_error("kind: furniture\n    origin: [2.6", "kind: chair\n    origin: [2.6"), {file, "objects[2].kind", "chair"});
  expect_mentions(config_error("yaw_deg: 12", "yaw_deg: 1200"), {file, "objects[3].yaw_deg", "1200"});
  expect_mentions(config_error("yaw_deg: 12", "yaw_deg: [12]"), {file, "objects[3].yaw_deg", "[12]"});
  // Furniture outside the footprint or too tall.
  expect_mentions(config_error("origin: [2.6, 3.55, 0.0]", "origin: [2.6, 3.75, 0.0]"),
                  {file, "objects[2].boxes[0]", "[0.0, 0.02, 0.04]", "furniture_footprint"});
  expect_mentions(config_error("{centre: [0.0, -0.01, 1.84]", "{centre: [0.0, -0.01, 1.89]"),
                  {file, "objects[2].boxes[2]", "[0.0, -0.01, 1.89]", "max_furniture_top"});
  expect_mentions(config_error("- name: table", "- name: sofa_1"), {file, "objects[", "sofa_1", "duplicate"});
  expect_mentions(config_error("\nfurniture_footprint:", "\nfurniture_footprint_typo:"), {file, "furniture_footprint_typo"});
  std::filesystem::remove_all(std::filesystem::path(file).parent_path());
}
