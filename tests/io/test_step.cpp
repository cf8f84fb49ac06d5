#include <gtest/gtest.h>

#include <bit>
#include <filesystem>
#include <fstream>

#include "stealthcov/core/coverage.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/io/step_io.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::io {
namespace {

using nlohmann::json;

json small_request() {
  return {{"drones", {{1.0, 0.0, 2.2, 0.0, 1.2}, {-1.0, 0.5, 2.3, 2.5, 1.0}, {0.0, -1.0, 2.1, -2.0, 1.4}}},
          {"u_h", {0.1, 0.0, 0.0, 0.02, -0.01}},
          {"phi", 0.6},
          {"config", {{"grid", {{"lo", {-2, -2, 0.4}}, {"hi", {2, 2, 1.2}}, {"cell_size", 0.4},
                                {"yaw_bins", 7}, {"pitch_bins", 3}}},
                      {"performance", {{"gamma", 0.01}}}}}};
}

TEST(Step, ReportsTheEvaluationAndAnInputPerMode) {
  const json out = evaluate_step(small_request(), "state.json", ".");
  EXPECT_EQ(out["m"].get<long>(), 10 * 10 * 2 * 21);
  EXPECT_NEAR(out["J"].get<double>(), 0.6, 1e-6);
  ASSERT_EQ(out["drones"].size(), 3u);
  long cells = 0;
  for (const json& drone : out["drones"]) cells += drone["cells"].get<long>();
  EXPECT_EQ(cells, out["m"].get<long>());
  for (const char* mode : {"off", "paper", "exact"}) {
    ASSERT_EQ(out["u"][mode].size(), 3u) << mode;
    EXPECT_EQ(out["status"][mode]["outcome"], "optimal") << mode;
    // Under stealth the mean total input is the operator's command.
    double mean_vx = 0.0;
    for (const json& u : out["u"][mode]) mean_vx += u[0].get<double>() / 3.0;
    if (std::string(mode) != "off") {
      EXPECT_NEAR(mean_vx, 0.1, 1e-12) << mode;
    }
  }
  EXPECT_EQ(out.dump().find("null"), std::string::npos) << "no NaN (null) anywhere";
}

TEST(Step, ReadsPhiFromALittleEndianFloat64File) {
  json request = small_request();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stealthcov_step_test";
  std::filesystem::create_directories(dir);
  const long m = 10 * 10 * 2 * 21;
  {
    std::ofstream file(dir / "phi.bin", std::ios::binary);
    for (long j = 0; j < m; ++j) {
      const double value = j % 2 ? 0.25 : 0.75;
      const auto bits = std::bit_cast<std::uint64_t>(value);
      for (int b = 0; b < 8; ++b) file.put(static_cast<char>((bits >> (8 * b)) & 0xff));
    }
  }
  request["phi"] = {{"file", "phi.bin"}};
  const json out = evaluate_step(request, "state.json", dir);
  EXPECT_NEAR(out["J"].get<double>(), 0.5, 1e-9);

  std::ofstream(dir / "short.bin", std::ios::binary) << "12345678";
  request["phi"] = {{"file", "short.bin"}};
  try {
    evaluate_step(request, "state.json", dir);
    ADD_FAILURE() << "accepted a φ file of the wrong size";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("phi.file"), std::string::npos) << error.what();
  }
}

TEST(Step, BadStatesNameTheKey) {
  const std::pair<const char*, json> cases[] = {
      {"u_h", {{"u_h", {1, 2}}}},
      {"drones[1]", {{"drones", {{0, 0, 2.2, 0, 1}, {0, 0, 2.2, 0}}}}},
      {"phi", {{"phi", 2.0}}},
      {"phi", {{"phi", {{"path", "x"}}}}},
      {"extra", {{"extra", 1}}},
      {"sensing.D", {{"config", {{"sensing", {{"D", -1}}}}}}},
      {"drones.initial", {{"drones", {{0, 0, 9.0, 0, 1}}}}},
  };
  for (const auto& [key, change] : cases) {
    json request = small_request();
    for (const auto& [k, v] : change.items()) request[k] = v;
    try {
      evaluate_step(request, "state.json", ".");
      ADD_FAILURE() << "accepted a bad '" << key << "'";
    } catch (const ConfigError& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find("state.json"), std::string::npos) << message;
      EXPECT_NE(message.find(std::string("'") + key), std::string::npos) << message;
    }
  }
}

