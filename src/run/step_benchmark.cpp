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
#include "stealthcov/io/svg_plot.hpp"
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

std::vector<BenchmarkCase> room_size_sweep(std::int64_t max_cells) {
  const BenchmarkCase paper = paper_benchmark_case();
  const core::GridSpec& grid = paper.config.grid;
  const double cells_per_square_metre = grid.num_yaw_bins * grid.num_pitch_bins *
                                        std::round((grid.hi.z() - grid.lo.z()) / grid.cell_size) /
                                        (grid.cell_size * grid.cell_size);
  std::vector<BenchmarkCase> cases;
  for (double target = 1e5; target <= static_cast<double>(max_cells) * 1.0001; target *= std::sqrt(10.0)) {
    // A side of whole pairs of cells keeps the room centred on the drones.
    const double side = std::max(1.0, std::round(std::sqrt(target / cells_per_square_metre) / (2 * grid.cell_size))) *
                        2 * grid.cell_size;
    BenchmarkCase benchmark = paper;
    benchmark.config.grid.lo.head<2>().setConstant(-side / 2);
    benchmark.config.grid.hi.head<2>().setConstant(side / 2);
    benchmark.config.controller.safety.flight_lo.head<2>().setConstant(-side / 2);
    benchmark.config.controller.safety.flight_hi.head<2>().setConstant(side / 2);
    const double m = cells_per_square_metre * side * side;
    benchmark.name = "room_" + std::to_string(static_cast<long long>(std::llround(side * 10))) + "dm";
    benchmark.steps = static_cast<int>(std::clamp(3e7 / m, 5.0, 200.0));
    benchmark.reference_repetitions = 0;
    cases.push_back(std::move(benchmark));
  }
  return cases;
}

