#pragma once
// `stealthcov summarize DIR`: summary.json rebuilt from what a run directory holds, for a run that
// was killed too. Every figure of `runs` that timeseries.csv determines is recomputed from its rows
// (with the counter the run itself uses); the others are kept from the summary.json there (written
// at the run's start with its parameters, and complete at its end), or null and listed as missing.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace stealthcov::run {

struct RebuiltSummary {
  nlohmann::json summary;             // with "rebuilt": {"from", "missing", "notes"}
  std::vector<std::string> missing;   // keys (and files) that could not be rebuilt
  std::vector<std::string> notes;     // what the rebuild had to assume or skip
};

// Throws ConfigError naming the directory when it is not a run directory (no timeseries.csv with
// the time series' header), or naming file and line when a file is not what the run writes.
RebuiltSummary rebuild_summary(const std::filesystem::path& run_dir);

}  // namespace stealthcov::run
