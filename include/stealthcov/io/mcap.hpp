#pragma once
// MCAP (mcap.dev/spec, major version 0): an indexed, chunked container of timestamped messages that
// Foxglove, Lichtblick and rosbag2 open. Debian packages no MCAP library; this is written from the
// specification: magic, header, schema/channel/message records in zstd-compressed chunks, each
// chunk followed by its message indexes, then data end, a summary (schemas, channels, statistics,
// chunk indexes), summary offsets, footer and CRCs.
//
// Crash safety: schemas and channels go to the file at once, outside chunks; a chunk goes out whole
// when it is full or older than `max_chunk_age` of wall time, and the file is flushed then. A file
// cut anywhere (SIGKILL) therefore holds every complete chunk before the cut, and `recover_mcap`
// rewrites such a file as a finished one.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace stealthcov::io {

enum class McapCompression { None, Zstd };

struct McapWriterOptions {
  std::string profile;  // "" (none), or a well-known profile such as "ros2"
  McapCompression compression = McapCompression::Zstd;
  std::size_t chunk_size = 1 << 20;  // uncompressed bytes after which a chunk is closed
  std::chrono::milliseconds max_chunk_age{1000};  // wall time after which a chunk is closed
};

class McapWriter {
 public:
  // Creates (truncates) the file; throws std::runtime_error naming the path when it cannot.
  McapWriter(const std::filesystem::path& path, McapWriterOptions options = {});
  ~McapWriter();  // close()
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  // Ids start at 1. encoding: e.g. "jsonschema"; data: the schema text.
  std::uint16_t add_schema(std::string_view name, std::string_view encoding, std::string_view data);
  // schema_id 0: no schema. message_encoding: e.g. "json".
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});

  // Throws std::invalid_argument for an unknown channel id.
  void write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::span<const std::uint8_t> data);
  void write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::string_view data);

  // Writes the open chunk (if any) and flushes the file.
  void flush();
  // Writes the open chunk, the data end, the summary and the footer; later calls do nothing.
  void close();

  const std::filesystem::path& path() const { return path_; }

 private:
  void put(std::span<const std::uint8_t> bytes);
  void write_chunk();

  std::filesystem::path path_;
  McapWriterOptions options_;
  std::FILE* file_ = nullptr;
  std::uint64_t offset_ = 0;      // bytes written to the file
  std::uint32_t data_crc_ = 0;    // CRC-32 of every byte written before the data end record
  std::vector<std::vector<std::uint8_t>> schema_records_, channel_records_;  // for the summary
  std::map<std::uint16_t, std::uint32_t> sequence_;  // per channel: the next sequence number
  std::map<std::uint16_t, std::uint64_t> channel_counts_;
  std::uint64_t message_count_ = 0, first_time_ = 0, last_time_ = 0;

  // The open chunk: its uncompressed records and per channel (log time, offset) pairs.
  std::vector<std::uint8_t> chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_time_ = 0, chunk_end_time_ = 0;
  std::chrono::steady_clock::time_point chunk_opened_;
  std::vector<std::vector<std::uint8_t>> chunk_index_records_;
  bool closed_ = false;
};

// What a reader finds in a file, read record by record from the start (not through the summary),
// with every chunk's CRC checked.
struct McapSchema {
  std::uint16_t id = 0;
  std::string name, encoding, data;
};
struct McapChannel {
  std::uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};
struct McapMessage {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0, publish_time = 0;
  std::string data;
};
struct McapContents {
  std::string profile, library;
  std::vector<McapSchema> schemas;
  std::vector<McapChannel> channels;
  std::vector<McapMessage> messages;
  std::size_t chunks = 0;
  // A finished file: data end, summary, footer and trailing magic present, every CRC right, and
  // the summary's statistics agree with what the data section holds.
  bool finished = false;
  // Where a cut or damaged file stops being readable: empty for a finished file.
  std::string damage;
};

// Reads as much as is complete. Throws std::runtime_error naming the path when the file cannot be
// opened or does not start with an MCAP magic and header.
McapContents read_mcap(const std::filesystem::path& path);

// Rewrites the readable part of `in` (a cut or damaged file) as a finished file `out`; returns what
// it kept. `in` and `out` may not be the same file.
McapContents recover_mcap(const std::filesystem::path& in, const std::filesystem::path& out);

}  // namespace stealthcov::io
