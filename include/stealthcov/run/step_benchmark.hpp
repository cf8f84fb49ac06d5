#pragma once
// The controller-step benchmark behind `stealthcov bench` and bench/bench_step: the fast step
// against the straightforward per-cell reference, in the same process.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::run {

struct BenchmarkCase {
  std::string name;
  sim::SimulationConfig config;
  int steps = 100;                 // timed steps of the fast path (after a short warm-up)
  int reference_repetitions = 3;   // timed reference coverage passes
};

// The E-circle initial state at paper scale: m = 672 000, n = 3.
BenchmarkCase paper_benchmark_case();
// Q = [−16,16]²×[0.4,1.2], Δq = 0.2, nh = 21, nv = 5 (m = 10 752 000), 32 drones on a lattice over
// P = [−16,16]²×[2.0,2.4].
BenchmarkCase large_benchmark_case();

struct BenchmarkResult {
  std::string name;
  std::int64_t m = 0;
  Index n = 0;
  int threads = 0;
  double step_ms_median = 0.0, step_ms_p90 = 0.0;
  double reference_ms_median = 0.0;
  double speedup = 0.0;
  // coverage_pass (f2, f1, partition and rows with the φ update fused in), phi_update (its share:
  // the pass with the update minus the pass without), qp, integrate.
  double coverage_ms = 0.0, phi_update_ms = 0.0, qp_ms = 0.0, integrate_ms = 0.0;
  double peak_rss_mb = 0.0;  // before the reference runs
  double active_position_fraction = 0.0;
};

// Runs one case: fast steps of the simulation, then the reference coverage pass at the same
// state. The reference's step time is its coverage pass plus the fast run's QP and integration
// (the same code in both).
BenchmarkResult run_benchmark(const BenchmarkCase& benchmark, int threads);

nlohmann::json benchmark_json(const std::vector<BenchmarkResult>& results);
std::string benchmark_table(const std::vector<BenchmarkResult>& results);

}  // namespace stealthcov::run
