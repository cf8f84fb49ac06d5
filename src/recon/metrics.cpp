#include "stealthcov/recon/metrics.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

namespace stealthcov::recon {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kLeafSize = 4;

Eigen::Vector3d corner(const LabelledMesh& mesh, int triangle, int k) {
  return mesh.vertices[mesh.triangles[triangle][k]].cast<double>();
}

double triangle_area(const LabelledMesh& mesh, int triangle) {
  const Eigen::Vector3d a = corner(mesh, triangle, 0);
  return 0.5 * (corner(mesh, triangle, 1) - a).cross(corner(mesh, triangle, 2) - a).norm();
}

// Parameter t in [0, 1] of the point of segment ab closest to p.
double closest_on_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  return len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
}

ClosestPoint make_closest(const Eigen::Vector3d& p, const Eigen::Vector3d& point,
                          const Eigen::Vector3d& barycentric) {
  return {point, barycentric, (p - point).squaredNorm()};
}

ClosestPoint closest_on_degenerate(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                   const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double tab = closest_on_segment(p, a, b);
  const double tbc = closest_on_segment(p, b, c);
  const double tca = closest_on_segment(p, c, a);
  const std::array<ClosestPoint, 3> candidates = {
      make_closest(p, a + tab * (b - a), {1 - tab, tab, 0}),
      make_closest(p, b + tbc * (c - b), {0, 1 - tbc, tbc}),
      make_closest(p, c + tca * (a - c), {tca, 0, 1 - tca})};
  return *std::min_element(candidates.begin(), candidates.end(),
                           [](const ClosestPoint& x, const ClosestPoint& y) {
                             return x.squared_distance < y.squared_distance;
                           });
}

// Interleaves the low 21 bits of x, y and z.
std::uint64_t morton_code(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  const auto spread = [](std::uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  return spread(x) | spread(y) << 1 | spread(z) << 2;
}

double mean_or_nan(double sum, std::size_t n) { return n ? sum / double(n) : kNaN; }
double fraction(std::size_t k, std::size_t n) { return n ? double(k) / double(n) : 0.0; }
double fscore(double p, double r) { return p + r > 0 ? 2 * p * r / (p + r) : 0.0; }

// Distance statistics of one set of samples.
struct DistanceTally {
  std::size_t n = 0, within_5cm = 0, within_2cm = 0;
  double sum = 0;

  void add(double d) {
    ++n;
    sum += d;
    within_5cm += d <= 0.05;
    within_2cm += d <= 0.02;
  }
};

// Each of `total` model samples stands for model_area / total of the surface.
FloaterMetrics floater_metrics(double model_area, std::size_t total, std::size_t in_region,
                               std::size_t floating) {
  FloaterMetrics f;
  f.model_area_m2 = total ? model_area * double(in_region) / double(total) : 0.0;
  f.floater_area_m2 = total ? model_area * double(floating) / double(total) : 0.0;
  f.floater_fraction = fraction(floating, in_region);
  return f;
}

nlohmann::json floater_json(const FloaterMetrics& f) {
  return {{"model_area_m2", f.model_area_m2},
          {"floater_area_m2", f.floater_area_m2},
          {"floater_fraction", f.floater_fraction}};
}

}  // namespace

double surface_area(const LabelledMesh& mesh) {
  double total = 0;
  for (int t = 0; t < int(mesh.triangles.size()); ++t) total += triangle_area(mesh, t);
  return total;
}

