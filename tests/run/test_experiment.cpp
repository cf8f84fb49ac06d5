// The human-in-the-loop experiment end to end at a reduced scale: the real program runs
// configs/paper_room.yaml with a coarse grid, small cameras and a short horizon, and every report
// artefact is checked; then the same experiment as independent cells (one process each, resumed
// after a kill, with a cell missing) against that one-process run.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "../support/run_program.hpp"

namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

using stealthcov::test_support::run_program;

// Column `name` of a CSV with a header line.
std::vector<double> column(const std::string& csv, const std::string& name) {
  std::stringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  std::vector<std::string> header;
  std::stringstream fields(line);
  for (std::string field; std::getline(fields, field, ',');) header.push_back(field);
  const auto index = std::find(header.begin(), header.end(), name) - header.begin();
  std::vector<double> values;
  while (std::getline(lines, line)) {
    std::stringstream row(line);
    std::string field;
    for (long k = 0; std::getline(row, field, ','); ++k) {
      if (k == index) values.push_back(std::stod(field));
    }
  }
  return values;
}

// A summary without what depends on the machine's speed: every wall_s and *_ms_median.
nlohmann::json without_timings(nlohmann::json json) {
  if (json.is_object()) {
    for (auto it = json.begin(); it != json.end();) {
      const std::string& key = it.key();
      if (key == "wall_s" || key.ends_with("_ms_median")) {
        it = json.erase(it);
      } else {
        *it = without_timings(*it);
        ++it;
      }
    }
  } else if (json.is_array()) {
    for (nlohmann::json& item : json) item = without_timings(item);
  }
  return json;
}

nlohmann::json read_json(const fs::path& path) { return nlohmann::json::parse(read(path)); }

// What the report reads of an experiment's directory, without its report: experiment.json (each
// condition's too), and each cell's files as hard links (a rerun removes a cell's directory first,
// the report writes only beside experiment.json, so the original is never written through a
// link). left_out is a cell's directory relative to from: `none-seed2`, `depth/oracle`.
void link_cells(const fs::path& from, const fs::path& to, const fs::path& left_out = {}) {
  fs::remove_all(to);
  fs::create_directories(to);
  fs::copy_file(from / "experiment.json", to / "experiment.json");
  for (const fs::directory_entry& cell : fs::directory_iterator(from)) {
    const fs::path name = cell.path().filename();
    if (!cell.is_directory() || name == left_out) continue;
    if (fs::exists(cell.path() / "experiment.json")) {  // a condition
      const bool inside = !left_out.empty() && *left_out.begin() == name;
      link_cells(cell.path(), to / name, inside ? left_out.lexically_relative(name) : fs::path());
      continue;
    }
    fs::create_directory(to / name);
    for (const fs::directory_entry& file : fs::directory_iterator(cell.path())) {
      fs::create_hard_link(file.path(), to / name / file.path().filename());
    }
  }
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream stream(text);
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  return lines;
}

class ReducedPaperRoom : public ::testing::Test {
 protected:
  // `run` of the reduced experiment into out, without the program's name.
  static std::string experiment_arguments(const fs::path& out) {
    return "run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_room.yaml --out " + out.string() +
           " --set scenario.duration=40 --set grid.lo=[-2,-2,0.4] --set grid.hi=[2,2,1.2]"
           " --set grid.cell_size=0.4 --set grid.yaw_bins=6 --set grid.pitch_bins=2"
           " --set operator.guidance.start=10 --set operator.guidance.rescore_period=5"
           " --set reconstruction.camera.width=80 --set reconstruction.camera.height=60"
           " --set reconstruction.fusion.voxel=0.05 --set reconstruction.fusion.truncation=0.15"
           " --set reconstruction.metrics_period=10 --set reconstruction.observable.spacing=1.0"
           " --set reconstruction.sample_density=200 --set experiment.seeds=[1,2]"
           // The experiment machinery on the depth pipeline alone, as an experiment without conditions;
           // rgb_stereo has its own tests (test_recon_stereo), the conditions ReducedConditions.
           " --set reconstruction.mode=depth --set experiment.conditions=[]"
           " --set experiment.snapshots=[0,10,40] --set output.record_every=1";
  }

  static void SetUpTestSuite() {
    out_ = fs::temp_directory_path() / "stealthcov_experiment_reduced";
    fs::remove_all(out_);
    status_ = run_program(experiment_arguments(out_), output_);

    // The same experiment cell by cell, each cell its own process, two at a time, from its plan.
    cells_out_ = fs::temp_directory_path() / "stealthcov_experiment_cells";
    fs::remove_all(cells_out_);
    plan_status_ = run_program(experiment_arguments(cells_out_) + " --plan", plan_);
    const fs::path plan_file = fs::temp_directory_path() / "stealthcov_experiment_plan.txt";
    std::ofstream(plan_file) << plan_;
    cells_status_ = std::system(("xargs -d '\\n' -n 1 -P 2 sh -c < " + plan_file.string() + " > " +
                                 (fs::temp_directory_path() / "stealthcov_experiment_cells.log").string() + " 2>&1")
                                    .c_str());
    cells_report_status_ = run_program("report " + cells_out_.string(), cells_report_output_);
  }

