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

// Repairs each cut recording.mcap of run_dir: its own, and those of the runs `summary` names (in
// its `runs` or its parameters' variants) in their subdirectories, where a directory of several
// runs keeps them. The readable part (every complete chunk) is rewritten as a finished
// recording.mcap, and the cut file is kept beside it as recording.mcap.cut (nothing the run wrote
// is lost: the part of a chunk cut off is still in it). Finished recordings are left alone.
// Returns a line per recording it looked at and did not find finished.
std::vector<std::string> repair_recordings(const std::filesystem::path& run_dir, const nlohmann::json& summary);

}  // namespace stealthcov::run
