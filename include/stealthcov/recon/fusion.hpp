#pragma once
// Live TSDF fusion of RGB-D frames into a sparse voxel volume, mesh extraction by marching cubes,
// and queries of what the volume has observed in a region.
//
// The volume is Open3D's legacy ScalableTSDFVolume (hash map of 8^3-voxel blocks, allocated within
// sdf_trunc of the depth samples). Integration and extraction follow its Integrate and
// ExtractTriangleMesh rule for rule, but run as TBB tasks over the blocks: Open3D forks an OpenMP
// team per block, which costs several times the work when the cores are busy (e.g. with the
// renderer), and its extraction is single-threaded. Without carve_free_space results equal
// Open3D's up to float rounding.
//
// carve_free_space departs from Open3D on purpose. Open3D updates only the blocks near the frame's
// own depth, so a surface that a later view looks straight through (a wrong stereo match floating
// in the air) is never updated again and stays in the model however many views see past it. With
// carving, a frame also updates the allocated blocks its rays cross in front of their depth, by
// the same projective rule (free space there takes tsdf +1), as a full-frustum TSDF does
// (KinectFusion); nothing is allocated for it, since carving empty space changes no surface.
//
// reject_occluded is the visibility rule of multi-view depth fusion (Merrell et al. 2007,
// "Real-time visibility-based fusion of depth maps"): a depth sample that lies behind a surface the
// volume already holds with confidence is one the camera cannot have seen, since that surface is
// in the way, so it is dropped before the frame is fused (it neither writes a surface nor carves).
// The projective TSDF needs it for depths that are too far (a wrong stereo match): such a sample
// writes a surface below the floor or inside furniture, where no later view can erase it, because
// every later view sees the true surface first and stops there. Carving only erases what lies in
// front of a surface.
#include <array>
#include <cstddef>
#include <deque>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "stealthcov/recon/types.hpp"

namespace open3d::pipelines::integration {
class ScalableTSDFVolume;
class UniformTSDFVolume;
}

namespace stealthcov::recon {

struct FusionConfig {
  double voxel_length = 0.02;  // metres
  double sdf_trunc = 0.06;     // truncation distance of the signed distance, metres
  double depth_max = 4.0;      // depth beyond this (metres) is ignored
  bool carve_free_space = true;  // also update the allocated blocks in front of the depth (above)
  // Drop the depth samples behind a confirmed surface (above): one that the sample's ray crosses
  // (voxels from in front, tsdf > 0, to on or behind it, tsdf ≤ 0, both of weight at least
  // occlusion_min_weight) within occlusion_search metres before the sample's own truncation band.
  bool reject_occluded = false;
  double occlusion_min_weight = 8;  // frames
  double occlusion_search = 1.0;    // metres along the ray
  // The mesh leaves out the voxels of weight below this (frames), as if unobserved; 1 keeps every
  // observed voxel.
  double mesh_min_weight = 1;
};

// One voxel as the volume holds it. weight is the number of frames that updated the voxel (a frame
// updates the voxels of the blocks near its depth samples, and with carving those of the allocated
// blocks its rays cross, that project onto a valid depth and lie in front of it or less than
// sdf_trunc behind it), so 0 means never observed. tsdf is the fused signed distance in units of sdf_trunc,
// in [-1, 1], positive in front of the surface; meaningless where weight is 0.
struct VoxelObservation {
  float weight = 0;
  float tsdf = 0;
};

// One fused frame as view statistics need it later: the camera, and its depth on a coarse grid of
// pixels (the frame as it came, before the depth_max cut, so depth beyond it still says "free up
// to here").
struct FusedView {
  static constexpr int kStride = 8;  // pixels between the kept samples along each image axis

  CameraIntrinsics intrinsics;  // of the full frame
  CameraPose pose;
  int columns = 0, rows = 0;
  std::vector<float> depth;  // pixel (kStride·i + kStride/2, kStride·j + kStride/2) at j·columns + i; 0 = none

  // Sample (i, j), 0 outside the grid.
  float sample(int i, int j) const {
    return i >= 0 && j >= 0 && i < columns && j < rows ? depth[std::size_t(j) * columns + i] : 0.0f;
  }
};

// What the volume knows about a set of voxels.
struct RegionConfidence {
  std::size_t voxels = 0;        // voxels queried
  std::size_t observed = 0;      // of those, with weight > 0
  std::size_t near_surface = 0;  // observed and |tsdf| < 1, i.e. within sdf_trunc of a surface
  double mean_weight = 0;        // over the observed ones, 0 when none

