// The MCAP writer and reader: round trips, a file cut at every byte, damage inside a chunk, and
// recovery. The same files are read by Foxglove's own reader in tests/mcap (mcap.independent_reader).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stealthcov/io/mcap.hpp"

namespace stealthcov::io {
namespace {

namespace fs = std::filesystem;

class McapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("stealthcov_mcap_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

struct Written {
  std::vector<McapMessage> messages;
};

std::string payload(int channel, int k) { return R"({"channel":)" + std::to_string(channel) + R"(,"k":)" + std::to_string(k) + "}"; }

// Two schemas, three channels, `count` messages round robin, chunks of `chunk_size` bytes.
Written write_sample(const fs::path& path, int count, McapCompression compression, std::size_t chunk_size) {
  McapWriter writer(path, {.profile = "", .compression = compression, .chunk_size = chunk_size});
  const auto state = writer.add_schema("stealthcov.State", "jsonschema", R"({"type":"object"})");
  const auto scene = writer.add_schema("foxglove.SceneUpdate", "jsonschema", R"({"type":"object","title":"s"})");
  const std::uint16_t channels[] = {writer.add_channel(state, "/state", "json", {{"rate", "20"}}),
                                    writer.add_channel(scene, "/scene", "json"),
                                    writer.add_channel(0, "/operator/command", "json")};
  Written written;
  for (int k = 0; k < count; ++k) {
    const int c = k % 3;
    McapMessage message{.channel_id = channels[c],
                        .sequence = static_cast<std::uint32_t>(k / 3),
                        .log_time = 1'000'000ull * static_cast<std::uint64_t>(k),
                        .publish_time = 1'000'000ull * static_cast<std::uint64_t>(k),
                        .data = payload(c, k)};
    writer.write(message.channel_id, message.log_time, message.data);
    written.messages.push_back(std::move(message));
  }
  writer.close();
  return written;
}

void expect_same_messages(const std::vector<McapMessage>& got, const std::vector<McapMessage>& want, std::size_t n) {
  ASSERT_EQ(got.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(got[i].channel_id, want[i].channel_id) << i;
    EXPECT_EQ(got[i].sequence, want[i].sequence) << i;
    EXPECT_EQ(got[i].log_time, want[i].log_time) << i;
    EXPECT_EQ(got[i].publish_time, want[i].log_time) << i;
    EXPECT_EQ(got[i].data, want[i].data) << i;
  }
}

std::vector<char> bytes_of(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& path, const std::vector<char>& bytes, std::size_t n) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(n));
}

TEST_F(McapTest, RoundTripKeepsEveryRecordInChunksWithAndWithoutCompression) {
  for (const McapCompression compression : {McapCompression::Zstd, McapCompression::None}) {
    const fs::path path = dir_ / "round.mcap";
    const Written written = write_sample(path, 600, compression, 2048);
    const McapContents read = read_mcap(path);
    EXPECT_TRUE(read.finished) << read.damage;
    EXPECT_EQ(read.damage, "");
    EXPECT_EQ(read.library, "stealthcov");
    EXPECT_GT(read.chunks, 5u);  // 600 messages of ~40 bytes in 2 KiB chunks
    ASSERT_EQ(read.schemas.size(), 2u);
    EXPECT_EQ(read.schemas[1].name, "foxglove.SceneUpdate");
    EXPECT_EQ(read.schemas[1].data, R"({"type":"object","title":"s"})");
    ASSERT_EQ(read.channels.size(), 3u);
    EXPECT_EQ(read.channels[0].topic, "/state");
    EXPECT_EQ(read.channels[0].metadata.at("rate"), "20");
    EXPECT_EQ(read.channels[2].schema_id, 0);
    expect_same_messages(read.messages, written.messages, written.messages.size());
  }
}

TEST_F(McapTest, CompressionShrinksRepetitiveRecordings) {
  write_sample(dir_ / "zstd.mcap", 3000, McapCompression::Zstd, 1 << 20);
  write_sample(dir_ / "plain.mcap", 3000, McapCompression::None, 1 << 20);
  EXPECT_LT(fs::file_size(dir_ / "zstd.mcap") * 2, fs::file_size(dir_ / "plain.mcap"));
}

// A SIGKILL can cut the file anywhere: every cut reads as the complete chunks before it, and
// recovers into a finished file holding exactly those messages.
TEST_F(McapTest, AFileCutAnywhereKeepsItsCompleteChunksAndRecovers) {
  const fs::path full = dir_ / "full.mcap";
  const Written written = write_sample(full, 90, McapCompression::Zstd, 256);
  const std::vector<char> bytes = bytes_of(full);
  const McapContents whole = read_mcap(full);
  ASSERT_TRUE(whole.finished);

  const fs::path cut = dir_ / "cut.mcap", recovered = dir_ / "recovered.mcap";
  std::size_t previous = 0;
  std::size_t header_end = 0;
  // Every byte through the header and the first chunks, then every 7th (each cut is a file write).
  for (std::size_t n = 0; n < bytes.size(); n += n < 1500 ? 1 : 7) {
    write_bytes(cut, bytes, n);
    McapContents partial;
    try {
      partial = read_mcap(cut);
    } catch (const std::runtime_error& error) {
      // Only a cut inside the magic and the header may be unreadable.
      EXPECT_EQ(header_end, 0u) << "cut at " << n << ": " << error.what();
      continue;
    }
    if (header_end == 0) header_end = n;
    EXPECT_FALSE(partial.finished) << n;
    EXPECT_NE(partial.damage, "") << n;
    // Messages arrive a whole chunk at a time, in order, and never go away as the cut moves on.
    EXPECT_GE(partial.messages.size(), previous) << n;
    previous = partial.messages.size();
    expect_same_messages(partial.messages, written.messages, partial.messages.size());
    if (n % 41 == 0) {
      const McapContents kept = recover_mcap(cut, recovered);
      const McapContents again = read_mcap(recovered);
      EXPECT_TRUE(again.finished) << n << ": " << again.damage;
      expect_same_messages(again.messages, written.messages, kept.messages.size());
    }
  }
  EXPECT_GT(header_end, 8u);
  // Just before the data end every chunk is complete.
  EXPECT_EQ(previous, written.messages.size());
}

TEST_F(McapTest, DamageInsideAChunkStopsReadingThereAndKeepsWhatCameBefore) {
  const fs::path path = dir_ / "damaged.mcap";
  const Written written = write_sample(path, 300, McapCompression::None, 1024);
  std::vector<char> bytes = bytes_of(path);
  // Change a payload two thirds in: inside some chunk's records (uncompressed, so findable).
  const std::string key = R"("k":)";
  const auto found = std::search(bytes.begin() + static_cast<long>(bytes.size() * 2 / 3), bytes.end(), key.begin(), key.end());
  ASSERT_NE(found, bytes.end());
  *(found + 1) = 'K';
  write_bytes(path, bytes, bytes.size());
  const McapContents read = read_mcap(path);
  EXPECT_FALSE(read.finished);
  EXPECT_NE(read.damage.find("CRC"), std::string::npos) << read.damage;
  EXPECT_GT(read.messages.size(), 0u);
  EXPECT_LT(read.messages.size(), written.messages.size());
  expect_same_messages(read.messages, written.messages, read.messages.size());
}

// A chunk older than max_chunk_age goes to disk with the next message: with age 0 every message is
// readable from the file while the writer is still open.
TEST_F(McapTest, ChunksOlderThanTheirAgeAreOnDiskBeforeTheWriterCloses) {
  const fs::path path = dir_ / "live.mcap";
  McapWriter writer(path, {.max_chunk_age = std::chrono::milliseconds(0)});
  const auto channel = writer.add_channel(0, "/state", "json");
  for (int k = 0; k < 5; ++k) {
    writer.write(channel, static_cast<std::uint64_t>(k), payload(0, k));
    const McapContents now = read_mcap(path);
    EXPECT_EQ(now.messages.size(), static_cast<std::size_t>(k + 1));
    EXPECT_FALSE(now.finished);
  }
  writer.close();
  EXPECT_TRUE(read_mcap(path).finished);
}

TEST_F(McapTest, MisuseIsRefusedNamingTheFile) {
  const fs::path path = dir_ / "misuse.mcap";
  McapWriter writer(path);
  EXPECT_THROW(writer.write(1, 0, std::string_view("{}")), std::invalid_argument);
  EXPECT_THROW(writer.add_channel(7, "/x", "json"), std::invalid_argument);
  writer.close();
  EXPECT_THROW(writer.write(1, 0, std::string_view("{}")), std::logic_error);
  try {
    McapWriter nowhere(dir_ / "no" / "such" / "dir.mcap");
    FAIL() << "created a file in a missing directory";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("dir.mcap"), std::string::npos);
  }
  std::ofstream(dir_ / "text.mcap") << "not an mcap file at all";
  EXPECT_THROW(read_mcap(dir_ / "text.mcap"), std::runtime_error);
  EXPECT_THROW(recover_mcap(path, path), std::invalid_argument);
}

}  // namespace
}  // namespace stealthcov::io
