#include "stealthcov/io/record_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <stdexcept>

namespace stealthcov::io {
namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error(path.string() + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

RecordFile::RecordFile(std::filesystem::path path, std::string_view header, Clock::duration flush_period)
    : path_(std::move(path)), flush_period_(flush_period) {
  fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail(path_, "cannot open for writing");
  if (!header.empty()) pending_.append(header).push_back('\n');
  write_pending();
}

RecordFile::~RecordFile() {
  if (fd_ < 0) return;
  try {
    write_pending();
  } catch (const std::runtime_error&) {
    // Lost: close() is where a failed write is reported.
  }
  ::close(fd_);
}

void RecordFile::append(std::string_view record) {
  pending_.append(record).push_back('\n');
  if (Clock::now() - last_write_ >= flush_period_) write_pending();
}

void RecordFile::flush() { write_pending(); }

void RecordFile::close() {
  if (fd_ < 0) return;
  write_pending();
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail(path_, "write failed");
}

void RecordFile::write_pending() {
  last_write_ = Clock::now();
  if (fd_ < 0) throw std::runtime_error(path_.string() + ": written after close");
  std::size_t written = 0;
  while (written < pending_.size()) {
    const ssize_t n = ::write(fd_, pending_.data() + written, pending_.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(path_, "write failed");
    written += static_cast<std::size_t>(n);
  }
  pending_.clear();
}

std::ostringstream record_stream() {
  std::ostringstream out;
  out << std::setprecision(17);
  return out;
}

void write_json(const std::filesystem::path& path, const nlohmann::json& json) {
  std::filesystem::path temporary = path;
  temporary += ".partial";
  {
    std::ofstream file(temporary);
    if (!file) throw std::runtime_error(temporary.string() + ": cannot open for writing");
    file << json.dump(2) << '\n';
    file.close();
    if (!file) throw std::runtime_error(temporary.string() + ": write failed");
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) throw std::runtime_error(path.string() + ": cannot replace it: " + error.message());
}

void publish_directory(const std::filesystem::path& staging, const std::filesystem::path& target) {
  std::filesystem::create_directories(target);
  for (const std::filesystem::directory_entry& entry : std::filesystem::directory_iterator(staging)) {
    std::error_code error;
    std::filesystem::rename(entry.path(), target / entry.path().filename(), error);
    if (error) throw std::runtime_error((target / entry.path().filename()).string() + ": cannot move it into place: " + error.message());
  }
  std::filesystem::remove_all(staging);
}

}  // namespace stealthcov::io
