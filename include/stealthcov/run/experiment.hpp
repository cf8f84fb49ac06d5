#pragma once
// The human-in-the-loop experiment: the same mission once per operator model and seed, each in
// its own directory, then summary.json and report.html over all of them.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "stealthcov/run/scenario_runner.hpp"

namespace stealthcov::run {

struct ExperimentRun {
  std::string name;           // its directory: <operator> or <operator>-seed<k>
  std::string operator_name;  // none, oracle, confidence, replay
  int seed = 0;
  RunResult result;
};

// The scenario of one run: config with the operator, the noise seed and the jittered start.
io::ScenarioConfig experiment_run_config(const io::ScenarioConfig& config, io::InputKind operator_kind, int seed);

// Called with the run's name and the fraction of it done.
using ExperimentProgress = std::function<void(const std::string&, double)>;

// Runs config.experiment (config.experiment.enabled must be set) into out_dir and writes the report.
std::vector<ExperimentRun> run_experiment(const io::ScenarioConfig& config, const std::filesystem::path& out_dir,
                                          const ExperimentProgress& progress = {});

// Writes out_dir/summary.json and out_dir/report.html with its figures beside it.
void write_experiment_report(const io::ScenarioConfig& config, const std::vector<ExperimentRun>& runs,
                             const std::filesystem::path& out_dir);

}  // namespace stealthcov::run
