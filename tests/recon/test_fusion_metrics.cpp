#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "stealthcov/recon/fusion.hpp"
#include "stealthcov/recon/metrics.hpp"

namespace stealthcov::recon {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;
using Eigen::Vector3i;

// ---------------------------------------------------------------------------------------------
// Test meshes

// Appends the triangles (indices into vertices) to mesh as a new object called name.
void append(LabelledMesh& mesh, const std::vector<Vector3d>& vertices,
            const std::vector<Vector3i>& triangles, const std::string& name) {
  const int offset = int(mesh.vertices.size());
  const int object = int(mesh.object_names.size());
  mesh.object_names.push_back(name);
  for (const Vector3d& v : vertices) mesh.vertices.push_back(v.cast<float>());
  for (const Vector3i& t : triangles) {
    mesh.triangles.push_back(t + Vector3i::Constant(offset));
    mesh.triangle_object.push_back(object);
  }
}

// Axis-aligned box with outward-facing triangles; face order -x, +x, -y, +y, -z, +z.
void append_box(LabelledMesh& mesh, const Vector3d& lo, const Vector3d& hi, const std::string& name,
                std::array<bool, 6> faces = {true, true, true, true, true, true}) {
  std::vector<Vector3d> vertices;
  for (int i = 0; i < 8; ++i) {
    vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                          i & 4 ? hi.z() : lo.z());
  }
  const std::array<std::array<int, 4>, 6> quads = {
      {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}}};
  std::vector<Vector3i> triangles;
  for (int f = 0; f < 6; ++f) {
    if (!faces[f]) continue;
    const auto& q = quads[f];
    triangles.emplace_back(q[0], q[1], q[2]);
    triangles.emplace_back(q[0], q[2], q[3]);
  }
  append(mesh, vertices, triangles, name);
}

// Rectangle [x0, x1] x [y0, y1] at height z, normal +z, as an n x n grid of quads.
void append_plane(LabelledMesh& mesh, double x0, double x1, double y0, double y1, double z, int n,
                  const std::string& name) {
  std::vector<Vector3d> vertices;
  std::vector<Vector3i> triangles;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      vertices.emplace_back(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * j / n, z);
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const int v = j * (n + 1) + i;
      triangles.emplace_back(v, v + 1, v + n + 2);
      triangles.emplace_back(v, v + n + 2, v + n + 1);
    }
  }
  append(mesh, vertices, triangles, name);
}

void append_icosphere(LabelledMesh& mesh, const Vector3d& centre, double radius, int subdivisions,
                      const std::string& name) {
  const double g = (1 + std::sqrt(5.0)) / 2;
  std::vector<Vector3d> v = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0},
                             {0, -1, g}, {0, 1, g}, {0, -1, -g}, {0, 1, -g},
                             {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  std::vector<Vector3i> t = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                             {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                             {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                             {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (Vector3d& p : v) p.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    const auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto [it, inserted] = midpoint.try_emplace(key, int(v.size()));
      if (inserted) v.push_back((v[a] + v[b]).normalized());
      return it->second;
    };
    std::vector<Vector3i> finer;
    for (const Vector3i& f : t) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      finer.insert(finer.end(), {{f[0], ab, ca}, {f[1], bc, ab}, {f[2], ca, bc}, {ab, bc, ca}});
    }
    t = std::move(finer);
  }
  for (Vector3d& p : v) p = centre + radius * p;
  append(mesh, v, t, name);
}

// ---------------------------------------------------------------------------------------------
// Point-triangle distance

double segment_distance2(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
  const Vector3d ab = b - a;
  double t = ab.squaredNorm() > 0 ? (p - a).dot(ab) / ab.squaredNorm() : 0;
  t = std::clamp(t, 0.0, 1.0);
  return (p - (a + t * ab)).squaredNorm();
}

// Independent reference: plane projection when it falls inside, otherwise the nearest edge.
double brute_distance2(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const Vector3d n = (b - a).cross(c - a);
  double best = std::min(
      {segment_distance2(p, a, b), segment_distance2(p, b, c), segment_distance2(p, c, a)});
  if (n.squaredNorm() > 1e-20) {
    const Vector3d q = p - n.dot(p - a) / n.squaredNorm() * n;
    const bool inside = (b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 &&
                        (a - c).cross(q - c).dot(n) >= 0;
    if (inside) best = std::min(best, (p - q).squaredNorm());
  }
  return best;
}

Vector3d random_vector(std::mt19937_64& rng, double half_width) {
  std::uniform_real_distribution<double> u(-half_width, half_width);
  return {u(rng), u(rng), u(rng)};
}

TEST(PointTriangle, MatchesBruteForceInEveryVoronoiRegion) {
  std::mt19937_64 rng(7);
  // Regions: 0..2 vertex a, b, c; 3 edge ab, 4 edge bc, 5 edge ca; 6 face.
  std::array<int, 7> hits{};
  for (int trial = 0; trial < 20000; ++trial) {
    const Vector3d a = random_vector(rng, 1), b = random_vector(rng, 1), c = random_vector(rng, 1);
    const Vector3d p = random_vector(rng, 2);
    const ClosestPoint cp = closest_point_on_triangle(p, a, b, c);
    ASSERT_NEAR(cp.squared_distance, brute_distance2(p, a, b, c), 1e-10);
    const Vector3d& w = cp.barycentric;
    ASSERT_NEAR(w.sum(), 1.0, 1e-12);
    ASSERT_GE(w.minCoeff(), -1e-12);
    ASSERT_LT((w[0] * a + w[1] * b + w[2] * c - cp.point).norm(), 1e-12);
    ASSERT_NEAR((p - cp.point).squaredNorm(), cp.squared_distance, 1e-12);
    const int zeros = int((w.array() == 0).count());
    int region = 6;
    if (zeros == 2) {
      Eigen::Index k = 0;
      w.maxCoeff(&k);
      region = int(k);
    } else if (zeros == 1) {
      region = w[2] == 0 ? 3 : w[0] == 0 ? 4 : 5;
    }
    ++hits[region];
  }
  for (int region = 0; region < 7; ++region) EXPECT_GT(hits[region], 100) << "region " << region;
}

TEST(PointTriangle, DegenerateTrianglesAreSegments) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 1000; ++trial) {
    const Vector3d a = random_vector(rng, 1), b = random_vector(rng, 1);
    const Vector3d p = random_vector(rng, 2);
    const double expected = segment_distance2(p, a, b);
    EXPECT_NEAR(closest_point_on_triangle(p, a, b, 0.5 * (a + b)).squared_distance, expected,
                1e-12);
    EXPECT_NEAR(closest_point_on_triangle(p, a, b, b).squared_distance, expected, 1e-12);
    EXPECT_NEAR(closest_point_on_triangle(p, a, a, a).squared_distance, (p - a).squaredNorm(),
                1e-12);
  }
}

TEST(TriangleBvh, MatchesBruteForceOverAllTriangles) {
  std::mt19937_64 rng(11);
  LabelledMesh soup;
  std::vector<Vector3d> vertices;
  std::vector<Vector3i> triangles;
  for (int t = 0; t < 2000; ++t) {
    const Vector3d centre = random_vector(rng, 3);
    const double size = t % 10 == 0 ? 1.0 : 0.1;  // a few large triangles across many leaves
    for (int k = 0; k < 3; ++k) vertices.push_back(centre + random_vector(rng, size));
    triangles.emplace_back(3 * t, 3 * t + 1, 3 * t + 2);
  }
  append(soup, vertices, triangles, "soup");
  const TriangleBvh bvh(soup);
  ASSERT_EQ(bvh.triangle_count(), triangles.size());

  std::vector<Vector3d> queries;
  for (int i = 0; i < 2000; ++i) queries.push_back(random_vector(rng, i % 2 ? 4 : 10));
  const std::vector<NearestTriangle> hits = bvh.nearest(queries);
  for (std::size_t i = 0; i < queries.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (const Vector3i& t : triangles) {
      best = std::min(best,
                      brute_distance2(queries[i], vertices[t[0]], vertices[t[1]], vertices[t[2]]));
    }
    ASSERT_NEAR(hits[i].distance, std::sqrt(best), 1e-6) << "query " << i;
    const Vector3i& t = triangles[hits[i].triangle];
    // The reported triangle attains the distance (the vertices were stored as floats).
    EXPECT_NEAR(std::sqrt(brute_distance2(queries[i], soup.vertices[t[0]].cast<double>(),
                                          soup.vertices[t[1]].cast<double>(),
                                          soup.vertices[t[2]].cast<double>())),
                hits[i].distance, 1e-9);
    EXPECT_EQ(bvh.nearest(queries[i]).distance, hits[i].distance);
  }
  EXPECT_EQ(bvh.nearest(std::vector<Vector3d>{queries[0]})[0].distance, hits[0].distance);
  EXPECT_TRUE(bvh.nearest(std::vector<Vector3d>{}).empty());
}