  static inline fs::path out_;
  static inline int status_ = -1;
  static inline std::string output_;
  static inline fs::path cells_out_;
  static inline int plan_status_ = -1, cells_status_ = -1, cells_report_status_ = -1;
  static inline std::string plan_, cells_report_output_;
  static constexpr const char* kOperators[] = {"none", "oracle", "confidence"};
};

TEST_F(ReducedPaperRoom, WritesEveryRunWithTheOutputsOfASingleRun) {
  ASSERT_EQ(status_, 0) << output_;
  EXPECT_NE(output_.find("report in"), std::string::npos) << output_;
  for (const char* op : kOperators) {
    for (int seed : {1, 2}) {
      const fs::path dir = out_ / (std::string(op) + "-seed" + std::to_string(seed));
      for (const char* file : {"mesh.ply", "scene.ply", "observable_gt.ply", "recon_metrics.csv", "timeseries.csv",
                               "summary.json", "model_view0.png", "scene_view2.png", "cost.svg", "path_xy.svg"}) {
        EXPECT_TRUE(fs::is_regular_file(dir / file) && fs::file_size(dir / file) > 0) << dir / file;
      }
      const std::string metrics = read(dir / "recon_metrics.csv");
      EXPECT_EQ(column(metrics, "t"), (std::vector<double>{10, 20, 30, 40})) << dir;
      EXPECT_EQ(metrics.find("nan"), std::string::npos);
    }
  }
}

TEST_F(ReducedPaperRoom, OperatorsSteerOnlyFromTheirStartAndWithinTheLimits) {
  ASSERT_EQ(status_, 0) << output_;
  for (const char* op : kOperators) {
    const std::string csv = read(out_ / (std::string(op) + "-seed1") / "timeseries.csv");
    const std::vector<double> t = column(csv, "t"), x = column(csv, "pv_x"), y = column(csv, "pv_y");
    ASSERT_EQ(t.size(), 800u) << op;
    double moved_before_start = 0, moved_after = 0, max_speed = 0;
    for (std::size_t k = 1; k < t.size(); ++k) {
      const double step = std::hypot(x[k] - x[k - 1], y[k] - y[k - 1]);
      (t[k] <= 10.0 ? moved_before_start : moved_after) += step;
      max_speed = std::max(max_speed, step / (t[k] - t[k - 1]));
    }
    EXPECT_EQ(moved_before_start, 0.0) << op;
    EXPECT_LE(max_speed, std::sqrt(2.0) * 0.5 + 1e-9) << op << ": |v_x|, |v_y| ≤ 0.5 m/s";
    for (const char* key : {"uh_vx", "uh_vy", "uh_vz"}) {
      for (double v : column(csv, key)) ASSERT_LE(std::abs(v), 0.5 + 1e-12) << op << " " << key;
    }
    for (const char* key : {"uh_wh", "uh_wv"}) {
      for (double w : column(csv, key)) ASSERT_LE(std::abs(w), 0.15 + 1e-12) << op << " " << key;
    }
    if (std::string(op) == "none") {
      EXPECT_EQ(moved_after, 0.0);
    } else {
      EXPECT_GT(moved_after, 0.5) << op << " steers the virtual drone";
      EXPECT_TRUE(fs::is_regular_file(out_ / (std::string(op) + "-seed1") / "operator_visits.csv")) << op;
    }
  }
}

TEST_F(ReducedPaperRoom, SummaryHoldsEveryRunAndMeanAndSdPerOperator) {
  ASSERT_EQ(status_, 0) << output_;
  const nlohmann::json summary = nlohmann::json::parse(read(out_ / "summary.json"));
  EXPECT_EQ(summary["runs"].size(), 6u);
  for (const char* op : kOperators) {
    const nlohmann::json& aggregate = summary["aggregate"][op];
    for (const char* metric : {"accuracy_mm", "completeness_mm", "chamfer_mm", "precision_5cm", "recall_5cm",
                               "f_score_5cm", "f_score_2cm", "floater_area_m2", "floater_fraction"}) {
      ASSERT_TRUE(aggregate[metric]["mean"].is_number()) << op << " " << metric;
      EXPECT_EQ(aggregate[metric]["n"], 2) << op << " " << metric;
      EXPECT_TRUE(aggregate[metric]["sd"].is_number()) << op << " " << metric;
    }
    // The mean is the mean of the runs' own final figures.
    const double f1 = summary["runs"][std::string(op) + "-seed1"]["reconstruction"]["f_score_5cm"];
    const double f2 = summary["runs"][std::string(op) + "-seed2"]["reconstruction"]["f_score_5cm"];
    EXPECT_NEAR(aggregate["f_score_5cm"]["mean"].get<double>(), 0.5 * (f1 + f2), 1e-12) << op;
    EXPECT_NEAR(aggregate["f_score_5cm"]["sd"].get<double>(), std::abs(f1 - f2) / std::sqrt(2.0), 1e-12) << op;
    for (const char* object : {"floor", "wardrobe", "table", "sofa_1", "sofa_2"}) {
      EXPECT_TRUE(summary["aggregate_per_object"][op].contains(object)) << op << " " << object;
    }
    for (const char* region : {"over_sofa_1", "over_sofa_2", "over_table", "wardrobe_top"}) {
      EXPECT_TRUE(summary["aggregate_per_region"][op][region]["floater_area_m2"]["mean"].is_number()) << op << " " << region;
    }
  }
  // Different seeds start differently (jitter) and see different noise.
  EXPECT_NE(summary["runs"]["none-seed1"]["final_J"], summary["runs"]["none-seed2"]["final_J"]);
}

