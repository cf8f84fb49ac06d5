#include "stealthcov/recon/fusion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <open3d/pipelines/integration/MarchingCubesConst.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/pipelines/integration/UniformTSDFVolume.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

namespace stealthcov::recon {
namespace {

namespace o3i = open3d::pipelines::integration;

// Voxels along a block edge. Half Open3D's default: a frame updates every voxel of the blocks near
// its surface points, so smaller blocks mean less work (~25% less per frame than 16 here). Fixed,
// so that block indexing compiles to shifts.
constexpr int kRes = 8;
constexpr std::size_t kBlockVoxels = std::size_t(kRes) * kRes * kRes;
static_assert(3 * kBlockVoxels <= std::numeric_limits<std::uint16_t>::max(),
              "per-block vertex ids are 16 bit");
// Set bits of a 3-bit edge mask (std::popcount is a libgcc call without -mpopcnt).
constexpr std::array<int, 8> kBitCount = {0, 1, 1, 2, 1, 2, 2, 3};

struct Accumulator {
  RegionConfidence result;
  double weight_sum = 0;

  void add(float weight, float tsdf) {
    if (weight <= 0) return;
    ++result.observed;
    weight_sum += weight;
    result.near_surface += std::abs(tsdf) < 1.0f;
  }

  RegionConfidence finish(std::size_t voxels) {
    result.voxels = voxels;
    result.mean_weight = result.observed ? weight_sum / double(result.observed) : 0.0;
    return result;
  }
};

Eigen::Vector3i floor_div(const Eigen::Vector3i& a, int b) {
  return a.unaryExpr([b](int x) { return x >= 0 ? x / b : -((-x + b - 1) / b); });
}

// Marching cubes over the blocks of a ScalableTSDFVolume with the tables, cell rules and vertex
// placement of its ExtractTriangleMesh (cells need all 8 corners observed, corner i is "inside"
// when tsdf < 0, vertices interpolated linearly, same winding), but parallel over blocks and with
// array lookups in place of its hash map of edges; the vertex order differs.
//
// Every edge of the voxel lattice is owned by the voxel at its start, so each block creates the
// vertices of its voxels' +x, +y and +z edges where the sign changes; a cell looks the ids of its
// 12 edges up in its own block or the +x/+y/+z neighbours. Edges with a sign change that no
// complete cell uses get a vertex too; those are dropped at the end.
class MarchingCubes {
 public:
  MarchingCubes(const o3i::ScalableTSDFVolume& volume, float min_weight)
      : voxel_length_(volume.voxel_length_), min_weight_(min_weight) {
    for (const auto& [index, unit] : volume.volume_units_)
      blocks_.push_back({index, unit.volume_.get()});
    std::sort(blocks_.begin(), blocks_.end(), [](const Block& a, const Block& b) {
      return std::lexicographical_compare(a.index.data(), a.index.data() + 3, b.index.data(),
                                          b.index.data() + 3);
    });
    std::unordered_map<Eigen::Vector3i, int, open3d::utility::hash_eigen<Eigen::Vector3i>> position;
    for (int b = 0; b < int(blocks_.size()); ++b) position.emplace(blocks_[b].index, b);
    for (Block& block : blocks_) {
      for (int k = 0; k < 8; ++k) {
        const auto it = position.find(block.index + Eigen::Vector3i(k & 1, (k >> 1) & 1, k >> 2));
        block.neighbour[k] = it == position.end() ? -1 : it->second;
      }
    }
  }

