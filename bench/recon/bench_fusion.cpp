// Timings of TSDF fusion and scoring on exact depth images of an analytic 6 x 5 x 3 m room with
// three pieces of furniture, seen by the default 320 x 240, 87 degree camera from 120 poses.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <benchmark/benchmark.h>

#include "stealthcov/recon/fusion.hpp"
#include "stealthcov/recon/metrics.hpp"

namespace {

using Eigen::Vector3d;
using stealthcov::recon::CameraPose;
using stealthcov::recon::LabelledMesh;
using stealthcov::recon::RgbdFrame;
using stealthcov::recon::TsdfFusion;

const Eigen::AlignedBox3d kRoom(Vector3d(0, 0, 0), Vector3d(6, 5, 3));
const std::vector<Eigen::AlignedBox3d> kFurniture = {
    {Vector3d(1, 1, 0), Vector3d(2.5, 2, 0.75)},
    {Vector3d(4.5, 0.2, 0), Vector3d(5.8, 0.8, 2)},
    {Vector3d(3, 3.5, 0), Vector3d(3.6, 4.2, 0.5)}};

// Ray parameter of the first surface hit from inside the room.
double cast(const Vector3d& o, const Vector3d& d) {
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (d[k] != 0)
      best = std::min(best, ((d[k] > 0 ? kRoom.max()[k] : kRoom.min()[k]) - o[k]) / d[k]);
  }
  for (const Eigen::AlignedBox3d& box : kFurniture) {
    double t0 = 0, t1 = best;
    for (int k = 0; k < 3; ++k) {
      double a = (box.min()[k] - o[k]) / d[k], b = (box.max()[k] - o[k]) / d[k];
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
    }
    if (t0 <= t1 && t0 > 0) best = t0;
  }
  return best;
}

RgbdFrame render(const CameraPose& pose) {
  RgbdFrame frame;
  frame.intrinsics = stealthcov::recon::CameraIntrinsics::from_horizontal_fov(
      320, 240, 87.0 * std::numbers::pi / 180.0);
  const auto& k = frame.intrinsics;
  frame.pose = pose;
  frame.depth.resize(std::size_t(k.width) * k.height);
  frame.rgb.assign(3 * frame.depth.size(), 128);
  const Eigen::Matrix3d r = pose.world_from_camera.linear();
  const Vector3d eye = pose.world_from_camera.translation();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Vector3d ray((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1);
      frame.depth[std::size_t(v) * k.width + u] = float(cast(eye, r * ray));
    }
  }
  return frame;
}

const std::vector<RgbdFrame>& frames() {
  static const std::vector<RgbdFrame> all = [] {
    std::vector<RgbdFrame> out;
    const int n = 120;
    for (int i = 0; i < n; ++i) {
      const double a = 2 * std::numbers::pi * i / 40.0;  // three turns
      const Vector3d eye(3 + 1.2 * std::cos(a), 2.5 + 1.2 * std::sin(a), 1.2 + 0.3 * (i % 3));
      out.push_back(render(CameraPose::from_drone_state(
          eye, a + std::numbers::pi / 2 + 0.5 * std::sin(3 * a), (i % 3 - 1) * 0.4)));
    }
    return out;
  }();
  return all;
}

const TsdfFusion& room_volume() {
  static const TsdfFusion fusion = [] {
    TsdfFusion f;
    for (const RgbdFrame& frame : frames()) f.integrate(frame);
    return f;
  }();
  return fusion;
}

LabelledMesh room_mesh() {
  LabelledMesh mesh;
  mesh.object_names = {"room", "furniture"};
  const auto add_box = [&mesh](const Eigen::AlignedBox3d& box, int object) {
    const int base = int(mesh.vertices.size());
    for (int i = 0; i < 8; ++i) {
      mesh.vertices.push_back(box.corner(Eigen::AlignedBox3d::CornerType(i)).cast<float>());
    }
    // Corner i has bit 0 = x max, bit 1 = y max, bit 2 = z max.
    const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                             {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (const auto& q : quads) {
      mesh.triangles.emplace_back(base + q[0], base + q[1], base + q[2]);
      mesh.triangles.emplace_back(base + q[0], base + q[2], base + q[3]);
      mesh.triangle_object.insert(mesh.triangle_object.end(), 2, object);
    }
  };
  add_box(kRoom, 0);
  for (const auto& box : kFurniture) add_box(box, 1);
  return mesh;
}

// Steady state: every block the frame touches already exists. Argument: 0 without the occlusion
// rule, 1 with it at FusionConfig's defaults (8 frames, 1 m), 2 as the paper configs set it (4
// frames, 2 m); every ray then searches the volume, though no sample of these exact frames is
// occluded.
void BM_IntegrateFrame(benchmark::State& state) {
  stealthcov::recon::FusionConfig config{.reject_occluded = state.range(0) != 0};
  if (state.range(0) == 2) {
    config.occlusion_min_weight = 4;
    config.occlusion_search = 2.0;
  }
  TsdfFusion fusion = [&config] {
    TsdfFusion f(config);
    for (const RgbdFrame& frame : frames()) f.integrate(frame);
    return f;
  }();
  std::size_t i = 0;
  for (auto _ : state) fusion.integrate(frames()[i++ % frames().size()]);
  state.counters["blocks"] = double(fusion.allocated_blocks());
}
BENCHMARK(BM_IntegrateFrame)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly();

// First pass over the room: frames also allocate the blocks they see first.
void BM_IntegrateFrameFirstPass(benchmark::State& state) {
  TsdfFusion fusion;
  std::size_t i = 0;
  for (auto _ : state) {
    if (i % frames().size() == 0) {
      state.PauseTiming();
      fusion.reset();
      state.ResumeTiming();
    }
    fusion.integrate(frames()[i++ % frames().size()]);
  }
}
BENCHMARK(BM_IntegrateFrameFirstPass)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly();

void BM_ExtractRoomMesh(benchmark::State& state) {
  const TsdfFusion& fusion = room_volume();
  std::size_t triangles = 0;
  for (auto _ : state) triangles = fusion.extract_mesh().triangles.size();
  state.counters["triangles"] = double(triangles);
  state.counters["blocks"] = double(fusion.allocated_blocks());
}
BENCHMARK(BM_ExtractRoomMesh)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly();

void BM_EvaluateRoom(benchmark::State& state) {
  const LabelledMesh model = room_volume().extract_mesh();
  const LabelledMesh gt = room_mesh();
  double f5 = 0;
  for (auto _ : state) f5 = stealthcov::recon::evaluate_reconstruction(model, gt).at_5cm.fscore;
  state.counters["F@5cm"] = f5;
}
BENCHMARK(BM_EvaluateRoom)->Unit(benchmark::kMillisecond)->Repetitions(3)->ReportAggregatesOnly();

}  // namespace

BENCHMARK_MAIN();
