#pragma once
// Scoring a reconstructed mesh against the ground-truth mesh with exact point-to-triangle
// distances (NeuralRecon / TransformerFusion style metrics), and the observable part of the
// ground truth.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

// Points on a mesh surface. normals[i] is the unit normal of triangle[i] (right-hand rule on its
// vertex order) and object[i] the triangle's label.
struct SurfaceSamples {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  std::vector<int> triangle;
  std::vector<int> object;

  std::size_t size() const { return points.size(); }
  // The samples i with keep[i] != 0, in order (keep has one entry per sample).
  SurfaceSamples subset(const std::vector<char>& keep) const;
};

// round(area * points_per_m2) points, independently uniform by area, ordered by triangle index.
// Deterministic: the same mesh, density and seed give the same samples (no std distributions, so
// standard libraries agree; only libm rounding could differ between platforms). object[i] is -1
// for a mesh without labels; throws std::invalid_argument when mesh.triangle_object is neither
// empty nor one entry per triangle. Zero-area triangles get no samples.
SurfaceSamples sample_surface(const LabelledMesh& mesh, double points_per_m2, std::uint64_t seed);

struct ClosestPoint {
  Eigen::Vector3d point;
  Eigen::Vector3d barycentric;  // weights of a, b, c; a zero weight means an edge or vertex region
  double squared_distance = 0;
};

// Exact closest point of triangle abc to p (degenerate triangles are handled as segments).
ClosestPoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

struct NearestTriangle {
  double distance = 0;  // +infinity when the mesh has no triangles
  int triangle = -1;    // index into the mesh's triangles
};

// Bounding-volume hierarchy over a mesh's triangles for exact nearest-triangle queries.
class TriangleBvh {
 public:
  explicit TriangleBvh(const LabelledMesh& mesh);

  NearestTriangle nearest(const Eigen::Vector3d& p) const;
  // One query per point, run in parallel; result i belongs to points[i].
  std::vector<NearestTriangle> nearest(const std::vector<Eigen::Vector3d>& points) const;

  std::size_t triangle_count() const { return triangle_id_.size(); }

 private:
  struct Node {
    Eigen::AlignedBox3d box;
    int first = 0;  // leaf: first triangle; inner node: index of the second child (first is +1)
    int count = 0;  // triangles in a leaf, 0 for an inner node
  };

  int build(int begin, int end, std::vector<Eigen::Vector3d>& centroids);

  std::vector<Node> nodes_;
  std::vector<Eigen::Vector3d> a_, b_, c_;  // triangle corners in leaf order
  std::vector<int> triangle_id_;            // leaf order -> mesh triangle index
};

// Total area of the mesh's triangles (m²).
double surface_area(const LabelledMesh& mesh);

struct MetricsConfig {
  double points_per_m2 = 10000;  // sampling density of both surfaces (1 cm mean spacing)
  std::uint64_t seed = 1;        // ground-truth samples use seed, model samples seed + 1
  std::vector<Region> regions;   // scored apart as well: recall and floaters inside each
};

// Model surface farther than 5 cm from every ground-truth surface: geometry in the air (wrong
// stereo matches in front of the surface) or displaced surface. The model samples are uniform by
// area, so an area is the model's area times the fraction of its samples, and overall
// floater_fraction = 1 − precision@5cm.
struct FloaterMetrics {
  double model_area_m2 = 0;    // model area (inside the region, for a region)
  double floater_area_m2 = 0;  // of it, farther than 5 cm from the ground truth
  double floater_fraction = 0; // floater / model area; 0 without model area
};

// One MetricsConfig region: the ground-truth samples in it and the model surface in it.
struct RegionMetrics {
  std::string name;
  std::size_t gt_samples = 0;
  double recall_5cm = 0;  // 0 without ground-truth samples
  FloaterMetrics floaters;
};

struct PrecisionRecall {
  double precision = 0;  // fraction of model samples within tau of the ground truth surface
  double recall = 0;     // fraction of ground-truth samples within tau of the model surface
  double fscore = 0;     // 2PR / (P + R), 0 when both are 0
};

// Per ground-truth object. Recall and completeness use the ground-truth samples of the object;
// precision and accuracy the model samples whose nearest ground-truth triangle belongs to it.
struct ObjectMetrics {
  std::string name;
  std::size_t gt_samples = 0;
  std::size_t model_samples = 0;
  double completeness = 0;  // NaN without ground-truth samples
  double accuracy = 0;      // NaN without model samples
  double recall_5cm = 0;
  double recall_2cm = 0;
  double precision_5cm = 0;
  double precision_2cm = 0;
};