TEST(TriangleBvh, EmptyMeshIsInfinitelyFar) {
  const TriangleBvh bvh(LabelledMesh{});
  const NearestTriangle hit = bvh.nearest(Vector3d(1, 2, 3));
  EXPECT_TRUE(std::isinf(hit.distance));
  EXPECT_EQ(hit.triangle, -1);
}

// ---------------------------------------------------------------------------------------------
// Sampling and metrics

TEST(SampleSurface, DeterministicByAreaAndOnItsTriangles) {
  LabelledMesh mesh;
  append_plane(mesh, 0, 1, 0, 1, 0, 1, "small");  // 1 m^2
  append_plane(mesh, 0, 3, 0, 1, 1, 1, "large");  // 3 m^2
  const SurfaceSamples s = sample_surface(mesh, 5000, 42);
  ASSERT_EQ(s.size(), 20000u);
  ASSERT_EQ(s.normals.size(), s.size());
  ASSERT_EQ(s.triangle.size(), s.size());
  ASSERT_EQ(s.object.size(), s.size());
  EXPECT_TRUE(std::is_sorted(s.triangle.begin(), s.triangle.end()));
  const auto large = std::count(s.object.begin(), s.object.end(), 1);
  EXPECT_NEAR(double(large) / double(s.size()), 0.75, 0.01);
  const TriangleBvh bvh(mesh);
  for (std::size_t i = 0; i < s.size(); ++i) {
    ASSERT_EQ(s.object[i], mesh.triangle_object[s.triangle[i]]);
    const Vector3i& t = mesh.triangles[s.triangle[i]];
    ASSERT_LT(std::sqrt(closest_point_on_triangle(s.points[i], mesh.vertices[t[0]].cast<double>(),
                                                  mesh.vertices[t[1]].cast<double>(),
                                                  mesh.vertices[t[2]].cast<double>())
                            .squared_distance),
              1e-9);
    ASSERT_NEAR(s.normals[i].z(), 1.0, 1e-12);
  }
  const SurfaceSamples again = sample_surface(mesh, 5000, 42);
  EXPECT_EQ(again.points, s.points);
  EXPECT_NE(sample_surface(mesh, 5000, 43).points, s.points);
}

TEST(Metrics, SphereAgainstLargerSphere) {
  LabelledMesh gt, model;
  append_icosphere(gt, Vector3d(0.1, -0.2, 0.3), 1.03, 5, "sphere");
  append_icosphere(model, Vector3d(0.1, -0.2, 0.3), 1.0, 5, "model");
  const ReconMetrics m = evaluate_reconstruction(model, gt, {.points_per_m2 = 2000});
  EXPECT_NEAR(m.accuracy, 0.03, 0.002);
  EXPECT_NEAR(m.completeness, 0.03, 0.002);
  EXPECT_NEAR(m.chamfer, 0.03, 0.002);
  EXPECT_EQ(m.at_2cm.fscore, 0.0);
  EXPECT_EQ(m.at_5cm.fscore, 1.0);
  EXPECT_NEAR(double(m.gt_samples), 2000 * 4 * std::numbers::pi * 1.03 * 1.03, 100);
}

TEST(Metrics, IdenticalMeshesScorePerfectly) {
  LabelledMesh gt;
  append_box(gt, Vector3d(0, 0, 0), Vector3d(1, 2, 0.5), "box");
  append_icosphere(gt, Vector3d(3, 0, 0), 0.5, 3, "ball");
  const ReconMetrics m = evaluate_reconstruction(gt, gt);
  EXPECT_LT(m.accuracy, 1e-3);
  EXPECT_LT(m.completeness, 1e-3);
  EXPECT_EQ(m.at_2cm.fscore, 1.0);
  EXPECT_EQ(m.at_5cm.fscore, 1.0);
  ASSERT_EQ(m.objects.size(), 2u);
  EXPECT_EQ(m.objects[1].name, "ball");
  EXPECT_EQ(m.objects[1].recall_2cm, 1.0);
}

// GT: the square [-1, 1]^2 as objects "left" (x < 0) and "right"; the model is the left half.
TEST(Metrics, HalfTheSurfaceMissing) {
  LabelledMesh gt, model;
  append_plane(gt, -1, 0, -1, 1, 0, 8, "left");
  append_plane(gt, 0, 1, -1, 1, 0, 8, "right");
  append_plane(model, -1, 0, -1, 1, 0, 4, "model");
  const ReconMetrics m = evaluate_reconstruction(model, gt, {.points_per_m2 = 20000, .seed = 5});
  // A GT point at x > 0 is x away from the model, so recall@tau = (1 + tau) / 2 and the mean
  // distance over the right half is 1/2.
  const double tolerance = 0.01;  // a few standard errors of 80000 samples
  EXPECT_NEAR(m.at_5cm.recall, 0.525, tolerance);
  EXPECT_NEAR(m.at_2cm.recall, 0.51, tolerance);
  EXPECT_NEAR(m.completeness, 0.25, tolerance);
  EXPECT_EQ(m.at_5cm.precision, 1.0);
  EXPECT_EQ(m.at_2cm.precision, 1.0);
  EXPECT_LT(m.accuracy, 1e-6);
  EXPECT_NEAR(m.at_5cm.fscore, 2 * 0.525 / 1.525, tolerance);

  ASSERT_EQ(m.objects.size(), 2u);
  const ObjectMetrics& left = m.objects[0];
  const ObjectMetrics& right = m.objects[1];
  EXPECT_EQ(left.recall_5cm, 1.0);
  EXPECT_EQ(left.precision_5cm, 1.0);
  EXPECT_LT(left.completeness, 1e-6);
  EXPECT_NEAR(right.recall_5cm, 0.05, tolerance);
  EXPECT_NEAR(right.completeness, 0.5, tolerance);
  EXPECT_EQ(right.model_samples, 0u);  // every model point is nearest to the left half
  EXPECT_TRUE(std::isnan(right.accuracy));
  EXPECT_EQ(left.gt_samples + right.gt_samples, m.gt_samples);
}

TEST(Metrics, EmptyModelAndJson) {
  LabelledMesh gt;
  append_plane(gt, 0, 1, 0, 1, 0, 1, "floor");
  const ReconMetrics m = evaluate_reconstruction(LabelledMesh{}, gt, {.points_per_m2 = 100});
  EXPECT_EQ(m.model_samples, 0u);
  EXPECT_EQ(m.at_5cm.recall, 0.0);
  EXPECT_EQ(m.at_5cm.fscore, 0.0);
  EXPECT_TRUE(std::isinf(m.completeness));
  const nlohmann::json j = to_json(m);
  EXPECT_EQ(j.at("gt_samples").get<std::size_t>(), 100u);
  EXPECT_TRUE(j.at("accuracy").is_number());  // NaN: dump() writes it as null
  EXPECT_NE(j.dump().find("\"accuracy\":null"), std::string::npos);
  EXPECT_EQ(j.at("objects").at(0).at("name"), "floor");
  EXPECT_EQ(j.at("at_5cm").at("fscore").get<double>(), 0.0);
  const nlohmann::json via_adl = m;
  EXPECT_EQ(via_adl.dump(), j.dump());  // NaN != NaN, so compare the text
}

