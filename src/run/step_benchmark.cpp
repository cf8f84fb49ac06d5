#include "stealthcov/run/step_benchmark.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <thread>

#include <tbb/info.h>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/reference_coverage.hpp"
#include "stealthcov/statistics.hpp"

namespace stealthcov::run {
namespace {

using Clock = std::chrono::steady_clock;

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

std::string cpu_model() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown";
}

std::string simd_level() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return "x86-64-v4 (AVX-512)";
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return "x86-64-v3 (AVX2+FMA)";
  return "x86-64 (SSE2)";
}

}  // namespace

BenchmarkCase paper_benchmark_case() {
  BenchmarkCase benchmark;
  benchmark.name = "paper";
  benchmark.steps = 200;
  benchmark.reference_repetitions = 3;
  for (int i = 0; i < 3; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / 3.0;
    benchmark.config.initial_poses.push_back(
        (Vector5() << std::cos(angle), std::sin(angle), 2.2, core::wrap_angle(angle), std::numbers::pi / 2).finished());
  }
  return benchmark;
}

BenchmarkCase large_benchmark_case() {
  BenchmarkCase benchmark;
  benchmark.name = "large";
  benchmark.steps = 30;
  benchmark.reference_repetitions = 1;
  sim::SimulationConfig& config = benchmark.config;
  config.grid.lo = Vector3(-16.0, -16.0, 0.4);
  config.grid.hi = Vector3(16.0, 16.0, 1.2);
  config.controller.safety.flight_lo = Vector3(-16.0, -16.0, 2.0);
  config.controller.safety.flight_hi = Vector3(16.0, 16.0, 2.4);
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 4; ++j) {
      const double x = -14.0 + 4.0 * i, y = -12.0 + 8.0 * j;
      config.initial_poses.push_back(
          (Vector5() << x, y, 2.0 + 0.05 * ((i + j) % 5), std::atan2(y, x), 1.0 + 0.1 * ((i * 3 + j) % 5)).finished());
    }
  }
  return benchmark;
}

BenchmarkResult run_benchmark(const BenchmarkCase& benchmark, int threads) {
  sim::SimulationConfig config = benchmark.config;
  config.coverage.evaluation.threads = threads;
  sim::Simulation simulation(config, std::make_unique<sim::ZeroInput>());

  BenchmarkResult result;
  result.name = benchmark.name;
  result.m = simulation.grid().num_cells();
  result.n = simulation.swarm().size();
  result.threads = threads > 0 ? threads : tbb::info::default_concurrency();

  constexpr int kWarmup = 3;
  for (int k = 0; k < kWarmup; ++k) simulation.step();
  std::vector<double> step_ms, coverage_ms, qp_ms, integrate_ms;
  for (int k = 0; k < benchmark.steps; ++k) {
    const auto start = Clock::now();
    const sim::StepRecord& record = simulation.step();
    step_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    coverage_ms.push_back(record.coverage_ms);
    qp_ms.push_back(record.control_ms);
    integrate_ms.push_back(record.integrate_ms);
  }
  result.step_ms_median = quantile(step_ms, 0.5);
  result.step_ms_p90 = quantile(step_ms, 0.9);
  result.coverage_ms = quantile(coverage_ms, 0.5);
  result.qp_ms = quantile(qp_ms, 0.5);
  result.integrate_ms = quantile(integrate_ms, 0.5);

  // The φ update's share of the fused pass, at the state the run reached.
  core::CoverageEvaluator evaluator(simulation.grid(), config.coverage);
  core::ImportanceField phi = simulation.importance();
  const core::AveragePose average = core::average_pose(simulation.swarm());
  core::CoverageEvaluation evaluation;
  std::vector<double> with_update, without_update;
  const int passes = std::max(3, benchmark.steps / 4);
  for (int k = 0; k < passes; ++k) {
    auto start = Clock::now();
    evaluator.evaluate(simulation.swarm(), average, phi, 0.0, evaluation);
    without_update.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    start = Clock::now();
    evaluator.evaluate(simulation.swarm(), average, phi, config.dt, evaluation);
    with_update.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  result.phi_update_ms = std::max(0.0, quantile(with_update, 0.5) - quantile(without_update, 0.5));
  result.active_position_fraction =
      static_cast<double>(evaluator.statistics().positions_active) /
      static_cast<double>(std::max<std::int64_t>(1, evaluator.statistics().positions));
  result.peak_rss_mb = peak_rss_mb();

  std::vector<double> reference_phi(phi.values.begin(), phi.values.end());
  std::vector<double> reference_ms;
  for (int k = 0; k < benchmark.reference_repetitions; ++k) {
    const auto start = Clock::now();
    core::evaluate_coverage_reference(simulation.grid(), config.coverage, simulation.swarm(), average,
                                      reference_phi, config.dt, evaluation);
    reference_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  result.reference_ms_median = quantile(reference_ms, 0.5) + result.qp_ms + result.integrate_ms;
  result.speedup = result.reference_ms_median / result.step_ms_median;
  return result;
}

nlohmann::json benchmark_json(const std::vector<BenchmarkResult>& results) {
  nlohmann::json cases = nlohmann::json::array();
  for (const BenchmarkResult& r : results) {
    cases.push_back({{"name", r.name},
                     {"m", r.m},
                     {"n", r.n},
                     {"threads", r.threads},
                     {"step_ms_median", r.step_ms_median},
                     {"step_ms_p90", r.step_ms_p90},
                     {"reference_ms_median", r.reference_ms_median},
                     {"speedup", r.speedup},
                     {"phases_ms", {{"coverage_pass", r.coverage_ms},
                                    {"phi_update", r.phi_update_ms},
                                    {"qp", r.qp_ms},
                                    {"integrate", r.integrate_ms}}},
                     {"active_position_fraction", r.active_position_fraction},
                     {"peak_rss_mb", r.peak_rss_mb}});
  }
  return {{"machine", {{"cpu", cpu_model()},
                       {"hardware_threads", std::thread::hardware_concurrency()},
                       {"simd", simd_level()},
                       {"compiler", __VERSION__}}},
          {"cases", cases}};
}

std::string benchmark_table(const std::vector<BenchmarkResult>& results) {
  std::string table;
  char line[512];
  std::snprintf(line, sizeof line, "%-6s %10s %4s %4s %10s %9s %12s %9s %9s %9s %8s %9s %8s\n", "case",
                "m", "n", "thr", "step_ms", "p90_ms", "reference_ms", "speedup", "pass_ms",
                "phi_ms", "qp_ms", "integ_ms", "rss_mb");
  table += line;
  for (const BenchmarkResult& r : results) {
    std::snprintf(line, sizeof line, "%-6s %10lld %4ld %4d %10.3f %9.3f %12.1f %8.1fx %9.3f %9.3f %8.3f %9.3f %8.1f\n",
                  r.name.c_str(), static_cast<long long>(r.m), static_cast<long>(r.n), r.threads,
                  r.step_ms_median, r.step_ms_p90, r.reference_ms_median, r.speedup, r.coverage_ms,
                  r.phi_update_ms, r.qp_ms, r.integrate_ms, r.peak_rss_mb);
    table += line;
  }
  return table;
}

}  // namespace stealthcov::run
