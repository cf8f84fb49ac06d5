#pragma once
// Scenario configuration: YAML (or the `step` request's JSON) validated once, here at the
// boundary, into the typed structs the core and the simulator take. Every key is one entry of one
// table (config.cpp) that reads it, writes it into summary.json's `parameters` and documents it in
// the README. Every error names the source, the key and the value.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "stealthcov/io/config_reader.hpp"

#include "stealthcov/operators/patch_scoring.hpp"
#include "stealthcov/recon/session.hpp"
#include "stealthcov/sim/operator_input.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace YAML {
class Node;
}

namespace stealthcov::io {

// Zero is written `none` (autonomous only); `zero` is accepted as its alias.
enum class InputKind { Zero, Constant, Circle, Waypoints, Replay, Oracle, Confidence };

// The operators that look at the live model (and so need a reconstruction).
inline bool looks_at_the_model(InputKind kind) { return kind == InputKind::Oracle || kind == InputKind::Confidence; }

// The patch-seeking operator models (oracle, confidence): operator.guidance.
struct GuidanceSpec {
  operators::PatchOperatorParams patrol;  // pilot limits, flight field and D are filled from the scenario
  operators::OracleScoring oracle;
  operators::ConfidenceScoring confidence;
};

struct OperatorInputSpec {
  InputKind kind = InputKind::Zero;
  Vector5 value = Vector5::Zero();           // constant
  double angular_frequency = 0.05;           // circle: ω
  Vector2 angular_rate = Vector2::Zero();    // circle: added (ωh, ωv)
  std::vector<sim::Waypoint> waypoints;      // waypoints
  std::filesystem::path file;                // replay: CSV t, vx, vy, vz, wh, wv
  std::vector<sim::HumanCommand> commands;   // replay: the file's rows, read at validation
  GuidanceSpec guidance;                     // oracle, confidence
};

// The human-in-the-loop experiment: the same mission once per reconstruction condition, operator
// model and seed.
struct ExperimentConfig {
  bool enabled = false;
  // Reconstruction modes compared, each a condition in DIR/<condition>/; empty: one condition, the
  // scenario's own reconstruction.mode, in DIR itself.
  std::vector<recon::ReconstructionMode> conditions;
  std::vector<InputKind> operators;  // none, oracle, confidence, replay (operator.input's file)
  std::vector<int> seeds;            // each sets the depth noise seed and the start jitter
  double initial_jitter = 0.0;       // m: each drone starts uniformly within ± this in x and y
  std::vector<double> snapshot_times;  // s: φ maps in the report
};

// ros2.discovery: how far the ROS 2 bridge looks for peers (ros2/discovery.hpp).
enum class Ros2Discovery { Localhost, Subnet };

struct ScenarioConfig {
  std::string name = "scenario";
  double duration = 300.0;
  // The stealth modes run, in order; each run takes its mode as an argument (Mission), so the
  // file sets no simulation.mode.
  std::vector<core::StealthMode> variants{core::StealthMode::Exact};
  sim::SimulationConfig simulation;
  OperatorInputSpec input;
  int record_every = 1;  // write every k-th step to the time series
  bool plots = true;
  bool mcap_recording = true;  // recording.mcap: write each run's recording.mcap
  bool ros2_bridge = false;    // ros2.enabled: publish each step to ROS 2 (ros2/bridge.hpp)
  Ros2Discovery ros2_discovery = Ros2Discovery::Localhost;
  recon::ReconstructionConfig reconstruction;
  ExperimentConfig experiment;
};

// A `--set key.path=value` override; the value is parsed as YAML (numbers, lists, strings).
struct Override {
  std::string key;
  std::string value;
};
Override parse_override(const std::string& text);  // throws ConfigError on "key=value" misuse

// Loads and validates a scenario file with overrides applied before validation.
ScenarioConfig load_scenario(const std::filesystem::path& path,
                             const std::vector<Override>& overrides = {});

// Validates a YAML tree on top of the defaults; `source` names it in errors. Relative files are
// resolved against base_dir.
ScenarioConfig parse_scenario(const YAML::Node& root, const std::string& source,
                              const std::filesystem::path& base_dir,
                              const std::vector<Override>& overrides = {});
// The same keys as JSON (the `step` request's "config", a Python dict), read as JSON: a number
// must be a JSON number, a name a JSON string.
ScenarioConfig parse_scenario_json(const nlohmann::json& root, const std::string& source,
                              const std::filesystem::path& base_dir);

// Every key with its value, for summary.json's `parameters`; keys that do not apply (another
// operator.input.type's) are left out. Parsing it again gives the same scenario.
nlohmann::json to_json(const ScenarioConfig& config);

// The README's "Configuration keys" table: key, default, allowed values, meaning.
std::string configuration_keys_markdown();

// Replay commands from CSV with the header t,vx,vy,vz,wh,wv. A last line without its '\n' that is
// not a row (a recording killed mid-write) is ignored with a warning on stderr.
std::vector<sim::HumanCommand> read_command_csv(const std::filesystem::path& path);

const char* to_string(core::StealthMode mode);
const char* to_string(core::ObserverRule rule);
const char* to_string(core::OrientationBasis basis);
const char* to_string(InputKind kind);
const char* to_string(recon::DepthNoiseMode mode);
const char* to_string(recon::SceneMaterials materials);
const char* to_string(recon::ReconstructionMode mode);

}  // namespace stealthcov::io