TEST(Metrics, RejectsBadObjectIds) {
  LabelledMesh gt;
  append_plane(gt, 0, 1, 0, 1, 0, 1, "floor");
  SurfaceSamples samples = sample_surface(gt, 10, 1);
  samples.object[0] = 3;
  EXPECT_THROW(evaluate_reconstruction(gt, gt, samples), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Floaters and regions

TEST(Floaters, ModelOnTheTruthHasNone) {
  LabelledMesh gt, model;
  append_plane(gt, -1, 1, -1, 1, 0, 4, "floor");
  append_plane(model, -1, 1, -1, 1, 0.02, 8, "model");  // 2 cm off: inaccurate, not floating
  const ReconMetrics m = evaluate_reconstruction(model, gt, {.points_per_m2 = 5000});
  EXPECT_NEAR(m.floaters.model_area_m2, 4.0, 1e-9);
  EXPECT_EQ(m.floaters.floater_area_m2, 0.0);
  EXPECT_EQ(m.floaters.floater_fraction, 0.0);
  const ReconMetrics empty = evaluate_reconstruction(LabelledMesh{}, gt, {.points_per_m2 = 5000});
  EXPECT_EQ(empty.floaters.model_area_m2, 0.0);
  EXPECT_EQ(empty.floaters.floater_fraction, 0.0);
}

// GT: the floor [-1, 1]^2. Model: the floor, plus a 0.5 m × 0.4 m patch floating 30 cm above it
// and a 0.3 m square 4 cm above it (inside the 5 cm tolerance). Two regions: the air over the
// floating patch (a box turned by 45° about z that holds it), and a box over the far corner.
TEST(Floaters, FloatingPatchIsItsAreaAndLandsInItsRegion) {
  LabelledMesh gt, model;
  append_plane(gt, -1, 1, -1, 1, 0, 4, "floor");
  append_plane(model, -1, 1, -1, 1, 0, 8, "floor");
  append_plane(model, 0.1, 0.6, 0.1, 0.5, 0.3, 3, "floater");
  append_plane(model, -0.8, -0.5, -0.8, -0.5, 0.04, 2, "low");
  const double floating = 0.5 * 0.4, low = 0.3 * 0.3, total = 4 + floating + low;

  Region over_patch{.name = "over_patch"};
  // Turned by 45°: a box of half-diagonal 0.45 around the patch centre (0.35, 0.3).
  over_patch.frame_from_world = Eigen::AngleAxisd(-std::numbers::pi / 4, Vector3d::UnitZ()) *
                                Eigen::Translation3d(-0.35, -0.3, 0);
  over_patch.box = Eigen::AlignedBox3d(Vector3d(-0.45, -0.45, 0.1), Vector3d(0.45, 0.45, 0.5));
  EXPECT_TRUE(over_patch.contains(Vector3d(0.35 + 0.3, 0.3 + 0.3, 0.3)));   // along the turned x axis
  EXPECT_FALSE(over_patch.contains(Vector3d(0.35 + 0.4, 0.3 - 0.4, 0.3)));  // 0.57 m along its y axis
  EXPECT_FALSE(over_patch.contains(Vector3d(0.35, 0.3, 0.0)));               // the floor under it
  const Region far_corner{.name = "far_corner",
                          .box = Eigen::AlignedBox3d(Vector3d(0.5, -1, -0.1), Vector3d(1, -0.5, 1))};

  const double density = 20000;
  const ReconMetrics m =
      evaluate_reconstruction(model, gt, {.points_per_m2 = density, .regions = {over_patch, far_corner}});
  // The area of k of n samples has a binomial sd of total·sqrt(p(1 − p)/n): about 0.003 m² here.
  const double tolerance = 0.012;
  EXPECT_NEAR(m.floaters.model_area_m2, total, 1e-6);  // float vertices
  EXPECT_NEAR(m.floaters.floater_area_m2, floating, tolerance);
  EXPECT_NEAR(m.floaters.floater_fraction, floating / total, tolerance / total);
  EXPECT_NEAR(1 - m.at_5cm.precision, m.floaters.floater_fraction, 1e-12);

  ASSERT_EQ(m.regions.size(), 2u);
  const RegionMetrics& patch = m.regions[0];
  EXPECT_EQ(patch.name, "over_patch");
  EXPECT_NEAR(patch.floaters.floater_area_m2, floating, tolerance);
  EXPECT_NEAR(patch.floaters.model_area_m2, floating, tolerance);  // the floor is below the box
  EXPECT_GT(patch.floaters.floater_fraction, 0.95);
  EXPECT_EQ(patch.gt_samples, 0u);
  EXPECT_EQ(patch.recall_5cm, 0.0);

  const RegionMetrics& corner = m.regions[1];
  EXPECT_EQ(corner.floaters.floater_area_m2, 0.0);
  EXPECT_NEAR(corner.floaters.model_area_m2, 0.25, tolerance);
  EXPECT_NEAR(double(corner.gt_samples), 0.25 * density, 4 * std::sqrt(0.25 * density));
  EXPECT_EQ(corner.recall_5cm, 1.0);

  const nlohmann::json j = to_json(m);
  EXPECT_NEAR(j.at("floaters").at("floater_area_m2").get<double>(), m.floaters.floater_area_m2, 1e-12);
  EXPECT_EQ(j.at("regions").at(1).at("name"), "far_corner");
  EXPECT_EQ(j.at("regions").at(1).at("recall_5cm").get<double>(), 1.0);
}

// Jet-like: dark blue at 0, green-cyan-yellow through the middle, dark red from 1 (and NaN) on.
TEST(ErrorColours, VerticesAreColouredByTheirDistanceToTheTruth) {
  EXPECT_TRUE(heat_color(0).isApprox(Vector3f(0, 0, 0.5f)));
  EXPECT_TRUE(heat_color(0.5).isApprox(Vector3f(0.5f, 1, 0.5f)));
  EXPECT_TRUE(heat_color(1).isApprox(Vector3f(0.5f, 0, 0)));
  EXPECT_EQ(heat_color(7), heat_color(1));
  EXPECT_EQ(heat_color(std::numeric_limits<double>::quiet_NaN()), heat_color(1));
  EXPECT_EQ(heat_color(-1), heat_color(0));

  LabelledMesh truth, mesh;
  append_plane(truth, -1, 1, -1, 1, 0, 2, "floor");
  append(mesh, {{0, 0, 0}, {0.5, 0, 0.025}, {0, 0.5, 0.05}, {0.5, 0.5, -0.2}}, {{0, 1, 2}, {1, 3, 2}}, "model");
  const LabelledMesh coloured = coloured_by_distance(mesh, truth, 0.05);
  EXPECT_EQ(coloured.vertices, mesh.vertices);
  EXPECT_EQ(coloured.triangles, mesh.triangles);
  ASSERT_EQ(coloured.vertex_colors.size(), 4u);
  EXPECT_TRUE(coloured.vertex_colors[0].isApprox(heat_color(0)));
  EXPECT_TRUE(coloured.vertex_colors[1].isApprox(heat_color(0.5), 1e-5f));
  EXPECT_TRUE(coloured.vertex_colors[2].isApprox(heat_color(1), 1e-5f));
  EXPECT_EQ(coloured.vertex_colors[3], heat_color(1));
  for (const Vector3f& c : coloured_by_distance(mesh, LabelledMesh{}, 0.05).vertex_colors) EXPECT_EQ(c, heat_color(1));
  EXPECT_THROW(coloured_by_distance(mesh, truth, 0), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Observable ground truth

// Segment test against the open box (touching its surface does not block).
bool segment_enters_box(const Vector3d& from, const Vector3d& to, const Vector3d& lo,
                        const Vector3d& hi) {
  double t0 = 0, t1 = 1;
  const Vector3d d = to - from;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0) {
      if (from[k] <= lo[k] || from[k] >= hi[k]) return false;
      continue;
    }
    double a = (lo[k] - from[k]) / d[k], b = (hi[k] - from[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 < t1;
}

TEST(ObservableGt, BoxOnFloorSeenFromAbove) {
  const Vector3d box_lo(-0.5, -0.5, 0), box_hi(0.5, 0.5, 0.5);
  LabelledMesh gt;
  append_plane(gt, -2, 2, -2, 2, 0, 4, "floor");
  append_box(gt, box_lo, box_hi, "box");
  const SurfaceSamples samples = sample_surface(gt, 2000, 9);
  const VisibilityOracle visible = [&](const Vector3d& from, std::span<const Vector3d> targets,
                                       std::span<char> seen) {
    for (std::size_t k = 0; k < targets.size(); ++k) {
      const bool crosses_floor = (from.z() > 0) != (targets[k].z() > 0);
      seen[k] = !crosses_floor && !segment_enters_box(from, targets[k], box_lo, box_hi);
    }
  };
  const std::vector<Vector3d> viewpoints = lattice_viewpoints(
      Eigen::AlignedBox3d(Vector3d(-1.5, -1.5, 2), Vector3d(1.5, 1.5, 2.5)), 0.5);
  ASSERT_EQ(viewpoints.size(), 7u * 7u * 2u);

  const SurfaceSamples kept = observable_samples(samples, viewpoints, visible);
  std::vector<char> is_kept(samples.size(), 0);
  {
    std::size_t j = 0;
    for (std::size_t i = 0; i < samples.size() && j < kept.size(); ++i) {
      if (samples.points[i] == kept.points[j]) {
        is_kept[i] = 1;
        ++j;
      }
    }
    ASSERT_EQ(j, kept.size());
  }
  std::map<std::string, std::array<int, 2>> tally;  // {kept, total}
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Vector3d& p = samples.points[i];
    std::string part;
    if (samples.object[i] == 0) {
      const bool under = std::abs(p.x()) < 0.5 && std::abs(p.y()) < 0.5;
      const bool beside = std::abs(p.x()) < 0.51 && std::abs(p.y()) < 0.51;
      part = under ? "floor under box" : beside ? "floor at box edge" : "floor";
    } else {
      const double nz = samples.normals[i].z();
      part = nz > 0.5 ? "top" : nz < -0.5 ? "bottom" : "side";
    }
    ++tally[part][1];
    tally[part][0] += is_kept[i];
  }
  EXPECT_EQ(tally["top"][0], tally["top"][1]);
  EXPECT_EQ(tally["side"][0], tally["side"][1]);
  EXPECT_EQ(tally["floor"][0], tally["floor"][1]);
  EXPECT_EQ(tally["bottom"][0], 0);
  EXPECT_EQ(tally["floor under box"][0], 0);
  EXPECT_GT(tally["bottom"][1], 100);
  EXPECT_GT(tally["floor under box"][1], 100);
  EXPECT_GT(tally["side"][1], 100);

  ObservabilityConfig short_range;
  short_range.max_range = 1.4;  // the lattice is at least 1.5 m above every surface
  EXPECT_EQ(observable_samples(samples, viewpoints, visible, short_range).size(), 0u);

  const std::string path = testing::TempDir() + "observable_gt.ply";
  write_samples_ply(path, kept, gt.object_names);
  std::ifstream in(path, std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("element vertex " + std::to_string(kept.size())), std::string::npos);
  EXPECT_NE(header.find("comment object 1 box"), std::string::npos);
  const auto body_start = in.tellg();
  in.seekg(0, std::ios::end);
  EXPECT_EQ(std::size_t(in.tellg() - body_start), kept.size() * 28);
}

// A 10 cm floor slab seen from above: only its top is observable. A model surface written 2 cm
// under the slab's underside is within 5 cm of the whole mesh but 12 cm from what a camera can see.
TEST(ObservableGt, SurfaceLeavesOutTheFacesNoViewpointSeesAndScoresWhatIsWrittenBehindThem) {
  LabelledMesh gt;
  append_box(gt, Vector3d(-2, -2, -0.1), Vector3d(2, 2, 0), "floor");
  // A downward triangle of 1e-6 m², below one sample at the density used: too small to judge.
  append(gt, {{0, 0, -0.5}, {0, 1e-3, -0.5}, {2e-3, 0, -0.5}}, {{0, 1, 2}}, "speck");
  const SurfaceSamples samples = sample_surface(gt, 2000, 9);
  const VisibilityOracle nothing_blocks = [](const Vector3d&, std::span<const Vector3d>,
                                             std::span<char> seen) {
    std::fill(seen.begin(), seen.end(), 1);
  };
  const SurfaceSamples observable = observable_samples(
      samples, lattice_viewpoints(Eigen::AlignedBox3d(Vector3d(-1.5, -1.5, 2), Vector3d(1.5, 1.5, 2.5)), 0.5),
      nothing_blocks);
  const LabelledMesh surface = observable_surface(gt, samples, observable);

  ASSERT_EQ(surface.triangles.size(), 3u);  // the top's two and the speck
  EXPECT_EQ(surface.object_names, gt.object_names);
  EXPECT_EQ(surface.vertices.size(), gt.vertices.size());
  ASSERT_EQ(surface.triangle_object.size(), 3u);
  int tops = 0, specks = 0;
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    const Vector3i& tri = surface.triangles[t];
    const Vector3f normal =
        (surface.vertices[tri[1]] - surface.vertices[tri[0]]).cross(surface.vertices[tri[2]] - surface.vertices[tri[0]]);
    if (surface.triangle_object[t] == 0) {
      EXPECT_GT(normal.normalized().z(), 0.999f);
      ++tops;
    } else {
      ++specks;
    }
  }
  EXPECT_EQ(tops, 2);
  EXPECT_EQ(specks, 1);

  LabelledMesh below, on_top;
  append_plane(below, -0.5, 0.5, -0.5, 0.5, -0.12, 4, "model");
  append_plane(on_top, -0.5, 0.5, -0.5, 0.5, 0.01, 4, "model");
  const MetricsConfig config{.points_per_m2 = 2000};
  EXPECT_EQ(evaluate_reconstruction(below, gt, observable, config).at_5cm.precision, 1.0);
  const ReconMetrics below_seen = evaluate_reconstruction(below, surface, observable, config);
  EXPECT_EQ(below_seen.at_5cm.precision, 0.0);
  EXPECT_EQ(below_seen.floaters.floater_fraction, 1.0);
  EXPECT_NEAR(below_seen.accuracy, 0.12, 1e-6);
  EXPECT_EQ(evaluate_reconstruction(on_top, surface, observable, config).at_5cm.precision, 1.0);

  SurfaceSamples stray = observable;
  stray.triangle.front() = int(gt.triangles.size());
  EXPECT_THROW(observable_surface(gt, samples, stray), std::invalid_argument);
}

// A 4 m high wall strip in the plane x = 0 facing +x, seen from one viewpoint 2 m in front of it at
// 2 m height: the ray to height z rises atan((z − 2) / 2), so an elevation band [atan(−1/2), 30°]
// keeps exactly the heights [1, 2 + 2 tan 30°].
TEST(ObservableGt, ElevationBandOfTheCamerasBoundsWhatIsSeen) {
  LabelledMesh wall;
  append(wall, {{0, -0.005, 0}, {0, 0.005, 0}, {0, 0.005, 4}, {0, -0.005, 4}}, {{0, 1, 2}, {0, 2, 3}},
         "wall");
  const SurfaceSamples samples = sample_surface(wall, 1e6, 3);  // 40 000 samples
  ASSERT_NEAR(samples.normals[0].x(), 1.0, 1e-12);
  const VisibilityOracle nothing_blocks = [](const Vector3d&, std::span<const Vector3d>,
                                             std::span<char> seen) {
    std::fill(seen.begin(), seen.end(), 1);
  };
  const std::vector<Vector3d> viewpoint = {Vector3d(2, 0, 2)};
  EXPECT_EQ(observable_samples(samples, viewpoint, nothing_blocks).size(), samples.size());

  const double z_lo = 1.0, z_hi = 2 + 2 * std::tan(std::numbers::pi / 6);
  ObservabilityConfig band;
  band.min_elevation_deg = std::atan(-0.5) * 180 / std::numbers::pi;
  band.max_elevation_deg = 30;
  const SurfaceSamples kept = observable_samples(samples, viewpoint, nothing_blocks, band);
  // The strip is 1 cm wide: the horizontal distance varies by < 1e-5 m, the heights by less.
  for (const Vector3d& p : kept.points) {
    EXPECT_GE(p.z(), z_lo - 1e-4);
    EXPECT_LE(p.z(), z_hi + 1e-4);
  }
  EXPECT_NEAR(double(kept.size()) / double(samples.size()), (z_hi - z_lo) / 4, 0.01);
}

TEST(ObservableGt, LatticeFillsTheBox) {
  const auto points =
      lattice_viewpoints(Eigen::AlignedBox3d(Vector3d(0, 0, 1), Vector3d(1, 0.25, 1)), 0.3);
  ASSERT_EQ(points.size(), 4u);  // 4 along x, 1 along y (centred), 1 along z
  EXPECT_NEAR(points.front().x(), 0.05, 1e-12);
  EXPECT_NEAR(points.back().x(), 0.95, 1e-12);
  EXPECT_NEAR(points.front().y(), 0.125, 1e-12);
  EXPECT_THROW(lattice_viewpoints(Eigen::AlignedBox3d(Vector3d(0, 0, 0), Vector3d(1, 1, 1)), 0),
               std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Fusion of exact depth images of an analytic scene: a box and a sphere floating apart.

struct AnalyticScene {
  Vector3d box_lo{-0.4, -0.3, -0.25}, box_hi{0.4, 0.3, 0.25};
  Vector3d sphere_centre{1.0, 0.0, 0.0};
  double sphere_radius = 0.3;

  // Smallest t > 0 with origin + t * dir on a surface (infinity if none) and which object.
  std::pair<double, int> cast(const Vector3d& origin, const Vector3d& dir) const {
    double best = std::numeric_limits<double>::infinity();
    int object = -1;
    double t0 = 0, t1 = best;
    for (int k = 0; k < 3; ++k) {
      double a = (box_lo[k] - origin[k]) / dir[k], b = (box_hi[k] - origin[k]) / dir[k];
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
    }
    if (t0 <= t1 && t0 > 0) {
      best = t0;
      object = 0;
    }
    const Vector3d oc = origin - sphere_centre;
    const double qa = dir.squaredNorm(), qb = 2 * dir.dot(oc);
    const double qc = oc.squaredNorm() - sphere_radius * sphere_radius;
    const double disc = qb * qb - 4 * qa * qc;
    if (disc >= 0) {
      const double t = (-qb - std::sqrt(disc)) / (2 * qa);
      if (t > 0 && t < best) {
        best = t;
        object = 1;
      }
    }
    return {best, object};
  }

  LabelledMesh mesh() const {
    LabelledMesh m;
    append_box(m, box_lo, box_hi, "box");
    append_icosphere(m, sphere_centre, sphere_radius, 5, "sphere");
    return m;
  }
};

CameraPose look_at(const Vector3d& eye, const Vector3d& target) {
  const Vector3d forward = (target - eye).normalized();
  const Vector3d up = std::abs(forward.z()) > 0.95 ? Vector3d::UnitY() : Vector3d::UnitZ();
  const Vector3d right = forward.cross(up).normalized();
  const Vector3d down = forward.cross(right);
  CameraPose pose;
  pose.world_from_camera.linear() << right, down, forward;
  pose.world_from_camera.translation() = eye;
  return pose;
}

RgbdFrame render(const AnalyticScene& scene, const CameraPose& pose) {
  RgbdFrame frame;
  frame.intrinsics.width = 320;
  frame.intrinsics.height = 240;
  frame.intrinsics.fx = frame.intrinsics.fy = 230;
  frame.intrinsics.cx = 160;
  frame.intrinsics.cy = 120;
  frame.pose = pose;
  const CameraIntrinsics& k = frame.intrinsics;
  frame.depth.resize(std::size_t(k.width) * k.height);
  frame.rgb.resize(3 * frame.depth.size());
  const Eigen::Matrix3d rotation = pose.world_from_camera.linear();
  const Vector3d eye = pose.world_from_camera.translation();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      // z = 1 in the camera frame, so the ray parameter is the z-depth.
      const Vector3d ray((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1);
      const auto [t, object] = scene.cast(eye, rotation * ray);
      const std::size_t i = std::size_t(v) * k.width + u;
      frame.depth[i] = object < 0 ? 0.0f : float(t);
      frame.rgb[3 * i] = object == 0 ? 200 : 30;
      frame.rgb[3 * i + 1] = object == 1 ? 200 : 30;
      frame.rgb[3 * i + 2] = 30;
    }
  }
  return frame;
}

class FusionTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    fusion_ = new TsdfFusion();
    const Vector3d target(0.3, 0, 0);
    const int views = 60;
    for (int i = 0; i < views; ++i) {
      // Fibonacci sphere of viewing directions.
      const double z = 1 - (2 * i + 1.0) / views;
      const double phi = i * std::numbers::pi * (3 - std::sqrt(5.0));
      const Vector3d dir(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi),
                         z);
      fusion_->integrate(render(AnalyticScene{}, look_at(target + 2.2 * dir, target)));
    }
    mesh_ = new LabelledMesh(fusion_->extract_mesh());
  }
  static void TearDownTestSuite() {
    delete mesh_;
    delete fusion_;
  }

  static TsdfFusion* fusion_;
  static LabelledMesh* mesh_;
};

TsdfFusion* FusionTest::fusion_ = nullptr;
LabelledMesh* FusionTest::mesh_ = nullptr;

TEST_F(FusionTest, ReconstructsTheAnalyticScene) {
  EXPECT_EQ(fusion_->frames_integrated(), 60u);
  EXPECT_GT(fusion_->allocated_blocks(), 0u);
  ASSERT_GT(mesh_->triangles.size(), 1000u);
  ASSERT_EQ(mesh_->vertex_colors.size(), mesh_->vertices.size());
  ASSERT_EQ(mesh_->triangle_object.size(), mesh_->triangles.size());
  ASSERT_EQ(mesh_->object_names, std::vector<std::string>{"model"});

  // Both objects are closed and seen from all sides: every edge joins exactly two triangles and
  // every vertex is used.
  std::map<std::pair<int, int>, int> edge_uses;
  std::vector<char> used(mesh_->vertices.size(), 0);
  for (const Vector3i& t : mesh_->triangles) {
    for (int k = 0; k < 3; ++k) {
      ++edge_uses[std::minmax(t[k], t[(k + 1) % 3])];
      used[t[k]] = 1;
    }
  }
  const auto two = std::count_if(edge_uses.begin(), edge_uses.end(),
                                 [](const auto& e) { return e.second == 2; });
  EXPECT_EQ(std::size_t(two), edge_uses.size());
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0);
  // Triangles face out of the objects (towards positive tsdf).
  const AnalyticScene scene;
  int outward = 0, on_sphere = 0;
  for (const Vector3i& t : mesh_->triangles) {
    const Vector3d a = mesh_->vertices[t[0]].cast<double>(),
                   b = mesh_->vertices[t[1]].cast<double>(),
                   c = mesh_->vertices[t[2]].cast<double>();
    const Vector3d from_centre = (a + b + c) / 3 - scene.sphere_centre;
    if (std::abs(from_centre.norm() - scene.sphere_radius) > 0.01) continue;
    ++on_sphere;
    outward += (b - a).cross(c - a).dot(from_centre) > 0;
  }
  ASSERT_GT(on_sphere, 1000);
  EXPECT_EQ(outward, on_sphere);

  const ReconMetrics m = evaluate_reconstruction(*mesh_, AnalyticScene{}.mesh());
  EXPECT_GE(m.at_5cm.fscore, 0.99);
  EXPECT_LT(m.accuracy, 0.01);
  EXPECT_LT(m.completeness, 0.01);
  // About 1.5 mm when the pixel-centre conventions agree; a half-pixel shift of the principal
  // point gives 2.7 mm.
  EXPECT_LT(m.accuracy, 0.002);
  ASSERT_EQ(m.objects.size(), 2u);
  EXPECT_GE(m.objects[0].recall_5cm, 0.99);
  EXPECT_GE(m.objects[1].recall_5cm, 0.99);
}

