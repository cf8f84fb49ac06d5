// The crash-safe writers: what reaches the file when, and that a replaced JSON file is never half
// written. (KilledServeTest kills a real run for the end-to-end check.)
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "stealthcov/io/record_file.hpp"

namespace stealthcov::io {
namespace {

using namespace std::chrono_literals;

std::string contents(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class RecordFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("stealthcov-record-" + std::to_string(std::random_device()()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(RecordFileTest, HeaderAtOnceAndRecordsAsWholeLinesWhenFlushed) {
  const std::filesystem::path path = dir_ / "rows.csv";
  RecordFile file(path, "a,b", 1h);
  EXPECT_EQ(contents(path), "a,b\n");  // before any record: a killed run keeps its header
  file.append("1,2");
  file.append("3,4");
  EXPECT_EQ(contents(path), "a,b\n");  // waiting: the period has not passed
  file.flush();
  EXPECT_EQ(contents(path), "a,b\n1,2\n3,4\n");
  file.append("5,6");
  file.close();
  EXPECT_EQ(contents(path), "a,b\n1,2\n3,4\n5,6\n");
}

TEST_F(RecordFileTest, ZeroPeriodWritesEachRecordAtOnceAndNoHeaderWhenEmpty) {
  const std::filesystem::path path = dir_ / "lines.jsonl";
  RecordFile file(path, "", RecordFile::Clock::duration::zero());
  EXPECT_EQ(contents(path), "");
  file.append("{\"t\":0}");
  EXPECT_EQ(contents(path), "{\"t\":0}\n");
}

TEST_F(RecordFileTest, DestructorWritesWhatWaits) {
  const std::filesystem::path path = dir_ / "rows.csv";
  {
    RecordFile file(path, "a", 1h);
    file.append("1");
  }
  EXPECT_EQ(contents(path), "a\n1\n");
}

TEST_F(RecordFileTest, UnwritablePathIsNamed) {
  try {
    RecordFile file(dir_ / "missing" / "rows.csv", "a");
    ADD_FAILURE() << "opened a file in a missing directory";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("rows.csv"), std::string::npos) << error.what();
  }
}

TEST_F(RecordFileTest, WriteJsonReplacesTheFileWhole) {
  const std::filesystem::path path = dir_ / "summary.json";
  write_json(path, {{"finished", false}});
  write_json(path, {{"finished", true}});
  EXPECT_EQ(nlohmann::json::parse(contents(path))["finished"], true);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir_), std::filesystem::directory_iterator()), 1)
      << "the temporary file was left behind";
}

TEST_F(RecordFileTest, PublishDirectoryMovesEveryFileAndRemovesTheStaging) {
  const std::filesystem::path staging = dir_ / "out" / ".partial", target = dir_ / "out";
  std::filesystem::create_directories(staging);
  std::ofstream(staging / "mesh.ply") << "ply\n";
  std::ofstream(staging / "recon_metrics.csv") << "t\n";
  publish_directory(staging, target);
  EXPECT_EQ(contents(target / "mesh.ply"), "ply\n");
  EXPECT_EQ(contents(target / "recon_metrics.csv"), "t\n");
  EXPECT_FALSE(std::filesystem::exists(staging));
}

}  // namespace
}  // namespace stealthcov::io
