#include "stealthcov/operators/patch_scoring.hpp"

#include <cmath>
#include <map>
#include <memory>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "stealthcov/recon/metrics.hpp"

namespace stealthcov::operators {
namespace {

using CubeKey = std::tuple<int, int, int>;

CubeKey cube_of(const PatchKey& key) { return {key.ix, key.iy, key.iz}; }

double f_score(double precision, double recall) {
  return precision + recall > 0 ? 2.0 * precision * recall / (precision + recall) : 0.0;
}

// The fixed patches of the observable ground truth and which patch each sample belongs to.
struct GroundTruthPatches {
  std::vector<ScoredPatch> patches;
  std::vector<int> patch_of_sample;
  std::vector<double> samples_in_patch;
};

GroundTruthPatches split_ground_truth(const recon::SurfaceSamples& samples, double patch_size,
                                      double samples_per_m2) {
  GroundTruthPatches split;
  std::map<PatchKey, int> index;
  std::vector<Vector3> normal_sums;
  split.patch_of_sample.reserve(samples.size());
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const PatchKey key = patch_key(samples.points[k], samples.normals[k], patch_size, samples.object[k]);
    const auto [entry, added] = index.try_emplace(key, static_cast<int>(split.patches.size()));
    if (added) {
      split.patches.push_back({.key = key, .centre = Vector3::Zero()});
      normal_sums.push_back(Vector3::Zero());
      split.samples_in_patch.push_back(0.0);
    }
    const int p = entry->second;
    split.patch_of_sample.push_back(p);
    split.patches[p].centre += samples.points[k];
    normal_sums[p] += samples.normals[k];
    split.samples_in_patch[p] += 1.0;
  }
  for (std::size_t p = 0; p < split.patches.size(); ++p) {
    ScoredPatch& patch = split.patches[p];
    patch.centre /= split.samples_in_patch[p];
    patch.normal = normal_sums[p].norm() > 0 ? normal_sums[p].normalized() : Vector3::UnitZ();
    patch.area = split.samples_in_patch[p] / samples_per_m2;
  }
  return split;
}

}  // namespace

PatchScorer oracle_scorer(const recon::ReconstructionSession& session, const OracleScoring& scoring) {
  const recon::SurfaceSamples& samples = session.observable_ground_truth();
  auto split = std::make_shared<const GroundTruthPatches>(
      split_ground_truth(samples, scoring.patch_size, session.config().sample_density));
  auto ground_truth = std::make_shared<const recon::TriangleBvh>(session.observable_surface());
  return [&session, &samples, split, ground_truth, scoring](double) {
    std::vector<ScoredPatch> patches = split->patches;
    const recon::LabelledMesh model = session.fusion().extract_mesh();
    if (model.triangles.empty()) {
      for (ScoredPatch& patch : patches) patch.badness = 1.0;
      return patches;
    }
    // Local recall: the patch's ground-truth samples near the model.
    const recon::TriangleBvh model_bvh(model);
    const std::vector<recon::NearestTriangle> to_model = model_bvh.nearest(samples.points);
    std::vector<double> recalled(patches.size(), 0.0);
    for (std::size_t k = 0; k < samples.size(); ++k) {
      if (to_model[k].distance <= scoring.threshold) recalled[split->patch_of_sample[k]] += 1.0;
    }
    // Local precision: the model's vertices in the patch's cube near the ground truth.
    std::vector<Vector3> vertices(model.vertices.size());
    for (std::size_t k = 0; k < vertices.size(); ++k) vertices[k] = model.vertices[k].cast<double>();
    const std::vector<recon::NearestTriangle> to_truth = ground_truth->nearest(vertices);
    std::map<CubeKey, std::pair<double, double>> cube_precision;  // (vertices, accurate ones)
    for (std::size_t k = 0; k < vertices.size(); ++k) {
      auto& [count, accurate] =
          cube_precision[cube_of(patch_key(vertices[k], Vector3::UnitZ(), scoring.patch_size, -1))];
      count += 1.0;
      accurate += to_truth[k].distance <= scoring.threshold ? 1.0 : 0.0;
    }
    for (std::size_t p = 0; p < patches.size(); ++p) {
      const double recall = recalled[p] / split->samples_in_patch[p];
      const auto cube = cube_precision.find(cube_of(patches[p].key));
      const double precision = cube == cube_precision.end() ? 0.0 : cube->second.second / cube->second.first;
      patches[p].badness = 1.0 - f_score(precision, recall);
    }
    return patches;
  };
}

