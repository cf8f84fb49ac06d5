#include "stealthcov/operators/patch_scoring.hpp"

#include <cmath>
#include <map>
#include <memory>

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
  auto ground_truth = std::make_shared<const recon::TriangleBvh>(session.scene().mesh());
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

PatchScorer confidence_scorer(const recon::ReconstructionSession& session, const ConfidenceScoring& scoring) {
  return [&session, scoring](double) {
    const recon::TsdfFusion& fusion = session.fusion();
    const recon::LabelledMesh model = fusion.extract_mesh();
    struct Sums {
      double area = 0, weighted_weight = 0;
      Vector3 weighted_centre = Vector3::Zero(), weighted_normal = Vector3::Zero();
    };
    std::map<PatchKey, Sums> sums;
    for (const Eigen::Vector3i& triangle : model.triangles) {
      const Vector3 a = model.vertices[triangle[0]].cast<double>();
      const Vector3 b = model.vertices[triangle[1]].cast<double>();
      const Vector3 c = model.vertices[triangle[2]].cast<double>();
      const Vector3 cross = (b - a).cross(c - a);
      const double twice_area = cross.norm();
      if (!(twice_area > 1e-12)) continue;
      const Vector3 centroid = (a + b + c) / 3.0;
      // The extraction winds every triangle to face the observed side (positive signed distance).
      const Vector3 normal = cross / twice_area;
      Sums& s = sums[patch_key(centroid, normal, scoring.patch_size, -1)];
      const double area = 0.5 * twice_area;
      s.area += area;
      s.weighted_weight += area * fusion.voxel_at(centroid).weight;
      s.weighted_centre += area * centroid;
      s.weighted_normal += area * normal;
    }
    std::vector<ScoredPatch> patches;
    patches.reserve(sums.size());
    for (const auto& [key, s] : sums) {
      ScoredPatch patch{.key = key, .centre = s.weighted_centre / s.area, .area = s.area};
      patch.normal = s.weighted_normal.norm() > 0 ? s.weighted_normal.normalized() : Vector3::UnitZ();
      patch.badness = 1.0 / (1.0 + (s.weighted_weight / s.area) / scoring.saturation_weight);
      patches.push_back(patch);
    }
    return patches;
  };
}

}  // namespace stealthcov::operators
