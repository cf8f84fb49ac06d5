#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "stealthcov/io/config.hpp"

namespace stealthcov::io {
namespace {

const char* kMinimal = R"(
drones:
  initial:
    - [1.0, 0.0, 2.2, 0.0, 1.5707963267948966]
    - [-1.0, 0.0, 2.2, 3.0, 1.2]
)";

ScenarioConfig parse(const std::string& text, const std::vector<Override>& overrides = {}) {
  return parse_scenario(YAML::Load(text), "test.yaml", ".", overrides);
}

// The message names the source, the key and the value.
void expect_error(const std::string& text, const std::string& key, const std::string& value,
                  const std::vector<Override>& overrides = {}) {
  try {
    parse(text, overrides);
    ADD_FAILURE() << "accepted a config with a bad '" << key << "'";
  } catch (const ConfigError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("test.yaml"), std::string::npos) << message;
    EXPECT_NE(message.find("'" + key + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(value), std::string::npos) << message;
  }
}

TEST(Config, DefaultsAreThePapersParameters) {
  const ScenarioConfig config = parse(kMinimal);
  const sim::SimulationConfig& sim = config.simulation;
  EXPECT_EQ(core::CellGrid(sim.grid).num_cells(), 672000);
  EXPECT_DOUBLE_EQ(sim.coverage.sensing.distance, 1.4);
  EXPECT_DOUBLE_EQ(sim.coverage.sensing.sigma_axis, 0.15);
  EXPECT_DOUBLE_EQ(sim.coverage.sensing.sigma_distance, 0.3);
  EXPECT_DOUBLE_EQ(sim.coverage.sensing.sigma_bar_axis, 0.12);
  EXPECT_DOUBLE_EQ(sim.coverage.performance.gamma, 4e-4);
  EXPECT_DOUBLE_EQ(sim.coverage.importance.delta, 0.5);
  EXPECT_DOUBLE_EQ(sim.controller.safety.input_limit, 0.05);
  EXPECT_DOUBLE_EQ(sim.controller.safety.flight_lo.z(), 2.0);
  EXPECT_DOUBLE_EQ(sim.controller.slack_weight, 1e4);
  EXPECT_DOUBLE_EQ(sim.controller.stealth.penalty_weight, 1e6);
  EXPECT_DOUBLE_EQ(sim.controller.stealth.command_weight, 1e6);
  EXPECT_DOUBLE_EQ(sim.command_limits.deadman_timeout, 0.3);
  EXPECT_DOUBLE_EQ(sim.dt, 0.05);
  EXPECT_EQ(config.variants, std::vector<core::StealthMode>{core::StealthMode::Exact});
  EXPECT_EQ(sim.initial_poses.size(), 2u);
}

TEST(Config, OverridesReachEveryKeyWithTheSameValidation) {
  const ScenarioConfig config = parse(kMinimal, {parse_override("grid.cell_size=0.4"),
                                                 parse_override("scenario.variants=[off, exact]"),
                                                 parse_override("operator.input.type=circle"),
                                                 parse_override("operator.input.omega=0.1")});
  EXPECT_DOUBLE_EQ(config.simulation.grid.cell_size, 0.4);
  ASSERT_EQ(config.variants.size(), 2u);
  EXPECT_EQ(config.variants[1], core::StealthMode::Exact);
  EXPECT_EQ(config.input.kind, InputKind::Circle);
  EXPECT_DOUBLE_EQ(config.input.angular_frequency, 0.1);
  expect_error(kMinimal, "sensing.sigma1", "-2", {parse_override("sensing.sigma1=-2")});
  expect_error(kMinimal, "grid.colour", "3", {parse_override("grid.colour=3")});
  EXPECT_THROW(parse_override("no_equals_sign"), ConfigError);
}

TEST(Config, BadValuesAreRejectedWithFileKeyAndValue) {
  const std::string base = kMinimal;
  expect_error(base + "sensing:\n  sigma2: 0\n", "sensing.sigma2", "0");
  expect_error(base + "evaluation:\n  cull_epsilon: 0.5\n", "evaluation.cull_epsilon", "0.5");
  expect_error(base + "evaluation:\n  threads: -1\n", "evaluation.threads", "-1");
  expect_error(base + "sensing:\n  sigma2: abc\n", "sensing.sigma2", "abc");
  expect_error(base + "sensing:\n  sigmaa: 1\n", "sensing.sigmaa", "1");
  expect_error(base + "bogus: 1\n", "bogus", "1");
  expect_error(base + "stealth:\n  mode: sneaky\n", "stealth.mode", "sneaky");
  expect_error(base + "importance:\n  observer: worst\n", "importance.observer", "worst");
  expect_error(base + "importance:\n  initial: 1.5\n", "importance.initial", "1.5");
  expect_error(base + "grid:\n  cell_size: 0.3\n", "grid.cell_size", "0.3");
  expect_error(base + "grid:\n  yaw_bins: 2.5\n", "grid.yaw_bins", "2.5");
  expect_error(base + "grid:\n  lo: [0, 0]\n", "grid.lo", "[0, 0]");
  expect_error(base + "scenario:\n  dt: -0.1\n", "scenario.dt", "-0.1");
  expect_error(base + "scenario:\n  duration: .nan\n", "scenario.duration", ".nan");
  expect_error(base + "scenario:\n  variants: [off, fast]\n", "scenario.variants[1]", "fast");
  expect_error(base + "safety:\n  pitch_min: 1.2\n  pitch_max: 1.0\n", "safety.pitch_max", "1");
  expect_error(base + "safety:\n  barrier_gain: 30\n", "safety.barrier_gain", "30");
  expect_error(base + "reconstruction:\n  fusion:\n    occlusion_min_weight: 0.5\n",
               "reconstruction.fusion.occlusion_min_weight", "0.5");
  expect_error(base + "reconstruction:\n  fusion:\n    occlusion_search: 0\n", "reconstruction.fusion.occlusion_search",
               "0");
  expect_error(base + "reconstruction:\n  fusion:\n    mesh_min_weight: 0\n", "reconstruction.fusion.mesh_min_weight",
               "0");
  expect_error(base + "operator:\n  input:\n    type: circle\n    omega: [1]\n", "operator.input.omega", "[1]");
  expect_error(base + "operator:\n  input:\n    type: replay\n", "operator.input.file", "null");
  expect_error(base + "operator:\n  input:\n    type: waypoints\n    waypoints: [[1,0,0,2.2,0,1], [0,0,0,2.2,0,1]]\n",
               "operator.input.waypoints", "[[1");
  expect_error("drones:\n  initial: [[9, 0, 2.2, 0, 1.0]]\n", "drones.initial", "9");
  expect_error("drones:\n  initial: [[0, 0, 2.2, 0, 0.01]]\n", "drones.initial", "0.01");
  expect_error("scenario:\n  name: x\n", "drones.initial", "null");
}

TEST(Config, OperatorModelsAndTheExperimentAreValidated) {
  const std::string base = kMinimal;
  const ScenarioConfig plain = parse(base);
  EXPECT_FALSE(plain.experiment.enabled);
  EXPECT_EQ(plain.input.kind, InputKind::Zero);
  EXPECT_STREQ(to_string(InputKind::Zero), "none");
  EXPECT_EQ(plain.input.guidance.patrol.view_distance, plain.simulation.coverage.sensing.distance);
  EXPECT_EQ(plain.input.guidance.patrol.pilot.limits.linear, 0.5);
  EXPECT_EQ(plain.input.guidance.patrol.start_time, 600.0);

  const std::string with_scene = base + "reconstruction:\n  enabled: true\n  scene: " +
                                 std::string(STEALTHCOV_SOURCE_DIR) + "/configs/scenes/paper_room.yaml\n";
  const ScenarioConfig experiment = parse(
      with_scene + "experiment:\n  operators: [none, oracle]\n  seeds: [4, 7]\n  snapshots: [0, 300]\n"
                   "operator:\n  max_linear: 0.3\n  guidance:\n    start: 5\n    patch_size: 0.5\n");
  EXPECT_TRUE(experiment.experiment.enabled);
  EXPECT_EQ(experiment.experiment.operators, (std::vector<InputKind>{InputKind::Zero, InputKind::Oracle}));
  EXPECT_EQ(experiment.experiment.seeds, (std::vector<int>{4, 7}));
  EXPECT_EQ(experiment.input.guidance.patrol.start_time, 5.0);
  EXPECT_EQ(experiment.input.guidance.oracle.patch_size, 0.5);
  EXPECT_EQ(experiment.input.guidance.confidence.patch_size, 0.5);
  EXPECT_EQ(experiment.input.guidance.patrol.pilot.limits.linear, 0.3) << "the operator's own limits";

  expect_error(base + "operator:\n  input:\n    type: oracle\n", "operator.input.type", "oracle");
  expect_error(base + "experiment:\n  operators: [none, confidence]\n", "experiment.operators", "confidence");
  expect_error(base + "experiment:\n  operators: [none, psychic]\n", "experiment.operators[1]", "psychic");
  expect_error(base + "experiment:\n  operators: [none]\n  seeds: [1.5]\n", "experiment.seeds[0]", "1.5");
  expect_error(base + "experiment:\n  seeds: [1]\n", "experiment.seeds", "[1]");
  expect_error(base + "experiment:\n  operators: [replay]\n", "experiment.operators", "replay");
  expect_error(base + "experiment:\n  operators: [none]\n  snapshots: [400]\n", "experiment.snapshots[0]", "400");
  expect_error(base + "experiment:\n  operators: [none]\nscenario:\n  variants: [off, exact]\n",
               "experiment.operators", "none");
  expect_error(base + "operator:\n  guidance:\n    improvement: 1.5\n", "operator.guidance.improvement", "1.5");
  expect_error(base + "operator:\n  guidance:\n    patch_size: 0\n", "operator.guidance.patch_size", "0");
  // Found by fuzz_config: a name longer than the file system's limit made the check throw.
  expect_error(base + "reconstruction:\n  scene: " + std::string(300, 'a') + "\n", "reconstruction.scene", "aaaa");
  // Found by fuzz_config: a key that is a list, not a name, was a yaml-cpp exception.
  expect_error(base + "grid: {[1]: 2}\n", "grid.?", "[1]");
}

TEST(Config, ExperimentConditionsAreReconstructionModesEachOnce) {
  const std::string with_scene = std::string(kMinimal) + "reconstruction:\n  enabled: true\n  scene: " +
                                 std::string(STEALTHCOV_SOURCE_DIR) + "/configs/scenes/paper_room.yaml\n";
  const ScenarioConfig one = parse(with_scene + "experiment:\n  operators: [none]\n");
  EXPECT_TRUE(one.experiment.conditions.empty());
  EXPECT_FALSE(to_json(one)["experiment"].contains("conditions")) << "parameters as before the key";

  const ScenarioConfig two = parse(with_scene + "experiment:\n  operators: [none]\n  conditions: [rgb_stereo, depth]\n");
  EXPECT_EQ(two.experiment.conditions, (std::vector<recon::ReconstructionMode>{recon::ReconstructionMode::rgb_stereo,
                                                                                recon::ReconstructionMode::depth}));
  EXPECT_EQ(to_json(two)["experiment"]["conditions"], nlohmann::json::array({"rgb_stereo", "depth"}));

  try {
    parse(with_scene + "experiment:\n  operators: [none]\n  conditions: [depth, stereo]\n");
    ADD_FAILURE() << "accepted the condition 'stereo'";
  } catch (const ConfigError& error) {
    const std::string message = error.what();
    for (const char* part : {"test.yaml", "'experiment.conditions[1]'", "stereo", "depth, rgb_stereo"}) {
      EXPECT_NE(message.find(part), std::string::npos) << message;
    }
  }
  expect_error(with_scene + "experiment:\n  operators: [none]\n  conditions: [depth, depth]\n",
               "experiment.conditions[1]", "twice");
  EXPECT_TRUE(parse(with_scene + "experiment:\n  operators: [none]\n  conditions: []\n").experiment.conditions.empty());
  EXPECT_TRUE(parse(with_scene + "experiment:\n  operators: [none]\n  conditions: [depth]\n", {{"experiment.conditions", "[]"}})
                  .experiment.conditions.empty())
      << "--set experiment.conditions=[] turns a file's conditions off";
  expect_error(with_scene + "experiment:\n  operators: [none]\n  conditions: depth\n", "experiment.conditions", "depth");
  expect_error(with_scene + "experiment:\n  conditions: [depth]\n", "experiment.conditions", "needs experiment.operators");
  expect_error(std::string(kMinimal) + "experiment:\n  operators: [none]\n  conditions: [depth]\n",
               "experiment.conditions", "reconstruction.enabled");
}

// stealth.mode is the one mode of a run, short for scenario.variants: [mode]; a file that gave
// both would run variants and report a mode that never ran.
TEST(Config, TheStealthModeIsTheModeThatRuns) {
  EXPECT_EQ(parse(std::string(kMinimal) + "stealth:\n  mode: paper\n").variants,
            std::vector<core::StealthMode>{core::StealthMode::Paper});
  EXPECT_EQ(parse(kMinimal, {parse_override("stealth.mode=off")}).variants,
            std::vector<core::StealthMode>{core::StealthMode::Off});
  expect_error(kMinimal, "stealth.mode", "paper",
               {parse_override("scenario.variants=[off, exact]"), parse_override("stealth.mode=paper")});
  const nlohmann::json parameters = to_json(parse(std::string(kMinimal) + "stealth:\n  mode: off\n"));
  EXPECT_EQ(parameters["scenario"]["variants"], nlohmann::json::array({"off"}));
  EXPECT_FALSE(parameters["stealth"].contains("mode")) << "the modes run are scenario.variants";
}

// A scenario that sets keys of every section away from their defaults.
std::string rich_scenario() {
  return std::string(kMinimal) +
         "scenario: {name: rich, duration: 120, dt: 0.1, variants: [off, paper]}\n"
         "grid: {cell_size: 0.4, yaw_bins: 7, pitch_bins: 3, pitch_range: [0.2, 1.5]}\n"
         "sensing: {D: 1.2, sigma3: 0.25}\n"
         "importance: {observer: paper_literal, initial: 0.8}\n"
         "performance: {gamma: 0.001, slack_weight: 100}\n"
         "safety: {pitch_min: 0.2, barrier_gain: 2}\n"
         "stealth: {basis: delete_column, deleted_column: 1, restoration_iterations: 5}\n"
         "operator: {max_linear: 0.3, input: {type: circle, omega: 0.1, angular_rate: [0.01, 0]},"
         " guidance: {patch_size: 0.5, view_distance: 1.1, position_gain: 0.7}}\n"
         "evaluation: {threads: 2, culling: false, float_lanes: true}\n"
         "output: {record_every: 4, plots: false}\n"
         "reconstruction: {enabled: true, mode: rgb_stereo, scene: " + std::string(STEALTHCOV_SOURCE_DIR) +
         "/configs/scenes/paper_room.yaml, camera: {width: 64, height: 48}, noise: {seed: 9},"
         " fusion: {voxel: 0.03, truncation: 0.09, reject_occluded: true, occlusion_min_weight: 5, mesh_min_weight: 3}, stereo: {noise_sigma: 1.5, keyframe: {rotation_deg: 7.5},"
         " pairs: {max_rotation_deg: 30, sources: 1}, sgbm: {block_size: 7}, consistency: 0.05}}\n";
}

// Equal but for the rounding of degrees to radians and back.
void expect_same_parameters(const nlohmann::json& actual, const nlohmann::json& expected, const std::string& path) {
  if (expected.is_number_float()) {
    ASSERT_TRUE(actual.is_number()) << path;
    EXPECT_NEAR(actual.get<double>(), expected.get<double>(), 1e-12 * std::max(1.0, std::abs(expected.get<double>())))
        << path;
    return;
  }
  if (!expected.is_structured()) {
    EXPECT_EQ(actual, expected) << path;
    return;
  }
  ASSERT_EQ(actual.type(), expected.type()) << path;
  ASSERT_EQ(actual.size(), expected.size()) << path << ": " << actual.dump() << " vs " << expected.dump();
  if (expected.is_array()) {
    for (std::size_t k = 0; k < expected.size(); ++k) {
      expect_same_parameters(actual[k], expected[k], path + "[" + std::to_string(k) + "]");
    }
    return;
  }
  for (const auto& [key, value] : expected.items()) {
    ASSERT_TRUE(actual.contains(key)) << path << "." << key;
    expect_same_parameters(actual[key], value, path + "." + key);
  }
}

// summary.json's parameters hold every key as the table writes it; read back (as JSON, the
// `step` request's form) they give the same scenario, so no key is written in another unit or
// under another name than it is read.
TEST(Config, ParametersReadBackToTheSameScenario) {
  const ScenarioConfig config = parse(rich_scenario());
  EXPECT_NEAR(config.reconstruction.stereo.keyframes.min_rotation, 7.5 * std::numbers::pi / 180.0, 1e-15);
  EXPECT_EQ(config.input.guidance.confidence.patch_size, 0.5);
  const nlohmann::json parameters = to_json(config);
  EXPECT_NEAR(parameters["reconstruction"]["stereo"]["keyframe"]["rotation_deg"].get<double>(), 7.5, 1e-12);
  EXPECT_EQ(parameters["operator"]["input"]["omega"].get<double>(), 0.1);
  EXPECT_FALSE(parameters["operator"]["input"].contains("value")) << "a key of another input type";
  const ScenarioConfig again = parse_scenario_json(parameters, "parameters", ".");
  expect_same_parameters(to_json(again), parameters, "");
  EXPECT_EQ(again.variants, config.variants);
  EXPECT_EQ(again.input.guidance.patrol.view_distance, 1.1);

  // The defaults too, where view_distance comes from sensing.D.
  const nlohmann::json defaults = to_json(parse(kMinimal));
  EXPECT_EQ(defaults["operator"]["guidance"]["view_distance"], defaults["sensing"]["D"]);
  expect_same_parameters(to_json(parse_scenario_json(defaults, "defaults", ".")), defaults, "");
}

TEST(Config, EveryShippedConfigLoadsAndReadsBack) {
  int configs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(STEALTHCOV_SOURCE_DIR) + "/configs")) {
    if (entry.path().extension() != ".yaml") continue;
    ++configs;
    const ScenarioConfig config = load_scenario(entry.path());
    const nlohmann::json parameters = to_json(config);
    expect_same_parameters(to_json(parse_scenario_json(parameters, "parameters", ".")), parameters,
                           entry.path().filename().string());
  }
  EXPECT_GE(configs, 4);
}