namespace {

// Area of the connected piece of mesh (triangles sharing vertices) each triangle belongs to.
std::vector<double> piece_area(const recon::LabelledMesh& mesh, const std::vector<double>& triangle_area) {
  std::vector<int> parent(mesh.vertices.size());
  std::iota(parent.begin(), parent.end(), 0);
  const auto root = [&parent](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    parent[root(t[1])] = root(t[0]);
    parent[root(t[2])] = root(t[0]);
  }
  std::vector<double> area_of_root(mesh.vertices.size(), 0.0);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) area_of_root[root(mesh.triangles[t][0])] += triangle_area[t];
  std::vector<double> area(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) area[t] = area_of_root[root(mesh.triangles[t][0])];
  return area;
}

// A piece of one patch where the model is tested against the views.
struct Probe {
  int patch = 0;
  double area = 0;
  Vector3 centre = Vector3::Zero(), normal = Vector3::Zero();  // area-weighted sums, then mean and unit
  // What the views say about it.
  double confirmations = 0, see_throughs = 0;
  Vector3 toward_confirming_cameras = Vector3::Zero();  // sum of unit vectors
};

// How the view's depth around the probe relates to the probe. Confirms when one of the four
// samples around its pixel lies within tolerance of it (and the view faces its front); looked
// through when all four lie farther; otherwise (something in front, holes) it says nothing.
void test_against(Probe& probe, const recon::FusedView& view, const Eigen::Isometry3d& camera_from_world,
                  const ConfidenceScoring& scoring) {
  const Vector3 p = camera_from_world * probe.centre;
  if (!(p.z() > 1e-3)) return;
  const recon::CameraIntrinsics& k = view.intrinsics;
  const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
  if (!(u >= 0 && u < k.width && v >= 0 && v < k.height)) return;
  const double tolerance = scoring.depth_tolerance + scoring.relative_tolerance * p.z();
  constexpr double stride = recon::FusedView::kStride;
  const int i0 = static_cast<int>(std::floor(u / stride - 0.5)), j0 = static_cast<int>(std::floor(v / stride - 0.5));
  int farther = 0;
  bool confirms = false;
  for (int a = 0; a < 4; ++a) {
    const double d = view.sample(i0 + (a & 1), j0 + (a >> 1));
    if (d <= 0) continue;
    confirms = confirms || std::abs(d - p.z()) <= tolerance;
    farther += d > p.z() + tolerance;
  }
  if (confirms) {
    const Vector3 to_camera = (view.pose.world_from_camera.translation() - probe.centre).normalized();
    if (to_camera.dot(probe.normal) <= 0) return;  // a surface cannot be seen from behind
    probe.confirmations += 1;
    probe.toward_confirming_cameras += to_camera;
  } else if (farther == 4) {
    probe.see_throughs += 1;
  }
}

}  // namespace

