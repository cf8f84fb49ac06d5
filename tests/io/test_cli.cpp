// Runs the real program on small scenarios and checks what it writes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

struct Result {
  int status;
  std::string output;
};

Result run(const std::string& arguments) {
  const std::string command = std::string(STEALTHCOV_BINARY) + " " + arguments + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, output};
}

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// One folder per test: CTest runs them in parallel.
fs::path scratch() {
  const fs::path dir = fs::temp_directory_path() /
                       ("stealthcov_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(Cli, RunWritesTimeSeriesSummaryAndPlots) {
  const fs::path dir = scratch();
  const Result result = run("run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_circle.yaml --out " +
                            (dir / "out").string() +
                            " --set scenario.duration=2 --set grid.cell_size=0.4"
                            " --set grid.yaw_bins=7 --set grid.pitch_bins=3");
  ASSERT_EQ(result.status, 0) << result.output;
  const nlohmann::json summary = nlohmann::json::parse(read(dir / "out/summary.json"));
  for (const char* variant : {"off", "paper", "exact"}) {
    const nlohmann::json& figures = summary["runs"][variant];
    EXPECT_EQ(figures["steps"], 40) << variant;
    for (const char* key : {"wall_s", "max_pos_dev_m", "max_axis_dev_rad", "max_axis_drift_rad",
                            "relaxed_steps", "fallback_steps", "final_J"}) {
      EXPECT_TRUE(figures.contains(key) && figures[key].is_number()) << variant << " " << key;
    }
  }
  EXPECT_EQ(summary["parameters"]["grid"]["cell_size"], 0.4);
  const std::string csv = read(dir / "out/timeseries.csv");
  EXPECT_EQ(csv.rfind("variant,t,J,", 0), 0u);
  long rows = 0;
  for (char c : csv) rows += c == '\n';
  EXPECT_EQ(rows, 1 + 3 * 40);
  EXPECT_EQ(csv.find("nan"), std::string::npos);
  for (const char* plot : {"path_xy.svg", "deviation.svg", "axis_drift.svg", "cost.svg"}) {
    const std::string svg = read(dir / "out" / plot);
    EXPECT_NE(svg.find("<svg"), std::string::npos) << plot;
    EXPECT_EQ(svg.find("nan"), std::string::npos) << plot;
  }
}

TEST(Cli, BadOverrideNamesTheKeyAndWritesNothing) {
  const fs::path dir = scratch();
  const Result result = run("run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_circle.yaml --out " +
                            (dir / "out").string() + " --set sensing.sigma3=-1");
  EXPECT_EQ(result.status, 2);
  EXPECT_NE(result.output.find("sensing.sigma3"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("-1"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(Cli, ReplayOfAMissingFileFailsBeforeAnyOutput) {
  const fs::path dir = scratch();
  const Result result = run("run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_circle.yaml --out " +
                            (dir / "out").string() + " --set operator.input.type=replay" +
                            " --set operator.input.file=" + (dir / "missing.csv").string());
  EXPECT_EQ(result.status, 2);
  EXPECT_NE(result.output.find("missing.csv"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(Cli, StepPrintsJson) {
  const fs::path dir = scratch();
  std::ofstream(dir / "state.json") << R"({"drones": [[1, 0, 2.2, 0, 1.2], [-1, 0, 2.2, 3, 1.0]],
    "u_h": [0, 0.1, 0, 0, 0], "phi": 1.0,
    "config": {"grid": {"cell_size": 0.4, "yaw_bins": 7, "pitch_bins": 3}}})";
  const Result result = run("step " + (dir / "state.json").string());
  ASSERT_EQ(result.status, 0) << result.output;
  const nlohmann::json out = nlohmann::json::parse(result.output);
  EXPECT_EQ(out["m"], 20 * 20 * 2 * 21);
  EXPECT_TRUE(out["u"].contains("exact"));
  std::ofstream(dir / "bad.json") << R"({"drones": [[1, 0, 2.2, 0, 1.2]], "u_h": [0, "x", 0, 0, 0]})";
  const Result bad = run("step " + (dir / "bad.json").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("'u_h'"), std::string::npos) << bad.output;
}

}  // namespace