TEST_F(ReducedPaperRoom, ReportHasTablesPlotsMapsModelsAndPath) {
  ASSERT_EQ(status_, 0) << output_;
  const std::string html = read(out_ / "report.html");
  for (const char* id : {"id=\"overall\"", "id=\"per-object\"", "id=\"per-region\"", "id=\"runs\""}) {
    EXPECT_NE(html.find(id), std::string::npos) << id;
  }
  // Every file the page shows exists beside it.
  const std::regex source("src=\"([^\"]+)\"");
  long images = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), source); it != std::sregex_iterator(); ++it) {
    EXPECT_TRUE(fs::is_regular_file(out_ / (*it)[1].str())) << (*it)[1].str();
    ++images;
  }
  // J(t), F(t), 3 operators × 3 maps, the path, 3 ground-truth and 3 × 3 model pictures, and per
  // operator 3 pictures of its model and 3 of the truth coloured by distance.
  EXPECT_EQ(images, 2 + 9 + 1 + 3 + 9 + 3 * 6);
  for (const char* op : kOperators) {
    for (const char* t : {"0000", "0010", "0040"}) {
      const std::string svg = read(out_ / ("importance_" + std::string(op) + "-seed1_t" + t + ".svg"));
      long cells = 0;
      for (std::size_t at = svg.find("class=\"cell\""); at != std::string::npos; at = svg.find("class=\"cell\"", at + 1)) ++cells;
      EXPECT_EQ(cells, 10 * 10) << op << " t=" << t;
    }
  }
  // At t = 0 φ is 1 everywhere, so every cell has one colour; by t = 40 the drones have lowered it
  // in places.
  const auto fills = [](const std::string& svg) {
    std::set<std::string> colours;
    const std::regex cell("class=\"cell\"[^>]*fill=\"([^\"]+)\"");
    for (auto it = std::sregex_iterator(svg.begin(), svg.end(), cell); it != std::sregex_iterator(); ++it) {
      colours.insert((*it)[1].str());
    }
    return colours.size();
  };
  const std::string initial = read(out_ / "importance_none-seed1_t0000.svg");
  EXPECT_EQ(fills(initial), 1u);
  EXPECT_GT(fills(read(out_ / "importance_none-seed1_t0040.svg")), 5u);
  EXPECT_NE(initial.find("class=\"average-pose\""), std::string::npos);
  const std::string fscore = read(out_ / "fscore.svg");
  EXPECT_NE(fscore.find("oracle-seed2"), std::string::npos);
  EXPECT_EQ(fscore.find("nan"), std::string::npos);
  EXPECT_NE(read(out_ / "virtual_path.svg").find("confidence-seed1"), std::string::npos);
}

}  // namespace