TEST_F(FusionTest, ColoursFollowTheObjects) {
  const LabelledMesh scene = AnalyticScene{}.mesh();
  const TriangleBvh gt(scene);
  int checked = 0, right = 0;
  for (std::size_t i = 0; i < mesh_->vertices.size(); i += 20) {
    const NearestTriangle hit = gt.nearest(mesh_->vertices[i].cast<double>());
    if (hit.distance > 0.01) continue;
    const Vector3f& c = mesh_->vertex_colors[i];
    const bool on_box = scene.triangle_object[hit.triangle] == 0;
    right += on_box == (c.x() > c.y());
    ++checked;
  }
  ASSERT_GT(checked, 100);
  EXPECT_GE(double(right) / checked, 0.98);
}

TEST_F(FusionTest, ConfidenceReflectsObservations) {
  // On the observed surface: the voxel was updated by many frames.
  const VoxelObservation top = fusion_->voxel_at(Vector3d(0.0, 0.0, 0.25));
  EXPECT_GT(top.weight, 5.0f);
  EXPECT_LT(std::abs(top.tsdf), 1.0f);
  // Far from every surface nothing is allocated.
  EXPECT_EQ(fusion_->voxel_at(Vector3d(5, 5, 5)).weight, 0.0f);

  const SurfaceSamples on_sphere = [] {
    LabelledMesh sphere;
    append_icosphere(sphere, AnalyticScene{}.sphere_centre, AnalyticScene{}.sphere_radius, 3, "s");
    return sample_surface(sphere, 2000, 1);
  }();
  const RegionConfidence surface = fusion_->confidence(on_sphere.points);
  EXPECT_EQ(surface.voxels, on_sphere.size());
  EXPECT_GE(surface.observed_fraction(), 0.99);
  EXPECT_GE(double(surface.near_surface) / double(surface.voxels), 0.99);
  EXPECT_GT(surface.mean_weight, 5.0);

  // A voxel-sized box centred at p holds exactly the voxel of p.
  std::mt19937_64 rng(5);
  const double half = fusion_->config().voxel_length / 2;
  int differing_neighbours = 0;
  for (std::size_t i = 0; i < on_sphere.size(); i += 4) {
    const Vector3d p = on_sphere.points[i] + random_vector(rng, 0.05);
    const VoxelObservation at = fusion_->voxel_at(p);
    const RegionConfidence cell =
        fusion_->confidence(Eigen::AlignedBox3d(p.array() - half, p.array() + half));
    ASSERT_EQ(cell.voxels, 1u);
    ASSERT_EQ(cell.observed, at.weight > 0 ? 1u : 0u);
    ASSERT_EQ(cell.mean_weight, at.weight);
    differing_neighbours += fusion_->voxel_at(p + Vector3d(2 * half, 0, 0)).weight != at.weight;
  }
  EXPECT_GT(differing_neighbours, 10);  // so that an off-by-one voxel would be noticed

  // Deep inside the box (more than sdf_trunc behind every surface) nothing is ever updated. The
  // query box ends between voxel centres (at +-0.01 + 0.02 k).
  const RegionConfidence core = fusion_->confidence(
      Eigen::AlignedBox3d(Vector3d(-0.195, -0.095, -0.095), Vector3d(0.195, 0.095, 0.095)));
  EXPECT_EQ(core.voxels, 20u * 10u * 10u);
  EXPECT_EQ(core.observed, 0u);

  // Ten voxel layers at z = 0.11 ... 0.29 under and over the box top (z = 0.25): only the layers
  // less than sdf_trunc behind the surface or in front of it are observed, all near the surface.
  const RegionConfidence slab =
      fusion_->confidence(Eigen::AlignedBox3d(Vector3d(-0.2, -0.1, 0.1), Vector3d(0.2, 0.1, 0.3)));
  const std::size_t layer = 20 * 10;
  EXPECT_EQ(slab.voxels, 10 * layer);
  EXPECT_GE(slab.observed, 5 * layer);
  EXPECT_LE(slab.observed, 6 * layer);
  EXPECT_GE(slab.near_surface, 5 * layer);
}

