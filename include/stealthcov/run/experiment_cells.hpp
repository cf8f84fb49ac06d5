#pragma once
// The files through which an experiment's cells hand their results to the report: DIR/experiment.json
// (what the report needs of the experiment's config) and, per cell, the summary and the report's
// inputs that a run's own outputs do not hold exactly (reconstruction_history.json,
// importance_snapshots.json). Every value is read back exactly as it was computed.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/run/experiment.hpp"

namespace stealthcov::run {

// What the report needs of an experiment's config, as DIR/experiment.json holds it.
struct ExperimentDescription {
  nlohmann::json header;  // summary_header of the experiment's config
  std::string name;
  double duration = 0.0;
  std::vector<std::string> conditions;  // empty: one condition, the cells in DIR itself
  std::vector<std::string> operators;
  std::vector<int> seeds;
  Vector3 flight_lo = Vector3::Zero(), flight_hi = Vector3::Zero();
  struct Cell {
    std::string condition;  // empty without conditions
    std::string name, operator_name;
    int seed = 0;
  };
  std::vector<Cell> cells;  // in run order
};

// Writes out_dir/experiment.json, and with conditions each condition's out_dir/<condition>/experiment.json
// (of condition_config); when one is already there (another cell's job wrote it) it must describe
// the same experiment, else io::ConfigError. Safe against concurrent jobs.
void write_experiment_description(const io::ScenarioConfig& config, const std::filesystem::path& out_dir);
ExperimentDescription read_experiment_description(const std::filesystem::path& out_dir);

// The parameters of the run in run_dir when its summary.json says it finished; nothing otherwise
// (no directory, a killed or half-written run).
std::optional<nlohmann::json> finished_cell_parameters(const std::filesystem::path& run_dir);

// Writes run_dir's reconstruction_history.json and importance_snapshots.json.
void write_report_inputs(const std::filesystem::path& run_dir, const RunResult& result);

// The finished run of cell in out_dir/<cell>/; nothing when it has not finished. A finished run
// whose files are missing or unreadable throws std::runtime_error naming the file.
std::optional<ExperimentRun> read_finished_cell(const std::filesystem::path& out_dir,
                                                const ExperimentDescription::Cell& cell);

}  // namespace stealthcov::run
