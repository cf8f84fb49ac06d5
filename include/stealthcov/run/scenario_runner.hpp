#pragma once
// Runs every variant of a scenario and writes its outputs: timeseries.csv, summary.json, plots.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/run/run_writer.hpp"

namespace stealthcov::run {


// φ on the x–y plane and the drones' average pose at one time of a run.
struct ImportanceSnapshot {
  double time = 0.0;
  core::PlanarImportance importance;
  Vector3 average_position = Vector3::Zero();
  Vector3 average_axis = Vector3::UnitX();
};

// Everything one run produced besides its files.
struct RunResult {
  RunFigures figures;
  RunTrace trace;
  nlohmann::json reconstruction;  // the session's summary; null without reconstruction
  std::vector<recon::ReconstructionSample> reconstruction_history;
  std::vector<ImportanceSnapshot> snapshots;  // one per requested time, in order
  sim::OperatorRecords operator_records;
};

// Runs a mission to its end as the run `name` of writer's directory, recording every step; the
// reconstruction (if any) writes its outputs into recon_dir. progress is called with the
// fraction done.
RunResult run_mission(Mission& mission, RunWriter& writer, const std::string& name,
                      const std::filesystem::path& recon_dir, const std::vector<double>& snapshot_times = {},
                      const std::function<void(double)>& progress = {});

// Writes path_xy.svg, deviation.svg, axis_drift.svg and cost.svg of runs named names.
void write_run_plots(const std::filesystem::path& out_dir, const std::string& title,
                     const std::vector<std::string>& names, const std::vector<RunTrace>& traces);

// Called with (variant index, fraction of that variant done).
using ProgressCallback = std::function<void(std::size_t, double)>;

// Runs the scenario, writing into out_dir (created if missing). Returns the figures per variant.
std::vector<RunFigures> run_scenario(const io::ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress = {});

}  // namespace stealthcov::run