TEST_F(FusionTest, ReaderAnswersAsVoxelAtAlongRays) {
  // Rays through the objects cross observed, unobserved and unallocated voxels and many blocks.
  std::mt19937_64 rng(9);
  std::size_t observed = 0, unobserved = 0;
  for (int r = 0; r < 50; ++r) {
    const Vector3d target = Vector3d(0.3, 0, 0) + random_vector(rng, 0.3);
    const Vector3d origin = target + 1.5 * random_vector(rng, 1.0).normalized();
    const Vector3d step = 0.007 * (target - origin).normalized();
    TsdfFusion::Reader reader(*fusion_);
    for (int i = 0; i < 500; ++i) {
      const Vector3d p = origin + i * step;
      const VoxelObservation expected = fusion_->voxel_at(p), got = reader.at(p);
      ASSERT_EQ(got.weight, expected.weight);
      ASSERT_EQ(got.tsdf, expected.tsdf);
      (expected.weight > 0 ? observed : unobserved) += 1;
    }
  }
  EXPECT_GT(observed, 1000u);
  EXPECT_GT(unobserved, 1000u);
}

TEST(Fusion, AFrameOfOtherIntrinsicsDoesNotChangeHowTheNextIsFused) {
  // A frame of a smaller camera far away (no block in common), then one of the analytic scene:
  // the scene's voxels are as if that frame had been fused alone.
  RgbdFrame elsewhere;
  elsewhere.intrinsics = {.width = 160, .height = 120, .fx = 90, .fy = 90, .cx = 80, .cy = 60};
  elsewhere.pose.world_from_camera.translation() = Vector3d(40, 0, 0);
  elsewhere.depth.assign(160 * 120, 1.5f);
  elsewhere.rgb.assign(3 * 160 * 120, 100);
  const RgbdFrame scene = render(AnalyticScene{}, look_at(Vector3d(2.5, 0.5, 1.0), Vector3d(0.3, 0, 0)));
  TsdfFusion both, alone;
  both.integrate(elsewhere);
  both.integrate(scene);
  alone.integrate(scene);
  std::size_t observed = 0;
  for (double x = -0.5; x <= 1.0; x += 0.01) {
    for (double y = -0.5; y <= 0.5; y += 0.01) {
      for (double z = -0.3; z <= 0.6; z += 0.03) {
        const VoxelObservation a = both.voxel_at(Vector3d(x, y, z)), b = alone.voxel_at(Vector3d(x, y, z));
        ASSERT_EQ(a.weight, b.weight);
        ASSERT_EQ(a.tsdf, b.tsdf);
        observed += a.weight > 0;
      }
    }
  }
  EXPECT_GT(observed, 1000u);
  EXPECT_GT(both.voxel_at(Vector3d(40, 0, 1.5)).weight, 0.0f);  // the first frame was fused too
}