// The step request's config is read as JSON by the same table, with the same messages; JSON's
// types are kept (a string is no number).
TEST(Config, JsonIsReadByTheSameKeysAndMessages) {
  const nlohmann::json drones = {{"initial", {{1.0, 0.0, 2.2, 0.0, 1.2}}}};
  const auto expect_json_error = [&](nlohmann::json config, const std::string& key, const std::string& value) {
    config["drones"] = drones;
    try {
      parse_scenario_json(config, "state.json", ".");
      ADD_FAILURE() << "accepted " << config.dump();
    } catch (const ConfigError& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find("state.json: key '" + key + "'"), std::string::npos) << message;
      EXPECT_NE(message.find("(value: " + value + ")"), std::string::npos) << message;
    }
  };
  expect_json_error({{"grid", {{"cell_size", "0.4"}}}}, "grid.cell_size", "\"0.4\"");
  expect_json_error({{"grid", {{"cell_size", 0.3}}}}, "grid.cell_size", "0.3");
  expect_json_error({{"sensing", {{"sigmaa", 1}}}}, "sensing.sigmaa", "1");
  expect_json_error({{"stealth", {{"basis", "qr"}}}}, "stealth.basis", "\"qr\"");
  expect_json_error({{"evaluation", {{"culling", 1}}}}, "evaluation.culling", "1");
  expect_json_error({{"grid", 3}}, "grid", "3");
  const ScenarioConfig config =
      parse_scenario_json({{"drones", drones}, {"grid", {{"cell_size", 0.4}}}, {"stealth", {{"mode", "off"}}}},
                          "state.json", ".");
  EXPECT_EQ(config.simulation.grid.cell_size, 0.4);
  EXPECT_EQ(config.variants, std::vector<core::StealthMode>{core::StealthMode::Off});
}