namespace {

std::set<std::string> every_cell() {
  std::set<std::string> cells;
  for (const char* op : {"none", "oracle", "confidence"}) {
    for (const char* seed : {"1", "2"}) cells.insert(std::string("operator=") + op + ",seed=" + seed);
  }
  return cells;
}

TEST_F(ReducedPaperRoom, PlanListsEveryCellOnceAsTheCommandThatRunsItAlone) {
  ASSERT_EQ(plan_status_, 0) << plan_;
  const std::vector<std::string> lines = lines_of(plan_);
  std::set<std::string> cells;
  for (const std::string& line : lines) {
    EXPECT_TRUE(line.starts_with(std::string(STEALTHCOV_BINARY) + " run ")) << line;
    EXPECT_NE(line.find(" --out " + cells_out_.string() + " "), std::string::npos) << line;
    EXPECT_NE(line.find(" --set 'grid.lo=[-2,-2,0.4]' "), std::string::npos) << line << ": quoted for the shell";
    const std::size_t only = line.rfind(" --only ");
    ASSERT_NE(only, std::string::npos) << line;
    cells.insert(line.substr(only + 8));
  }
  EXPECT_EQ(lines.size(), 6u);
  EXPECT_EQ(cells, every_cell());

  std::string oracle_plan;
  ASSERT_EQ(run_program(experiment_arguments(cells_out_) + " --plan --only operator=oracle", oracle_plan), 0) << oracle_plan;
  EXPECT_EQ(lines_of(oracle_plan), (std::vector<std::string>{lines[1], lines[4]}));
}

TEST_F(ReducedPaperRoom, CellsRunApartGiveTheNumbersAndTheReportOfOneRun) {
  ASSERT_EQ(status_, 0) << output_;
  ASSERT_EQ(cells_status_, 0) << read(fs::temp_directory_path() / "stealthcov_experiment_cells.log");
  ASSERT_EQ(cells_report_status_, 0) << cells_report_output_;
  EXPECT_EQ(without_timings(read_json(cells_out_ / "summary.json")), without_timings(read_json(out_ / "summary.json")));
  // Every cell computes the same in another process: its records are the same bytes.
  for (const char* op : kOperators) {
    for (const char* seed : {"1", "2"}) {
      const std::string cell = std::string(op) + "-seed" + seed;
      for (const char* file : {"timeseries.csv", "recon_metrics.csv", "reconstruction_history.json",
                               "importance_snapshots.json", "operator_visits.csv"}) {
        if (!fs::exists(out_ / cell / file)) continue;
        EXPECT_EQ(read(cells_out_ / cell / file), read(out_ / cell / file)) << cell << "/" << file;
      }
    }
  }
  long figures = 0;
  for (const fs::directory_entry& file : fs::directory_iterator(out_)) {
    if (file.path().extension() != ".svg") continue;
    EXPECT_EQ(read(cells_out_ / file.path().filename()), read(file.path())) << file.path().filename();
    ++figures;
  }
  EXPECT_EQ(figures, 3 + 9);
}

TEST_F(ReducedPaperRoom, ReportRebuildsTheOneProcessRunBitForBit) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path rebuilt = fs::temp_directory_path() / "stealthcov_experiment_rebuilt";
  link_cells(out_, rebuilt);
  std::string output;
  ASSERT_EQ(run_program("report " + rebuilt.string(), output), 0) << output;
  long files = 0;
  for (const fs::directory_entry& file : fs::directory_iterator(out_)) {
    if (!file.is_regular_file()) continue;
    EXPECT_EQ(read(rebuilt / file.path().filename()), read(file.path())) << file.path().filename();
    ++files;
  }
  EXPECT_EQ(files, 3 + 2 + 9 + 1);  // experiment.json, summary.json, report.html; J(t), F(t), the maps, the path
  fs::remove_all(rebuilt);
}

TEST_F(ReducedPaperRoom, AKilledCellIsRedoneAndFinishedCellsAreSkipped) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path resume = fs::temp_directory_path() / "stealthcov_experiment_resume";
  link_cells(out_, resume, "oracle-seed2");
  const std::string oracle = experiment_arguments(resume) + " --only operator=oracle";

  // Killed as soon as the cell has begun: its summary.json is there, unfinished.
  const std::string command = "exec " + std::string(STEALTHCOV_BINARY) + " " + oracle + " > /dev/null 2>&1";
  const char* argv[] = {"sh", "-c", command.c_str(), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ), 0);
  const fs::path killed = resume / "oracle-seed2";
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  int status = 0;
  bool exited = false;
  while (!fs::exists(killed / "summary.json") && std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    usleep(5000);
  }
  if (!exited) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
  }
  ASSERT_FALSE(exited) << "the run ended before its second cell began";
  ASSERT_TRUE(fs::exists(killed / "summary.json")) << "the second cell did not begin within 5 minutes";
  ASSERT_EQ(read_json(killed / "summary.json")["finished"], false);

  std::string output;
  EXPECT_EQ(run_program("report " + resume.string(), output), 3) << output;
  EXPECT_NE(output.find("not finished, left out: oracle-seed2"), std::string::npos) << output;

  output.clear();
  ASSERT_EQ(run_program(oracle, output), 0) << output;
  EXPECT_NE(output.find("oracle-seed1: finished before, skipped"), std::string::npos) << output;
  EXPECT_EQ(output.find("oracle-seed2: finished before"), std::string::npos) << output;
  // The finished cell is untouched (still the one-process run's file), the killed one redone whole.
  EXPECT_TRUE(fs::equivalent(resume / "oracle-seed1" / "summary.json", out_ / "oracle-seed1" / "summary.json"));
  EXPECT_EQ(read_json(killed / "summary.json")["finished"], true);
  EXPECT_EQ(read(killed / "timeseries.csv"), read(out_ / "oracle-seed2" / "timeseries.csv"));

  output.clear();
  ASSERT_EQ(run_program("report " + resume.string(), output), 0) << output;
  EXPECT_EQ(without_timings(read_json(resume / "summary.json")), without_timings(read_json(out_ / "summary.json")));
  fs::remove_all(resume);
}

TEST_F(ReducedPaperRoom, ReportOfAnExperimentWithACellMissingNamesItAndWritesTheRest) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path partial = fs::temp_directory_path() / "stealthcov_experiment_partial";
  link_cells(out_, partial, "none-seed2");
  std::string output;
  EXPECT_EQ(run_program("report " + partial.string(), output), 3) << output;
  EXPECT_NE(output.find("left out: none-seed2"), std::string::npos) << output;

  const nlohmann::json summary = read_json(partial / "summary.json");
  const nlohmann::json whole = read_json(out_ / "summary.json");
  EXPECT_EQ(summary["runs"].size(), 5u);
  EXPECT_FALSE(summary["runs"].contains("none-seed2"));
  EXPECT_EQ(summary["missing_runs"], nlohmann::json::array({"none-seed2"}));
  EXPECT_EQ(whole["missing_runs"], nlohmann::json::array());
  const nlohmann::json& none = summary["aggregate"]["none"]["f_score_5cm"];
  EXPECT_EQ(none["n"], 1);
  EXPECT_TRUE(none["sd"].is_null());
  EXPECT_EQ(none["mean"], whole["runs"]["none-seed1"]["reconstruction"]["f_score_5cm"]);
  EXPECT_EQ(summary["aggregate"]["oracle"], whole["aggregate"]["oracle"]);

  const std::string html = read(partial / "report.html");
  EXPECT_NE(html.find("id=\"missing\""), std::string::npos);
  EXPECT_EQ(html.find("href=\"none-seed2/"), std::string::npos);
  EXPECT_NE(html.find("href=\"none-seed1/"), std::string::npos);
  fs::remove_all(partial);
}