// Pixels of the square patch in the middle of a wall_frame.
constexpr int kPatchHalf = 46;
constexpr std::size_t kPatchPixels = std::size_t(2 * kPatchHalf) * (2 * kPatchHalf);

// A camera at (x, y, z) looking along +z at a wall 3 m in front of it; with a patch depth, the
// square in the middle of the image has that depth instead, as a stereo mismatch makes (at 1 m: a
// 40 cm square floating in front of the wall).
RgbdFrame wall_frame(double x, double y, float patch_depth = 0, double z = 0) {
  RgbdFrame frame;
  frame.intrinsics = {.width = 320, .height = 240, .fx = 230, .fy = 230, .cx = 160, .cy = 120};
  frame.pose.world_from_camera.translation() = Vector3d(x, y, z);
  frame.depth.assign(320 * 240, 3.0f);
  frame.rgb.assign(3 * 320 * 240, 120);
  if (patch_depth > 0) {
    for (int v = 120 - kPatchHalf; v < 120 + kPatchHalf; ++v)
      for (int u = 160 - kPatchHalf; u < 160 + kPatchHalf; ++u) frame.depth[std::size_t(v) * 320 + u] = patch_depth;
  }
  return frame;
}

std::size_t triangles_between(const LabelledMesh& mesh, double z_lo, double z_hi) {
  return std::size_t(std::count_if(mesh.triangles.begin(), mesh.triangles.end(), [&](const Vector3i& t) {
    const double z = (mesh.vertices[t[0]].z() + mesh.vertices[t[1]].z() + mesh.vertices[t[2]].z()) / 3;
    return z > z_lo && z < z_hi;
  }));
}