// The ROS 2 bridge changes no figure: off by default and then absent from the parameters, so that
// runs from before the key keep theirs.
TEST(Config, Ros2BridgeIsOffUnlessEnabledAndEntersTheParametersOnlyWhenOn) {
  const ScenarioConfig plain = parse(kMinimal);
  EXPECT_FALSE(plain.ros2_bridge);
  EXPECT_FALSE(to_json(plain).contains("ros2"));
  const ScenarioConfig on = parse(kMinimal, {parse_override("ros2.enabled=true")});
  EXPECT_TRUE(on.ros2_bridge);
  EXPECT_EQ(to_json(on)["ros2"]["enabled"], true);
  EXPECT_TRUE(parse_scenario_json(to_json(on), "parameters", ".").ros2_bridge);
  expect_error(std::string(kMinimal) + "ros2:\n  enabled: 1\n", "ros2.enabled", "1");
  expect_error(std::string(kMinimal) + "ros2:\n  domain: 3\n", "ros2.domain", "3");
}

// Discovery changes no figure either: this machine only by default, and in the parameters only
// when the subnet is asked for.
TEST(Config, Ros2DiscoveryIsLocalhostUnlessSubnetIsAsked) {
  const ScenarioConfig plain = parse(kMinimal, {parse_override("ros2.enabled=true")});
  EXPECT_EQ(plain.ros2_discovery, Ros2Discovery::Localhost);
  EXPECT_FALSE(to_json(plain)["ros2"].contains("discovery"));
  const ScenarioConfig subnet =
      parse(kMinimal, {parse_override("ros2.enabled=true"), parse_override("ros2.discovery=subnet")});
  EXPECT_EQ(subnet.ros2_discovery, Ros2Discovery::Subnet);
  EXPECT_EQ(to_json(subnet)["ros2"]["discovery"], "subnet");
  EXPECT_EQ(parse_scenario_json(to_json(subnet), "parameters", ".").ros2_discovery, Ros2Discovery::Subnet);
  expect_error(std::string(kMinimal) + "ros2:\n  discovery: LAN\n", "ros2.discovery", "LAN");
}