  LabelledMesh run() {
    const std::size_t n = blocks_.size();
    edge_mask_.assign(n * kBlockVoxels, 0);
    cell_code_.assign(n * kBlockVoxels, 0);
    vertex_prefix_.assign(n * kBlockVoxels, 0);
    tbb::parallel_for(std::size_t(0), n, [this](std::size_t b) { classify(int(b)); });

    std::size_t vertices = 0, triangles = 0;
    for (Block& block : blocks_) {
      block.first_vertex = vertices;
      block.first_triangle = triangles;
      vertices += block.vertex_count;
      triangles += block.triangle_count;
    }
    LabelledMesh mesh;
    mesh.vertices.resize(vertices);
    mesh.vertex_colors.resize(vertices);
    mesh.triangles.resize(triangles);
    tbb::parallel_for(std::size_t(0), n, [this, &mesh](std::size_t b) { emit(int(b), mesh); });
    drop_unused_vertices(mesh);
    mesh.triangle_object.assign(mesh.triangles.size(), 0);
    mesh.object_names = {"model"};
    return mesh;
  }

 private:
  struct Block {
    Eigen::Vector3i index;
    const o3i::UniformTSDFVolume* volume;
    std::array<int, 8> neighbour{};  // block at index + (k & 1, k >> 1 & 1, k >> 2), or -1
    std::size_t vertex_count = 0, triangle_count = 0;
    std::size_t first_vertex = 0, first_triangle = 0;
  };

  static const std::array<std::uint8_t, 256>& triangle_count_table() {
    static const std::array<std::uint8_t, 256> table = [] {
      std::array<std::uint8_t, 256> t{};
      for (int code = 0; code < 256; ++code) {
        int i = 0;
        while (i < 16 && tri_table[code][i] != -1) ++i;
        t[code] = std::uint8_t(i / 3);
      }
      return t;
    }();
    return table;
  }

  static int local(int x, int y, int z) { return (x * kRes + y) * kRes + z; }

  // Voxel (x, y, z) of block b, each coordinate in [0, kRes]; null where no block holds it.
  const open3d::geometry::TSDFVoxel* voxel(int b, int x, int y, int z) const {
    const int k = (x == kRes) | (y == kRes) << 1 | (z == kRes) << 2;
    const int owner = blocks_[b].neighbour[k];
    if (owner < 0) return nullptr;
    return &blocks_[owner].volume->voxels_[local(x % kRes, y % kRes, z % kRes)];
  }

  // Edge masks, vertex prefix sums and cell codes of block b.
  void classify(int b) {
    const int r1 = kRes + 1;
    // tsdf over the block and its +1 layer, NaN where unobserved or of less than min_weight_.
    std::vector<float> f(std::size_t(r1) * r1 * r1);
    const auto& own = blocks_[b].volume->voxels_;
    for (int x = 0; x < r1; ++x) {
      for (int y = 0; y < r1; ++y) {
        for (int z = 0; z < r1; ++z) {
          const bool inside = x < kRes && y < kRes && z < kRes;
          const auto* v = inside ? &own[local(x, y, z)] : voxel(b, x, y, z);
          f[(x * r1 + y) * r1 + z] =
              v && v->weight_ > 0 && v->weight_ >= min_weight_ ? v->tsdf_
                                                               : std::numeric_limits<float>::quiet_NaN();
        }
      }
    }
    const std::array<int, 8> corner = {
        0, r1 * r1,     r1 * r1 + r1,     r1,
        1, r1 * r1 + 1, r1 * r1 + r1 + 1, r1 + 1};  // offsets of MarchingCubesConst's shift[8]
    const std::array<int, 3> step = {r1 * r1, r1, 1};
    const auto& triangle_count = triangle_count_table();
    const std::size_t base = b * kBlockVoxels;
    Block& block = blocks_[b];
    for (int x = 0; x < kRes; ++x) {
      for (int y = 0; y < kRes; ++y) {
        for (int z = 0; z < kRes; ++z) {
          const int p = (x * r1 + y) * r1 + z;
          const std::size_t i = base + local(x, y, z);
          vertex_prefix_[i] = std::uint16_t(block.vertex_count);
          if (std::isnan(f[p])) continue;
          std::uint8_t mask = 0;
          for (int a = 0; a < 3; ++a) {
            const float g = f[p + step[a]];
            if (!std::isnan(g) && (f[p] < 0) != (g < 0)) mask |= std::uint8_t(1 << a);
          }
          edge_mask_[i] = mask;
          block.vertex_count += kBitCount[mask];
          int code = 0;
          bool complete = true;
          for (int c = 0; c < 8 && complete; ++c) {
            const float g = f[p + corner[c]];
            complete = !std::isnan(g);
            code |= (g < 0) << c;
          }
          if (complete && code != 0 && code != 255) {
            cell_code_[i] = std::uint8_t(code);
            block.triangle_count += triangle_count[code];
          }
        }
      }
    }
  }