std::vector<BenchmarkCase> swarm_size_sweep(int max_drones) {
  std::vector<BenchmarkCase> cases;
  for (int n = 1; n <= max_drones; n *= 2) {
    BenchmarkCase benchmark = paper_benchmark_case();
    benchmark.name = "swarm_" + std::to_string(n);
    benchmark.steps = std::clamp(600 / n, 10, 200);
    benchmark.reference_repetitions = 0;
    // A k × k lattice over the middle of P, filled row by row, every camera facing the centre.
    const int k = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
    const core::SafetyParams& safety = benchmark.config.controller.safety;
    const Vector3 lo = safety.flight_lo, hi = safety.flight_hi;
    benchmark.config.initial_poses.clear();
    for (int i = 0; i < n; ++i) {
      const double fx = k == 1 ? 0.5 : 0.1 + 0.8 * (i % k) / (k - 1);
      const double fy = k == 1 ? 0.5 : 0.1 + 0.8 * (i / k) / (k - 1);
      const double x = lo.x() + fx * (hi.x() - lo.x()), y = lo.y() + fy * (hi.y() - lo.y());
      const double z = 0.5 * (lo.z() + hi.z());
      benchmark.config.initial_poses.push_back((Vector5() << x, y, z, std::atan2(-y, -x), 1.2).finished());
    }
    cases.push_back(std::move(benchmark));
  }
  return cases;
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
  result.pass_work = evaluator.statistics();
  result.peak_rss_mb = peak_rss_mb();

  if (benchmark.reference_repetitions == 0) return result;
  std::vector<double> reference_phi(phi.values.begin(), phi.values.end());
  std::vector<double> reference_ms;
  for (int k = 0; k < benchmark.reference_repetitions; ++k) {
    const auto start = Clock::now();
    core::evaluate_coverage_reference(simulation.grid(), config.coverage, simulation.swarm(), average,
                                      reference_phi, config.dt, evaluation);
    reference_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  result.has_reference = true;
  result.reference_ms_median = quantile(reference_ms, 0.5) + result.qp_ms + result.integrate_ms;
  result.speedup = result.reference_ms_median / result.step_ms_median;
  return result;
}

nlohmann::json benchmark_json(const std::vector<BenchmarkResult>& results) {
  nlohmann::json cases = nlohmann::json::array();
  for (const BenchmarkResult& r : results) {
    const core::EvaluationStatistics& work = r.pass_work;
    const std::int64_t positions = std::max<std::int64_t>(1, work.positions);
    cases.push_back({{"name", r.name},
                     {"m", r.m},
                     {"n", r.n},
                     {"threads", r.threads},
                     {"step_ms_median", r.step_ms_median},
                     {"step_ms_p90", r.step_ms_p90},
                     {"reference_ms_median", r.has_reference ? nlohmann::json(r.reference_ms_median) : nlohmann::json()},
                     {"speedup", r.has_reference ? nlohmann::json(r.speedup) : nlohmann::json()},
                     {"phases_ms", {{"coverage_pass", r.coverage_ms},
                                    {"phi_update", r.phi_update_ms},
                                    {"qp", r.qp_ms},
                                    {"integrate", r.integrate_ms}}},
                     {"active_position_fraction",
                      static_cast<double>(work.positions_active) / static_cast<double>(positions)},
                     // cell_pass sweeps the nd = m / positions bins of every active position.
                     {"bins_per_step", {{"passed", work.positions_active * (r.m / positions)},
                                        {"folded", work.bins_folded},
                                        {"summed", work.bins_summed},
                                        {"counted", work.bins_counted}}},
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
  std::snprintf(line, sizeof line, "%-10s %10s %4s %4s %10s %9s %12s %9s %9s %9s %8s %9s %8s\n", "case",
                "m", "n", "thr", "step_ms", "p90_ms", "reference_ms", "speedup", "pass_ms",
                "phi_ms", "qp_ms", "integ_ms", "rss_mb");
  table += line;
  for (const BenchmarkResult& r : results) {
    char reference[32] = "-", speedup[32] = "-";
    if (r.has_reference) {
      std::snprintf(reference, sizeof reference, "%.1f", r.reference_ms_median);
      std::snprintf(speedup, sizeof speedup, "%.1fx", r.speedup);
    }
    std::snprintf(line, sizeof line, "%-10s %10lld %4ld %4d %10.3f %9.3f %12s %9s %9.3f %9.3f %8.3f %9.3f %8.1f\n",
                  r.name.c_str(), static_cast<long long>(r.m), static_cast<long>(r.n), r.threads,
                  r.step_ms_median, r.step_ms_p90, reference, speedup, r.coverage_ms,
                  r.phi_update_ms, r.qp_ms, r.integrate_ms, r.peak_rss_mb);
    table += line;
  }
  return table;
}

void write_sweep_plot(const std::filesystem::path& path, const std::vector<BenchmarkResult>& rooms,
                      const std::vector<BenchmarkResult>& swarms) {
  constexpr double kRealTimeMs = 50.0;
  io::Figure figure{.title = "Controller step against the problem's size (medians)"};
  const auto panel = [&](const std::vector<BenchmarkResult>& results, const std::string& title,
                         const std::string& x_label, auto size_of) {
    // The cost rises to the right, so the legend goes top left.
    io::Panel p{.title = title, .x_label = x_label, .y_label = "ms", .log_x = true, .log_y = true, .legend_top_left = true};
    io::Series step{.label = "step", .markers = true}, pass{.label = "coverage pass", .dashed = true};
    for (const BenchmarkResult& r : results) {
      step.x.push_back(size_of(r));
      step.y.push_back(r.step_ms_median);
      pass.x.push_back(size_of(r));
      pass.y.push_back(r.coverage_ms);
    }
    io::Series real_time{.label = "50 ms (real time at dt = 0.05 s)",
                         .x = {step.x.front(), step.x.back()},
                         .y = {kRealTimeMs, kRealTimeMs},
                         .color = "#999999",
                         .dashed = true};
    p.series = {std::move(step), std::move(pass), std::move(real_time)};
    figure.panels.push_back(std::move(p));
  };
  if (!rooms.empty()) {
    panel(rooms, "3 drones, rooms of growing size", "cells m", [](const BenchmarkResult& r) { return double(r.m); });
  }
  if (!swarms.empty()) {
    panel(swarms, "the paper room (m = 672 000), growing swarms", "drones n",
          [](const BenchmarkResult& r) { return double(r.n); });
  }
  io::write_svg(path, figure);
}

}  // namespace stealthcov::run
