#include "stealthcov/recon/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace stealthcov::recon {
namespace {

constexpr int kLanes = 16;
constexpr int kPacketSide = 4;  // a packet is a 4×4 pixel block: coherent rays
constexpr int kTileSide = 16;   // a TBB task renders a 16×16 pixel tile
constexpr std::size_t kRayPacketsPerTask = 16;

void throw_on_device_error(RTCDevice device, const char* what) {
  const RTCError error = rtcGetDeviceError(device);
  if (error != RTC_ERROR_NONE) {
    throw std::runtime_error(std::string("Embree: ") + what + " failed with error code " + std::to_string(error));
  }
}

// Debian's Embree is built with ray masks: a ray with mask 0 misses everything.
void set_ray(RTCRayHit16& rh, int lane, const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t_near,
             float t_far) {
  rh.ray.org_x[lane] = origin.x();
  rh.ray.org_y[lane] = origin.y();
  rh.ray.org_z[lane] = origin.z();
  rh.ray.dir_x[lane] = direction.x();
  rh.ray.dir_y[lane] = direction.y();
  rh.ray.dir_z[lane] = direction.z();
  rh.ray.tnear[lane] = t_near;
  rh.ray.tfar[lane] = t_far;
  rh.ray.time[lane] = 0.0f;
  rh.ray.mask[lane] = 0xFFFFFFFFu;
  rh.ray.id[lane] = static_cast<unsigned>(lane);
  rh.ray.flags[lane] = 0;
  rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
}

Eigen::Vector3f hit_normal(const RTCRayHit16& rh, int lane) {
  return Eigen::Vector3f(rh.hit.Ng_x[lane], rh.hit.Ng_y[lane], rh.hit.Ng_z[lane]).normalized();
}

}  // namespace

struct RayTracer::Impl {
  const Scene* scene = nullptr;
  RTCDevice device = nullptr;
  RTCScene rtc_scene = nullptr;

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() {
    if (rtc_scene) rtcReleaseScene(rtc_scene);
    if (device) rtcReleaseDevice(device);
  }
};

RayTracer::RayTracer(const Scene& scene) : impl_(std::make_unique<Impl>()) {
  impl_->scene = &scene;
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) {
    throw std::runtime_error("Embree: cannot create a device (error code " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  }
  impl_->rtc_scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->rtc_scene, RTC_BUILD_QUALITY_HIGH);

  const LabelledMesh& mesh = scene.mesh();
  if (!mesh.triangles.empty()) {
    RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                                 3 * sizeof(float), mesh.vertices.size()));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                   3 * sizeof(unsigned), mesh.triangles.size()));
    if (!vertices || !indices) {
      rtcReleaseGeometry(geometry);
      throw_on_device_error(impl_->device, "allocating the geometry buffers");
    }
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      for (int c = 0; c < 3; ++c) vertices[3 * i + c] = mesh.vertices[i][c];
    }
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      for (int c = 0; c < 3; ++c) indices[3 * i + c] = static_cast<unsigned>(mesh.triangles[i][c]);
    }
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(impl_->rtc_scene, geometry);
    rtcReleaseGeometry(geometry);
  }
  rtcCommitScene(impl_->rtc_scene);
  throw_on_device_error(impl_->device, "building the BVH");
}

RayTracer::RayTracer(RayTracer&&) noexcept = default;
RayTracer& RayTracer::operator=(RayTracer&&) noexcept = default;
RayTracer::~RayTracer() = default;

const Scene& RayTracer::scene() const { return *impl_->scene; }

void RayTracer::intersect(std::span<const Eigen::Vector3f> origins, std::span<const Eigen::Vector3f> directions,
                          std::span<RayHit> hits, float t_near, float t_far) const {
  if (origins.size() != directions.size() || origins.size() != hits.size()) {
    throw std::invalid_argument("RayTracer::intersect: origins, directions and hits differ in length");
  }
  const std::size_t n = origins.size();
  const std::size_t packets = (n + kLanes - 1) / kLanes;
  const RTCScene rtc_scene = impl_->rtc_scene;
  const std::vector<int>& triangle_object = impl_->scene->mesh().triangle_object;

  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, packets, kRayPacketsPerTask), [&](const auto& range) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    alignas(64) int valid[kLanes];
    RTCRayHit16 rh;
    for (std::size_t packet = range.begin(); packet != range.end(); ++packet) {
      const std::size_t first = packet * kLanes;
      const int count = static_cast<int>(std::min<std::size_t>(kLanes, n - first));
      for (int lane = 0; lane < kLanes; ++lane) {
        const std::size_t i = first + static_cast<std::size_t>(std::min(lane, count - 1));
        valid[lane] = lane < count ? -1 : 0;
        set_ray(rh, lane, origins[i], directions[i], t_near, t_far);
      }
      rtcIntersect16(valid, rtc_scene, &context, &rh);
      for (int lane = 0; lane < count; ++lane) {
        RayHit& out = hits[first + lane];
        if (rh.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) {
          out = RayHit{};
          continue;
        }
        out.distance = rh.ray.tfar[lane];
        out.triangle = static_cast<int>(rh.hit.primID[lane]);
        out.object = triangle_object[out.triangle];
        out.normal = hit_normal(rh, lane);
        if (out.normal.dot(directions[first + lane]) > 0.0f) out.normal = -out.normal;
      }
    }
  });
}