  // Id of the vertex on the edge of block b's voxel (x, y, z) (coordinates in [0, kRes]) along
  // axis.
  int vertex_id(int b, int x, int y, int z, int axis) const {
    const int k = (x == kRes) | (y == kRes) << 1 | (z == kRes) << 2;
    const int owner = blocks_[b].neighbour[k];
    const std::size_t i = std::size_t(owner) * kBlockVoxels + local(x % kRes, y % kRes, z % kRes);
    return int(blocks_[owner].first_vertex + vertex_prefix_[i] +
               kBitCount[edge_mask_[i] & ((1 << axis) - 1)]);
  }

  void emit(int b, LabelledMesh& mesh) const {
    const Block& block = blocks_[b];
    const std::size_t base = b * kBlockVoxels;
    std::size_t next_vertex = block.first_vertex;
    std::size_t next_triangle = block.first_triangle;
    for (int x = 0; x < kRes; ++x) {
      for (int y = 0; y < kRes; ++y) {
        for (int z = 0; z < kRes; ++z) {
          const std::size_t i = base + local(x, y, z);
          const std::uint8_t mask = edge_mask_[i];
          if (mask) {
            const open3d::geometry::TSDFVoxel& v0 = block.volume->voxels_[local(x, y, z)];
            const Eigen::Vector3i global = block.index * kRes + Eigen::Vector3i(x, y, z);
            for (int a = 0; a < 3; ++a) {
              if (!(mask & (1 << a))) continue;
              const Eigen::Vector3i e = Eigen::Vector3i::Unit(a);
              const open3d::geometry::TSDFVoxel& v1 = *voxel(b, x + e.x(), y + e.y(), z + e.z());
              const double f0 = std::abs(double(v0.tsdf_)), f1 = std::abs(double(v1.tsdf_));
              Eigen::Vector3d point = voxel_length_ * (global.cast<double>().array() + 0.5);
              point[a] += f0 * voxel_length_ / (f0 + f1);
              mesh.vertices[next_vertex] = point.cast<float>();
              mesh.vertex_colors[next_vertex] =
                  ((v0.color_ * f1 + v1.color_ * f0) / (f0 + f1) / 255.0).cast<float>();
              ++next_vertex;
            }
          }
          const int code = cell_code_[i];
          if (code == 0) continue;
          std::array<int, 12> ids{};
          for (int edge = 0; edge < 12; ++edge) {
            if (!(edge_table[code] & (1 << edge))) continue;
            const Eigen::Vector4i& s = edge_shift[edge];
            ids[edge] = vertex_id(b, x + s[0], y + s[1], z + s[2], s[3]);
          }
          for (int t = 0; tri_table[code][t] != -1; t += 3) {
            mesh.triangles[next_triangle++] = Eigen::Vector3i(
                ids[tri_table[code][t]], ids[tri_table[code][t + 2]], ids[tri_table[code][t + 1]]);
          }
        }
      }
    }
  }

  static void drop_unused_vertices(LabelledMesh& mesh) {
    std::vector<int> remap(mesh.vertices.size(), 0);
    for (const Eigen::Vector3i& t : mesh.triangles) remap[t[0]] = remap[t[1]] = remap[t[2]] = 1;
    int kept = 0;
    for (std::size_t v = 0; v < remap.size(); ++v) {
      if (!remap[v]) {
        remap[v] = -1;
        continue;
      }
      mesh.vertices[kept] = mesh.vertices[v];
      mesh.vertex_colors[kept] = mesh.vertex_colors[v];
      remap[v] = kept++;
    }
    if (std::size_t(kept) == remap.size()) return;
    mesh.vertices.resize(kept);
    mesh.vertex_colors.resize(kept);
    for (Eigen::Vector3i& t : mesh.triangles)
      t = Eigen::Vector3i(remap[t[0]], remap[t[1]], remap[t[2]]);
  }