TEST_F(ReducedPaperRoom, BadCellSelectionsAndOtherExperimentsAreRefusedNamingWhy) {
  ASSERT_EQ(status_, 0) << output_;
  const std::pair<const char*, std::vector<const char*>> cases[] = {
      {"seed=9", {"seed '9'", "allowed: 1, 2"}},
      {"operator=replay", {"operator 'replay'", "allowed: none, oracle, confidence"}},
      {"colour=red", {"unknown key 'colour'", "allowed: operator, seed"}},
      {"condition=depth", {"unknown key 'condition'", "allowed: operator, seed"}},
      {"operator", {"'operator' is not key=value"}},
      {"seed=1,seed=2", {"seed given twice"}}};
  for (const auto& [selection, messages] : cases) {
    std::string output;
    EXPECT_EQ(run_program(experiment_arguments(out_) + " --only " + selection, output), 2) << selection;
    for (const char* message : messages) EXPECT_NE(output.find(message), std::string::npos) << output;
  }
  // A cell of other parameters would mix two experiments in one report.
  const std::string before = read(out_ / "none-seed1" / "summary.json");
  std::string output;
  EXPECT_EQ(run_program(experiment_arguments(out_) + " --set scenario.duration=45 --only operator=none,seed=1", output), 2);
  EXPECT_NE(output.find("describes another experiment"), std::string::npos) << output;
  EXPECT_EQ(read(out_ / "none-seed1" / "summary.json"), before);

  output.clear();
  EXPECT_EQ(run_program("report " + (fs::temp_directory_path() / "stealthcov_no_experiment").string(), output), 2);
  EXPECT_NE(output.find("experiment.json: not found"), std::string::npos) << output;
}

}  // namespace

namespace {

// The experiment with its two reconstruction conditions (experiment.conditions) at a still smaller
// scale: 2 conditions × 2 operators × 1 seed of 20 s, as one run, as cells apart, and the depth
// condition as an experiment of its own.
class ReducedConditions : public ::testing::Test {
 protected:
  static std::string arguments(const fs::path& out) {
    return "run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_room.yaml --out " + out.string() + settings();
  }
  static std::string settings() {
    return " --set scenario.duration=20 --set grid.lo=[-2,-2,0.4] --set grid.hi=[2,2,1.2]"
           " --set grid.cell_size=0.4 --set grid.yaw_bins=6 --set grid.pitch_bins=2"
           " --set operator.guidance.start=5 --set operator.guidance.rescore_period=5"
           " --set reconstruction.camera.width=80 --set reconstruction.camera.height=60"
           " --set reconstruction.fusion.voxel=0.05 --set reconstruction.fusion.truncation=0.15"
           " --set reconstruction.metrics_period=10 --set reconstruction.observable.spacing=1.0"
           " --set reconstruction.sample_density=200 --set experiment.seeds=[1]"
           " --set experiment.operators=[none,oracle] --set experiment.snapshots=[0,20]"
           " --set experiment.conditions=[rgb_stereo,depth]";
  }

  static void SetUpTestSuite() {
    const fs::path tmp = fs::temp_directory_path();
    out_ = tmp / "stealthcov_conditions";
    fs::remove_all(out_);
    status_ = run_program(arguments(out_), output_);

    cells_out_ = tmp / "stealthcov_conditions_cells";
    fs::remove_all(cells_out_);
    plan_status_ = run_program(arguments(cells_out_) + " --plan", plan_);
    const fs::path plan_file = tmp / "stealthcov_conditions_plan.txt";
    std::ofstream(plan_file) << plan_;
    cells_log_ = tmp / "stealthcov_conditions_cells.log";
    cells_status_ = std::system(
        ("xargs -d '\\n' -n 1 -P 2 sh -c < " + plan_file.string() + " > " + cells_log_.string() + " 2>&1").c_str());
    cells_report_status_ = run_program("report " + cells_out_.string(), cells_report_output_);

    depth_alone_ = tmp / "stealthcov_conditions_depth_alone";
    fs::remove_all(depth_alone_);
    depth_alone_status_ = run_program(
        arguments(depth_alone_) + " --set experiment.conditions=[] --set reconstruction.mode=depth", depth_alone_output_);
  }