SurfaceSamples sample_surface(const LabelledMesh& mesh, double points_per_m2, std::uint64_t seed) {
  if (!mesh.triangle_object.empty() && mesh.triangle_object.size() != mesh.triangles.size()) {
    throw std::invalid_argument("sample_surface: triangle_object must have one entry per triangle");
  }
  std::vector<int> candidates;
  std::vector<double> cumulative;
  double total = 0;
  for (int t = 0; t < int(mesh.triangles.size()); ++t) {
    const double area = triangle_area(mesh, t);
    if (area > 0) {
      total += area;
      candidates.push_back(t);
      cumulative.push_back(total);
    }
  }
  SurfaceSamples samples;
  if (candidates.empty() || !(points_per_m2 > 0)) return samples;
  const auto count = std::size_t(std::llround(total * points_per_m2));

  // Bits to doubles by hand: std::uniform_real_distribution differs between standard libraries.
  std::mt19937_64 rng(seed);
  const auto uniform = [&rng] { return double(rng() >> 11) * 0x1.0p-53; };
  // The sorted positions of `count` independent uniform points on [0, total) are the normalised
  // partial sums of count + 1 exponential variates. Drawn in order they walk the triangles in mesh
  // order, with no search per sample.
  std::vector<double> position(count);
  double sum = 0;
  for (double& x : position) {
    sum -= std::log1p(-uniform());
    x = sum;
  }
  sum -= std::log1p(-uniform());
  const double scale = total / sum;

  samples.points.resize(count);
  samples.normals.resize(count);
  samples.triangle.resize(count);
  samples.object.resize(count);
  std::size_t k = 0;
  int t = -1;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = a, c = a, normal = a;
  for (std::size_t i = 0; i < count; ++i) {
    const double x = position[i] * scale;
    while (k + 1 < candidates.size() && cumulative[k] <= x) ++k;
    if (candidates[k] != t) {
      t = candidates[k];
      a = corner(mesh, t, 0);
      b = corner(mesh, t, 1);
      c = corner(mesh, t, 2);
      normal = (b - a).cross(c - a).normalized();
    }
    const double s = std::sqrt(uniform());
    const double r = uniform();
    samples.points[i] = (1 - s) * a + s * (1 - r) * b + s * r * c;
    samples.normals[i] = normal;
    samples.triangle[i] = t;
    samples.object[i] = mesh.triangle_object.empty() ? -1 : mesh.triangle_object[t];
  }
  return samples;
}

// Region tests of Ericson, Real-Time Collision Detection, 5.1.5.
ClosestPoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a;
  if (!(ab.cross(ac).squaredNorm() > 0)) return closest_on_degenerate(p, a, b, c);

  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return make_closest(p, a, {1, 0, 0});

  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return make_closest(p, b, {0, 1, 0});

  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return make_closest(p, a + v * ab, {1 - v, v, 0});
  }

  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return make_closest(p, c, {0, 0, 1});

  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return make_closest(p, a + w * ac, {1 - w, 0, w});
  }

  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return make_closest(p, b + w * (c - b), {0, 1 - w, w});
  }

  const double sum = va + vb + vc;
  // Rounding can leave a sliver here with a non-positive area term.
  if (!(sum > 0)) return closest_on_degenerate(p, a, b, c);
  const double v = vb / sum, w = vc / sum;
  return make_closest(p, a + v * ab + w * ac, {1 - v - w, v, w});
}

TriangleBvh::TriangleBvh(const LabelledMesh& mesh) {
  const int n = int(mesh.triangles.size());
  a_.resize(n);
  b_.resize(n);
  c_.resize(n);
  std::vector<Eigen::Vector3d> centroids(n);
  for (int t = 0; t < n; ++t) {
    a_[t] = corner(mesh, t, 0);
    b_[t] = corner(mesh, t, 1);
    c_[t] = corner(mesh, t, 2);
    centroids[t] = (a_[t] + b_[t] + c_[t]) / 3;
  }
  triangle_id_.resize(n);
  std::iota(triangle_id_.begin(), triangle_id_.end(), 0);
  if (n == 0) return;
  nodes_.reserve(2 * std::size_t(n) / kLeafSize + 1);
  build(0, n, centroids);

  const auto reorder = [this](std::vector<Eigen::Vector3d>& corners) {
    std::vector<Eigen::Vector3d> ordered(corners.size());
    for (std::size_t i = 0; i < ordered.size(); ++i) ordered[i] = corners[triangle_id_[i]];
    corners = std::move(ordered);
  };
  reorder(a_);
  reorder(b_);
  reorder(c_);
}

