#pragma once
// Runs every variant of a scenario and writes its outputs: timeseries.csv, summary.json, plots.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"

namespace stealthcov::io {

// Figures of one variant's run (the keys of summary.json's `runs`).
struct RunFigures {
  std::string name;
  long steps = 0;
  double wall_s = 0.0;
  double step_ms_median = 0.0;
  double max_pos_dev_m = 0.0;
  double max_axis_dev_rad = 0.0;
  double max_axis_drift_rad = 0.0;
  double max_restoration_residual_rad = 0.0;
  long relaxed_steps = 0;
  long fallback_steps = 0;
  long slack_active_steps = 0;
  long human_clipped_steps = 0;
  long deadman_steps = 0;
  long degenerate_axis_steps = 0;
  double max_kkt_residual = 0.0;
  double mean_qp_iterations = 0.0;
  double initial_J = 0.0;
  double final_J = 0.0;
  double max_slack = 0.0;
  bool inside_flight_field = true;  // every drone in P and its pitch in limits at every step
};

nlohmann::json to_json(const RunFigures& figures);
nlohmann::json to_json(const ScenarioConfig& config);

// Called with (variant index, fraction of that variant done).
using ProgressCallback = std::function<void(std::size_t, double)>;

// Runs the scenario, writing into out_dir (created if missing). Returns the figures per variant.
std::vector<RunFigures> run_scenario(const ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress = {});

}  // namespace stealthcov::io
