#pragma once
// The byte layout shared by the MCAP writer and reader: opcodes, little-endian fields, CRC-32.
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <zlib.h>

namespace stealthcov::io::mcap_detail {

inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

inline std::uint32_t crc32_update(std::uint32_t crc, std::span<const std::uint8_t> bytes) {
  // zlib's crc32 takes a uInt length: feed it in pieces.
  while (!bytes.empty()) {
    const std::size_t piece = std::min<std::size_t>(bytes.size(), 1u << 30);
    crc = static_cast<std::uint32_t>(::crc32(crc, bytes.data(), static_cast<uInt>(piece)));
    bytes = bytes.subspan(piece);
  }
  return crc;
}

// Appends MCAP fields to a byte buffer.
class RecordBuilder {
 public:
  explicit RecordBuilder(std::vector<std::uint8_t>& out) : out_(out) {}

  template <typename T>
  void uint(T value) {
    for (std::size_t i = 0; i < sizeof(T); ++i) out_.push_back(static_cast<std::uint8_t>(value >> (8 * i)));
  }
  void bytes(std::span<const std::uint8_t> data) { out_.insert(out_.end(), data.begin(), data.end()); }
  void bytes(std::string_view data) {
    out_.insert(out_.end(), reinterpret_cast<const std::uint8_t*>(data.data()),
                reinterpret_cast<const std::uint8_t*>(data.data()) + data.size());
  }
  void string(std::string_view text) {
    uint(static_cast<std::uint32_t>(text.size()));
    bytes(text);
  }
  // Opens a record: opcode and a length patched by end_record().
  void begin_record(Opcode opcode) {
    out_.push_back(opcode);
    length_at_ = out_.size();
    uint(std::uint64_t{0});
  }
  void end_record() { patch<std::uint64_t>(length_at_, out_.size() - length_at_ - 8); }
  // Opens a uint32 byte-length prefix (maps, arrays) patched by end_prefix(at).
  std::size_t begin_prefix() {
    const std::size_t at = out_.size();
    uint(std::uint32_t{0});
    return at;
  }
  void end_prefix(std::size_t at) { patch<std::uint32_t>(at, static_cast<std::uint32_t>(out_.size() - at - 4)); }

 private:
  template <typename T>
  void patch(std::size_t at, std::uint64_t value) {
    for (std::size_t i = 0; i < sizeof(T); ++i) out_[at + i] = static_cast<std::uint8_t>(value >> (8 * i));
  }
  std::vector<std::uint8_t>& out_;
  std::size_t length_at_ = 0;
};

// Reads MCAP fields from a byte span; every read checks the bounds and turns `ok` false instead of
// reading past them.
class FieldReader {
 public:
  explicit FieldReader(std::span<const std::uint8_t> data) : data_(data) {}

  template <typename T>
  T uint() {
    if (!take(sizeof(T))) return 0;
    T value = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) value |= static_cast<T>(T(data_[at_ - sizeof(T) + i]) << (8 * i));
    return value;
  }
  std::span<const std::uint8_t> bytes(std::uint64_t n) {
    if (!take(n)) return {};
    return data_.subspan(at_ - n, n);
  }
  std::string string() {
    const std::uint32_t n = uint<std::uint32_t>();
    const auto raw = bytes(n);
    return {reinterpret_cast<const char*>(raw.data()), raw.size()};
  }
  std::span<const std::uint8_t> rest() { return bytes(data_.size() - at_); }
  bool ok() const { return ok_; }
  bool done() const { return at_ == data_.size(); }
  std::size_t position() const { return at_; }

 private:
  bool take(std::uint64_t n) {
    if (!ok_ || n > data_.size() - at_) {
      ok_ = false;
      return false;
    }
    at_ += n;
    return true;
  }
  std::span<const std::uint8_t> data_;
  std::size_t at_ = 0;
  bool ok_ = true;
};

}  // namespace stealthcov::io::mcap_detail