// Median split along the longest axis of the centroid bounds; a_, b_, c_ are still in mesh order.
int TriangleBvh::build(int begin, int end, std::vector<Eigen::Vector3d>& centroids) {
  const int index = int(nodes_.size());
  nodes_.emplace_back();
  Eigen::AlignedBox3d box, centroid_box;
  for (int i = begin; i < end; ++i) {
    const int t = triangle_id_[i];
    box.extend(a_[t]).extend(b_[t]).extend(c_[t]);
    centroid_box.extend(centroids[t]);
  }
  nodes_[index].box = box;
  if (end - begin <= kLeafSize) {
    nodes_[index].first = begin;
    nodes_[index].count = end - begin;
    return index;
  }
  int axis = 0;
  centroid_box.sizes().maxCoeff(&axis);
  const int mid = begin + (end - begin) / 2;
  std::nth_element(
      triangle_id_.begin() + begin, triangle_id_.begin() + mid, triangle_id_.begin() + end,
      [&centroids, axis](int x, int y) { return centroids[x][axis] < centroids[y][axis]; });
  build(begin, mid, centroids);
  const int second = build(mid, end, centroids);
  nodes_[index].first = second;
  return index;
}

NearestTriangle TriangleBvh::nearest(const Eigen::Vector3d& p) const {
  NearestTriangle result{kInf, -1};
  if (nodes_.empty()) return result;
  struct Entry {
    int node;
    double squared_distance;
  };
  // Median splits keep the depth below log2(triangles) + 1, so 64 entries never overflow.
  std::array<Entry, 64> stack;
  int top = 0;
  stack[top++] = {0, nodes_[0].box.squaredExteriorDistance(p)};
  double best = kInf;
  int best_leaf_index = -1;
  while (top > 0) {
    const Entry entry = stack[--top];
    if (entry.squared_distance >= best) continue;
    const Node& node = nodes_[entry.node];
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const double d2 = closest_point_on_triangle(p, a_[i], b_[i], c_[i]).squared_distance;
        if (d2 < best) {
          best = d2;
          best_leaf_index = i;
        }
      }
      continue;
    }
    Entry near{entry.node + 1, nodes_[entry.node + 1].box.squaredExteriorDistance(p)};
    Entry far{node.first, nodes_[node.first].box.squaredExteriorDistance(p)};
    if (far.squared_distance < near.squared_distance) std::swap(near, far);
    if (far.squared_distance < best) stack[top++] = far;
    if (near.squared_distance < best) stack[top++] = near;
  }
  result.distance = std::sqrt(best);
  result.triangle = triangle_id_[best_leaf_index];
  return result;
}

std::vector<NearestTriangle> TriangleBvh::nearest(
    const std::vector<Eigen::Vector3d>& points) const {
  // Queries run in Morton order of the points, so that consecutive ones find the BVH nodes they
  // need in cache; that is several times faster than random order on large meshes.
  Eigen::AlignedBox3d bounds;
  for (const Eigen::Vector3d& p : points) bounds.extend(p);
  const Eigen::Array3d scale = double((1 << 21) - 1) / bounds.sizes().array().max(1e-12);
  std::vector<std::pair<std::uint64_t, std::size_t>> order(points.size());
  tbb::parallel_for(std::size_t(0), points.size(), [&](std::size_t i) {
    const Eigen::Array3d q = ((points[i] - bounds.min()).array() * scale).round();
    order[i] = {morton_code(std::uint32_t(q.x()), std::uint32_t(q.y()), std::uint32_t(q.z())), i};
  });
  tbb::parallel_sort(order.begin(), order.end());

  std::vector<NearestTriangle> result(points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, order.size(), 256),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t j = range.begin(); j != range.end(); ++j) {
                        const std::size_t i = order[j].second;
                        result[i] = nearest(points[i]);
                      }
                    });
  return result;
}

ReconMetrics evaluate_reconstruction(const LabelledMesh& model, const LabelledMesh& gt,
                                     const MetricsConfig& config) {
  return evaluate_reconstruction(model, gt, sample_surface(gt, config.points_per_m2, config.seed),
                                 config);
}

