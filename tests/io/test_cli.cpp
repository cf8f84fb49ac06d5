// Runs the real program on small scenarios and checks what it writes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "../support/run_program.hpp"
#include "../support/short_room.hpp"

namespace {

namespace fs = std::filesystem;

struct Result {
  int status;
  std::string output;
};

Result run(const std::string& arguments) {
  Result result;
  result.status = stealthcov::test_support::run_program(arguments, result.output);
  return result;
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

// summarize recomputes from the rows what they determine: on a finished run the same counts as
// the run's own summary (and the maxima over the rows, which exclude the state after the last
// step); on a run cut mid-row, as a kill leaves it, the figures of the whole rows.
TEST(Cli, SummarizeRebuildsTheFiguresFromTheTimeSeries) {
  const fs::path dir = scratch();
  const fs::path out = dir / "out";
  const Result result = run("run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_circle.yaml --out " +
                            out.string() +
                            " --set scenario.duration=2 --set grid.cell_size=0.4 --set grid.yaw_bins=7"
                            " --set grid.pitch_bins=3 --set output.plots=false"
                            " --set 'operator.input={type: constant, value: [0.6, 0, 0, 0, 0]}'");
  ASSERT_EQ(result.status, 0) << result.output;
  const nlohmann::json original = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_TRUE(original["finished"].get<bool>());

  const Result summarized = run("summarize " + out.string());
  ASSERT_EQ(summarized.status, 0) << summarized.output;
  const nlohmann::json rebuilt = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(rebuilt["parameters"], original["parameters"]);
  for (const char* variant : {"off", "paper", "exact"}) {
    const nlohmann::json& a = original["runs"][variant];
    const nlohmann::json& b = rebuilt["runs"][variant];
    for (const char* key : {"steps", "relaxed_steps", "fallback_steps", "slack_active_steps", "human_clipped_steps",
                            "axis_reseated_steps", "max_axis_reseat_rad", "deadman_steps", "degenerate_axis_steps", "initial_J", "max_kkt_residual",
                            "mean_qp_iterations", "max_slack", "inside_flight_field",
                            "wall_s", "final_J"}) {  // the last two kept from the finished summary
      EXPECT_EQ(b[key], a[key]) << variant << " " << key;
    }
    EXPECT_GT(b["max_pos_dev_m"].get<double>(), 0.0) << variant;  // the operator moved the virtual drone
    for (const char* key : {"max_pos_dev_m", "max_axis_dev_rad", "max_axis_drift_rad"}) {
      EXPECT_LE(b[key].get<double>(), a[key].get<double>()) << variant << " " << key;
    }
  }

  // Killed: the start's summary and a time series cut in the middle of a row of `paper`.
  nlohmann::json started = original;
  started.erase("runs");
  started["finished"] = false;
  std::ofstream(out / "summary.json") << started.dump();
  const std::string csv = read(out / "timeseries.csv");
  const std::size_t row_start = csv.find("\npaper,") + 1;
  const std::size_t cut = csv.find("\npaper,", csv.find("\npaper,", row_start) + 1) + 30;  // inside the third row
  std::ofstream(out / "timeseries.csv", std::ios::trunc) << csv.substr(0, cut);
  const Result killed = run("summarize " + out.string());
  ASSERT_EQ(killed.status, 0) << killed.output;
  EXPECT_NE(killed.output.find("cut"), std::string::npos) << killed.output;
  EXPECT_NE(killed.output.find("runs.paper.wall_s"), std::string::npos) << killed.output;
  const nlohmann::json partial = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_FALSE(partial["finished"].get<bool>());
  EXPECT_EQ(partial["runs"]["off"]["steps"], 40);
  EXPECT_EQ(partial["runs"]["paper"]["steps"], 2);
  EXPECT_FALSE(partial["runs"].contains("exact"));
  EXPECT_TRUE(partial["runs"]["paper"]["wall_s"].is_null());
  EXPECT_EQ(partial["runs"]["off"]["initial_J"], original["runs"]["off"]["initial_J"]);

  // A time series recorded before the axis_reseat column: the rest is rebuilt, those two are missing.
  std::string without_reseat;
  for (std::size_t start = 0, end; (end = csv.find('\n', start)) != std::string::npos; start = end + 1) {
    without_reseat += csv.substr(start, csv.rfind(',', end) - start) + "\n";
  }
  ASSERT_EQ(without_reseat.find("axis_reseat"), std::string::npos);
  std::ofstream(out / "timeseries.csv", std::ios::trunc) << without_reseat;
  std::ofstream(out / "summary.json", std::ios::trunc) << started.dump();
  const Result older = run("summarize " + out.string());
  ASSERT_EQ(older.status, 0) << older.output;
  EXPECT_NE(older.output.find("runs.exact.axis_reseated_steps"), std::string::npos) << older.output;
  const nlohmann::json older_summary = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(older_summary["runs"]["exact"]["steps"], original["runs"]["exact"]["steps"]);
  EXPECT_TRUE(older_summary["runs"]["exact"]["max_axis_reseat_rad"].is_null());
}

// The scaling study on its smallest cases: one room near 1e5 cells, swarms of 1 and 2 drones;
// the JSON has them without a reference, and the figure has one panel per sweep.
TEST(Cli, BenchSweepWritesTheScalingStudy) {
  const fs::path dir = scratch();
  const Result result = run("bench --sweep rooms,swarms --max-cells 150000 --max-drones 2 --threads 1 --out " +
                            (dir / "sweep").string());
  ASSERT_EQ(result.status, 0) << result.output;
  const nlohmann::json sweep = nlohmann::json::parse(read(dir / "sweep/bench_sweep.json"));
  const nlohmann::json& cases = sweep["cases"];
  ASSERT_EQ(cases.size(), 3u) << cases.dump();
  EXPECT_NEAR(cases[0]["m"].get<double>(), 1e5, 0.15e5);
  EXPECT_EQ(cases[0]["n"], 3);
  EXPECT_EQ(cases[1]["n"], 1);
  EXPECT_EQ(cases[2]["n"], 2);
  EXPECT_EQ(cases[1]["m"], 672000);
  EXPECT_EQ(cases[2]["m"], 672000);
  for (const nlohmann::json& c : cases) {
    EXPECT_TRUE(c["reference_ms_median"].is_null()) << c.dump();
    EXPECT_TRUE(c["speedup"].is_null()) << c.dump();
    EXPECT_GT(c["step_ms_median"].get<double>(), 0.0);
    // The pass's work: cell_pass sweeps every cell of the active positions, each active position
    // is summed over its padded bins at least once, every owner was a viewer folded in, and a lone
    // drone is the one viewer and owner of every position it sees (no partition to count).
    const nlohmann::json& bins = c["bins_per_step"];
    const double m = c["m"].get<double>();
    EXPECT_NEAR(bins["passed"].get<double>(), c["active_position_fraction"].get<double>() * m, 0.5) << c.dump();
    EXPECT_GT(bins["passed"].get<double>(), 0.0) << c.dump();
    EXPECT_GE(bins["summed"].get<double>(), bins["passed"].get<double>()) << c.dump();
    EXPECT_GE(bins["folded"].get<double>(), bins["summed"].get<double>()) << c.dump();
    if (c["n"] == 1) {
      EXPECT_EQ(bins["folded"], bins["summed"]) << c.dump();
      EXPECT_EQ(bins["counted"], 0) << c.dump();
    }
  }
  const std::string svg = read(dir / "sweep/bench_sweep.svg");
  std::size_t panels = 0;
  for (std::size_t at = svg.find("class=\"plot-area\""); at != std::string::npos;
       at = svg.find("class=\"plot-area\"", at + 1)) {
    ++panels;
  }
  EXPECT_EQ(panels, 2u);
  EXPECT_EQ(result.output.find("nan"), std::string::npos) << result.output;

  const Result unknown = run("bench --sweep planets --out " + (dir / "unknown").string());
  EXPECT_EQ(unknown.status, 2);
  EXPECT_NE(unknown.output.find("unknown sweep 'planets' (known: rooms, swarms)"), std::string::npos) << unknown.output;
  EXPECT_FALSE(fs::exists(dir / "unknown"));
}

// `score` on a run's mesh.ply gives the figures of the run's final evaluation, to the bit: the same
// model (PLY keeps float32 vertices and the triangle order), scored by the same code.
TEST(Cli, ScoreOfARunsMeshIsItsFinalEvaluation) {
  const fs::path dir = scratch();
  std::ofstream(dir / "room.yaml")
      << stealthcov::test_support::short_room_scenario(std::string(STEALTHCOV_SOURCE_DIR) + "/configs/scenes/paper_room.yaml", 3);
  const std::string config = (dir / "room.yaml").string();
  const Result ran = run("run " + config + " --out " + (dir / "out").string());
  ASSERT_EQ(ran.status, 0) << ran.output;
  const nlohmann::json summary = nlohmann::json::parse(read(dir / "out/summary.json"))["reconstruction"];

  const Result scored = run("score " + config + " " + (dir / "out/mesh.ply").string());
  ASSERT_EQ(scored.status, 0) << scored.output;
  const nlohmann::json figures = nlohmann::json::parse(scored.output);
  ASSERT_GT(figures["f_score_5cm"].get<double>(), 0.0);
  for (const auto& [key, value] : figures.items()) EXPECT_EQ(value, summary[key]) << key;
  EXPECT_EQ(figures.size(), 14u);

  const Result off = run("score " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_circle.yaml " +
                         (dir / "out/mesh.ply").string());
  EXPECT_EQ(off.status, 2);
  EXPECT_NE(off.output.find("reconstruction.enabled"), std::string::npos) << off.output;
  const Result not_a_mesh = run("score " + config + " " + config);
  EXPECT_EQ(not_a_mesh.status, 2);
  EXPECT_NE(not_a_mesh.output.find(config + ": cannot read a triangle mesh"), std::string::npos) << not_a_mesh.output;
}

TEST(Cli, SummarizeRefusesADirectoryThatIsNotARun) {
  const fs::path dir = scratch();
  const Result empty = run("summarize " + dir.string());
  EXPECT_EQ(empty.status, 2);
  EXPECT_NE(empty.output.find("not a run directory"), std::string::npos) << empty.output;
  fs::create_directories(dir / "oracle");
  std::ofstream(dir / "oracle" / "timeseries.csv") << "variant,t,J\n";
  const Result experiment = run("summarize " + dir.string());
  EXPECT_EQ(experiment.status, 2);
  EXPECT_NE(experiment.output.find("oracle"), std::string::npos) << experiment.output;
  std::ofstream(dir / "timeseries.csv") << "not,a,time,series\n";
  EXPECT_EQ(run("summarize " + dir.string()).status, 2);
  EXPECT_EQ(run("summarize " + (dir / "missing").string()).status, 2);
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
}

}  // namespace