// The README's "Configuration keys" table is `stealthcov keys`; this fails until it is pasted in
// after a key changes.
TEST(Config, ReadmeTableIsTheKeyTable) {
  std::ifstream in(std::string(STEALTHCOV_SOURCE_DIR) + "/README.md");
  ASSERT_TRUE(in) << "README.md not found";
  std::string readme_table, line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) in_section = line == "## Configuration keys";
    if (in_section && line.rfind("|", 0) == 0) readme_table += line + "\n";
  }
  const std::string table = configuration_keys_markdown();
  EXPECT_TRUE(readme_table == table) << "paste the output of `stealthcov keys` into README.md:\n" << table;
}

TEST(Config, KeyTableHasOneRowPerKeyWithItsDefault) {
  const std::string table = configuration_keys_markdown();
  EXPECT_NE(table.find("| `grid.cell_size` | 0.2 | > 0 | Δq |\n"), std::string::npos) << table;
  EXPECT_NE(table.find("| `safety.pitch_max` | π/2 | (0, π/2] |"), std::string::npos) << table;
  EXPECT_NE(table.find("| `stealth.penalty_weight` | 1e6 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| `reconstruction.stereo.keyframe.rotation_deg` | 5 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| `scenario.variants` | `[exact]` |"), std::string::npos) << table;
  // Every key the parameters hold has its row.
  const std::function<void(const nlohmann::json&, const std::string&)> each_key = [&](const nlohmann::json& node,
                                                                                     const std::string& path) {
    if (!node.is_object()) {
      EXPECT_NE(table.find("| `" + path + "` |"), std::string::npos) << path;
      return;
    }
    for (const auto& [key, value] : node.items()) each_key(value, path.empty() ? key : path + "." + key);
  };
  each_key(to_json(parse(rich_scenario())), "");
}