ReconMetrics evaluate_reconstruction(const LabelledMesh& model, const LabelledMesh& gt,
                                     const SurfaceSamples& gt_samples,
                                     const MetricsConfig& config) {
  const int objects = int(gt.object_names.size());
  const auto check_object = [objects](int id) {
    if (id < 0 || id >= objects) {
      throw std::invalid_argument("evaluate_reconstruction: ground-truth object id out of range");
    }
  };
  if (gt.triangle_object.size() != gt.triangles.size()) {
    throw std::invalid_argument("evaluate_reconstruction: gt needs one object per triangle");
  }
  std::for_each(gt.triangle_object.begin(), gt.triangle_object.end(), check_object);
  std::for_each(gt_samples.object.begin(), gt_samples.object.end(), check_object);

  const SurfaceSamples model_samples = sample_surface(model, config.points_per_m2, config.seed + 1);
  const std::vector<NearestTriangle> to_gt = TriangleBvh(gt).nearest(model_samples.points);
  const std::vector<NearestTriangle> to_model = TriangleBvh(model).nearest(gt_samples.points);

  DistanceTally accuracy, completeness;
  std::vector<DistanceTally> object_accuracy(objects), object_completeness(objects);
  for (const NearestTriangle& hit : to_gt) {
    accuracy.add(hit.distance);
    if (hit.triangle >= 0) object_accuracy[gt.triangle_object[hit.triangle]].add(hit.distance);
  }
  for (std::size_t i = 0; i < to_model.size(); ++i) {
    completeness.add(to_model[i].distance);
    object_completeness[gt_samples.object[i]].add(to_model[i].distance);
  }

  ReconMetrics m;
  m.gt_samples = completeness.n;
  m.model_samples = accuracy.n;
  m.accuracy = mean_or_nan(accuracy.sum, accuracy.n);
  m.completeness = mean_or_nan(completeness.sum, completeness.n);
  m.chamfer = (m.accuracy + m.completeness) / 2;
  const auto score = [&](std::size_t precise, std::size_t recalled) {
    PrecisionRecall s;
    s.precision = fraction(precise, accuracy.n);
    s.recall = fraction(recalled, completeness.n);
    s.fscore = fscore(s.precision, s.recall);
    return s;
  };
  m.at_5cm = score(accuracy.within_5cm, completeness.within_5cm);
  m.at_2cm = score(accuracy.within_2cm, completeness.within_2cm);
  const double model_area = surface_area(model);
  m.floaters = floater_metrics(model_area, accuracy.n, accuracy.n, accuracy.n - accuracy.within_5cm);
  for (const Region& region : config.regions) {
    std::size_t model_in = 0, floating = 0, gt_in = 0, recalled = 0;
    for (std::size_t i = 0; i < model_samples.size(); ++i) {
      if (!region.contains(model_samples.points[i])) continue;
      ++model_in;
      floating += to_gt[i].distance > 0.05;
    }
    for (std::size_t i = 0; i < gt_samples.size(); ++i) {
      if (!region.contains(gt_samples.points[i])) continue;
      ++gt_in;
      recalled += to_model[i].distance <= 0.05;
    }
    m.regions.push_back({.name = region.name,
                         .gt_samples = gt_in,
                         .recall_5cm = fraction(recalled, gt_in),
                         .floaters = floater_metrics(model_area, accuracy.n, model_in, floating)});
  }
  for (int k = 0; k < objects; ++k) {
    const DistanceTally& acc = object_accuracy[k];
    const DistanceTally& comp = object_completeness[k];
    ObjectMetrics o;
    o.name = gt.object_names[k];
    o.gt_samples = comp.n;
    o.model_samples = acc.n;
    o.completeness = mean_or_nan(comp.sum, comp.n);
    o.accuracy = mean_or_nan(acc.sum, acc.n);
    o.recall_5cm = fraction(comp.within_5cm, comp.n);
    o.recall_2cm = fraction(comp.within_2cm, comp.n);
    o.precision_5cm = fraction(acc.within_5cm, acc.n);
    o.precision_2cm = fraction(acc.within_2cm, acc.n);
    m.objects.push_back(std::move(o));
  }
  return m;
}

