// Frame time of the recon renderer on the paper room: 320×240 depth + RGB, 87° horizontal FOV,
// one frame per repetition over 200 repetitions (median reported), poses on a loop around the
// room at drone height looking down into it. The argument caps the TBB worker threads.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include <tbb/global_control.h>
#include <vector>

#include "stealthcov/recon/depth_noise.hpp"
#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"

namespace sr = stealthcov::recon;

namespace {

const sr::Scene& room() {
  static const sr::Scene scene = sr::Scene::from_yaml(STEALTHCOV_SCENE_DIR "/paper_room.yaml");
  return scene;
}

const sr::RayTracer& room_tracer() {
  static const sr::RayTracer tracer(room());
  return tracer;
}

sr::CameraPose loop_pose(int frame) {
  const double phase = 2.0 * std::numbers::pi * (frame % 200) / 200.0;
  const Eigen::Vector3d position(3.2 * std::cos(phase), 3.2 * std::sin(phase), 2.2 + 0.2 * std::sin(3 * phase));
  const double yaw = phase + std::numbers::pi;  // towards the room centre
  const double pitch = (35.0 + 20.0 * std::sin(2 * phase)) * std::numbers::pi / 180.0;
  return sr::CameraPose::from_drone_state(position, yaw, pitch);
}

void BM_RenderRoom(benchmark::State& state) {
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  sr::Renderer renderer(room_tracer());
  int frame = 0;
  for (auto _ : state) {
    const sr::RenderOutput& out = renderer.render(loop_pose(frame++));
    benchmark::DoNotOptimize(out.frame.depth.data());
  }
}
BENCHMARK(BM_RenderRoom)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(200)
    ->ReportAggregatesOnly(true);

void BM_DepthNoise(benchmark::State& state) {
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  sr::Renderer renderer(room_tracer());
  const sr::RenderOutput& out = renderer.render(loop_pose(0));
  sr::DepthNoise noise(sr::DepthNoiseParams{});
  std::vector<float> noisy(out.frame.depth.size());
  for (auto _ : state) {
    noise.apply(out.frame.intrinsics, out.frame.depth, out.cos_incidence, noisy);
    benchmark::DoNotOptimize(noisy.data());
  }
}
BENCHMARK(BM_DepthNoise)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