std::vector<PatchConfidence> judge_model(const recon::TsdfFusion& fusion, const ConfidenceScoring& scoring) {
  const recon::LabelledMesh model = fusion.extract_mesh();
  std::vector<double> triangle_area(model.triangles.size());
  for (std::size_t t = 0; t < model.triangles.size(); ++t) {
    const Eigen::Vector3i& triangle = model.triangles[t];
    const Vector3 a = model.vertices[triangle[0]].cast<double>();
    triangle_area[t] = 0.5 * (model.vertices[triangle[1]].cast<double>() - a)
                                 .cross(model.vertices[triangle[2]].cast<double>() - a)
                                 .norm();
  }
  const std::vector<double> piece = piece_area(model, triangle_area);

  struct Sums {
    double area = 0, weighted_weight = 0, weighted_fragment = 0;
    Vector3 weighted_centre = Vector3::Zero(), weighted_normal = Vector3::Zero();
  };
  std::map<PatchKey, int> patch_index;
  std::vector<Sums> sums;
  std::map<std::pair<int, CubeKey>, int> probe_index;
  std::vector<Probe> probes;
  for (std::size_t t = 0; t < model.triangles.size(); ++t) {
    const double area = triangle_area[t];
    if (!(area > 5e-13)) continue;
    const Eigen::Vector3i& triangle = model.triangles[t];
    const Vector3 a = model.vertices[triangle[0]].cast<double>();
    const Vector3 b = model.vertices[triangle[1]].cast<double>();
    const Vector3 c = model.vertices[triangle[2]].cast<double>();
    const Vector3 centroid = (a + b + c) / 3.0;
    // The extraction winds every triangle to face the observed side (positive signed distance).
    const Vector3 normal = (b - a).cross(c - a).normalized();
    const auto [entry, added] =
        patch_index.try_emplace(patch_key(centroid, normal, scoring.patch_size, -1), int(sums.size()));
    if (added) sums.emplace_back();
    Sums& s = sums[entry->second];
    s.area += area;
    s.weighted_weight += area * fusion.voxel_at(centroid).weight;
    s.weighted_fragment += area * std::max(0.0, 1.0 - piece[t] / scoring.fragment_area);
    s.weighted_centre += area * centroid;
    s.weighted_normal += area * normal;
    const PatchKey cube = patch_key(centroid, normal, scoring.probe_spacing, -1);
    const auto [probe, new_probe] =
        probe_index.try_emplace({entry->second, cube_of(cube)}, int(probes.size()));
    if (new_probe) probes.push_back({.patch = entry->second});
    Probe& p = probes[probe->second];
    p.area += area;
    p.centre += area * centroid;
    p.normal += area * normal;
  }
  for (Probe& p : probes) {
    p.centre /= p.area;
    p.normal = p.normal.norm() > 0 ? p.normal.normalized() : Vector3::UnitZ();
  }
  const std::deque<recon::FusedView>& views = fusion.views();
  std::vector<Eigen::Isometry3d> camera_from_world;
  camera_from_world.reserve(views.size());
  for (const recon::FusedView& view : views) camera_from_world.push_back(view.pose.world_from_camera.inverse());
  // A block of probes against one view after another: the view's pose and depth stay in cache
  // for the whole block, and each probe still meets the views in order.
  constexpr std::size_t kProbesPerBlock = 256;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, probes.size(), kProbesPerBlock),
                    [&](const tbb::blocked_range<std::size_t>& block) {
                      for (std::size_t v = 0; v < views.size(); ++v) {
                        for (std::size_t k = block.begin(); k < block.end(); ++k) {
                          test_against(probes[k], views[v], camera_from_world[v], scoring);
                        }
                      }
                    });

  struct Evidence {
    double area = 0, free_space = 0, confirmations = 0;
    Vector3 toward_cameras = Vector3::Zero();
  };
  std::vector<Evidence> evidence(sums.size());
  for (const Probe& p : probes) {
    Evidence& e = evidence[p.patch];
    e.area += p.area;
    const double looks = p.confirmations + p.see_throughs;
    if (looks > 0) e.free_space += p.area * p.see_throughs / looks;
    e.confirmations += p.area * p.confirmations;
    e.toward_cameras += p.area * p.toward_confirming_cameras;
  }
  std::vector<PatchConfidence> judged;
  judged.reserve(sums.size());
  for (const auto& [key, index] : patch_index) {
    const Sums& s = sums[index];
    const Evidence& e = evidence[index];
    PatchConfidence j{.patch = {.key = key, .centre = s.weighted_centre / s.area, .area = s.area}};
    j.patch.normal = s.weighted_normal.norm() > 0 ? s.weighted_normal.normalized() : Vector3::UnitZ();
    j.support = std::max(0.0, 1.0 - s.weighted_weight / s.area / scoring.saturation_weight);
    j.free_space = e.free_space / e.area;
    const double directional_spread = e.confirmations > 0 ? 1.0 - e.toward_cameras.norm() / e.confirmations : 0.0;
    j.spread = std::clamp(1.0 - directional_spread / scoring.full_spread, 0.0, 1.0);
    j.fragment = s.weighted_fragment / s.area;
    j.patch.badness = 1.0 - (1.0 - j.support) * (1.0 - j.free_space) * (1.0 - j.spread) * (1.0 - j.fragment);
    judged.push_back(j);
  }
  return judged;
}

PatchScorer confidence_scorer(const recon::TsdfFusion& fusion, const ConfidenceScoring& scoring) {
  return [&fusion, scoring](double) {
    std::vector<ScoredPatch> patches;
    for (const PatchConfidence& judged : judge_model(fusion, scoring)) patches.push_back(judged.patch);
    return patches;
  };
}

}  // namespace stealthcov::operators