void to_json(nlohmann::json& json, const ReconMetrics& m) {
  const auto score = [](const PrecisionRecall& s) {
    return nlohmann::json{{"precision", s.precision}, {"recall", s.recall}, {"fscore", s.fscore}};
  };
  nlohmann::json objects = nlohmann::json::array();
  for (const ObjectMetrics& o : m.objects) {
    objects.push_back({{"name", o.name},
                       {"gt_samples", o.gt_samples},
                       {"model_samples", o.model_samples},
                       {"completeness", o.completeness},
                       {"accuracy", o.accuracy},
                       {"recall_5cm", o.recall_5cm},
                       {"recall_2cm", o.recall_2cm},
                       {"precision_5cm", o.precision_5cm},
                       {"precision_2cm", o.precision_2cm}});
  }
  nlohmann::json regions = nlohmann::json::array();
  for (const RegionMetrics& r : m.regions) {
    nlohmann::json region = floater_json(r.floaters);
    region["name"] = r.name;
    region["gt_samples"] = r.gt_samples;
    region["recall_5cm"] = r.recall_5cm;
    regions.push_back(std::move(region));
  }
  json = {{"gt_samples", m.gt_samples}, {"model_samples", m.model_samples},
          {"accuracy", m.accuracy},     {"completeness", m.completeness},
          {"chamfer", m.chamfer},       {"at_5cm", score(m.at_5cm)},
          {"at_2cm", score(m.at_2cm)},  {"floaters", floater_json(m.floaters)},
          {"objects", std::move(objects)}, {"regions", std::move(regions)}};
}

nlohmann::json to_json(const ReconMetrics& metrics) {
  nlohmann::json json;
  to_json(json, metrics);
  return json;
}

std::vector<Eigen::Vector3d> lattice_viewpoints(const Eigen::AlignedBox3d& box, double spacing) {
  if (!(spacing > 0) || box.isEmpty()) {
    throw std::invalid_argument("lattice_viewpoints: needs a non-empty box and a positive spacing");
  }
  std::array<int, 3> count{};
  Eigen::Vector3d start;
  for (int k = 0; k < 3; ++k) {
    const double extent = box.max()[k] - box.min()[k];
    count[k] = int(std::floor(extent / spacing + 1e-9)) + 1;
    start[k] = box.min()[k] + 0.5 * (extent - (count[k] - 1) * spacing);
  }
  std::vector<Eigen::Vector3d> points;
  points.reserve(std::size_t(count[0]) * count[1] * count[2]);
  for (int z = 0; z < count[2]; ++z) {
    for (int y = 0; y < count[1]; ++y) {
      for (int x = 0; x < count[0]; ++x) {
        points.push_back(start + spacing * Eigen::Vector3d(x, y, z));
      }
    }
  }
  return points;
}

SurfaceSamples observable_samples(const SurfaceSamples& samples,
                                  const std::vector<Eigen::Vector3d>& viewpoints,
                                  const VisibilityOracle& visible,
                                  const ObservabilityConfig& config) {
  const auto radians = [](double deg) { return deg * std::numbers::pi / 180.0; };
  const double cos_max = std::cos(radians(config.max_incidence_deg));
  // No bound at ±90°: there, rounding of the distance could reject a sample straight below.
  const double sin_min_elevation =
      config.min_elevation_deg > -90.0 ? std::sin(radians(config.min_elevation_deg)) : -kInf;
  const double sin_max_elevation =
      config.max_elevation_deg < 90.0 ? std::sin(radians(config.max_elevation_deg)) : kInf;
  const double range2 = config.max_range * config.max_range;
  std::vector<std::size_t> pending(samples.size());
  std::iota(pending.begin(), pending.end(), std::size_t(0));
  std::vector<char> keep(samples.size(), 0);
  std::vector<std::size_t> batch;
  std::vector<Eigen::Vector3d> targets;
  std::vector<char> visible_in_batch;
  for (const Eigen::Vector3d& view : viewpoints) {
    batch.clear();
    targets.clear();
    for (std::size_t i : pending) {
      const Eigen::Vector3d& p = samples.points[i];
      const Eigen::Vector3d& normal = samples.normals[i];
      const Eigen::Vector3d ray = view - p;
      const double d2 = ray.squaredNorm();
      const double distance = std::sqrt(d2);
      if (d2 > range2 || normal.dot(ray) <= cos_max * distance) continue;
      // The ray from the viewpoint to the sample is -ray.
      if (-ray.z() < sin_min_elevation * distance || -ray.z() > sin_max_elevation * distance) continue;
      batch.push_back(i);
      targets.push_back(p + config.surface_offset * normal);
    }
    visible_in_batch.assign(batch.size(), 0);
    visible(view, targets, visible_in_batch);
    for (std::size_t k = 0; k < batch.size(); ++k) keep[batch[k]] = visible_in_batch[k];
    std::erase_if(pending, [&](std::size_t i) { return keep[i] != 0; });
    if (pending.empty()) break;
  }
  return samples.subset(keep);
}

