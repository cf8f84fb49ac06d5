// Google Benchmark programs for the controller step (`stealthcov bench` prints the same figures
// as a table and as JSON, with the reference in the same process).
#include <benchmark/benchmark.h>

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

}  // namespace

BENCHMARK(BM_PaperStep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LargeStep)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(20);
BENCHMARK(BM_PaperReferencePass)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Qp32Drones)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
