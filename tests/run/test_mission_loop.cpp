// run_mission, the one step loop of `run`, the experiment and `serve`: what its hooks see and when.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/record_file.hpp"
#include "stealthcov/run/scenario_runner.hpp"

namespace stealthcov::run {
namespace {

namespace fs = std::filesystem;

// Records every call, checks the order, and stops the mission before a given step.
class RecordingHooks final : public MissionHooks {
 public:
  explicit RecordingHooks(long stop_before) : stop_before_(stop_before) {}

  bool before_step(long k) override {
    EXPECT_EQ(k, steps_recorded) << "before_step after the step it announces was recorded";
    EXPECT_FALSE(done);
    return k < stop_before_;
  }
  std::optional<io::LiveStatus> step_taken(long k, const sim::StepRecord&) override {
    EXPECT_EQ(k, steps_recorded);
    ++steps_taken;
    return io::LiveStatus{.holder = "hooks", .last_seq = k, .speed = 1.0};
  }
  void step_recorded(long k, const sim::StepRecord& record) override {
    EXPECT_EQ(k + 1, steps_taken) << "recorded before taken";
    times.push_back(record.time);
    ++steps_recorded;
  }
  bool model_refresh_due(const recon::ReconstructionSession&) override { return ++refresh_queries % 50 == 0; }
  void model_recorded(const recon::ReconstructionSession&, double time, const recon::LabelledMesh&,
                      std::optional<double> f_score_5cm) override {
    models.push_back({time, f_score_5cm.has_value()});
  }
  void steps_done() override {
    EXPECT_FALSE(done) << "steps_done twice";
    done = true;
  }

  long steps_taken = 0, steps_recorded = 0, refresh_queries = 0;
  bool done = false;
  std::vector<double> times;
  std::vector<std::pair<double, bool>> models;  // time, from an evaluation

 private:
  long stop_before_;
};

class MissionLoop : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stealthcov_mission_loop_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static io::ScenarioConfig live_small(double duration) {
    return io::load_scenario(std::string(STEALTHCOV_SOURCE_DIR) + "/configs/live_small.yaml",
                             {io::parse_override("scenario.duration=" + std::to_string(duration))});
  }

  fs::path dir_;
};

// A mission stopped by its hooks ends at that step, with every taken step recorded once, the
// steps' start times in order, and the run's figures counting exactly those steps.
TEST_F(MissionLoop, HooksSeeEveryStepInOrderAndCanStopTheMission) {
  const io::ScenarioConfig config = live_small(2.0);
  Mission mission(config, config.variants.front());
  RunWriter writer(dir_, config, config.name);
  RecordingHooks hooks(/*stop_before=*/17);
  writer.begin_run("exact", mission.simulation());
  const RunResult result = run_mission(mission, writer, dir_, hooks);
  EXPECT_EQ(hooks.steps_taken, 17);
  EXPECT_EQ(hooks.steps_recorded, 17);
  EXPECT_TRUE(hooks.done);
  EXPECT_EQ(result.figures.steps, 17);
  ASSERT_EQ(hooks.times.size(), 17u);
  for (std::size_t k = 0; k < hooks.times.size(); ++k) {
    EXPECT_NEAR(hooks.times[k], static_cast<double>(k) * config.simulation.dt, 1e-9);
  }
  writer.finish();
}

// Every evaluation's model is recorded and handed to the hooks with its F-score, the refreshes
// they ask for come without one, and the final evaluation's model is the last, at the end time.
TEST_F(MissionLoop, EveryModelIsRecordedAndHandedToTheHooks) {
  const io::ScenarioConfig config = live_small(12.0);  // evaluations at 10 s and at the end
  Mission mission(config, config.variants.front());
  RunWriter writer(dir_, config, config.name);
  RecordingHooks hooks(/*stop_before=*/mission.total_steps());
  writer.begin_run("exact", mission.simulation());
  const RunResult result = run_mission(mission, writer, dir_, hooks);
  writer.finish();
  long evaluations = 0, refreshes = 0;
  for (const auto& [time, from_evaluation] : hooks.models) (from_evaluation ? evaluations : refreshes)++;
  EXPECT_EQ(static_cast<std::size_t>(evaluations), result.reconstruction_history.size());
  EXPECT_GE(evaluations, 2);
  EXPECT_GT(refreshes, 0) << "model_refresh_due returned true but no refresh was recorded";
  ASSERT_FALSE(hooks.models.empty());
  EXPECT_TRUE(hooks.models.back().second);
  EXPECT_NEAR(hooks.models.back().first, config.duration, 1e-9);
  for (std::size_t k = 1; k < hooks.models.size(); ++k) EXPECT_GE(hooks.models[k].first, hooks.models[k - 1].first);
}

}  // namespace
}  // namespace stealthcov::run
