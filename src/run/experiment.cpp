#include "stealthcov/run/experiment.hpp"

#include <algorithm>
#include <cstdint>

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

std::string run_name(const io::ScenarioConfig& config, io::InputKind kind, int seed) {
  std::string name = io::to_string(kind);
  if (config.experiment.seeds.size() > 1) name += "-seed" + std::to_string(seed);
  return name;
}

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

std::vector<ExperimentRun> run_experiment(const io::ScenarioConfig& config, const std::filesystem::path& out_dir,
                                          const ExperimentProgress& progress) {
  if (!config.experiment.enabled) throw std::invalid_argument("run_experiment: the scenario has no experiment");
  std::filesystem::create_directories(out_dir);
  std::vector<ExperimentRun> runs;
  for (int seed : config.experiment.seeds) {
    for (io::InputKind kind : config.experiment.operators) {
      const io::ScenarioConfig run_config = experiment_run_config(config, kind, seed);
      const std::string name = run_name(config, kind, seed);
      const std::filesystem::path run_dir = out_dir / name;
      RunWriter writer(run_dir, run_config, name);
      Mission mission(run_config, run_config.variants.front());
      RunResult result = run_mission(mission, writer, name, run_dir, config.experiment.snapshot_times,
                                     [&](double fraction) { if (progress) progress(name, fraction); });
      writer.finish();  // last: "finished" means every file is there
      runs.push_back({.name = name, .operator_name = io::to_string(kind), .seed = seed, .result = std::move(result)});
    }
  }
  write_experiment_report(config, runs, out_dir);
  return runs;
}

}  // namespace stealthcov::run