  static inline fs::path out_, cells_out_, cells_log_, depth_alone_;
  static inline int status_ = -1, plan_status_ = -1, cells_status_ = -1, cells_report_status_ = -1,
                    depth_alone_status_ = -1;
  static inline std::string output_, plan_, cells_report_output_, depth_alone_output_;
  static constexpr const char* kConditions[] = {"rgb_stereo", "depth"};
  static constexpr const char* kOperators[] = {"none", "oracle"};
};

TEST_F(ReducedConditions, PlanListsEachCellOnceWithItsCondition) {
  ASSERT_EQ(plan_status_, 0) << plan_;
  std::vector<std::string> selections;
  for (const std::string& line : lines_of(plan_)) {
    EXPECT_NE(line.find(" --out " + cells_out_.string() + " "), std::string::npos) << line;
    const std::size_t only = line.rfind(" --only ");
    ASSERT_NE(only, std::string::npos) << line;
    selections.push_back(line.substr(only + 8));
  }
  // By seed, then condition in the file's order, then operator.
  EXPECT_EQ(selections, (std::vector<std::string>{"condition=rgb_stereo,operator=none,seed=1",
                                                  "condition=rgb_stereo,operator=oracle,seed=1",
                                                  "condition=depth,operator=none,seed=1",
                                                  "condition=depth,operator=oracle,seed=1"}));
  std::string depth_plan;
  ASSERT_EQ(run_program(arguments(cells_out_) + " --plan --only condition=depth", depth_plan), 0) << depth_plan;
  const std::vector<std::string> lines = lines_of(plan_);
  EXPECT_EQ(lines_of(depth_plan), (std::vector<std::string>{lines[2], lines[3]}));
}

TEST_F(ReducedConditions, OneRunWritesEachConditionAndTheirComparison) {
  ASSERT_EQ(status_, 0) << output_;
  EXPECT_NE(output_.find("depth/oracle"), std::string::npos) << output_;
  const nlohmann::json summary = read_json(out_ / "summary.json");
  EXPECT_EQ(summary["conditions"], nlohmann::json::array({"rgb_stereo", "depth"}));
  EXPECT_EQ(summary["missing_runs"], nlohmann::json::array());
  for (const char* condition : kConditions) {
    const nlohmann::json condition_summary = read_json(out_ / condition / "summary.json");
    EXPECT_EQ(condition_summary["runs"].size(), 2u) << condition;
    EXPECT_EQ(condition_summary["parameters"]["reconstruction"]["mode"], condition);
    EXPECT_FALSE(condition_summary["parameters"]["experiment"].contains("conditions")) << condition;
    EXPECT_TRUE(fs::is_regular_file(out_ / condition / "report.html")) << condition;
    for (const char* op : kOperators) {
      const nlohmann::json cell = read_json(out_ / condition / op / "summary.json");
      EXPECT_EQ(cell["finished"], true) << condition << "/" << op;
      EXPECT_EQ(cell["parameters"]["reconstruction"]["mode"], condition) << condition << "/" << op;
      // The comparison is the condition's own statistics, read from the same numbers.
      const nlohmann::json& compared = summary["comparison"][condition][op];
      EXPECT_EQ(compared["runs"], 1) << condition << "/" << op;
      for (const char* metric : {"f_score_5cm", "accuracy_mm", "completeness_mm"}) {
        EXPECT_EQ(compared[metric], condition_summary["aggregate"][op][metric]) << condition << "/" << op << " " << metric;
        EXPECT_TRUE(compared[metric].contains("min") && compared[metric].contains("max")) << metric;
      }
      const nlohmann::json& f = compared["f_score_5cm"];
      EXPECT_EQ(f["mean"], condition_summary["runs"][op]["reconstruction"]["f_score_5cm"]) << condition << "/" << op;
      EXPECT_EQ(f["min"], f["mean"]) << "one seed";
      EXPECT_EQ(f["max"], f["mean"]) << "one seed";
    }
  }
  // The two conditions built different models from the same flights.
  EXPECT_NE(summary["comparison"]["rgb_stereo"]["none"]["f_score_5cm"]["mean"],
            summary["comparison"]["depth"]["none"]["f_score_5cm"]["mean"]);
  EXPECT_EQ(read_json(out_ / "rgb_stereo" / "none" / "summary.json")["final_J"],
            read_json(out_ / "depth" / "none" / "summary.json")["final_J"]);

  const std::string html = read(out_ / "report.html");
  EXPECT_NE(html.find("id=\"comparison\""), std::string::npos);
  EXPECT_EQ(html.find("id=\"missing\""), std::string::npos);
  for (const char* condition : kConditions) {
    EXPECT_NE(html.find("href=\"" + std::string(condition) + "/report.html\""), std::string::npos) << condition;
    for (const char* op : kOperators) {
      EXPECT_NE(html.find("<tr><td>" + std::string(condition) + "</td><td>" + op + "</td>"), std::string::npos)
          << condition << "/" << op;
    }
  }
  EXPECT_EQ(html.find("nan"), std::string::npos);
}

TEST_F(ReducedConditions, CellsRunApartGiveTheSummariesOfOneRun) {
  ASSERT_EQ(status_, 0) << output_;
  ASSERT_EQ(cells_status_, 0) << read(cells_log_);
  ASSERT_EQ(cells_report_status_, 0) << cells_report_output_;
  EXPECT_EQ(without_timings(read_json(cells_out_ / "summary.json")), without_timings(read_json(out_ / "summary.json")));
  EXPECT_EQ(read(cells_out_ / "report.html"), read(out_ / "report.html"));
  for (const char* condition : kConditions) {
    EXPECT_EQ(without_timings(read_json(cells_out_ / condition / "summary.json")),
              without_timings(read_json(out_ / condition / "summary.json")))
        << condition;
    for (const char* op : kOperators) {
      EXPECT_EQ(read(cells_out_ / condition / op / "recon_metrics.csv"), read(out_ / condition / op / "recon_metrics.csv"))
          << condition << "/" << op;
    }
  }
}

TEST_F(ReducedConditions, AConditionIsTheExperimentOfItsModeAlone) {
  ASSERT_EQ(status_, 0) << output_;
  ASSERT_EQ(depth_alone_status_, 0) << depth_alone_output_;
  EXPECT_EQ(read(out_ / "depth" / "experiment.json"), read(depth_alone_ / "experiment.json"));
  EXPECT_EQ(without_timings(read_json(out_ / "depth" / "summary.json")),
            without_timings(read_json(depth_alone_ / "summary.json")));
  for (const char* op : kOperators) {
    EXPECT_EQ(read(out_ / "depth" / op / "timeseries.csv"), read(depth_alone_ / op / "timeseries.csv")) << op;
  }
  // So `report DIR/<condition>` rebuilds that condition's report by itself.
  const fs::path rebuilt = fs::temp_directory_path() / "stealthcov_conditions_depth_rebuilt";
  link_cells(out_ / "depth", rebuilt);
  std::string output;
  ASSERT_EQ(run_program("report " + rebuilt.string(), output), 0) << output;
  EXPECT_EQ(read(rebuilt / "summary.json"), read(out_ / "depth" / "summary.json"));
  fs::remove_all(rebuilt);
}

TEST_F(ReducedConditions, AMissingCellOfOneConditionIsNamed) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path partial = fs::temp_directory_path() / "stealthcov_conditions_partial";
  link_cells(out_, partial, "depth/oracle");
  ASSERT_FALSE(fs::exists(partial / "depth" / "oracle"));
  std::string output;
  EXPECT_EQ(run_program("report " + partial.string(), output), 3) << output;
  EXPECT_NE(output.find("not finished, left out: depth/oracle"), std::string::npos) << output;

