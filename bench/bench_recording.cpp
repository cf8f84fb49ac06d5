// The run writer's cost per step (RunWriter::record: the time series row and, when on,
// recording.mcap's /state, /scene and /importance), E-circle with one stealth mode; the step itself
// is not timed there. Arguments: 1 records the MCAP file, 0 does not. Writes into a temporary
// directory. BM_CircleStep times the step alone, for the ratio.
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <unistd.h>

#include "stealthcov/io/config.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/run/run_writer.hpp"

namespace {

using namespace stealthcov;

io::ScenarioConfig circle_config() {
  io::ScenarioConfig config = io::load_scenario(STEALTHCOV_SOURCE_DIR "/configs/paper_circle.yaml", {});
  config.variants = {core::StealthMode::Exact};
  config.plots = false;
  return config;
}

void BM_CircleStep(benchmark::State& state) {
  const io::ScenarioConfig config = circle_config();
  run::Mission mission(config, config.variants.front());
  for (auto _ : state) benchmark::DoNotOptimize(mission.step().cost);
}

void BM_RecordCircleStep(benchmark::State& state) {
  io::ScenarioConfig config = circle_config();
  config.mcap_recording = state.range(0) != 0;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("stealthcov_bench_recording_" + std::to_string(getpid()));
  {
    run::RunWriter writer(dir, config, config.name);
    run::Mission mission(config, config.variants.front());
    writer.begin_run("exact", mission.simulation());
    for (auto _ : state) {
      state.PauseTiming();
      const sim::StepRecord& record = mission.step();
      state.ResumeTiming();
      writer.record(record, 5.0);
    }
    writer.end_run(mission.simulation(), 0.0, nullptr);
    writer.finish();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace

BENCHMARK(BM_CircleStep)->Iterations(1200)->Repetitions(3)->ReportAggregatesOnly(true)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RecordCircleStep)->Arg(0)->Arg(1)->Iterations(1200)->Repetitions(3)->ReportAggregatesOnly(true)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
