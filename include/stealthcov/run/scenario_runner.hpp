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

namespace stealthcov::run {

nlohmann::json to_json(const io::ScenarioConfig& config);

// summary.json's members shared by every kind of run: scenario, parameters, duration_s, dt_s, m, n.
nlohmann::json summary_header(const io::ScenarioConfig& config);

// Writes out_dir/summary.json with "finished": at a run's start false (a killed run keeps its
// parameters, and `stealthcov summarize` fills in the rest), at its end true.
void write_summary(const std::filesystem::path& out_dir, nlohmann::json summary, bool finished);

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
  std::vector<operators::PatchVisit> visits;  // what a patch operator did
};

// Runs a mission to its end, recording every step; the reconstruction (if any) writes its
// outputs into recon_dir. progress is called with the fraction done.
RunResult run_mission(Mission& mission, RunRecorder& recorder, const std::filesystem::path& recon_dir,
                      const std::vector<double>& snapshot_times = {},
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