TEST(Config, LoadScenarioNamesTheFile) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stealthcov_config_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "broken.yaml";
  std::ofstream(file) << "grid: [1, 2\n";
  try {
    load_scenario(file);
    ADD_FAILURE() << "accepted invalid YAML";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("broken.yaml"), std::string::npos);
  }
  EXPECT_THROW(load_scenario(dir / "missing.yaml"), ConfigError);
}

TEST(CommandCsv, ReadsRowsAndRejectsBadOnes) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stealthcov_config_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path good = dir / "good.csv";
  std::ofstream(good) << "t,vx,vy,vz,wh,wv\n0,0.1,0,0,0,0\n0.5,0,0.2,0,0,0.01\n";
  const std::vector<sim::HumanCommand> rows = read_command_csv(good);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(rows[1].time, 0.5);
  EXPECT_DOUBLE_EQ(rows[1].value[4], 0.01);
  const std::pair<const char*, const char*> bad_files[] = {
      {"t,vx,vy,vz,wh,wv\n0,0.1,0,0,0\n", "bad.csv:2"},
      {"t,vx,vy,vz,wh,wv\n0,x,0,0,0,0\n", "bad.csv:2"},
      {"t,vx,vy,vz,wh,wv\n1,0,0,0,0,0\n0,0,0,0,0,0\n", "bad.csv:3"},
      {"t,vx,vy,vz,wh,wv\n0,nan,0,0,0,0\n", "bad.csv:2"}};
  for (const auto& [content, where] : bad_files) {
    const std::filesystem::path file = dir / "bad.csv";
    std::ofstream(file) << content;
    try {
      read_command_csv(file);
      ADD_FAILURE() << "accepted: " << content;
    } catch (const ConfigError& error) {
      EXPECT_NE(std::string(error.what()).find(where), std::string::npos) << error.what();
    }
  }
}

