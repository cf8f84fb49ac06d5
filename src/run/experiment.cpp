#include "stealthcov/run/experiment.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <optional>

#include "stealthcov/run/experiment_cells.hpp"

namespace stealthcov::run {
namespace {

// SplitMix64: a fixed, portable stream of numbers for the start jitter.
class Jitter {
 public:
  explicit Jitter(std::uint64_t seed) : state_(seed) {}
  double uniform(double half_width) {  // in [−half_width, half_width)
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return half_width * (2.0 * static_cast<double>(z >> 11) * 0x1.0p-53 - 1.0);
  }

 private:
  std::uint64_t state_;
};

}  // namespace

io::ScenarioConfig experiment_run_config(const io::ScenarioConfig& config, io::InputKind operator_kind, int seed) {
  io::ScenarioConfig run = config;
  run.input.kind = operator_kind;
  run.reconstruction.noise_seed = static_cast<std::uint64_t>(seed);
  run.experiment = {};
  const double jitter = config.experiment.initial_jitter;
  if (jitter > 0) {
    Jitter random(static_cast<std::uint64_t>(seed));
    const core::SafetyParams& safety = config.simulation.controller.safety;
    for (Vector5& pose : run.simulation.initial_poses) {
      for (int k = 0; k < 2; ++k) {
        pose[k] = std::clamp(pose[k] + random.uniform(jitter), safety.flight_lo[k], safety.flight_hi[k]);
      }
    }
  }
  return run;
}

std::vector<ExperimentCell> experiment_cells(const io::ScenarioConfig& config) {
  std::vector<ExperimentCell> cells;
  for (int seed : config.experiment.seeds) {
    for (io::InputKind kind : config.experiment.operators) {
      std::string name = io::to_string(kind);
      if (config.experiment.seeds.size() > 1) name += "-seed" + std::to_string(seed);
      cells.push_back({.name = std::move(name), .operator_kind = kind, .seed = seed});
    }
  }
  return cells;
}

std::string cell_selection(const ExperimentCell& cell) {
  return std::string("operator=") + io::to_string(cell.operator_kind) + ",seed=" + std::to_string(cell.seed);
}

std::vector<ExperimentCell> select_cells(const io::ScenarioConfig& config, const std::string& selection) {
  std::string allowed_operators, allowed_seeds;
  for (io::InputKind kind : config.experiment.operators) {
    allowed_operators += (allowed_operators.empty() ? "" : ", ") + std::string(io::to_string(kind));
  }
  for (int seed : config.experiment.seeds) {
    allowed_seeds += (allowed_seeds.empty() ? "" : ", ") + std::to_string(seed);
  }
  std::optional<io::InputKind> only_operator;
  std::optional<int> only_seed;
  std::size_t begin = 0;
  while (begin <= selection.size()) {
    const std::size_t end = std::min(selection.find(',', begin), selection.size());
    const std::string pair = selection.substr(begin, end - begin);
    begin = end + 1;
    const std::size_t equals = pair.find('=');
    if (equals == std::string::npos) {
      throw io::ConfigError("--only '" + selection + "': '" + pair + "' is not key=value (keys: operator, seed)");
    }
    const std::string key = pair.substr(0, equals), value = pair.substr(equals + 1);
    if (key == "operator") {
      if (only_operator) throw io::ConfigError("--only '" + selection + "': operator given twice");
      const auto& operators = config.experiment.operators;
      const auto found = std::find_if(operators.begin(), operators.end(),
                                      [&](io::InputKind kind) { return value == io::to_string(kind); });
      if (found == operators.end()) {
        throw io::ConfigError("--only: operator '" + value + "' is not in the experiment (allowed: " +
                              allowed_operators + ")");
      }
      only_operator = *found;
    } else if (key == "seed") {
      if (only_seed) throw io::ConfigError("--only '" + selection + "': seed given twice");
      int seed = 0;
      const auto [rest, error] = std::from_chars(value.data(), value.data() + value.size(), seed);
      const auto& seeds = config.experiment.seeds;
      if (error != std::errc() || rest != value.data() + value.size() ||
          std::find(seeds.begin(), seeds.end(), seed) == seeds.end()) {
        throw io::ConfigError("--only: seed '" + value + "' is not in the experiment (allowed: " + allowed_seeds + ")");
      }
      only_seed = seed;
    } else {
      throw io::ConfigError("--only: unknown key '" + key + "' (allowed: operator, seed)");
    }
  }
  std::vector<ExperimentCell> cells = experiment_cells(config);
  std::erase_if(cells, [&](const ExperimentCell& cell) {
    return (only_operator && cell.operator_kind != *only_operator) || (only_seed && cell.seed != *only_seed);
  });
  return cells;
}

ExperimentCellsRun run_experiment(const io::ScenarioConfig& config, const std::filesystem::path& out_dir,
                                  const ExperimentOptions& options) {
  if (!config.experiment.enabled) throw std::invalid_argument("run_experiment: the scenario has no experiment");
  const std::vector<ExperimentCell> cells =
      options.selection.empty() ? experiment_cells(config) : select_cells(config, options.selection);
  std::filesystem::create_directories(out_dir);
  write_experiment_description(config, out_dir);
  ExperimentCellsRun outcome;
  for (const ExperimentCell& cell : cells) {
    const io::ScenarioConfig run_config = experiment_run_config(config, cell.operator_kind, cell.seed);
    const std::string& name = cell.name;
    const std::filesystem::path run_dir = out_dir / name;
    const std::optional<nlohmann::json> parameters = finished_cell_parameters(run_dir);
    if (parameters && !options.force) {
      if (*parameters != to_json(run_config)) {
        throw io::ConfigError(run_dir.string() + " holds a finished run with other parameters than " + name +
                              " of this experiment (--force reruns it)");
      }
      outcome.skipped.push_back(name);
      continue;
    }
    std::filesystem::remove_all(run_dir);  // a half-written or forced cell starts afresh
    RunWriter writer(run_dir, run_config, name);
    Mission mission(run_config, run_config.variants.front());
    BatchHooks hooks(mission, config.experiment.snapshot_times,
                     [&](double fraction) { if (options.progress) options.progress(name, fraction); });
    writer.begin_run(name, mission.simulation());
    RunResult result = run_mission(mission, writer, run_dir, hooks);
    result.snapshots = std::move(hooks.snapshots());
    write_report_inputs(run_dir, result);
    writer.finish();  // last: "finished" means every file is there
    outcome.ran.push_back(name);
  }
  if (options.selection.empty()) outcome.report = write_experiment_report(out_dir);
  return outcome;
}

}  // namespace stealthcov::run
