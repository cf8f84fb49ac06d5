#include "stealthcov/run/experiment.hpp"

#include <algorithm>
#include <cstdint>
#include <functional>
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

std::filesystem::path ExperimentCell::directory() const {
  return condition ? std::filesystem::path(io::to_string(*condition)) / name : std::filesystem::path(name);
}

io::ScenarioConfig condition_config(const io::ScenarioConfig& config, recon::ReconstructionMode condition) {
  io::ScenarioConfig experiment = config;
  experiment.reconstruction.mode = condition;
  experiment.experiment.conditions.clear();
  return experiment;
}

io::ScenarioConfig experiment_run_config(const io::ScenarioConfig& config, const ExperimentCell& cell) {
  io::ScenarioConfig run = cell.condition ? condition_config(config, *cell.condition) : config;
  run.input.kind = cell.operator_kind;
  run.reconstruction.noise_seed = static_cast<std::uint64_t>(cell.seed);
  run.experiment = {};
  const double jitter = config.experiment.initial_jitter;
  if (jitter > 0) {
    Jitter random(static_cast<std::uint64_t>(cell.seed));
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
  std::vector<std::optional<recon::ReconstructionMode>> conditions(config.experiment.conditions.begin(),
                                                                   config.experiment.conditions.end());
  if (conditions.empty()) conditions.push_back(std::nullopt);
  std::vector<ExperimentCell> cells;
  for (int seed : config.experiment.seeds) {
    for (const std::optional<recon::ReconstructionMode>& condition : conditions) {
      for (io::InputKind kind : config.experiment.operators) {
        std::string name = io::to_string(kind);
        if (config.experiment.seeds.size() > 1) name += "-seed" + std::to_string(seed);
        cells.push_back({.condition = condition, .name = std::move(name), .operator_kind = kind, .seed = seed});
      }
    }
  }
  return cells;
}

std::string cell_selection(const ExperimentCell& cell) {
  const std::string condition = cell.condition ? std::string("condition=") + io::to_string(*cell.condition) + "," : "";
  return condition + "operator=" + io::to_string(cell.operator_kind) + ",seed=" + std::to_string(cell.seed);
}

namespace {

// The value of one key of a selection among the experiment's values; the error names them.
template <typename Value>
Value selected(const std::string& key, const std::string& value, const std::vector<Value>& values,
               const std::function<std::string(const Value&)>& name_of) {
  std::string allowed;
  for (const Value& candidate : values) {
    const std::string name = name_of(candidate);
    if (name == value) return candidate;
    allowed += (allowed.empty() ? "" : ", ") + name;
  }
  throw io::ConfigError("--only: " + key + " '" + value + "' is not in the experiment (allowed: " + allowed + ")");
}

}  // namespace

std::vector<ExperimentCell> select_cells(const io::ScenarioConfig& config, const std::string& selection) {
  const bool has_conditions = !config.experiment.conditions.empty();
  const std::string keys = has_conditions ? "condition, operator, seed" : "operator, seed";
  std::optional<recon::ReconstructionMode> only_condition;
  std::optional<io::InputKind> only_operator;
  std::optional<int> only_seed;
  std::size_t begin = 0;
  while (begin <= selection.size()) {
    const std::size_t end = std::min(selection.find(',', begin), selection.size());
    const std::string pair = selection.substr(begin, end - begin);
    begin = end + 1;
    const std::size_t equals = pair.find('=');
    if (equals == std::string::npos) {
      throw io::ConfigError("--only '" + selection + "': '" + pair + "' is not key=value (keys: " + keys + ")");
    }
    const std::string key = pair.substr(0, equals), value = pair.substr(equals + 1);
    const auto once = [&](bool given) {
      if (given) throw io::ConfigError("--only '" + selection + "': " + key + " given twice");
    };
    if (key == "condition" && has_conditions) {
      once(only_condition.has_value());
      only_condition = selected<recon::ReconstructionMode>(
          key, value, config.experiment.conditions, [](const recon::ReconstructionMode& mode) { return io::to_string(mode); });
    } else if (key == "operator") {
      once(only_operator.has_value());
      only_operator = selected<io::InputKind>(key, value, config.experiment.operators,
                                              [](const io::InputKind& kind) { return io::to_string(kind); });
    } else if (key == "seed") {
      once(only_seed.has_value());
      only_seed = selected<int>(key, value, config.experiment.seeds, [](const int& seed) { return std::to_string(seed); });
    } else {
      throw io::ConfigError("--only: unknown key '" + key + "' (allowed: " + keys + ")");
    }
  }
  std::vector<ExperimentCell> cells = experiment_cells(config);
  std::erase_if(cells, [&](const ExperimentCell& cell) {
    return (only_condition && cell.condition != only_condition) ||
           (only_operator && cell.operator_kind != *only_operator) || (only_seed && cell.seed != *only_seed);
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
    const io::ScenarioConfig run_config = experiment_run_config(config, cell);
    const std::string& name = cell.name;
    const std::string directory = cell.directory().string();
    const std::filesystem::path run_dir = out_dir / cell.directory();
    const std::optional<nlohmann::json> parameters = finished_cell_parameters(run_dir);
    if (parameters && !options.force) {
      if (*parameters != to_json(run_config)) {
        throw io::ConfigError(run_dir.string() + " holds a finished run with other parameters than " + directory +
                              " of this experiment (--force reruns it)");
      }
      outcome.skipped.push_back(directory);
      continue;
    }
    std::filesystem::remove_all(run_dir);  // a half-written or forced cell starts afresh
    RunWriter writer(run_dir, run_config, name);
    Mission mission(run_config, run_config.variants.front());
    BatchHooks hooks(mission, config.experiment.snapshot_times,
                     [&](double fraction) { if (options.progress) options.progress(directory, fraction); });
    writer.begin_run(name, mission.simulation());
    RunResult result = run_mission(mission, writer, run_dir, hooks);
    result.snapshots = std::move(hooks.snapshots());
    write_report_inputs(run_dir, result);
    writer.finish();  // last: "finished" means every file is there
    outcome.ran.push_back(directory);
  }
  if (options.selection.empty()) outcome.report = write_experiment_report(out_dir);
  return outcome;
}

}  // namespace stealthcov::run
