// Per-keyframe time of the rgb_stereo capture path on the paper room at 320×240: a drone at 2.2 m,
// its camera pitched 1.2 rad down and facing outward, moves 6 cm sideways per image around a
// 2.5 m circle, so every image is a keyframe matched against two earlier ones. One keyframe per
// repetition (median reported):
//   BM_StereoKeyframe: pair selection, rectification and SGBM of both sources, their
//     combination and the TSDF fusion of the depth frame, with the expected depth from the flight
//     geometry (model_prior:0, the widest disparity range) or from the model of one lap before
//     (model_prior:1, as in a run once the model covers the view), with the stereo and fusion
//     settings of configs/paper_room.yaml, whose surface rule (on the combined depth) and
//     occlusion rule (in the fusion) are off (rules:0) or as the file sets them (rules:1);
//   BM_StereoMatchPair: one source alone (rectification + SGBM + triangulation);
//   BM_SurfaceRule: the surface rule alone (the plane fit around every pixel and the drop) on
//     one source's depth map.
// The argument `threads` caps OpenCV's and TBB's worker threads.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

// OpenCV 4.6's headers mix enumeration types in arithmetic, which C++20 deprecates.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-enum-enum-conversion"
#include <opencv2/core/utility.hpp>
#pragma GCC diagnostic pop
#include <tbb/global_control.h>

#include "stealthcov/io/config.hpp"
#include "stealthcov/recon/fusion.hpp"
#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/session.hpp"
#include "stealthcov/recon/stereo.hpp"

namespace sr = stealthcov::recon;

namespace {

constexpr int kImages = 200;

sr::CameraPose circle_pose(int image) {
  const double angle = 0.06 * image / 2.5;
  const Eigen::Vector3d position(2.5 * std::cos(angle), 2.5 * std::sin(angle), 2.2);
  return sr::CameraPose::from_drone_state(position, angle, 1.2);
}

const std::vector<sr::CameraImage>& images() {
  static const std::vector<sr::CameraImage> all = [] {
    const sr::Scene scene = sr::Scene::from_yaml(STEALTHCOV_SCENE_DIR "/paper_room.yaml");
    const sr::RayTracer tracer(scene);
    sr::Renderer renderer(tracer);
    sr::ImageFormation formation(sr::ImageFormationParams{});
    std::vector<sr::CameraImage> out;
    for (int i = 0; i < kImages; ++i) {
      const sr::CameraPose pose = circle_pose(i);
      out.push_back(formation.form(renderer.intrinsics(), pose, renderer.render(pose).frame.rgb));
    }
    return out;
  }();
  return all;
}

const sr::ReconstructionConfig& paper_room() {
  static const sr::ReconstructionConfig config =
      stealthcov::io::load_scenario(STEALTHCOV_CONFIG_DIR "/paper_room.yaml").reconstruction;
  return config;
}

sr::StereoConfig paper_stereo(bool rules) {
  sr::StereoConfig config = sr::stereo_config(paper_room());
  if (!rules) config.max_incidence = sr::StereoConfig{}.max_incidence;
  return config;
}

sr::FusionConfig paper_fusion(bool rules) {
  sr::FusionConfig config = sr::fusion_config(paper_room());
  if (!rules) config.reject_occluded = false;
  return config;
}

struct StereoRun {
  sr::StereoPipeline pipeline;
  sr::TsdfFusion fusion;
  sr::ModelDepthPrior prior;

  StereoRun(bool model_prior, bool rules)
      : pipeline(paper_stereo(rules)),
        fusion(paper_fusion(rules)),
        prior(sr::DepthRangeParams{}, model_prior ? &fusion : nullptr) {}
  int next = 0;

  // One image through the pipeline and its depth frame (if any) into the volume.
  std::size_t step() {
    const sr::CameraImage& image = images()[std::size_t(next % kImages)];
    const std::vector<sr::RgbdFrame> frames = pipeline.process(double(next), {image}, prior);
    for (const sr::RgbdFrame& frame : frames) fusion.integrate(frame);
    ++next;
    return frames.size();
  }
};

StereoRun& run(bool model_prior, bool rules) {
  static std::unique_ptr<StereoRun> runs[2][2];
  std::unique_ptr<StereoRun>& r = runs[model_prior][rules];
  if (!r) {
    r = std::make_unique<StereoRun>(model_prior, rules);
    // The first images have no source far enough away yet; with the model prior, a whole lap
    // builds the model the prior casts rays into.
    const int warm_up = model_prior ? kImages : 8;
    while (r->next < warm_up) r->step();
  }
  return *r;
}

void BM_StereoKeyframe(benchmark::State& state) {
  const tbb::global_control tbb_threads(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  cv::setNumThreads(int(state.range(1)));
  StereoRun& r = run(state.range(0) != 0, state.range(2) != 0);
  std::size_t frames = 0;
  for (auto _ : state) frames += r.step();
  state.counters["depth_frames"] = double(frames);
}
BENCHMARK(BM_StereoKeyframe)
    ->ArgNames({"model_prior", "threads", "rules"})
    ->ArgsProduct({{0, 1}, {1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(60)
    ->ReportAggregatesOnly(true);

void BM_StereoMatchPair(benchmark::State& state) {
  cv::setNumThreads(int(state.range(0)));
  const tbb::global_control tbb_threads(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(0)));
  sr::StereoMatcher matcher(sr::MatchingParams{}, sr::DepthRangeParams{});
  const sr::ModelDepthPrior no_model{sr::DepthRangeParams{}};
  const sr::CameraImage& reference = images()[10];
  const sr::CameraImage& source = images()[5];  // 30 cm away: baseline/depth ≈ 0.13
  const sr::DepthPrior prior = no_model.estimate(reference.intrinsics, reference.pose);
  std::vector<float> depth;
  for (auto _ : state) {
    benchmark::DoNotOptimize(matcher.match(reference, source, prior, depth).pixels_with_depth);
  }
}
BENCHMARK(BM_StereoMatchPair)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_SurfaceRule(benchmark::State& state) {
  sr::StereoMatcher matcher(sr::MatchingParams{}, sr::DepthRangeParams{});
  const sr::ModelDepthPrior no_model{sr::DepthRangeParams{}};
  const sr::CameraImage& reference = images()[10];
  std::vector<float> matched;
  matcher.match(reference, images()[5], no_model.estimate(reference.intrinsics, reference.pose), matched);
  sr::StereoConfig config;
  config.max_incidence = 70 * std::numbers::pi / 180;
  config.drop_unsupported = true;
  sr::StereoStatistics stats;
  for (auto _ : state) {
    std::vector<float> depth = matched;
    sr::keep_depths_on_facing_surfaces(depth, reference.intrinsics, config, stats);
    benchmark::DoNotOptimize(depth.data());
  }
  state.counters["dropped_per_frame"] =
      double(stats.pixels_grazing + stats.pixels_unsupported) / double(std::max<benchmark::IterationCount>(1, state.iterations()));
}
BENCHMARK(BM_SurfaceRule)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