  const nlohmann::json summary = read_json(partial / "summary.json");
  const nlohmann::json whole = read_json(out_ / "summary.json");
  EXPECT_EQ(summary["missing_runs"], nlohmann::json::array({"depth/oracle"}));
  EXPECT_EQ(summary["comparison"]["depth"]["oracle"]["runs"], 0);
  EXPECT_EQ(summary["comparison"]["depth"]["oracle"]["f_score_5cm"]["n"], 0);
  EXPECT_TRUE(summary["comparison"]["depth"]["oracle"]["f_score_5cm"]["mean"].is_null());
  EXPECT_EQ(summary["comparison"]["depth"]["none"], whole["comparison"]["depth"]["none"]);
  EXPECT_EQ(summary["comparison"]["rgb_stereo"], whole["comparison"]["rgb_stereo"]);
  EXPECT_EQ(read_json(partial / "depth" / "summary.json")["missing_runs"], nlohmann::json::array({"oracle"}));
  EXPECT_EQ(read_json(partial / "rgb_stereo" / "summary.json")["missing_runs"], nlohmann::json::array());
  const std::string html = read(partial / "report.html");
  const std::size_t missing = html.find("id=\"missing\"");
  ASSERT_NE(missing, std::string::npos);
  EXPECT_NE(html.find("depth/oracle", missing), std::string::npos);
  fs::remove_all(partial);
}

TEST_F(ReducedConditions, FinishedCellsAreSkippedAndHalfWrittenOrForcedOnesRedonePerCondition) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path resume = fs::temp_directory_path() / "stealthcov_conditions_resume";
  link_cells(out_, resume);
  // depth/none as a killed run leaves it: its summary.json there, unfinished (a new file, not
  // written through the link).
  nlohmann::json cut = read_json(out_ / "depth" / "none" / "summary.json");
  cut["finished"] = false;
  fs::remove(resume / "depth" / "none" / "summary.json");
  std::ofstream(resume / "depth" / "none" / "summary.json") << cut.dump();

  std::string output;
  ASSERT_EQ(run_program(arguments(resume) + " --only condition=depth", output), 0) << output;
  EXPECT_NE(output.find("depth/oracle: finished before, skipped"), std::string::npos) << output;
  EXPECT_EQ(output.find("depth/none: finished before"), std::string::npos) << output;
  EXPECT_EQ(read_json(resume / "depth" / "none" / "summary.json")["finished"], true);
  EXPECT_EQ(read(resume / "depth" / "none" / "timeseries.csv"), read(out_ / "depth" / "none" / "timeseries.csv"));
  EXPECT_TRUE(fs::equivalent(resume / "depth" / "oracle" / "summary.json", out_ / "depth" / "oracle" / "summary.json"));
  EXPECT_TRUE(fs::equivalent(resume / "rgb_stereo" / "none" / "summary.json", out_ / "rgb_stereo" / "none" / "summary.json"))
      << "another condition's cell of the same operator untouched";

  output.clear();
  ASSERT_EQ(run_program(arguments(resume) + " --only condition=rgb_stereo,operator=none --force", output), 0) << output;
  EXPECT_FALSE(fs::equivalent(resume / "rgb_stereo" / "none" / "summary.json", out_ / "rgb_stereo" / "none" / "summary.json"));
  EXPECT_EQ(read(resume / "rgb_stereo" / "none" / "recon_metrics.csv"), read(out_ / "rgb_stereo" / "none" / "recon_metrics.csv"));

  output.clear();
  ASSERT_EQ(run_program("report " + resume.string(), output), 0) << output;
  EXPECT_EQ(without_timings(read_json(resume / "summary.json")), without_timings(read_json(out_ / "summary.json")));
  fs::remove_all(resume);
}

