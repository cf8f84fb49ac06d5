#pragma once
// Ray casting against a Scene with Embree (RayTracer: the immutable BVH) and a pinhole RGB-D
// renderer on top of it (Renderer: per-frame buffers, reused between frames).
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

struct RayHit {
  // Ray parameter t of the hit: origin + t·direction; metres when the direction is a unit vector.
  float distance = std::numeric_limits<float>::infinity();
  int triangle = -1;  // -1: the ray missed
  int object = -1;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // unit geometric normal, turned towards the ray origin

  bool hit() const { return triangle >= 0; }
};

// BVH over a Scene's mesh. Queries are const and may run concurrently. The scene must outlive it
// and stay where it is (the tracer keeps its address).
class RayTracer {
 public:
  explicit RayTracer(const Scene& scene);
  explicit RayTracer(const Scene&&) = delete;
  RayTracer(RayTracer&&) noexcept;
  RayTracer& operator=(RayTracer&&) noexcept;
  RayTracer(const RayTracer&) = delete;
  RayTracer& operator=(const RayTracer&) = delete;
  ~RayTracer();

  const Scene& scene() const;

  // hits[i] = first hit of origins[i] + t·directions[i] with t in [t_near, t_far]. Directions need
  // not be unit vectors. All three spans have the same length. Parallel over the rays.
  void intersect(std::span<const Eigen::Vector3f> origins, std::span<const Eigen::Vector3f> directions,
                 std::span<RayHit> hits, float t_near = 0.0f,
                 float t_far = std::numeric_limits<float>::infinity()) const;

 private:
  friend class Renderer;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// RGB = albedo × (ambient + diffuse·max(0, n·light_direction) + headlight·cos θ), clamped to [0, 1].
struct ShadingParams {
  Eigen::Vector3f light_direction = Eigen::Vector3f(0.35f, 0.25f, 1.0f).normalized();  // towards the light
  float ambient = 0.3f;
  float diffuse = 0.5f;
  float headlight = 0.3f;
};

// Everything one render produces, indexed like RgbdFrame::depth (v * width + u).
struct RenderOutput {
  RgbdFrame frame;                     // depth (0 on a miss) and RGB (black on a miss)
  std::vector<float> cos_incidence;    // cos θ between the pixel ray and the surface normal; 0 on a miss
  std::vector<std::int32_t> object;    // object id of the surface seen; -1 on a miss
};

inline CameraIntrinsics default_intrinsics() {
  return CameraIntrinsics::from_horizontal_fov(320, 240, 87.0 * std::numbers::pi / 180.0);
}

// Renders z-depth and shaded RGB with one ray through each pixel centre. Not thread-safe: one
// Renderer per thread (they can share the RayTracer). The tracer must outlive it; moving the tracer
// is fine.
class Renderer {
 public:
  explicit Renderer(const RayTracer& tracer, const CameraIntrinsics& intrinsics = default_intrinsics(),
                    const ShadingParams& shading = {});

  // The returned buffers are overwritten by the next call.
  const RenderOutput& render(const CameraPose& pose);

  const CameraIntrinsics& intrinsics() const { return output_.frame.intrinsics; }

 private:
  const RayTracer::Impl* tracer_;
  ShadingParams shading_;
  RenderOutput output_;
};

}  // namespace stealthcov::recon
