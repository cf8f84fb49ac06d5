#pragma once
// Runs every variant of a scenario and writes its outputs: timeseries.csv, summary.json, plots.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/mission.hpp"

namespace stealthcov::io {

nlohmann::json to_json(const ScenarioConfig& config);

// summary.json's members shared by every kind of run: scenario, parameters, duration_s, dt_s, m, n.
nlohmann::json summary_header(const ScenarioConfig& config);

// Called with (variant index, fraction of that variant done).
using ProgressCallback = std::function<void(std::size_t, double)>;

// Runs the scenario, writing into out_dir (created if missing). Returns the figures per variant.
std::vector<RunFigures> run_scenario(const ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress = {});

}  // namespace stealthcov::io
