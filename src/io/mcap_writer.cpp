#include <stdexcept>

#include <zstd.h>

#include "mcap_records.hpp"
#include "stealthcov/io/mcap.hpp"

namespace stealthcov::io {

using namespace mcap_detail;

namespace {

constexpr std::string_view kLibrary = "stealthcov";

const char* compression_name(McapCompression compression) {
  return compression == McapCompression::Zstd ? "zstd" : "";
}

std::vector<std::uint8_t> compress(McapCompression compression, const std::vector<std::uint8_t>& records) {
  if (compression == McapCompression::None) return records;
  std::vector<std::uint8_t> out(ZSTD_compressBound(records.size()));
  // Level 3 is zstd's default: fast enough for a live recording.
  const std::size_t size = ZSTD_compress(out.data(), out.size(), records.data(), records.size(), 3);
  if (ZSTD_isError(size)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(size));
  out.resize(size);
  return out;
}

}  // namespace

McapWriter::McapWriter(const std::filesystem::path& path, McapWriterOptions options)
    : path_(path), options_(std::move(options)) {
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr) throw std::runtime_error(path.string() + ": cannot create the MCAP recording");
  std::vector<std::uint8_t> start(std::begin(kMagic), std::end(kMagic));
  RecordBuilder out(start);
  out.begin_record(kHeader);
  out.string(options_.profile);
  out.string(kLibrary);
  out.end_record();
  put(start);
  std::fflush(file_);
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (...) {
    // A destructor must not throw; close() reports errors to callers that call it themselves.
  }
}

void McapWriter::put(std::span<const std::uint8_t> bytes) {
  if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size()) {
    throw std::runtime_error(path_.string() + ": write failed (disk full?)");
  }
  data_crc_ = crc32_update(data_crc_, bytes);
  offset_ += bytes.size();
}

std::uint16_t McapWriter::add_schema(std::string_view name, std::string_view encoding, std::string_view data) {
  const auto id = static_cast<std::uint16_t>(schema_records_.size() + 1);
  std::vector<std::uint8_t> record;
  RecordBuilder out(record);
  out.begin_record(kSchema);
  out.uint(id);
  out.string(name);
  out.string(encoding);
  out.string(data);  // uint32 length-prefixed bytes
  out.end_record();
  put(record);
  schema_records_.push_back(std::move(record));
  return id;
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, std::string_view topic,
                                      std::string_view message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  if (schema_id > schema_records_.size()) {
    throw std::invalid_argument(path_.string() + ": channel " + std::string(topic) + " names unknown schema " +
                                std::to_string(schema_id));
  }
  const auto id = static_cast<std::uint16_t>(channel_records_.size() + 1);
  std::vector<std::uint8_t> record;
  RecordBuilder out(record);
  out.begin_record(kChannel);
  out.uint(id);
  out.uint(schema_id);
  out.string(topic);
  out.string(message_encoding);
  const std::size_t map = out.begin_prefix();
  for (const auto& [key, value] : metadata) {
    out.string(key);
    out.string(value);
  }
  out.end_prefix(map);
  out.end_record();
  put(record);
  channel_records_.push_back(std::move(record));
  return id;
}

void McapWriter::write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::string_view data) {
  write(channel_id, log_time_ns,
        std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(data.data()), data.size()));
}

void McapWriter::write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::span<const std::uint8_t> data) {
  if (closed_) throw std::logic_error(path_.string() + ": write after close");
  if (channel_id == 0 || channel_id > channel_records_.size()) {
    throw std::invalid_argument(path_.string() + ": message on unknown channel " + std::to_string(channel_id));
  }
  const auto now = std::chrono::steady_clock::now();
  if (chunk_.empty()) {
    chunk_opened_ = now;
    chunk_start_time_ = chunk_end_time_ = log_time_ns;
  }
  chunk_index_[channel_id].emplace_back(log_time_ns, chunk_.size());
  RecordBuilder out(chunk_);
  out.begin_record(kMessage);
  out.uint(channel_id);
  out.uint(sequence_[channel_id]++);
  out.uint(log_time_ns);
  out.uint(log_time_ns);  // publish time: the same, as the spec asks when there is no other
  out.bytes(data);
  out.end_record();

  chunk_start_time_ = std::min(chunk_start_time_, log_time_ns);
  chunk_end_time_ = std::max(chunk_end_time_, log_time_ns);
  first_time_ = message_count_ == 0 ? log_time_ns : std::min(first_time_, log_time_ns);
  last_time_ = message_count_ == 0 ? log_time_ns : std::max(last_time_, log_time_ns);
  ++message_count_;
  ++channel_counts_[channel_id];

  if (chunk_.size() >= options_.chunk_size || now - chunk_opened_ >= options_.max_chunk_age) flush();
}

void McapWriter::flush() {
  if (closed_) return;
  write_chunk();
  std::fflush(file_);
}

