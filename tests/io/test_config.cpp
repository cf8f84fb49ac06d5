#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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
  EXPECT_EQ(sim.mode, core::StealthMode::Exact);
  ASSERT_EQ(config.variants.size(), 1u);
  EXPECT_EQ(sim.initial_poses.size(), 2u);
}

TEST(Config, OverridesReachEveryKeyWithTheSameValidation) {
  const ScenarioConfig config = parse(kMinimal, {parse_override("grid.cell_size=0.4"),
                                                 parse_override("scenario.variants=[off, exact]"),
                                                 parse_override("stealth.mode=paper"),
                                                 parse_override("operator.input.type=circle"),
                                                 parse_override("operator.input.omega=0.1")});
  EXPECT_DOUBLE_EQ(config.simulation.grid.cell_size, 0.4);
  ASSERT_EQ(config.variants.size(), 2u);
  EXPECT_EQ(config.variants[1], core::StealthMode::Exact);
  EXPECT_EQ(config.simulation.mode, core::StealthMode::Paper);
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

}  // namespace
}  // namespace stealthcov::io
