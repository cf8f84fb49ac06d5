#pragma once
// The files a run writes, written so that a crash of the program (SIGKILL included) at any moment
// leaves each readable up to its last complete record:
// - RecordFile: a header line, then records (CSV rows, JSON lines) handed to the kernel only as
//   whole lines, in one write(2) per batch, at most a flush period after the previous write. A
//   SIGKILL during that write can still cut it: Linux checks for a fatal signal before each page
//   (folio) it copies, so the file then ends in part of a line, at a multiple of the page size.
//   Readers take the complete lines and ignore such a cut last one (summarize, read_command_csv);
// - write_json and publish_directory: a temporary name first, then one rename(2), so a reader
//   finds the old file, the new one or none, never half of one.
// What reached the kernel survives the process; surviving a power loss (fsync) is not attempted.
#include <chrono>
#include <filesystem>
#include <sstream>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace stealthcov::io {

class RecordFile {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr Clock::duration kDefaultFlushPeriod = std::chrono::milliseconds(500);

  // Creates (or truncates) path and writes header, one line without its '\n' (none if empty), at once.
  // flush_period: how long appended records may wait in memory; zero writes each at once.
  // Throws std::runtime_error naming the file when it cannot be opened.
  RecordFile(std::filesystem::path path, std::string_view header, Clock::duration flush_period = kDefaultFlushPeriod);
  ~RecordFile();  // writes what waits; close() reports errors, the destructor cannot
  RecordFile(const RecordFile&) = delete;
  RecordFile& operator=(const RecordFile&) = delete;

  // Appends one record, a line without its '\n'; it is written at once when the flush period
  // has passed since the last write.
  void append(std::string_view record);
  // Writes every record that waits.
  void flush();
  // Flushes and closes; throws std::runtime_error naming the file on a failed write.
  void close();

  const std::filesystem::path& path() const { return path_; }

 private:
  void write_pending();

  std::filesystem::path path_;
  int fd_ = -1;
  Clock::duration flush_period_;
  Clock::time_point last_write_;
  std::string pending_;  // whole lines only
};

// A stream that formats one record, numbers at full double precision (they read back exactly).
std::ostringstream record_stream();

// Writes json (indented) to path through a temporary file and a rename; throws
// std::runtime_error naming the file on failure.
void write_json(const std::filesystem::path& path, const nlohmann::json& json);

// Moves every file of staging into target (created if missing), each by one rename, then removes
// staging: a file written elsewhere (by a library that writes to a path) appears whole or not at
// all.
void publish_directory(const std::filesystem::path& staging, const std::filesystem::path& target);

}  // namespace stealthcov::io
