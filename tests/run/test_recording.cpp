// recording.mcap as the real program writes it: a short E-circle and a short room mission with its
// reconstruction, read back with io's reader and held against timeseries.csv; turned off; and a
// SIGKILLed run's cut file, which `stealthcov summarize` repairs.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "../support/csv_rows.hpp"
#include "../support/run_program.hpp"

#include "stealthcov/io/mcap.hpp"

namespace stealthcov {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using stealthcov::test_support::csv_rows;
using stealthcov::test_support::run_program;

std::string config(const char* name) { return std::string(STEALTHCOV_SOURCE_DIR) + "/configs/" + name; }

json read_json(const fs::path& path) {
  std::ifstream in(path);
  return json::parse(in);
}

// A recording's messages by topic, each decoded, with log times checked to never go backwards
// per channel and publish times equal to them.
struct Topics {
  std::map<std::string, std::vector<std::pair<std::uint64_t, json>>> messages;
  std::map<std::string, std::string> schema_names;
  std::size_t count(const std::string& topic) const {
    const auto found = messages.find(topic);
    return found == messages.end() ? 0 : found->second.size();
  }
};

Topics by_topic(const io::McapContents& contents) {
  Topics topics;
  std::map<std::uint16_t, std::string> topic_of;
  std::map<std::uint16_t, std::string> schema_of;
  for (const io::McapSchema& schema : contents.schemas) schema_of[schema.id] = schema.name;
  for (const io::McapChannel& channel : contents.channels) {
    topic_of[channel.id] = channel.topic;
    topics.schema_names[channel.topic] = schema_of[channel.schema_id];
    EXPECT_EQ(channel.message_encoding, "json") << channel.topic;
    topics.messages[channel.topic];
  }
  for (const io::McapMessage& message : contents.messages) {
    auto& list = topics.messages[topic_of.at(message.channel_id)];
    EXPECT_EQ(message.publish_time, message.log_time);
    if (!list.empty()) {
      EXPECT_GE(message.log_time, list.back().first) << topic_of.at(message.channel_id) << " goes back in time";
    }
    list.emplace_back(message.log_time, json::parse(message.data));  // throws on a payload that is not JSON
  }
  return topics;
}

std::uint64_t ns(double seconds) { return static_cast<std::uint64_t>(std::llround(seconds * 1e9)); }

class Recording : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("stealthcov_recording_" + std::to_string(getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(Recording, ARunRecordsTheLiveChannelsWithOneStatePerControlStep) {
  // 3 s at dt 0.05: 60 steps, every second one in the time series.
  std::string output;
  ASSERT_EQ(run_program("run " + config("paper_circle.yaml") + " --out " + dir_.string() +
                    " --set scenario.duration=3 --set scenario.variants=[exact] --set output.record_every=2",
                output),
            0)
      << output;
  const io::McapContents contents = io::read_mcap(dir_ / "recording.mcap");
  EXPECT_TRUE(contents.finished) << contents.damage;
  const Topics topics = by_topic(contents);
  EXPECT_EQ(topics.schema_names, (std::map<std::string, std::string>{{"/state", "stealthcov.State"},
                                                                      {"/scene", "foxglove.SceneUpdate"},
                                                                      {"/model", "stealthcov.Mesh"},
                                                                      {"/importance", "foxglove.Grid"},
                                                                      {"/model/scene", "foxglove.SceneUpdate"}}));
  const auto rows = csv_rows(dir_ / "timeseries.csv");
  const long steps = read_json(dir_ / "summary.json")["runs"]["exact"]["steps"];
  ASSERT_EQ(steps, 60);
  EXPECT_EQ(rows.size() * 2, 60u);
  ASSERT_EQ(topics.count("/state"), 60u);
  EXPECT_EQ(topics.count("/scene"), 1u + 60 / 2);       // the start, then every 0.1 s
  EXPECT_EQ(topics.count("/importance"), 1u + 60 / 20);  // the start, then every 1 s
  EXPECT_EQ(topics.count("/model"), 0u);                 // no reconstruction
  EXPECT_EQ(topics.count("/model/scene"), 0u);

  // /state k is the state after step k (time (k + 1) dt), with that step's J (at its start), as the
  // time series' row of step k holds it.
  const auto& states = topics.messages.at("/state");
  for (std::size_t k = 0; k < states.size(); ++k) {
    const auto& [log_time, state] = states[k];
    EXPECT_EQ(log_time, ns(0.05 * static_cast<double>(k + 1))) << k;
    EXPECT_NEAR(state["t"].get<double>(), 0.05 * static_cast<double>(k + 1), 1e-9);
    EXPECT_EQ(state["stealth_mode"], "exact");
    EXPECT_TRUE(state["holder"].is_null());
    EXPECT_TRUE(state["f_score_5cm"].is_null());
    EXPECT_EQ(state["command"].size(), 5u);
    if (k % 2 == 0) {
      const auto& row = rows[k / 2];
      EXPECT_NEAR(std::stod(row.at("t")), 0.05 * static_cast<double>(k), 1e-9);
      EXPECT_NEAR(state["J"].get<double>(), std::stod(row.at("J")), 1e-6 * std::abs(state["J"].get<double>())) << k;
      EXPECT_NEAR(state["virtual"]["position"][0].get<double>(), std::stod(row.at("pv_x")), 1e-3) << k;
    }
  }
  const json& scene = topics.messages.at("/scene").back().second;
  EXPECT_EQ(scene["entities"].size(), 3u + 1u);  // three drones and the virtual drone
  const json& grid = topics.messages.at("/importance").back().second;
  EXPECT_EQ(topics.messages.at("/importance").back().first, ns(3.0));
  EXPECT_GT(grid["column_count"].get<int>(), 0);
}

TEST_F(Recording, EachVariantRecordsInItsOwnDirectoryAndTheKeyTurnsItOff) {
  std::string output;
  ASSERT_EQ(run_program("run " + config("paper_circle.yaml") + " --out " + dir_.string() +
                    " --set scenario.duration=1 --set scenario.variants=[off,exact]",
                output),
            0)
      << output;
  EXPECT_FALSE(fs::exists(dir_ / "recording.mcap"));
  for (const char* variant : {"off", "exact"}) {
    const io::McapContents contents = io::read_mcap(dir_ / variant / "recording.mcap");
    EXPECT_TRUE(contents.finished) << variant;
    const Topics topics = by_topic(contents);
    ASSERT_EQ(topics.count("/state"), 20u) << variant;
    EXPECT_EQ(topics.messages.at("/state").front().second["stealth_mode"], variant);
  }

  const fs::path off = dir_ / "off_key";
  output.clear();
  ASSERT_EQ(run_program("run " + config("paper_circle.yaml") + " --out " + off.string() +
                    " --set scenario.duration=1 --set scenario.variants=[off,exact] --set recording.mcap=false",
                output),
            0)
      << output;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(off)) {
    EXPECT_NE(entry.path().extension(), ".mcap") << entry.path();
  }
  EXPECT_EQ(read_json(off / "summary.json")["parameters"]["recording"]["mcap"], false);
  EXPECT_FALSE(read_json(dir_ / "summary.json")["parameters"].contains("recording"));
}

TEST_F(Recording, TheRoomRecordsEachModelItsReconstructionMakesAndItsFScore) {
  // live_small evaluates every 10 s: at 10 s, and at the end (12 s).
  std::string output;
  ASSERT_EQ(run_program("run " + config("live_small.yaml") + " --out " + dir_.string() + " --set scenario.duration=12", output),
            0)
      << output;
  const io::McapContents contents = io::read_mcap(dir_ / "recording.mcap");
  EXPECT_TRUE(contents.finished) << contents.damage;
  const Topics topics = by_topic(contents);
  EXPECT_EQ(topics.count("/state"), 240u);
  const auto evaluations = csv_rows(dir_ / "recon_metrics.csv");
  const auto& models = topics.messages.at("/model");
  ASSERT_EQ(models.size(), evaluations.size());
  ASSERT_GE(models.size(), 1u);
  const auto& model_scenes = topics.messages.at("/model/scene");
  ASSERT_EQ(model_scenes.size(), models.size());
  for (std::size_t k = 0; k < models.size(); ++k) {
    const auto& [log_time, model] = models[k];
    EXPECT_GT(model["vertex_count"].get<long>(), 0);
    EXPECT_EQ(model["id"], "model");
    EXPECT_EQ(model_scenes[k].first, log_time);
    const json& primitive = model_scenes[k].second["entities"][0]["models"][0];
    EXPECT_EQ(primitive["media_type"], "model/gltf-binary");
    EXPECT_EQ(primitive["data"].get<std::string>().substr(0, 4), "Z2xU");  // base64 of "glTF"
  }
  // /state shows the F-score from the first evaluation on, null before: in a batch run the
  // evaluation due at time t is part of the step that ends at t, so that step's state has it.
  const auto& states = topics.messages.at("/state");
  for (const auto& [log_time, state] : states) {
    EXPECT_EQ(state["f_score_5cm"].is_null(), log_time < models.front().first) << log_time;
  }
  EXPECT_NEAR(states.back().second["f_score_5cm"].get<double>(), std::stod(evaluations.front().at("f_score_5cm")), 1e-5);
  EXPECT_EQ(read_json(dir_ / "summary.json")["finished"], true);
}

// A run killed mid-way leaves the complete chunks (closed at least every second of wall time);
// `summarize` rewrites them as a finished file and keeps the cut one. Killed in the first of two
// variants, whose recording is in its own subdirectory.
TEST_F(Recording, AKilledRunLeavesARecordingThatSummarizeRepairs) {
  fs::create_directories(dir_);
  const std::string command = "exec " + std::string(STEALTHCOV_BINARY) + " run " + config("paper_circle.yaml") +
                              " --out " + dir_.string() + " --set scenario.variants=[off,exact] > /dev/null 2>&1";
  const char* argv[] = {"sh", "-c", command.c_str(), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ), 0);
  const fs::path recording = dir_ / "off" / "recording.mcap";
  // Killed once the file holds a few complete chunks (or after a minute, whatever it holds).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(1);
  int status = 0;
  bool exited = false;
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::error_code error;
    if (fs::file_size(recording, error) > 40'000 && !error) break;
    usleep(20'000);
  }
  if (!exited) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
  }
  ASSERT_FALSE(exited) << "the 300 s run ended before the kill";
  EXPECT_FALSE(fs::exists(dir_ / "exact")) << "the kill came after the first variant";

  const io::McapContents cut = io::read_mcap(recording);
  EXPECT_FALSE(cut.finished);
  ASSERT_GT(cut.chunks, 0u) << cut.damage;
  const std::size_t cut_states = by_topic(cut).count("/state");
  EXPECT_GT(cut_states, 0u);
  std::ifstream cut_in(recording, std::ios::binary);
  const std::string cut_bytes{std::istreambuf_iterator<char>(cut_in), std::istreambuf_iterator<char>()};

  std::string output;
  ASSERT_EQ(run_program("summarize " + dir_.string(), output), 0) << output;
  EXPECT_NE(output.find("recording: off/recording.mcap: cut"), std::string::npos) << output;
  const io::McapContents repaired = io::read_mcap(recording);
  EXPECT_TRUE(repaired.finished) << repaired.damage;
  const Topics topics = by_topic(repaired);
  EXPECT_EQ(topics.count("/state"), cut_states);
  EXPECT_EQ(repaired.messages.size(), cut.messages.size());
  // The states are the first steps, none missing.
  const auto& states = topics.messages.at("/state");
  for (std::size_t k = 0; k < states.size(); ++k) EXPECT_EQ(states[k].first, ns(0.05 * static_cast<double>(k + 1)));
  std::ifstream kept(dir_ / "off" / "recording.mcap.cut", std::ios::binary);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(kept), std::istreambuf_iterator<char>()), cut_bytes);

  // Once repaired, it is left alone.
  output.clear();
  ASSERT_EQ(run_program("summarize " + dir_.string(), output), 0) << output;
  EXPECT_EQ(output.find("recording:"), std::string::npos) << output;
}

}  // namespace
}  // namespace stealthcov
