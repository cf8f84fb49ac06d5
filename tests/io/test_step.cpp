#include <gtest/gtest.h>

#include <bit>
#include <filesystem>
#include <fstream>

#include "stealthcov/core/coverage.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/io/step_io.hpp"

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

}  // namespace
}  // namespace stealthcov::io