  double observed_fraction() const { return voxels ? double(observed) / double(voxels) : 0.0; }
};

// Not thread-safe: integrate and reset must not overlap any other call; the const members may run
// concurrently with each other.
class TsdfFusion {
 public:
  explicit TsdfFusion(const FusionConfig& config = {});
  ~TsdfFusion();
  TsdfFusion(TsdfFusion&&) noexcept;
  TsdfFusion& operator=(TsdfFusion&&) noexcept;

  // Fuses one frame; depth 0, non-finite or beyond depth_max is skipped. Throws
  // std::invalid_argument when the image sizes do not match the intrinsics.
  void integrate(const RgbdFrame& frame);

  // Marching-cubes surface as one object "model" with vertex colours, over the voxels of weight
  // at least config().mesh_min_weight, or min_weight.
  LabelledMesh extract_mesh() const;
  LabelledMesh extract_mesh(double min_weight) const;

  void reset();

  std::size_t frames_integrated() const { return frames_integrated_; }
  // Depth samples fused, and those of them dropped by reject_occluded, over all frames.
  std::size_t depth_samples() const { return depth_samples_; }
  std::size_t occluded_samples() const { return occluded_samples_; }
  // The last kViewHistory frames integrated (oldest first), for statistics over viewpoints, with
  // the depth as given except the samples the occlusion rule dropped (a wrong depth behind a
  // confirmed surface would say the view looked through that surface).
  static constexpr std::size_t kViewHistory = 8192;
  const std::deque<FusedView>& views() const { return views_; }
  std::size_t allocated_blocks() const;
  const FusionConfig& config() const { return config_; }

  // The voxel whose cell contains p (cells are voxel_length cubes aligned with the world origin).
  VoxelObservation voxel_at(const Eigen::Vector3d& p) const;

  // voxel_at for a run of nearby points, such as the steps along a ray or along neighbouring
  // rays: it remembers the blocks it looked up last (a small cache indexed by block), so that
  // points in a block it has seen skip the volume's hash lookup. Valid until the volume is next
  // integrated into or reset.
  class Reader {
   public:
    explicit Reader(const TsdfFusion& fusion) : fusion_(fusion) {}
    VoxelObservation at(const Eigen::Vector3d& p);
    // The voxel at p on a ray with the given unit direction, and, where p's block is unallocated,
    // the distance along the ray to where it leaves that block: every voxel up to there is
    // unobserved (0 where the block is allocated).
    struct RayProbe {
      VoxelObservation voxel;
      double unallocated_run = 0;
    };
    RayProbe probe(const Eigen::Vector3d& p, const Eigen::Vector3d& direction);

   private:
    struct CachedBlock {
      bool valid = false;
      Eigen::Vector3i index = Eigen::Vector3i::Zero();
      const open3d::pipelines::integration::UniformTSDFVolume* block = nullptr;  // null: unallocated
    };
    static constexpr unsigned kCachedBlocks = 64;  // a power of two

    const CachedBlock& block_of(const Eigen::Vector3i& global);
    static VoxelObservation voxel_in(const CachedBlock& cached, const Eigen::Vector3i& global);

    const TsdfFusion& fusion_;
    std::array<CachedBlock, kCachedBlocks> cache_{};
  };
  // The voxel of each point, counted once per point.
  RegionConfidence confidence(const std::vector<Eigen::Vector3d>& points) const;
  // Every voxel whose centre lies in box, allocated or not.
  RegionConfidence confidence(const Eigen::AlignedBox3d& box) const;

 private:
  void record_view(const RgbdFrame& frame);  // after depth_ holds what was fused
  // Sets the samples of depth_ that reject_occluded drops to 0 and returns how many they were.
  std::size_t reject_occluded_samples(const CameraIntrinsics& intrinsics, const CameraPose& pose);

  FusionConfig config_;
  std::unique_ptr<open3d::pipelines::integration::ScalableTSDFVolume> volume_;
  std::size_t frames_integrated_ = 0;
  std::size_t depth_samples_ = 0, occluded_samples_ = 0;
  // Per pixel of the last frame's intrinsics: distance along its ray per metre of depth.
  CameraIntrinsics ray_scale_intrinsics_{.width = 0, .height = 0};
  std::vector<float> ray_scale_;
  std::vector<float> depth_;  // the frame's depth with the pixels that are not fused set to 0
  std::deque<FusedView> views_;
};

}  // namespace stealthcov::recon