Renderer::Renderer(const RayTracer& tracer, const CameraIntrinsics& intrinsics, const ShadingParams& shading)
    : tracer_(tracer.impl_.get()), shading_(shading) {
  if (intrinsics.width <= 0 || intrinsics.height <= 0 || !(intrinsics.fx > 0.0) || !(intrinsics.fy > 0.0)) {
    throw std::invalid_argument("Renderer: intrinsics need a positive size and focal lengths");
  }
  shading_.light_direction.normalize();
  const auto pixels = static_cast<std::size_t>(intrinsics.width) * static_cast<std::size_t>(intrinsics.height);
  output_.frame.intrinsics = intrinsics;
  output_.frame.depth.resize(pixels);
  output_.frame.rgb.resize(3 * pixels);
  output_.cos_incidence.resize(pixels);
  output_.object.resize(pixels);
}

const RenderOutput& Renderer::render(const CameraPose& pose) {
  const CameraIntrinsics& k = output_.frame.intrinsics;
  output_.frame.pose = pose;
  const Eigen::Matrix3f rotation = pose.world_from_camera.linear().cast<float>();
  const Eigen::Vector3f origin = pose.world_from_camera.translation().cast<float>();
  const RTCScene rtc_scene = tracer_->rtc_scene;
  const Scene& scene = *tracer_->scene;
  const std::vector<int>& triangle_object = scene.mesh().triangle_object;
  const int width = k.width, height = k.height;
  const int tiles_x = (width + kTileSide - 1) / kTileSide;
  const int tiles_y = (height + kTileSide - 1) / kTileSide;
  const auto inv_fx = static_cast<float>(1.0 / k.fx), inv_fy = static_cast<float>(1.0 / k.fy);
  const auto cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const ShadingParams& shading = shading_;

  float* depth = output_.frame.depth.data();
  std::uint8_t* rgb = output_.frame.rgb.data();
  float* cos_incidence = output_.cos_incidence.data();
  std::int32_t* object = output_.object.data();

  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_x * tiles_y), [&](const tbb::blocked_range<int>& range) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(64) int valid[kLanes];
    RTCRayHit16 rh;
    Eigen::Vector3f directions[kLanes];
    for (int tile = range.begin(); tile != range.end(); ++tile) {
      const int tile_u = (tile % tiles_x) * kTileSide, tile_v = (tile / tiles_x) * kTileSide;
      const int tile_u_end = std::min(tile_u + kTileSide, width), tile_v_end = std::min(tile_v + kTileSide, height);
      for (int v0 = tile_v; v0 < tile_v_end; v0 += kPacketSide) {
        for (int u0 = tile_u; u0 < tile_u_end; u0 += kPacketSide) {
          for (int lane = 0; lane < kLanes; ++lane) {
            const int u = std::min(u0 + lane % kPacketSide, tile_u_end - 1);
            const int v = std::min(v0 + lane / kPacketSide, tile_v_end - 1);
            valid[lane] = (u0 + lane % kPacketSide < tile_u_end && v0 + lane / kPacketSide < tile_v_end) ? -1 : 0;
            // Camera-frame direction (x/z, y/z, 1): the hit's ray parameter t is its z-depth.
            const float xc = (static_cast<float>(u) + 0.5f - cx) * inv_fx;
            const float yc = (static_cast<float>(v) + 0.5f - cy) * inv_fy;
            directions[lane] = rotation.col(0) * xc + rotation.col(1) * yc + rotation.col(2);
            set_ray(rh, lane, origin, directions[lane], 0.0f, std::numeric_limits<float>::infinity());
          }
          rtcIntersect16(valid, rtc_scene, &context, &rh);
          for (int lane = 0; lane < kLanes; ++lane) {
            if (!valid[lane]) continue;
            const int u = u0 + lane % kPacketSide, v = v0 + lane / kPacketSide;
            const std::size_t pixel = static_cast<std::size_t>(v) * static_cast<std::size_t>(width) + static_cast<std::size_t>(u);
            std::uint8_t* px = rgb + 3 * pixel;
            if (rh.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) {
              depth[pixel] = 0.0f;
              cos_incidence[pixel] = 0.0f;
              object[pixel] = -1;
              px[0] = px[1] = px[2] = 0;
              continue;
            }
            const Eigen::Vector3f& d = directions[lane];
            const float t = rh.ray.tfar[lane];
            Eigen::Vector3f n = hit_normal(rh, lane);
            float n_dot_d = n.dot(d);
            if (n_dot_d > 0.0f) {
              n = -n;
              n_dot_d = -n_dot_d;
            }
            const float cos_theta = -n_dot_d / d.norm();
            const auto triangle = static_cast<int>(rh.hit.primID[lane]);
            const Eigen::Vector3f albedo = scene.albedo(triangle, origin + t * d, rh.hit.u[lane], rh.hit.v[lane]);
            const float light = shading.ambient + shading.diffuse * std::max(0.0f, n.dot(shading.light_direction)) +
                                shading.headlight * cos_theta;
            depth[pixel] = t;
            cos_incidence[pixel] = cos_theta;
            object[pixel] = triangle_object[triangle];
            for (int c = 0; c < 3; ++c) {
              px[c] = static_cast<std::uint8_t>(std::clamp(albedo[c] * light, 0.0f, 1.0f) * 255.0f + 0.5f);
            }
          }
        }
      }
    }
  });
  return output_;
}

}  // namespace stealthcov::recon
