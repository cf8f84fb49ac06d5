#pragma once
// The human-in-the-loop experiment: the same mission once per reconstruction condition, operator
// model and seed. Each of these cells is an independent job writing its own directory
// DIR/[<condition>/]<cell>/, so that a batch system can run them apart; the summaries and reports
// (DIR/<condition>/ per condition, DIR/ comparing them) are then built from those directories.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/run/scenario_runner.hpp"

namespace stealthcov::run {

// One run of the experiment: one condition, operator model and seed.
struct ExperimentCell {
  std::optional<recon::ReconstructionMode> condition;  // where the experiment has experiment.conditions
  std::string name;  // <operator> or <operator>-seed<k>: its directory within its condition's
  io::InputKind operator_kind = io::InputKind::Zero;
  int seed = 0;

  std::filesystem::path directory() const;  // relative to the experiment's: [<condition>/]<name>
};

// Every cell of config.experiment, in the order a one-process run runs them: by seed, then
// condition, then operator, so that a queue cut short has whole comparisons of its first seeds.
std::vector<ExperimentCell> experiment_cells(const io::ScenarioConfig& config);

// The cells matching every `key=value` of selection (comma-separated; keys condition, where the
// experiment has conditions, operator and seed, each at most once). An unknown key or a value the
// experiment does not have throws io::ConfigError naming the key and the allowed values.
std::vector<ExperimentCell> select_cells(const io::ScenarioConfig& config, const std::string& selection);

// The selection that picks exactly this cell (`operator=oracle,seed=2`, with `condition=depth,` first
// where it has one).
std::string cell_selection(const ExperimentCell& cell);

// The experiment of one condition: config with reconstruction.mode = condition and no conditions,
// the experiment DIR/<condition>/ holds (the same as a separate experiment of that mode).
io::ScenarioConfig condition_config(const io::ScenarioConfig& config, recon::ReconstructionMode condition);

// The scenario of one cell: config (of its condition) with the operator, the noise seed and the
// jittered start.
io::ScenarioConfig experiment_run_config(const io::ScenarioConfig& config, const ExperimentCell& cell);

// Called with the cell's name and the fraction of it done.
using ExperimentProgress = std::function<void(const std::string&, double)>;

struct ExperimentOptions {
  std::string selection;  // select_cells' syntax; empty runs every cell and then writes the report
  bool force = false;     // rerun cells that already finished
  ExperimentProgress progress;
};

// What the report reads back of one finished cell's directory.
struct ExperimentRun {
  std::string name;           // its directory, relative to the experiment's
  std::string operator_name;  // none, oracle, confidence, replay
  int seed = 0;
  nlohmann::json entry;  // summary.json's runs.<name>: the run's figures, operator, seed, visits, reconstruction
  std::vector<recon::ReconstructionSample> reconstruction_history;
  std::vector<ImportanceSnapshot> snapshots;
  RunTrace trace;  // t, J, pv_x and pv_y of every recorded step
};

struct ExperimentReport {
  std::vector<ExperimentRun> runs;    // the finished cells, in run order
  std::vector<std::string> missing;   // cells without a finished run
};

struct ExperimentCellsRun {
  std::vector<std::string> ran, skipped;  // cell directories; skipped: finished before, not forced
  std::optional<ExperimentReport> report;  // written when every cell was asked for
};

// Runs the selected cells of config.experiment (config.experiment.enabled must be set) into
// out_dir/<cell directory>/, skipping those whose summary.json says finished (unless forced) and
// rerunning half-written ones. Writes out_dir/experiment.json (what the report needs of the
// config; with conditions each out_dir/<condition>/experiment.json too) and, when no selection was
// given, the report.
ExperimentCellsRun run_experiment(const io::ScenarioConfig& config, const std::filesystem::path& out_dir,
                                  const ExperimentOptions& options = {});

// Rebuilds out_dir/summary.json and out_dir/report.html (with its figures) from out_dir's
// experiment.json and cell directories alone; cells not finished are left out and named in both.
// With conditions, each condition's directory gets its report, and out_dir's summary.json and
// report.html compare the conditions' final models.
ExperimentReport write_experiment_report(const std::filesystem::path& out_dir);

}  // namespace stealthcov::run
