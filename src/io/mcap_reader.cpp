#include <fstream>
#include <iterator>
#include <stdexcept>

#include <zstd.h>

#include "mcap_records.hpp"
#include "stealthcov/io/mcap.hpp"

namespace stealthcov::io {

using namespace mcap_detail;

namespace {

// A chunk claiming more than this is damage, not data (the writer closes chunks at 1 MiB).
constexpr std::uint64_t kMaxChunkBytes = std::uint64_t{1} << 32;

struct Record {
  std::uint8_t opcode = 0;
  std::span<const std::uint8_t> content;
};

// The next record of `reader`, or null (and reader not ok) where the bytes end mid-record.
std::optional<Record> next_record(FieldReader& reader) {
  Record record;
  record.opcode = reader.uint<std::uint8_t>();
  const auto length = reader.uint<std::uint64_t>();
  record.content = reader.bytes(length);
  if (!reader.ok()) return std::nullopt;
  return record;
}

std::optional<McapSchema> parse_schema(std::span<const std::uint8_t> content) {
  FieldReader in(content);
  McapSchema schema;
  schema.id = in.uint<std::uint16_t>();
  schema.name = in.string();
  schema.encoding = in.string();
  schema.data = in.string();
  if (!in.ok()) return std::nullopt;
  return schema;
}

std::optional<McapChannel> parse_channel(std::span<const std::uint8_t> content) {
  FieldReader in(content);
  McapChannel channel;
  channel.id = in.uint<std::uint16_t>();
  channel.schema_id = in.uint<std::uint16_t>();
  channel.topic = in.string();
  channel.message_encoding = in.string();
  FieldReader map(in.bytes(in.uint<std::uint32_t>()));
  while (in.ok() && map.ok() && !map.done()) {
    std::string key = map.string();
    channel.metadata[std::move(key)] = map.string();
  }
  if (!in.ok() || !map.ok()) return std::nullopt;
  return channel;
}

std::optional<McapMessage> parse_message(std::span<const std::uint8_t> content) {
  FieldReader in(content);
  McapMessage message;
  message.channel_id = in.uint<std::uint16_t>();
  message.sequence = in.uint<std::uint32_t>();
  message.log_time = in.uint<std::uint64_t>();
  message.publish_time = in.uint<std::uint64_t>();
  const auto data = in.rest();
  if (!in.ok()) return std::nullopt;
  message.data.assign(reinterpret_cast<const char*>(data.data()), data.size());
  return message;
}

// Collects one schema, channel or message record (in a chunk or outside one); false when malformed.
bool collect(const Record& record, McapContents& contents) {
  switch (record.opcode) {
    case kSchema: {
      auto schema = parse_schema(record.content);
      if (!schema) return false;
      if (schema->id != 0) contents.schemas.push_back(std::move(*schema));
      return true;
    }
    case kChannel: {
      auto channel = parse_channel(record.content);
      if (!channel) return false;
      contents.channels.push_back(std::move(*channel));
      return true;
    }
    case kMessage: {
      auto message = parse_message(record.content);
      if (!message) return false;
      contents.messages.push_back(std::move(*message));
      return true;
    }
    default:
      return true;  // other records are allowed and ignored
  }
}

// Decompresses and checks one chunk, then collects its records; the reason when it cannot.
std::string read_chunk(std::span<const std::uint8_t> content, McapContents& contents) {
  FieldReader in(content);
  in.uint<std::uint64_t>();  // message start time
  in.uint<std::uint64_t>();  // message end time
  const auto uncompressed_size = in.uint<std::uint64_t>();
  const auto crc = in.uint<std::uint32_t>();
  const std::string compression = in.string();
  const auto records = in.bytes(in.uint<std::uint64_t>());
  if (!in.ok()) return "malformed chunk record";
  if (uncompressed_size > kMaxChunkBytes) return "chunk claims " + std::to_string(uncompressed_size) + " bytes";

  std::vector<std::uint8_t> plain;
  if (compression.empty()) {
    plain.assign(records.begin(), records.end());
  } else if (compression == "zstd") {
    if (ZSTD_getFrameContentSize(records.data(), records.size()) != uncompressed_size) {
      return "zstd frame size differs from the chunk's header";
    }
    plain.resize(uncompressed_size);
    const std::size_t size = ZSTD_decompress(plain.data(), plain.size(), records.data(), records.size());
    if (ZSTD_isError(size)) return std::string("zstd: ") + ZSTD_getErrorName(size);
    plain.resize(size);
  } else {
    return "unsupported chunk compression \"" + compression + "\"";
  }
  if (plain.size() != uncompressed_size) return "chunk size differs from its header";
  if (crc != 0 && crc32_update(0, plain) != crc) return "chunk CRC mismatch";

  McapContents found;
  FieldReader inner(plain);
  while (!inner.done()) {
    const auto record = next_record(inner);
    if (!record || !collect(*record, found)) return "malformed record inside a chunk";
  }
  for (auto& schema : found.schemas) contents.schemas.push_back(std::move(schema));
  for (auto& channel : found.channels) contents.channels.push_back(std::move(channel));
  for (auto& message : found.messages) contents.messages.push_back(std::move(message));
  ++contents.chunks;
  return {};
}

// Checks the summary section and the footer against the data section; the reason when they disagree.
std::string check_summary(FieldReader& reader, std::span<const std::uint8_t> file, const McapContents& contents) {
  const std::size_t summary_start = reader.position();
  while (true) {
    const std::size_t record_start = reader.position();
    const auto record = next_record(reader);
    if (!record) return "cut in the summary section";
    if (record->opcode == kStatistics) {
      FieldReader stats(record->content);
      const auto messages = stats.uint<std::uint64_t>();
      stats.uint<std::uint16_t>();
      stats.uint<std::uint32_t>();
      stats.uint<std::uint32_t>();
      stats.uint<std::uint32_t>();
      const auto chunks = stats.uint<std::uint32_t>();
      if (!stats.ok()) return "malformed statistics record";
      if (messages != contents.messages.size() || chunks != contents.chunks) {
        return "statistics count " + std::to_string(messages) + " messages in " + std::to_string(chunks) +
               " chunks, the data section holds " + std::to_string(contents.messages.size()) + " in " +
               std::to_string(contents.chunks);
      }
    }
    if (record->opcode != kFooter) continue;
    FieldReader footer(record->content);
    const auto start = footer.uint<std::uint64_t>();
    footer.uint<std::uint64_t>();  // summary offset start
    const auto crc = footer.uint<std::uint32_t>();
    if (!footer.ok()) return "malformed footer";
    if (start != 0 && start != summary_start) return "footer's summary start is wrong";
    const std::size_t crc_end = record_start + 1 + 8 + 16;
    if (crc != 0 && crc32_update(0, file.subspan(summary_start, crc_end - summary_start)) != crc) {
      return "summary CRC mismatch";
    }
    const auto magic = reader.bytes(sizeof(kMagic));
    if (!reader.ok() || !std::equal(magic.begin(), magic.end(), std::begin(kMagic))) return "no trailing magic";
    if (!reader.done()) return "bytes after the trailing magic";
    return {};
  }
}

std::vector<std::uint8_t> read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the MCAP file");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

McapContents read_mcap(const std::filesystem::path& path) {
  const std::vector<std::uint8_t> bytes = read_bytes(path);
  const std::span<const std::uint8_t> file(bytes);
  FieldReader reader(file);
  const auto magic = reader.bytes(sizeof(kMagic));
  if (!reader.ok() || !std::equal(magic.begin(), magic.end(), std::begin(kMagic))) {
    throw std::runtime_error(path.string() + ": not an MCAP file (no magic)");
  }
  McapContents contents;
  const auto header = next_record(reader);
  FieldReader header_fields(header ? header->content : std::span<const std::uint8_t>{});
  contents.profile = header_fields.string();
  contents.library = header_fields.string();
  if (!header || header->opcode != kHeader || !header_fields.ok()) {
    throw std::runtime_error(path.string() + ": not an MCAP file (no header record)");
  }

  while (true) {
    const std::size_t record_start = reader.position();
    const auto record = next_record(reader);
    if (!record) {
      contents.damage = "cut at byte " + std::to_string(record_start) + " of " + std::to_string(file.size());
      return contents;
    }
    std::string problem;
    if (record->opcode == kChunk) {
      problem = read_chunk(record->content, contents);
    } else if (record->opcode == kDataEnd) {
      FieldReader end(record->content);
      const auto crc = end.uint<std::uint32_t>();
      if (!end.ok()) {
        problem = "malformed data end record";
      } else if (crc != 0 && crc32_update(0, file.first(record_start)) != crc) {
        problem = "data section CRC mismatch";
      } else {
        problem = check_summary(reader, file, contents);
        if (problem.empty()) {
          contents.finished = true;
          return contents;
        }
      }
    } else if (!collect(*record, contents)) {
      problem = "malformed record";
    }
    if (!problem.empty()) {
      contents.damage = problem + " (record at byte " + std::to_string(record_start) + ")";
      return contents;
    }
  }
}

McapContents recover_mcap(const std::filesystem::path& in, const std::filesystem::path& out) {
  std::error_code same_error;
  if (std::filesystem::equivalent(in, out, same_error)) {
    throw std::invalid_argument(in.string() + ": recover into a different file");
  }
  McapContents contents = read_mcap(in);
  McapWriter writer(out, {.profile = contents.profile});
  std::map<std::uint16_t, std::uint16_t> schema_ids, channel_ids;
  for (const McapSchema& schema : contents.schemas) {
    if (schema_ids.count(schema.id) == 0) {
      schema_ids[schema.id] = writer.add_schema(schema.name, schema.encoding, schema.data);
    }
  }
  for (const McapChannel& channel : contents.channels) {
    if (channel_ids.count(channel.id) != 0) continue;
    const auto schema = schema_ids.find(channel.schema_id);
    channel_ids[channel.id] = writer.add_channel(schema == schema_ids.end() ? 0 : schema->second, channel.topic,
                                                 channel.message_encoding, channel.metadata);
  }
  for (const McapMessage& message : contents.messages) {
    const auto channel = channel_ids.find(message.channel_id);
    if (channel != channel_ids.end()) writer.write(channel->second, message.log_time, message.data);
  }
  writer.close();
  return contents;
}

}  // namespace stealthcov::io