// A killed recording ends in part of a row: the rows before it replay, and a cut row is not
// mistaken for a bad one anywhere else in the file.
TEST(CommandCsv, IgnoresACutLastLineOnly) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stealthcov_config_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "killed.csv";
  const std::string rows = "t,vx,vy,vz,wh,wv\n0,0.1,0,0,0,0\n0.5,0,0.2,0,0,0.01\n";
  for (const std::string cut : {"1.0,0.3", "1.0,0.3,0,0,0,", "1.0,0.3,0,0,0,0.0x"}) {
    std::ofstream(file, std::ios::trunc) << rows << cut;
    const std::vector<sim::HumanCommand> commands = read_command_csv(file);
    ASSERT_EQ(commands.size(), 2u) << cut;
    EXPECT_DOUBLE_EQ(commands[1].value[1], 0.2);
    std::ofstream(file, std::ios::trunc) << rows << cut << "\n";
    EXPECT_THROW(read_command_csv(file), ConfigError) << "a whole bad last row is an error: " << cut;
  }
  // A hand-written file without the final newline keeps its last row.
  std::ofstream(file, std::ios::trunc) << rows << "1.0,0.3,0,0,0,0";
  EXPECT_EQ(read_command_csv(file).size(), 3u);
  // The header alone (a live mission killed before any command) is no command at all.
  std::ofstream(file, std::ios::trunc) << "t,vx,vy,vz,wh,wv\n";
  EXPECT_TRUE(read_command_csv(file).empty());
}

}  // namespace
}  // namespace stealthcov::io