SurfaceSamples SurfaceSamples::subset(const std::vector<char>& keep) const {
  if (keep.size() != size()) throw std::invalid_argument("SurfaceSamples::subset: one flag per sample");
  SurfaceSamples kept;
  for (std::size_t i = 0; i < size(); ++i) {
    if (!keep[i]) continue;
    kept.points.push_back(points[i]);
    kept.normals.push_back(normals[i]);
    kept.triangle.push_back(triangle[i]);
    kept.object.push_back(object[i]);
  }
  return kept;
}

LabelledMesh observable_surface(const LabelledMesh& mesh, const SurfaceSamples& all_samples,
                                const SurfaceSamples& observable) {
  const auto count_on_triangles = [&](const SurfaceSamples& samples) {
    std::vector<int> count(mesh.triangles.size(), 0);
    for (int t : samples.triangle) {
      if (t < 0 || std::size_t(t) >= count.size()) {
        throw std::invalid_argument("observable_surface: a sample's triangle is not in the mesh");
      }
      ++count[t];
    }
    return count;
  };
  const std::vector<int> sampled = count_on_triangles(all_samples);
  const std::vector<int> seen = count_on_triangles(observable);
  LabelledMesh surface;
  surface.vertices = mesh.vertices;
  surface.vertex_colors = mesh.vertex_colors;
  surface.object_names = mesh.object_names;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (sampled[t] > 0 && seen[t] == 0) continue;
    surface.triangles.push_back(mesh.triangles[t]);
    if (!mesh.triangle_object.empty()) surface.triangle_object.push_back(mesh.triangle_object[t]);
  }
  return surface;
}

Eigen::Vector3f heat_color(double fraction) {
  const double f = std::isnan(fraction) ? 1.0 : std::clamp(fraction, 0.0, 1.0);
  const auto channel = [f](double centre) { return float(std::clamp(1.5 - std::abs(4.0 * f - centre), 0.0, 1.0)); };
  return {channel(3.0), channel(2.0), channel(1.0)};
}

LabelledMesh coloured_by_distance(const LabelledMesh& mesh, const LabelledMesh& truth, double full_scale) {
  if (!(full_scale > 0)) throw std::invalid_argument("coloured_by_distance: full_scale must be positive");
  std::vector<Eigen::Vector3d> points(mesh.vertices.size());
  for (std::size_t i = 0; i < points.size(); ++i) points[i] = mesh.vertices[i].cast<double>();
  const std::vector<NearestTriangle> nearest = TriangleBvh(truth).nearest(points);
  LabelledMesh coloured = mesh;
  coloured.vertex_colors.resize(mesh.vertices.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    coloured.vertex_colors[i] = heat_color(nearest[i].distance / full_scale);
  }
  return coloured;
}

void write_samples_ply(const std::string& path, const SurfaceSamples& samples,
                       const std::vector<std::string>& object_names) {
  static_assert(std::endian::native == std::endian::little, "the PLY body is written as in memory");
  std::ofstream out(path, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\n";
  for (std::size_t k = 0; k < object_names.size(); ++k) {
    out << "comment object " << k << ' ' << object_names[k] << '\n';
  }
  out << "element vertex " << samples.size() << '\n'
      << "property float x\nproperty float y\nproperty float z\n"
      << "property float nx\nproperty float ny\nproperty float nz\n"
      << "property int object\nend_header\n";
  constexpr std::size_t kRecord = 6 * sizeof(float) + sizeof(std::int32_t);
  std::vector<char> body(kRecord * samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::array<float, 6> xyzn = {
        float(samples.points[i].x()),  float(samples.points[i].y()),
        float(samples.points[i].z()),  float(samples.normals[i].x()),
        float(samples.normals[i].y()), float(samples.normals[i].z())};
    const std::int32_t object = samples.object[i];
    std::memcpy(body.data() + i * kRecord, xyzn.data(), sizeof(xyzn));
    std::memcpy(body.data() + i * kRecord + sizeof(xyzn), &object, sizeof(object));
  }
  out.write(body.data(), std::streamsize(body.size()));
  if (!out) throw std::runtime_error("write_samples_ply: cannot write " + path);
}

}  // namespace stealthcov::recon
