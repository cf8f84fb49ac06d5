// Google Benchmark programs for the controller step (`stealthcov bench` prints the same figures
// as a table and as JSON, with the reference in the same process).
#include <benchmark/benchmark.h>

#include <cstdint>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/reference_coverage.hpp"
#include "stealthcov/run/step_benchmark.hpp"

namespace {

using namespace stealthcov;

void step(benchmark::State& state, const run::BenchmarkCase& benchmark) {
  sim::SimulationConfig config = benchmark.config;
  config.coverage.evaluation.threads = static_cast<int>(state.range(0));
  sim::Simulation simulation(config, std::make_unique<sim::ZeroInput>());
  for (auto _ : state) benchmark::DoNotOptimize(simulation.step().cost);
  state.counters["m"] = static_cast<double>(simulation.grid().num_cells());
}

void BM_PaperStep(benchmark::State& state) { step(state, run::paper_benchmark_case()); }
void BM_LargeStep(benchmark::State& state) { step(state, run::large_benchmark_case()); }

void BM_PaperReferencePass(benchmark::State& state) {
  const run::BenchmarkCase benchmark = run::paper_benchmark_case();
  const core::CellGrid grid(benchmark.config.grid);
  const core::Swarm swarm = core::Swarm::from_poses(benchmark.config.initial_poses);
  std::vector<double> phi(static_cast<std::size_t>(grid.num_cells()), 1.0);
  core::CoverageEvaluation out;
  for (auto _ : state) {
    core::evaluate_coverage_reference(grid, benchmark.config.coverage, swarm, core::average_pose(swarm),
                                      phi, benchmark.config.dt, out);
  }
}

// The QP at n = 32 (160 inputs, the 5 of the applied command and 32 slacks), warm-started.
void BM_Qp32Drones(benchmark::State& state) {
  run::BenchmarkCase benchmark = run::large_benchmark_case();
  benchmark.config.coverage.evaluation.threads = 0;
  sim::Simulation simulation(benchmark.config, std::make_unique<sim::ZeroInput>());
  for (int k = 0; k < 3; ++k) simulation.step();
  const core::CellGrid& grid = simulation.grid();
  core::CoverageEvaluator evaluator(grid, benchmark.config.coverage);
  core::ImportanceField phi = simulation.importance();
  const core::AveragePose average = core::average_pose(simulation.swarm());
  core::CoverageEvaluation coverage;
  evaluator.evaluate(simulation.swarm(), average, phi, 0.0, coverage);
  const core::StealthController controller(benchmark.config.controller);
  core::ControllerData data = controller.create_data(simulation.swarm().size());
  const core::VirtualDrone virtual_drone = core::VirtualDrone::from_average(average);
  for (auto _ : state) {
    controller.compute(data, simulation.swarm(), average, virtual_drone, Vector5::Zero(), coverage,
                       core::StealthMode::Exact);
    benchmark::DoNotOptimize(data.decision.kkt_residual);
  }
}

// The roof of the coverage pass's roofline: this machine's double-precision peak, as independent
// multiply-adds on 8-lane vectors (a zmm each under AVX-512, the pass's widest clone), ten chains
// so that the FMA latency is hidden on one or two FMA units. 160 flops per iteration.
using PeakLanes = double __attribute__((vector_size(64)));

[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]]
double multiply_add_chains(std::int64_t iterations, double seed) {
  const PeakLanes scale = PeakLanes{} + 0.999999, shift = PeakLanes{} + 1e-7;
  PeakLanes c0 = PeakLanes{} + seed, c1 = c0 + 1.0, c2 = c0 + 2.0, c3 = c0 + 3.0, c4 = c0 + 4.0;
  PeakLanes c5 = c0 + 5.0, c6 = c0 + 6.0, c7 = c0 + 7.0, c8 = c0 + 8.0, c9 = c0 + 9.0;
  for (std::int64_t i = 0; i < iterations; ++i) {
    c0 = c0 * scale + shift;
    c1 = c1 * scale + shift;
    c2 = c2 * scale + shift;
    c3 = c3 * scale + shift;
    c4 = c4 * scale + shift;
    c5 = c5 * scale + shift;
    c6 = c6 * scale + shift;
    c7 = c7 * scale + shift;
    c8 = c8 * scale + shift;
    c9 = c9 * scale + shift;
  }
  const PeakLanes total = c0 + c1 + c2 + c3 + c4 + c5 + c6 + c7 + c8 + c9;
  double sum = 0.0;
  for (int lane = 0; lane < 8; ++lane) sum += total[lane];
  return sum;
}

void BM_PeakMultiplyAdd(benchmark::State& state) {
  constexpr std::int64_t kIterations = 1 << 20;
  for (auto _ : state) benchmark::DoNotOptimize(multiply_add_chains(kIterations, 1.0));
  state.counters["GFLOP/s"] = benchmark::Counter(160.0 * kIterations * static_cast<double>(state.iterations()) * 1e-9,
                                                 benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_PeakMultiplyAdd)->Threads(1)->Threads(2)->UseRealTime();
BENCHMARK(BM_PaperStep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LargeStep)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(20);
BENCHMARK(BM_PaperReferencePass)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Qp32Drones)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
