// The human-in-the-loop experiment end to end at a reduced scale: the real program runs
// configs/paper_room.yaml with a coarse grid, small cameras and a short horizon, and every report
// artefact is checked.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

int run(const std::string& arguments, std::string& output) {
  FILE* pipe = popen((std::string(STEALTHCOV_BINARY) + " " + arguments + " 2>&1").c_str(), "r");
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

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

class ReducedPaperRoom : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    out_ = fs::temp_directory_path() / "stealthcov_experiment_reduced";
    fs::remove_all(out_);
    const std::string arguments =
        "run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/paper_room.yaml --out " + out_.string() +
        " --set scenario.duration=40 --set grid.lo=[-2,-2,0.4] --set grid.hi=[2,2,1.2]"
        " --set grid.cell_size=0.4 --set grid.yaw_bins=6 --set grid.pitch_bins=2"
        " --set operator.guidance.start=10 --set operator.guidance.rescore_period=5"
        " --set reconstruction.camera.width=80 --set reconstruction.camera.height=60"
        " --set reconstruction.fusion.voxel=0.05 --set reconstruction.fusion.truncation=0.15"
        " --set reconstruction.metrics_period=10 --set reconstruction.observable.spacing=1.0"
        " --set reconstruction.sample_density=200 --set experiment.seeds=[1,2]"
        // The experiment machinery on the depth pipeline; rgb_stereo has its own tests (test_recon_stereo).
        " --set reconstruction.mode=depth"
        " --set experiment.snapshots=[0,10,40] --set output.record_every=1";
    status_ = run(arguments, output_);
  }

  static inline fs::path out_;
  static inline int status_ = -1;
  static inline std::string output_;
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