// scripts/slurm_experiment.sh against a stand-in sbatch that runs each job at once, an array's
// tasks one after another, as resubmitted after a cell did not finish.
TEST_F(ReducedConditions, TheSlurmScriptRunsTheCellsNotFinishedAndThenTheReport) {
  ASSERT_EQ(status_, 0) << output_;
  const fs::path dir = fs::temp_directory_path() / "stealthcov_conditions_slurm";
  link_cells(out_, dir / "out", "depth/oracle");
  fs::create_directories(dir / "bin");
  std::ofstream(dir / "bin" / "sbatch") << R"(#!/bin/bash
array= stage=
while [[ $1 == --* ]]; do
  case $1 in --array=*) array=${1#--array=} ;; --export=ALL,*) stage=${1#--export=ALL,} ;; esac
  shift
done
if [ -n "$array" ]; then
  for ((k = ${array%-*}; k <= ${array#*-}; ++k)); do
    SLURM_ARRAY_TASK_ID=$k bash "$@" >> "$STANDIN_LOG" 2>&1 || echo "task $k failed" >> "$STANDIN_LOG"
  done
else
  env $stage bash "$@" >> "$STANDIN_LOG" 2>&1 || echo "job failed" >> "$STANDIN_LOG"
fi
echo 4242
)";
  fs::permissions(dir / "bin" / "sbatch", fs::perms::owner_all);
  const fs::path log = dir / "jobs.log";
  const std::string command = "cd " + std::string(STEALTHCOV_SOURCE_DIR) + " && PATH=" + (dir / "bin").string() +
                              ":$PATH STEALTHCOV=" + STEALTHCOV_BINARY + " STANDIN_LOG=" + log.string() +
                              " bash scripts/slurm_experiment.sh " + STEALTHCOV_SOURCE_DIR + "/configs/paper_room.yaml " + (dir / "out").string() +
                              settings() + " > " + (dir / "submit.log").string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << read(dir / "submit.log") << read(log);
  EXPECT_NE(read(dir / "submit.log").find("submitted 4 cells"), std::string::npos) << read(dir / "submit.log");
  const std::string jobs = read(log);
  EXPECT_EQ(jobs.find("failed"), std::string::npos) << jobs;
  for (const char* cell : {"rgb_stereo/none", "rgb_stereo/oracle", "depth/none"}) {
    EXPECT_NE(jobs.find(std::string(cell) + ": finished before, skipped"), std::string::npos) << cell << "\n" << jobs;
  }
  EXPECT_EQ(jobs.find("depth/oracle: finished before"), std::string::npos) << jobs;
  EXPECT_EQ(read(dir / "out" / "depth" / "oracle" / "timeseries.csv"), read(out_ / "depth" / "oracle" / "timeseries.csv"));
  EXPECT_EQ(without_timings(read_json(dir / "out" / "summary.json")), without_timings(read_json(out_ / "summary.json")));
  fs::remove_all(dir);
}

TEST_F(ReducedConditions, BadConditionsAreRefusedNamingWhy) {
  ASSERT_EQ(status_, 0) << output_;
  const std::pair<std::string, std::vector<const char*>> cases[] = {
      {" --only condition=stereo", {"condition 'stereo'", "allowed: rgb_stereo, depth"}},
      {" --only condition=depth,condition=depth", {"condition given twice"}},
      {" --only colour=red", {"unknown key 'colour'", "allowed: condition, operator, seed"}},
      {" --set experiment.conditions=[depth,sonar]", {"'experiment.conditions[1]'", "sonar", "depth, rgb_stereo"}},
      {" --set experiment.conditions=[depth,depth]", {"'experiment.conditions[1]'", "twice"}},
      {" --set experiment.conditions=[depth] --only operator=none", {"describes another experiment"}}};
  for (const auto& [extra, messages] : cases) {
    std::string output;
    EXPECT_EQ(run_program(arguments(out_) + extra, output), 2) << extra;
    for (const char* message : messages) EXPECT_NE(output.find(message), std::string::npos) << extra << ": " << output;
  }
}

}  // namespace