TEST(Fusion, ViewsThatSeeThroughAFloaterCarveItAway) {
  TsdfFusion carving, open3d_rule({.carve_free_space = false});
  for (TsdfFusion* fusion : {&carving, &open3d_rule}) {
    fusion->integrate(wall_frame(0, 0, 1.0f));
    for (int i = 0; i < 6; ++i) fusion->integrate(wall_frame(0.05 * (i % 3), 0.05 * (i / 3)));
  }
  const LabelledMesh carved = carving.extract_mesh(), kept = open3d_rule.extract_mesh();
  // Without carving the square stays (0.16 m² at 2 cm voxels: hundreds of triangles).
  EXPECT_GT(triangles_between(kept, 0.9, 1.1), 500u);
  EXPECT_EQ(triangles_between(carved, 0.9, 1.1), 0u);
  // The wall is the same surface either way, and carving allocated nothing.
  EXPECT_EQ(carving.allocated_blocks(), open3d_rule.allocated_blocks());
  const std::size_t wall = triangles_between(kept, 2.9, 3.1);
  EXPECT_GT(wall, 1000u);
  EXPECT_EQ(triangles_between(carved, 2.9, 3.1), wall);
  for (double z = 2.95; z < 3.07; z += 0.02) {
    EXPECT_EQ(carving.voxel_at(Vector3d(0.3, 0.2, z)).tsdf, open3d_rule.voxel_at(Vector3d(0.3, 0.2, z)).tsdf);
  }
  // In front of the floater's place, where a frame's rays cross allocated blocks, the carved voxels
  // were updated by every frame; the Open3D rule updated them by the first only.
  EXPECT_EQ(carving.voxel_at(Vector3d(0, 0, 0.97)).weight, 7.0f);
  EXPECT_EQ(open3d_rule.voxel_at(Vector3d(0, 0, 0.97)).weight, 1.0f);
}

// Every voxel of the two volumes near the wall frames' rays (x, y within 2 m, z to 4 m) is the same.
void expect_same_volume(const TsdfFusion& a, const TsdfFusion& b) {
  std::size_t observed = 0;
  for (double x = -2; x <= 2; x += 0.1) {
    for (double y = -1.5; y <= 1.5; y += 0.1) {
      for (double z = 0.01; z <= 4; z += 0.02) {
        const VoxelObservation va = a.voxel_at(Vector3d(x, y, z)), vb = b.voxel_at(Vector3d(x, y, z));
        ASSERT_EQ(va.weight, vb.weight) << x << ' ' << y << ' ' << z;
        ASSERT_EQ(va.tsdf, vb.tsdf) << x << ' ' << y << ' ' << z;
        observed += va.weight > 0;
      }
    }
  }
  EXPECT_GT(observed, 1000u);
}

// The wall z = 3 + z seen by `frames` frames from nearby cameras: every voxel at the wall has that weight.
void fuse_confirmed_wall(TsdfFusion& fusion, int frames = 10, double z = 0) {
  for (int i = 0; i < frames; ++i) fusion.integrate(wall_frame(0.05 * (i % 5), 0.05 * (i / 5), 0, z));
}

TEST(Fusion, DepthBehindAConfirmedSurfaceIsRejected) {
  TsdfFusion rejecting({.reject_occluded = true}), open({.reject_occluded = false});
  for (TsdfFusion* fusion : {&rejecting, &open}) {
    fuse_confirmed_wall(*fusion);
    fusion->integrate(wall_frame(0.1, 0.05, 3.5f));  // a far outlier patch half a metre behind the wall
  }
  // Without the rule the patch writes a surface behind the wall, where no view from this side can
  // reach it; with it, exactly the patch's samples are dropped and nothing lies behind the wall.
  EXPECT_GT(triangles_between(open.extract_mesh(), 3.4, 3.6), 500u);
  EXPECT_EQ(triangles_between(rejecting.extract_mesh(), 3.4, 3.6), 0u);
  EXPECT_EQ(rejecting.occluded_samples(), kPatchPixels);
  EXPECT_EQ(rejecting.depth_samples(), 11u * 320 * 240);
  EXPECT_EQ(open.occluded_samples(), 0u);
  EXPECT_EQ(rejecting.voxel_at(Vector3d(0.1, 0.05, 3.49)).weight, 0.0f);
  // The rest of the frame, on the wall, was fused.
  EXPECT_EQ(rejecting.voxel_at(Vector3d(1.5, 0.05, 3.01)).weight, 11.0f);
  // The views an operator judges hold the depth that was fused: the patch is gone from the last.
  const auto samples_at = [](const TsdfFusion& fusion, float depth) {
    const std::vector<float>& samples = fusion.views().back().depth;
    return std::count(samples.begin(), samples.end(), depth);
  };
  EXPECT_GT(samples_at(open, 3.5f), 0);
  EXPECT_EQ(samples_at(rejecting, 3.5f), 0);
  EXPECT_EQ(samples_at(rejecting, 0.0f), samples_at(open, 3.5f));
  EXPECT_EQ(samples_at(open, 0.0f), 0);
}

// The search skips the steps that fall in unallocated blocks; wherever the wall and the camera lie
// against the blocks' boundaries (shifted along the rays by 0 to 15 half voxels, a block less
// one), it still finds the wall and drops the patch. At odd shifts the wall passes through voxel
// centres, where its voxels' tsdf is 0 and a step may land on the surface itself.
TEST(Fusion, DepthBehindAConfirmedSurfaceIsRejectedWhereverTheBlocksBegin) {
  const FusionConfig config{.reject_occluded = true, .occlusion_min_weight = 3};
  for (int half_voxels = 0; half_voxels < 16; ++half_voxels) {
    const double shift = 0.5 * half_voxels * config.voxel_length;
    TsdfFusion fusion(config);
    fuse_confirmed_wall(fusion, 3, shift);
    fusion.integrate(wall_frame(0.1, 0.05, 3.5f, shift));
    EXPECT_EQ(fusion.occluded_samples(), kPatchPixels) << "shift " << shift;
    EXPECT_EQ(triangles_between(fusion.extract_mesh(), 3.4 + shift, 3.6 + shift), 0u) << "shift " << shift;
  }
}