  double voxel_length_;
  float min_weight_;
  std::vector<Block> blocks_;
  // Per block, kBlockVoxels entries each, indexed like UniformTSDFVolume::voxels_.
  std::vector<std::uint8_t> edge_mask_;  // bit a: the +a edge of the voxel has a vertex
  std::vector<std::uint8_t> cell_code_;  // cube index of the cell at the voxel, 0 if no triangles
  std::vector<std::uint16_t> vertex_prefix_;  // vertices of the block's earlier voxels
};

// Depth pixels between the samples that choose the blocks a frame updates (Open3D's default).
constexpr int kAllocationStride = 4;
// Depth pixels between the rays that find the blocks a frame carves. With 87° over 320 pixels, 8
// pixels span a block (16 cm) at 3.4 m: nearer, every block in the frustum is crossed; farther,
// some blocks fall between rays, and other views cross them.
constexpr int kCarvingStride = 8;

o3i::UniformTSDFVolume& open_block(o3i::ScalableTSDFVolume& volume, const Eigen::Vector3i& index) {
  o3i::ScalableTSDFVolume::VolumeUnit& unit = volume.volume_units_[index];
  if (!unit.volume_) {
    unit.volume_ = std::make_shared<o3i::UniformTSDFVolume>(
        volume.volume_unit_length_, kRes, volume.sdf_trunc_, volume.color_type_,
        index.cast<double>() * volume.volume_unit_length_);
    unit.index_ = index;
  }
  return *unit.volume_;
}

struct FrameView {
  int width, height;
  float fx, fy, cx, cy;
  const float* depth;      // metres, 0 = no measurement
  const float* ray_scale;  // distance along the pixel's ray per metre of depth
  const std::uint8_t* rgb;
  Eigen::Matrix4f camera_from_world;
};

// Open3D's projective TSDF update (UniformTSDFVolume::Integrate): every voxel of the block whose
// centre projects onto a valid depth d and lies less than sdf_trunc behind it along the ray takes
// the running mean of min(1, signed ray distance / sdf_trunc) and of the pixel colour.
void integrate_block(o3i::UniformTSDFVolume& block, const FrameView& f, float voxel_length,
                     float sdf_trunc) {
  const Eigen::Vector3f step = f.camera_from_world.block<3, 1>(0, 2) * voxel_length;
  const Eigen::Vector3f first = block.origin_.cast<float>().array() + voxel_length / 2;
  for (int x = 0; x < kRes; ++x) {
    for (int y = 0; y < kRes; ++y) {
      Eigen::Vector3f p =
          (f.camera_from_world * Eigen::Vector4f(first.x() + voxel_length * x,
                                                 first.y() + voxel_length * y, first.z(), 1))
              .head<3>();
      open3d::geometry::TSDFVoxel* column = &block.voxels_[block.IndexOf(x, y, 0)];
      // Memory bound (48-byte voxels): fetch the next column while this one is updated.
      if (x + 1 < kRes || y + 1 < kRes) {
        const auto* next = reinterpret_cast<const char*>(column + kRes);
        for (std::size_t byte = 0; byte < kRes * sizeof(*column); byte += 64) {
          __builtin_prefetch(next + byte, 1);
        }
      }
      for (int z = 0; z < kRes; ++z, p += step) {
        if (p.z() <= 0) continue;
        const float u = p.x() * f.fx / p.z() + f.cx, v = p.y() * f.fy / p.z() + f.cy;
        if (!(u >= 0 && u < float(f.width) && v >= 0 && v < float(f.height))) continue;
        const std::size_t i = std::size_t(v) * f.width + std::size_t(u);
        const float d = f.depth[i];
        if (d <= 0) continue;
        const float sdf = (d - p.z()) * f.ray_scale[i];
        if (sdf <= -sdf_trunc) continue;
        open3d::geometry::TSDFVoxel& voxel = column[z];
        const float w = voxel.weight_;
        voxel.tsdf_ = (voxel.tsdf_ * w + std::min(1.0f, sdf / sdf_trunc)) / (w + 1);
        const std::uint8_t* c = f.rgb + 3 * i;
        voxel.color_ = (voxel.color_ * w + Eigen::Vector3d(c[0], c[1], c[2])) / (w + 1);
        voxel.weight_ = w + 1;
      }
    }
  }
}

}  // namespace

TsdfFusion::TsdfFusion(const FusionConfig& config)
    : config_(config),
      volume_(std::make_unique<o3i::ScalableTSDFVolume>(config.voxel_length, config.sdf_trunc,
                                                        o3i::TSDFVolumeColorType::RGB8, kRes)) {}

TsdfFusion::~TsdfFusion() = default;
TsdfFusion::TsdfFusion(TsdfFusion&&) noexcept = default;
TsdfFusion& TsdfFusion::operator=(TsdfFusion&&) noexcept = default;

void TsdfFusion::integrate(const RgbdFrame& frame) {
  const CameraIntrinsics& k = frame.intrinsics;
  const std::size_t pixels = std::size_t(std::max(k.width, 0)) * std::size_t(std::max(k.height, 0));
  if (pixels == 0 || frame.depth.size() != pixels || frame.rgb.size() != 3 * pixels) {
    throw std::invalid_argument("TsdfFusion::integrate: depth/rgb sizes do not match intrinsics");
  }
  std::vector<float>& depth = depth_;
  depth.resize(pixels);
  const auto max_depth = float(config_.depth_max);
  std::transform(frame.depth.begin(), frame.depth.end(), depth.begin(), [max_depth](float d) {
    return std::isfinite(d) && d > 0 && d <= max_depth ? d : 0.0f;
  });
  const CameraIntrinsics& cached = ray_scale_intrinsics_;
  if (cached.width != k.width || cached.height != k.height || cached.fx != k.fx || cached.fy != k.fy ||
      cached.cx != k.cx || cached.cy != k.cy) {
    ray_scale_.resize(pixels);
    for (int v = 0; v < k.height; ++v) {
      for (int u = 0; u < k.width; ++u) {
        const double x = (u + 0.5 - k.cx) / k.fx, y = (v + 0.5 - k.cy) / k.fy;
        ray_scale_[std::size_t(v) * k.width + u] = float(std::sqrt(1 + x * x + y * y));
      }
    }
    ray_scale_intrinsics_ = k;
  }

  depth_samples_ += std::size_t(std::count_if(depth.begin(), depth.end(), [](float d) { return d > 0; }));
  if (config_.reject_occluded && frames_integrated_ > 0) {
    occluded_samples_ += reject_occluded_samples(k, frame.pose);
  }

  // The blocks within sdf_trunc of every kAllocationStride-th depth sample.
  const double unit_length = config_.voxel_length * kRes;
  const double trunc = config_.sdf_trunc;
  std::unordered_set<Eigen::Vector3i, open3d::utility::hash_eigen<Eigen::Vector3i>> seen;
  std::vector<o3i::UniformTSDFVolume*> blocks;
  for (int v = 0; v < k.height; v += kAllocationStride) {
    for (int u = 0; u < k.width; u += kAllocationStride) {
      const float d = depth[std::size_t(v) * k.width + u];
      if (d <= 0) continue;
      const Eigen::Vector3d p =
          frame.pose.world_from_camera *
          Eigen::Vector3d((u + 0.5 - k.cx) / k.fx * d, (v + 0.5 - k.cy) / k.fy * d, d);
      const Eigen::Vector3i lo = ((p.array() - trunc) / unit_length).floor().cast<int>();
      const Eigen::Vector3i hi = ((p.array() + trunc) / unit_length).floor().cast<int>();
      for (int x = lo.x(); x <= hi.x(); ++x) {
        for (int y = lo.y(); y <= hi.y(); ++y) {
          for (int z = lo.z(); z <= hi.z(); ++z) {
            const Eigen::Vector3i index(x, y, z);
            if (seen.insert(index).second) blocks.push_back(&open_block(*volume_, index));
          }
        }
      }
    }
  }

  if (config_.carve_free_space) {
    // The allocated blocks each carving ray crosses from the camera to sdf_trunc before its depth,
    // by a 3D DDA over the block lattice (Amanatides and Woo).
    const Eigen::Vector3d origin = frame.pose.world_from_camera.translation() / unit_length;
    for (int v = kCarvingStride / 2; v < k.height; v += kCarvingStride) {
      for (int u = kCarvingStride / 2; u < k.width; u += kCarvingStride) {
        const std::size_t i = std::size_t(v) * k.width + u;
        const float d = depth[i];
        if (d <= 0) continue;
        const Eigen::Vector3d direction =
            frame.pose.world_from_camera.linear() *
            Eigen::Vector3d((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1).normalized();
        const double length = (double(d) * ray_scale_[i] - trunc) / unit_length;
        if (length <= 0) continue;
        Eigen::Vector3i block = origin.array().floor().cast<int>();
        Eigen::Vector3i step;
        Eigen::Vector3d next_crossing, crossing_spacing;
        for (int a = 0; a < 3; ++a) {
          step[a] = direction[a] >= 0 ? 1 : -1;
          const double boundary = direction[a] >= 0 ? block[a] + 1.0 : double(block[a]);
          const double speed = std::abs(direction[a]);
          next_crossing[a] = speed > 0 ? (boundary - origin[a]) / direction[a]
                                       : std::numeric_limits<double>::infinity();
          crossing_spacing[a] = speed > 0 ? 1.0 / speed : std::numeric_limits<double>::infinity();
        }
        for (double travelled = 0; travelled < length;) {
          if (!seen.count(block)) {
            const auto it = volume_->volume_units_.find(block);
            if (it != volume_->volume_units_.end()) {
              seen.insert(block);
              blocks.push_back(it->second.volume_.get());
            }
          }
          Eigen::Index axis;
          travelled = next_crossing.minCoeff(&axis);
          block[axis] += step[axis];
          next_crossing[axis] += crossing_spacing[axis];
        }
      }
    }
  }

  const FrameView view{
      k.width,          k.height,
      float(k.fx),      float(k.fy),
      float(k.cx),      float(k.cy),
      depth.data(),     ray_scale_.data(),
      frame.rgb.data(), frame.pose.world_from_camera.inverse().matrix().cast<float>()};
  const auto voxel_length = float(config_.voxel_length);
  tbb::parallel_for(std::size_t(0), blocks.size(), [&](std::size_t b) {
    integrate_block(*blocks[b], view, voxel_length, float(trunc));
  });
  ++frames_integrated_;
  record_view(frame);
}

std::size_t TsdfFusion::reject_occluded_samples(const CameraIntrinsics& k, const CameraPose& pose) {
  const Eigen::Matrix3d rotation = pose.world_from_camera.linear();
  const Eigen::Vector3d origin = pose.world_from_camera.translation();
  const double trunc = config_.sdf_trunc;
  // Steps of half the truncation cannot jump the band behind a surface where its tsdf is negative.
  const double step = 0.5 * trunc;
  const auto min_weight = float(config_.occlusion_min_weight);
  constexpr double kBoundaryMargin = 1e-9;  // m
  return tbb::parallel_reduce(
      tbb::blocked_range<int>(0, k.height), std::size_t(0),
      [&](const tbb::blocked_range<int>& rows, std::size_t rejected) {
        Reader volume(*this);
        for (int v = rows.begin(); v < rows.end(); ++v) {
          for (int u = 0; u < k.width; ++u) {
            const std::size_t i = std::size_t(v) * k.width + u;
            if (depth_[i] <= 0) continue;
            // Distances along the unit ray; the search ends where the sample's own band begins.
            const double sample = depth_[i] * ray_scale_[i], end = sample - trunc;
            if (end <= 0) continue;
            const Eigen::Vector3d direction =
                rotation * Eigen::Vector3d((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1).normalized();
            // A sample on a surface the volume holds with confidence agrees with the model: it is
            // kept without a search (most samples, once a place is mapped).
            const VoxelObservation at_sample = volume.at(origin + sample * direction);
            if (at_sample.weight >= min_weight && std::abs(at_sample.tsdf) < 1) continue;
            const int steps = int(std::ceil(std::min(end, config_.occlusion_search) / step));
            bool confirmed_in_front = false;
            for (int s = steps; s >= 0; --s) {
              const double t = std::max(0.0, end - s * step);
              const auto [voxel, unallocated_run] = volume.probe(origin + t * direction, direction);
              // No voxel of an unallocated block is confirmed: its steps are skipped, all but
              // those within kBoundaryMargin of its far side, which rounding may put beyond it.
              if (unallocated_run > kBoundaryMargin) {
                confirmed_in_front = false;
                s = std::min(s, int(std::floor((end - t - unallocated_run + kBoundaryMargin) / step)) + 1);
                continue;
              }
              const bool confirmed = voxel.weight >= min_weight;
              // A confirmed voxel on or behind a surface right after one in front of it: the ray
              // crossed that surface (a step may land on it, where the tsdf is 0).
              if (confirmed && voxel.tsdf <= 0 && confirmed_in_front) {
                depth_[i] = 0;
                ++rejected;
                break;
              }
              confirmed_in_front = confirmed && voxel.tsdf > 0;
            }
          }
        }
        return rejected;
      },
      std::plus<>());
}

void TsdfFusion::record_view(const RgbdFrame& frame) {
  constexpr int stride = FusedView::kStride;
  const CameraIntrinsics& k = frame.intrinsics;
  FusedView view{.intrinsics = k, .pose = frame.pose, .columns = k.width / stride, .rows = k.height / stride};
  view.depth.resize(std::size_t(view.columns) * view.rows);
  const auto max_depth = float(config_.depth_max);
  for (int j = 0; j < view.rows; ++j) {
    for (int i = 0; i < view.columns; ++i) {
      const std::size_t pixel = std::size_t(stride * j + stride / 2) * k.width + stride * i + stride / 2;
      // A depth beyond depth_max is not fused, but the view saw through everything before it.
      const float raw = frame.depth[pixel];
      view.depth[std::size_t(j) * view.columns + i] = std::isfinite(raw) && raw > max_depth ? raw : depth_[pixel];
    }
  }
  if (views_.size() == kViewHistory) views_.pop_front();
  views_.push_back(std::move(view));
}

LabelledMesh TsdfFusion::extract_mesh() const { return extract_mesh(config_.mesh_min_weight); }

LabelledMesh TsdfFusion::extract_mesh(double min_weight) const {
  return MarchingCubes(*volume_, float(min_weight)).run();
}

void TsdfFusion::reset() {
  volume_->Reset();
  frames_integrated_ = 0;
  depth_samples_ = occluded_samples_ = 0;
  views_.clear();
}

std::size_t TsdfFusion::allocated_blocks() const { return volume_->volume_units_.size(); }

VoxelObservation TsdfFusion::voxel_at(const Eigen::Vector3d& p) const { return Reader(*this).at(p); }

const TsdfFusion::Reader::CachedBlock& TsdfFusion::Reader::block_of(const Eigen::Vector3i& global) {
  const Eigen::Vector3i unit = floor_div(global, kRes);
  // Neighbouring blocks land in different entries.
  const unsigned slot = (unsigned(unit.x()) * 73856093u ^ unsigned(unit.y()) * 19349663u ^
                         unsigned(unit.z()) * 83492791u) & (kCachedBlocks - 1);
  CachedBlock& cached = cache_[slot];
  if (!cached.valid || cached.index != unit) {
    const auto it = fusion_.volume_->volume_units_.find(unit);
    cached = {.valid = true,
              .index = unit,
              .block = it == fusion_.volume_->volume_units_.end() ? nullptr : it->second.volume_.get()};
  }
  return cached;
}

VoxelObservation TsdfFusion::Reader::voxel_in(const CachedBlock& cached, const Eigen::Vector3i& global) {
  if (!cached.block) return {};
  const open3d::geometry::TSDFVoxel& voxel = cached.block->voxels_[cached.block->IndexOf(global - cached.index * kRes)];
  return {voxel.weight_, voxel.tsdf_};
}

VoxelObservation TsdfFusion::Reader::at(const Eigen::Vector3d& p) {
  const Eigen::Vector3i global = (p / fusion_.config_.voxel_length).array().floor().cast<int>();
  return voxel_in(block_of(global), global);
}

TsdfFusion::Reader::RayProbe TsdfFusion::Reader::probe(const Eigen::Vector3d& p, const Eigen::Vector3d& direction) {
  const double voxel_length = fusion_.config_.voxel_length;
  const Eigen::Vector3i global = (p / voxel_length).array().floor().cast<int>();
  const CachedBlock& cached = block_of(global);
  if (cached.block) return {.voxel = voxel_in(cached, global)};
  const double block_length = voxel_length * kRes;
  const Eigen::Vector3d low = cached.index.cast<double>() * block_length;
  double run = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (direction[axis] > 0) run = std::min(run, (low[axis] + block_length - p[axis]) / direction[axis]);
    if (direction[axis] < 0) run = std::min(run, (low[axis] - p[axis]) / direction[axis]);
  }
  return {.unallocated_run = std::max(0.0, run)};
}

RegionConfidence TsdfFusion::confidence(const std::vector<Eigen::Vector3d>& points) const {
  Accumulator acc;
  for (const Eigen::Vector3d& p : points) {
    const VoxelObservation o = voxel_at(p);
    acc.add(o.weight, o.tsdf);
  }
  return acc.finish(points.size());
}

RegionConfidence TsdfFusion::confidence(const Eigen::AlignedBox3d& box) const {
  // Voxel g has its centre at (g + 0.5) * voxel_length.
  const Eigen::Vector3i lo =
      (box.min().array() / config_.voxel_length - 0.5).ceil().cast<int>().matrix();
  const Eigen::Vector3i hi =
      (box.max().array() / config_.voxel_length - 0.5).floor().cast<int>().matrix();
  if ((hi.array() < lo.array()).any()) return {};
  const Eigen::Vector3i extent = hi - lo + Eigen::Vector3i::Ones();
  const std::size_t voxels = std::size_t(extent.x()) * extent.y() * extent.z();

  Accumulator acc;
  for (const auto& [index, unit] : volume_->volume_units_) {
    const Eigen::Vector3i first = (index * kRes).cwiseMax(lo);
    const Eigen::Vector3i last = (index * kRes + Eigen::Vector3i::Constant(kRes - 1)).cwiseMin(hi);
    if ((last.array() < first.array()).any()) continue;
    const o3i::UniformTSDFVolume& block = *unit.volume_;
    for (int x = first.x(); x <= last.x(); ++x) {
      for (int y = first.y(); y <= last.y(); ++y) {
        for (int z = first.z(); z <= last.z(); ++z) {
          const open3d::geometry::TSDFVoxel& voxel =
              block.voxels_[block.IndexOf(Eigen::Vector3i(x, y, z) - index * kRes)];
          acc.add(voxel.weight_, voxel.tsdf_);
        }
      }
    }
  }
  return acc.finish(voxels);
}

}  // namespace stealthcov::recon