void McapWriter::write_chunk() {
  if (chunk_.empty()) return;
  const std::vector<std::uint8_t> compressed = compress(options_.compression, chunk_);

  std::vector<std::uint8_t> record;
  RecordBuilder out(record);
  out.begin_record(kChunk);
  out.uint(chunk_start_time_);
  out.uint(chunk_end_time_);
  out.uint(static_cast<std::uint64_t>(chunk_.size()));
  out.uint(crc32_update(0, chunk_));
  out.string(compression_name(options_.compression));
  out.uint(static_cast<std::uint64_t>(compressed.size()));
  out.bytes(compressed);
  out.end_record();

  // The message indexes follow the chunk; one chunk and its indexes go out in one write, so that a
  // cut never leaves a chunk without the records a reader expects after it.
  const std::uint64_t chunk_start = offset_;
  const std::uint64_t chunk_length = record.size();
  std::map<std::uint16_t, std::uint64_t> index_offsets;
  for (const auto& [channel, entries] : chunk_index_) {
    index_offsets[channel] = chunk_start + record.size();
    out.begin_record(kMessageIndex);
    out.uint(channel);
    const std::size_t array = out.begin_prefix();
    for (const auto& [time, offset] : entries) {
      out.uint(time);
      out.uint(offset);
    }
    out.end_prefix(array);
    out.end_record();
  }
  const std::uint64_t index_length = record.size() - chunk_length;

  std::vector<std::uint8_t> chunk_index;
  RecordBuilder index(chunk_index);
  index.begin_record(kChunkIndex);
  index.uint(chunk_start_time_);
  index.uint(chunk_end_time_);
  index.uint(chunk_start);
  index.uint(chunk_length);
  const std::size_t map = index.begin_prefix();
  for (const auto& [channel, offset] : index_offsets) {
    index.uint(channel);
    index.uint(offset);
  }
  index.end_prefix(map);
  index.uint(index_length);
  index.string(compression_name(options_.compression));
  index.uint(static_cast<std::uint64_t>(compressed.size()));
  index.uint(static_cast<std::uint64_t>(chunk_.size()));
  index.end_record();

  put(record);
  chunk_index_records_.push_back(std::move(chunk_index));
  chunk_.clear();
  chunk_index_.clear();
}

void McapWriter::close() {
  if (closed_) return;
  write_chunk();
  closed_ = true;

  std::vector<std::uint8_t> data_end;
  RecordBuilder end(data_end);
  end.begin_record(kDataEnd);
  end.uint(data_crc_);
  end.end_record();
  put(data_end);

  // Summary: groups of records with one opcode each, then one summary offset per group.
  const std::uint64_t summary_start = offset_;
  std::vector<std::uint8_t> summary;
  std::vector<std::uint8_t> offsets;
  RecordBuilder offset_out(offsets);
  const auto group = [&](Opcode opcode, const std::vector<std::vector<std::uint8_t>>& records) {
    if (records.empty()) return;
    const std::uint64_t start = summary_start + summary.size();
    for (const auto& record : records) summary.insert(summary.end(), record.begin(), record.end());
    offset_out.begin_record(kSummaryOffset);
    offset_out.uint(static_cast<std::uint8_t>(opcode));
    offset_out.uint(start);
    offset_out.uint(summary_start + summary.size() - start);
    offset_out.end_record();
  };
  std::vector<std::uint8_t> statistics;
  RecordBuilder stats(statistics);
  stats.begin_record(kStatistics);
  stats.uint(message_count_);
  stats.uint(static_cast<std::uint16_t>(schema_records_.size()));
  stats.uint(static_cast<std::uint32_t>(channel_records_.size()));
  stats.uint(std::uint32_t{0});  // attachments
  stats.uint(std::uint32_t{0});  // metadata
  stats.uint(static_cast<std::uint32_t>(chunk_index_records_.size()));
  stats.uint(first_time_);
  stats.uint(last_time_);
  const std::size_t counts = stats.begin_prefix();
  for (const auto& [channel, count] : channel_counts_) {
    stats.uint(channel);
    stats.uint(count);
  }
  stats.end_prefix(counts);
  stats.end_record();

  group(kSchema, schema_records_);
  group(kChannel, channel_records_);
  group(kStatistics, {statistics});
  group(kChunkIndex, chunk_index_records_);
  const std::uint64_t summary_offset_start = summary_start + summary.size();

  std::vector<std::uint8_t> tail = summary;
  tail.insert(tail.end(), offsets.begin(), offsets.end());
  RecordBuilder footer(tail);
  footer.uint(static_cast<std::uint8_t>(kFooter));
  footer.uint(std::uint64_t{8 + 8 + 4});
  footer.uint(summary_start);
  footer.uint(summary_offset_start);
  // The summary CRC covers the summary, the summary offsets and the footer up to this field.
  footer.uint(crc32_update(0, tail));
  tail.insert(tail.end(), std::begin(kMagic), std::end(kMagic));
  put(tail);
  const bool flushed = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!flushed || !closed) throw std::runtime_error(path_.string() + ": could not finish the MCAP recording");
}

}  // namespace stealthcov::io
