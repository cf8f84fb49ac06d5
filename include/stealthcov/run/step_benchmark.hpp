#pragma once
#include <filesystem>
// The controller-step benchmark behind `stealthcov bench` and bench/bench_step: the fast step
// against the straightforward per-cell reference, in the same process.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/core/coverage.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::run {

struct BenchmarkCase {
  std::string name;
  sim::SimulationConfig config;
  int steps = 100;                 // timed steps of the fast path (after a short warm-up)
  int reference_repetitions = 3;   // timed reference coverage passes; 0: no reference
};

// The E-circle initial state at paper scale: m = 672 000, n = 3.
BenchmarkCase paper_benchmark_case();
// Q = [−16,16]²×[0.4,1.2], Δq = 0.2, nh = 21, nv = 5 (m = 10 752 000), 32 drones on a lattice over
// P = [−16,16]²×[2.0,2.4].
BenchmarkCase large_benchmark_case();

// The scaling study of `stealthcov bench --sweep`, without the reference. rooms: the paper's grid
// resolution (Δq = 0.2, nh = 21, nv = 5) and its three drones in square rooms whose side grows
// so that m runs over about 1e5, 3e5, 1e6, … up to max_cells. swarms: the paper room (m = 672 000)
// with 1, 2, 4, … up to max_drones drones on a lattice over P.
std::vector<BenchmarkCase> room_size_sweep(std::int64_t max_cells);
std::vector<BenchmarkCase> swarm_size_sweep(int max_drones);

struct BenchmarkResult {
  std::string name;
  std::int64_t m = 0;
  Index n = 0;
  int threads = 0;
  double step_ms_median = 0.0, step_ms_p90 = 0.0;
  bool has_reference = false;  // reference_ms_median and speedup are set
  double reference_ms_median = 0.0;
  double speedup = 0.0;
  // coverage_pass (f2, f1, partition and rows with the φ update fused in), phi_update (its share:
  // the pass with the update minus the pass without), qp, integrate.
  double coverage_ms = 0.0, phi_update_ms = 0.0, qp_ms = 0.0, integrate_ms = 0.0;
  double peak_rss_mb = 0.0;  // before the reference runs
  // The pass's positions and its work in direction bins per kernel, at the run's final state.
  core::EvaluationStatistics pass_work;
};

// Runs one case: fast steps of the simulation, then the reference coverage pass at the same
// state. The reference's step time is its coverage pass plus the fast run's QP and integration
// (the same code in both).
BenchmarkResult run_benchmark(const BenchmarkCase& benchmark, int threads);

nlohmann::json benchmark_json(const std::vector<BenchmarkResult>& results);
std::string benchmark_table(const std::vector<BenchmarkResult>& results);

// The sweep's figure: the step's median time (and the coverage pass's) against m, and against n,
// on log–log axes with the 50 ms of a real-time step at dt = 0.05 s as a line; one panel per
// sweep that has results.
void write_sweep_plot(const std::filesystem::path& path, const std::vector<BenchmarkResult>& rooms,
                      const std::vector<BenchmarkResult>& swarms);

}  // namespace stealthcov::run