// accuracy     = mean distance of model samples to the ground-truth surface,
// completeness = mean distance of ground-truth samples to the model surface,
// chamfer      = (accuracy + completeness) / 2   (metres; point-to-triangle distances).
// A mean over no samples is NaN, and distances to an empty model are +infinity; both are written
// as null by to_json. Fractions over no samples are 0.
struct ReconMetrics {
  std::size_t gt_samples = 0;
  std::size_t model_samples = 0;
  double accuracy = 0;
  double completeness = 0;
  double chamfer = 0;
  PrecisionRecall at_5cm;
  PrecisionRecall at_2cm;
  FloaterMetrics floaters;
  std::vector<ObjectMetrics> objects;  // one per gt.object_names entry, same order
  std::vector<RegionMetrics> regions;  // one per MetricsConfig region, same order
};

// Samples both surfaces with config and scores model against gt.
ReconMetrics evaluate_reconstruction(const LabelledMesh& model, const LabelledMesh& gt,
                                     const MetricsConfig& config = {});

// As above with given ground-truth samples (e.g. only the observable ones); their object ids index
// gt.object_names. Model samples are still scored against the whole gt surface.
ReconMetrics evaluate_reconstruction(const LabelledMesh& model, const LabelledMesh& gt,
                                     const SurfaceSamples& gt_samples,
                                     const MetricsConfig& config = {});

void to_json(nlohmann::json& json, const ReconMetrics& metrics);
nlohmann::json to_json(const ReconMetrics& metrics);

// visible[k] = whether the segment from → targets[k] is unobstructed. Called once per viewpoint
// with every sample not yet seen that is in range and faces it, so a ray caster can answer the
// whole batch at once.
using VisibilityOracle = std::function<void(const Eigen::Vector3d& from,
                                            std::span<const Eigen::Vector3d> targets,
                                            std::span<char> visible)>;

struct ObservabilityConfig {
  double max_range = 4.0;           // metres from viewpoint to sample
  double max_incidence_deg = 80.0;  // angle between the sample normal and the ray to the viewpoint
  double surface_offset = 1e-3;     // the oracle's target is the sample lifted this far along its
                                    // normal, so that its own surface cannot block it
  // Elevation of the ray from the viewpoint to the sample above its horizon: a camera with no roll
  // and gimbal pitch in [θv_min, θv_max] sees elevations from −(θv_max + half vertical field of
  // view) to half vertical field of view − θv_min, in any yaw.
  double min_elevation_deg = -90.0;
  double max_elevation_deg = 90.0;
};

// Regular lattice filling box with the given spacing (at least one point per axis, centred in the
// box along axes it does not fill exactly), in x-fastest order.
std::vector<Eigen::Vector3d> lattice_viewpoints(const Eigen::AlignedBox3d& box, double spacing);

// The samples that at least one viewpoint sees within range, within the elevation band and from
// the front side. Keeps the
// input order; deterministic when the oracle is. Viewpoints are visited in order and a sample is
// not asked about again once some viewpoint has seen it.
SurfaceSamples observable_samples(const SurfaceSamples& samples,
                                  const std::vector<Eigen::Vector3d>& viewpoints,
                                  const VisibilityOracle& visible,
                                  const ObservabilityConfig& config = {});

// The true surface a camera in P can see, the reference that accuracy and floaters are measured
// against: the triangles of mesh that hold an observable sample, and those too small to hold any of
// all_samples (the samples observable was chosen from, drawn from mesh). Faces no viewpoint sees (a
// slab's underside, a wall's outer face) are left out, so that a model surface written behind them
// counts as the error it is. Vertices, colours, labels and object names are kept.
LabelledMesh observable_surface(const LabelledMesh& mesh, const SurfaceSamples& all_samples,
                                const SurfaceSamples& observable);

// Blue (0) → cyan → green → yellow → red (1 and above; NaN too), the colormap of the figures.
Eigen::Vector3f heat_color(double fraction);

// The mesh with each vertex coloured by its distance to `truth` (heat_color of distance /
// full_scale): the paper's Fig. 9 made measurable. Every vertex is red when truth is empty.
LabelledMesh coloured_by_distance(const LabelledMesh& mesh, const LabelledMesh& truth, double full_scale);

// Binary little-endian PLY: float x y z nx ny nz, int object; object names as comment lines.
// Throws std::runtime_error when the file cannot be written.
void write_samples_ply(const std::string& path, const SurfaceSamples& samples,
                       const std::vector<std::string>& object_names);

}  // namespace stealthcov::recon
