// Google Benchmark programs for the controller step (`stealthcov bench` prints the same figures
// as a table and as JSON, with the reference in the same process).
#include <benchmark/benchmark.h>

#include <cstdint>
#include <vector>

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

// The roof of the coverage pass's roofline: this machine's peak, as independent multiply-adds on
// 64-byte vectors (a zmm each under AVX-512, the pass's widest clone: 8 doubles or 16 floats), ten
// chains so that the FMA latency is hidden on one or two FMA units: 20 flops per lane and iteration.
template <class Real>
[[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]]
Real multiply_add_chains(std::int64_t iterations, Real seed) {
  typedef Real Lanes __attribute__((vector_size(64)));  // GCC takes a dependent vector type only in this form
  const Lanes scale = Lanes{} + Real(0.999999), shift = Lanes{} + Real(1e-7);
  Lanes c0 = Lanes{} + seed, c1 = c0 + 1, c2 = c0 + 2, c3 = c0 + 3, c4 = c0 + 4;
  Lanes c5 = c0 + 5, c6 = c0 + 6, c7 = c0 + 7, c8 = c0 + 8, c9 = c0 + 9;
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
  const Lanes total = c0 + c1 + c2 + c3 + c4 + c5 + c6 + c7 + c8 + c9;
  Real sum = 0;
  for (std::size_t lane = 0; lane < 64 / sizeof(Real); ++lane) sum += total[lane];
  return sum;
}

template <class Real>
void BM_PeakMultiplyAdd(benchmark::State& state) {
  constexpr std::int64_t kIterations = 1 << 20;
  constexpr double kFlopsPerIteration = 20.0 * 64 / sizeof(Real);
  for (auto _ : state) benchmark::DoNotOptimize(multiply_add_chains<Real>(kIterations, Real(1)));
  state.counters["GFLOP/s"] = benchmark::Counter(
      kFlopsPerIteration * kIterations * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
}

// The other roof: memory bandwidth, as the pass uses memory, φ read and written once per cell
// (4 + 4 bytes), here over 64 MiB of floats per thread: more than the large case's whole φ (43 MB),
// so the bandwidth of whichever level of memory holds the pass's φ on this machine, or a slower one.
void BM_MemoryReadWrite(benchmark::State& state) {
  std::vector<float> values(std::size_t{16} << 20, 0.5f);
  for (auto _ : state) {
    for (float& value : values) value = value * 0.999f + 1e-4f;
    benchmark::ClobberMemory();
  }
  state.counters["GB/s"] = benchmark::Counter(8e-9 * static_cast<double>(values.size()) *
                                                  static_cast<double>(state.iterations()),
                                              benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK_TEMPLATE(BM_PeakMultiplyAdd, double)->Threads(1)->Threads(2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_PeakMultiplyAdd, float)->Threads(1)->Threads(2)->UseRealTime();
BENCHMARK(BM_MemoryReadWrite)->Threads(1)->Threads(2)->UseRealTime();
BENCHMARK(BM_PaperStep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LargeStep)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(20);
BENCHMARK(BM_PaperReferencePass)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Qp32Drones)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