// `stealthcov step` on the state of step k of a run (the drones, the virtual drone, φ and the
// operator's command) gives the decision of step k: the inputs, u_h' and the status. It is the
// same computation (sim::ControlStep) on the same data, so the state's figures and the gated
// command are bitwise equal; the inputs are not: the run's QPs are warm-started from step k − 1
// and the step command's are cold, the two active-set paths round differently, and the command
// weight w_h = 1e6 in the Hessian magnifies that rounding to about 3e−12 (with cold starts in
// the run too they agree to 1e−12). Hence 1e−11, and the iteration counts are not compared.
TEST(Step, GivesTheDecisionOfTheRunsStepFromItsState) {
  json config = small_request()["config"];
  config["drones"] = {{"initial", small_request()["drones"]}};
  // Beyond the limits: saturated, and into the z floor and the gimbal floor at times, so that
  // the QP chooses the applied command on some steps.
  const Vector5 command = (Vector5() << 0.7, -0.2, -0.3, 0.1, -0.2).finished();
  for (core::StealthMode mode : {core::StealthMode::Off, core::StealthMode::Paper, core::StealthMode::Exact}) {
    ScenarioConfig scenario = parse_scenario_json(config, "test", ".");
    scenario.simulation.mode = mode;
    sim::Simulation simulation(scenario.simulation, std::make_unique<sim::ConstantInput>(command));
    int clipped = 0;
    for (int k = 0; k < 40; ++k) {
      const std::vector<double> phi(simulation.importance().values.begin(), simulation.importance().values.end());
      const sim::StepRecord& r = simulation.step();
      if (k % 3 != 0) continue;
      json drones = json::array();
      for (Index i = 0; i < 3; ++i) {
        const Vector5 pose = r.state.segment<5>(5 * i);
        drones.push_back(std::vector<double>(pose.data(), pose.data() + 5));
      }
      const core::VirtualDrone& v = r.virtual_drone;
      const json request = {{"drones", drones},
                            {"u_h", std::vector<double>(command.data(), command.data() + 5)},
                            {"virtual_drone", {v.position.x(), v.position.y(), v.position.z(), v.yaw, v.pitch}},
                            {"config", small_request()["config"]}};
      const json out = evaluate_step(request, "state.json", ".", phi);
      const std::string name = to_string(mode);
      SCOPED_TRACE(name + ", step " + std::to_string(k));
      EXPECT_EQ(out["J"].get<double>(), r.cost);
      for (int c = 0; c < 5; ++c) EXPECT_EQ(out["u_h"][static_cast<std::size_t>(c)].get<double>(), r.human_command[c]);
      const json& status = out["status"][name];
      EXPECT_EQ(status["outcome"], core::to_string(r.decision.outcome));
      EXPECT_EQ(status["qp_status"], qp::to_string(r.decision.qp_status));
      EXPECT_EQ(status["human_clipped"].get<bool>(), r.decision.human_clipped);
      EXPECT_EQ(status["orientation_rank"].get<int>(), r.decision.orientation_rank);
      for (int c = 0; c < 5; ++c) EXPECT_NEAR(status["u_h_applied"][static_cast<std::size_t>(c)].get<double>(), r.u_h_applied[c], 1e-11);
      const Vector total = r.decision.total_input();
      for (Index i = 0; i < 3; ++i) {
        for (int c = 0; c < 5; ++c) EXPECT_NEAR(out["u"][name][static_cast<std::size_t>(i)][static_cast<std::size_t>(c)].get<double>(),
                      total[5 * i + c], 1e-11);
      }
      clipped += r.decision.human_clipped;
    }
    EXPECT_GT(clipped, 0) << "some compared steps have the QP choose the command";
  }
}

}  // namespace
}  // namespace stealthcov::io