// The rule's verdicts are those of a march that visits every step of every search (no skipping
// of unallocated blocks, no cache of blocks), over oblique cameras and patches of wrong depth in
// front of and behind a confirmed wall: each frame drops as many samples as that march finds
// occluded in the volume before it.
TEST(Fusion, OcclusionRuleAgreesWithAMarchOverEveryStep) {
  const FusionConfig config{.reject_occluded = true, .occlusion_min_weight = 3, .occlusion_search = 2.0};
  const CameraIntrinsics k{.width = 160, .height = 120, .fx = 115, .fy = 115, .cx = 80, .cy = 60};
  std::mt19937 random(11);
  std::uniform_real_distribution<double> uniform(0, 1);
  auto oblique_frame = [&](bool patches) {
    RgbdFrame frame;
    frame.intrinsics = k;
    const Vector3d axis = Vector3d(uniform(random) - 0.5, uniform(random) - 0.5, 0).normalized();
    frame.pose.world_from_camera.linear() = Eigen::AngleAxisd(0.4 * uniform(random), axis).toRotationMatrix();
    frame.pose.world_from_camera.translation() = Vector3d(uniform(random) - 0.5, uniform(random) - 0.5, 0.3 * uniform(random));
    frame.rgb.assign(3 * std::size_t(k.width * k.height), 120);
    const Eigen::Matrix3d rotation = frame.pose.world_from_camera.linear();
    const double camera_z = frame.pose.world_from_camera.translation().z();
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const Vector3d ray = rotation * Vector3d((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1);
        frame.depth.push_back(float((3.0 - camera_z) / ray.z()));  // z-depth of the wall z = 3
      }
    }
    for (int patch = 0; patches && patch < 12; ++patch) {
      const int u0 = int(uniform(random) * (k.width - 12)), v0 = int(uniform(random) * (k.height - 12));
      const auto wrong = float(0.5 + 4 * uniform(random));
      for (int v = v0; v < v0 + 12; ++v)
        for (int u = u0; u < u0 + 12; ++u) frame.depth[std::size_t(v) * k.width + u] = wrong;
    }
    return frame;
  };
  auto occluded_by_march = [&](const TsdfFusion& volume, const RgbdFrame& frame) {
    const Eigen::Matrix3d rotation = frame.pose.world_from_camera.linear();
    const Vector3d origin = frame.pose.world_from_camera.translation();
    const double trunc = config.sdf_trunc, step = 0.5 * trunc;
    std::size_t occluded = 0;
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const float depth = frame.depth[std::size_t(v) * k.width + u];
        if (!(depth > 0) || depth > config.depth_max) continue;
        const double x = (u + 0.5 - k.cx) / k.fx, y = (v + 0.5 - k.cy) / k.fy;
        const double sample = depth * float(std::sqrt(1 + x * x + y * y)), end = sample - trunc;
        if (end <= 0) continue;
        const Vector3d direction = rotation * Vector3d(x, y, 1).normalized();
        const VoxelObservation at_sample = volume.voxel_at(origin + sample * direction);
        if (at_sample.weight >= config.occlusion_min_weight && std::abs(at_sample.tsdf) < 1) continue;
        const int steps = int(std::ceil(std::min(end, config.occlusion_search) / step));
        bool in_front = false;
        for (int s = steps; s >= 0; --s) {
          const VoxelObservation voxel = volume.voxel_at(origin + std::max(0.0, end - s * step) * direction);
          const bool confirmed = voxel.weight >= config.occlusion_min_weight;
          if (confirmed && voxel.tsdf <= 0 && in_front) {
            ++occluded;
            break;
          }
          in_front = confirmed && voxel.tsdf > 0;
        }
      }
    }
    return occluded;
  };
  TsdfFusion fusion(config);
  for (int i = 0; i < 6; ++i) fusion.integrate(oblique_frame(false));
  std::size_t total = 0;
  for (int i = 0; i < 6; ++i) {
    const RgbdFrame frame = oblique_frame(true);
    const std::size_t expected = occluded_by_march(fusion, frame), before = fusion.occluded_samples();
    fusion.integrate(frame);
    EXPECT_EQ(fusion.occluded_samples() - before, expected) << "frame " << i;
    total += expected;
  }
  EXPECT_GT(total, 1000u) << total;  // patches behind the wall
}

TEST(Fusion, DepthInFrontOfOrAwayFromConfirmedSurfacesIsKept) {
  TsdfFusion rejecting({.reject_occluded = true}), open({.reject_occluded = false});
  for (TsdfFusion* fusion : {&rejecting, &open}) {
    fuse_confirmed_wall(*fusion);
    fusion->integrate(wall_frame(0.1, 0.1, 3.03f));  // within the truncation behind the wall: noise
    fusion->integrate(wall_frame(6, 0));  // the wall where no frame saw it before
    fusion->integrate(wall_frame(0.1, 0.05, 2.0f));  // a new surface in front of the wall
  }
  EXPECT_EQ(rejecting.occluded_samples(), 0u);
  EXPECT_GT(triangles_between(rejecting.extract_mesh(), 1.9, 2.1), 500u);
  EXPECT_EQ(rejecting.voxel_at(Vector3d(6, 0, 3.01)).weight, 1.0f);
  // Nothing was rejected, so the rule changed nothing.
  expect_same_volume(rejecting, open);
}

TEST(Fusion, DepthBehindASurfaceSeenByTooFewFramesIsKept) {
  TsdfFusion rejecting({.reject_occluded = true, .occlusion_min_weight = 8});
  fuse_confirmed_wall(rejecting, 7);  // the wall's voxels have weight 7
  rejecting.integrate(wall_frame(0.1, 0.05, 3.5f));
  EXPECT_EQ(rejecting.occluded_samples(), 0u);
  EXPECT_GT(triangles_between(rejecting.extract_mesh(), 3.4, 3.6), 500u);
}

TEST(Fusion, TheMeshLeavesOutTheVoxelsOfLessThanItsLeastWeight) {
  TsdfFusion fusion;
  fuse_confirmed_wall(fusion, 7);  // the wall's voxels have weight 7 where every frame saw them
  fusion.integrate(wall_frame(0.1, 0.05, 3.5f));  // the patch's surface half a metre behind: weight 1
  const LabelledMesh every = fusion.extract_mesh(), at_2 = fusion.extract_mesh(2),
                     at_8 = fusion.extract_mesh(8), at_9 = fusion.extract_mesh(9);
  EXPECT_GT(triangles_between(every, 3.4, 3.6), 500u);
  EXPECT_EQ(triangles_between(at_2, 3.4, 3.6), 0u);
  // The wall in front of the patch was seen by all eight frames (the last carved it), the rest of
  // the wall by seven or eight.
  EXPECT_GT(triangles_between(at_8, 2.9, 3.1), 500u);
  EXPECT_LT(triangles_between(at_8, 2.9, 3.1), triangles_between(every, 2.9, 3.1));
  EXPECT_TRUE(at_9.triangles.empty());
  // The config's least weight is the one extract_mesh() applies.
  TsdfFusion configured({.mesh_min_weight = 2});
  fuse_confirmed_wall(configured, 7);
  configured.integrate(wall_frame(0.1, 0.05, 3.5f));
  const LabelledMesh from_config = configured.extract_mesh();
  EXPECT_EQ(from_config.vertices, at_2.vertices);
  EXPECT_EQ(from_config.triangles, at_2.triangles);
}

TEST(Fusion, OcclusionSearchEndsItsLengthBeforeTheSample) {
  // The patch lies 1 m behind the wall: a search of 0.8 m before its truncation band starts behind
  // the wall and finds nothing; one of 1.2 m crosses the wall.
  TsdfFusion short_search({.reject_occluded = true, .occlusion_search = 0.8}),
      long_search({.reject_occluded = true, .occlusion_search = 1.2});
  for (TsdfFusion* fusion : {&short_search, &long_search}) {
    fuse_confirmed_wall(*fusion);
    fusion->integrate(wall_frame(0.1, 0.05, 4.0f));
  }
  EXPECT_EQ(short_search.occluded_samples(), 0u);
  EXPECT_EQ(long_search.occluded_samples(), kPatchPixels);
}

TEST(Fusion, RejectsMismatchedFrames) {
  TsdfFusion fusion;
  RgbdFrame frame;
  frame.intrinsics.fx = frame.intrinsics.fy = 100;
  frame.depth.assign(10, 1.0f);
  EXPECT_THROW(fusion.integrate(frame), std::invalid_argument);
  EXPECT_EQ(fusion.frames_integrated(), 0u);
}

TEST(Fusion, DepthBeyondMaxIsIgnored) {
  TsdfFusion fusion({.voxel_length = 0.02, .sdf_trunc = 0.06, .depth_max = 1.5});
  // The box front face is 1.8 m from this camera.
  fusion.integrate(render(AnalyticScene{}, look_at(Vector3d(-0.4, 0, 2.05), Vector3d(-0.4, 0, 0))));
  EXPECT_EQ(fusion.frames_integrated(), 1u);
  EXPECT_EQ(fusion.allocated_blocks(), 0u);
  EXPECT_TRUE(fusion.extract_mesh().triangles.empty());
  fusion.reset();
  EXPECT_EQ(fusion.frames_integrated(), 0u);
}

}  // namespace
}  // namespace stealthcov::recon
