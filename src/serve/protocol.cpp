#include "stealthcov/serve/protocol.hpp"

#include <algorithm>
#include <bit>
#include <cctype>

namespace stealthcov::serve {
namespace {

using nlohmann::json;

void put_le(std::uint8_t* out, std::uint64_t value, int bytes) {
  for (int k = 0; k < bytes; ++k) out[k] = static_cast<std::uint8_t>(value >> (8 * k));
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
  return text;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::vector<AdvertisedChannel> live_channels() {
  std::vector<AdvertisedChannel> channels;
  for (Channel channel : kChannels) {
    channels.push_back({.id = static_cast<std::uint32_t>(channel),
                        .topic = topic(channel),
                        .encoding = "json",
                        .schema_name = io::schema_name(channel),
                        .schema = io::schema(channel).dump(),
                        .schema_encoding = "jsonschema"});
  }
  return channels;
}

json advertise_message(const std::vector<AdvertisedChannel>& channels) {
  json entries = json::array();
  for (const AdvertisedChannel& channel : channels) {
    entries.push_back({{"id", channel.id},
                       {"topic", channel.topic},
                       {"encoding", channel.encoding},
                       {"schemaName", channel.schema_name},
                       {"schema", channel.schema},
                       {"schemaEncoding", channel.schema_encoding}});
  }
  return {{"op", "advertise"}, {"channels", entries}};
}

json advertise_message() { return advertise_message(live_channels()); }

json status_message(StatusLevel level, const std::string& message, std::uint64_t id, std::string_view category) {
  return {{"op", "status"},
          {"level", static_cast<int>(level)},
          {"message", message},
          {"id", std::to_string(id)},
          {"category", category}};
}

std::array<std::uint8_t, kMessageDataHeaderBytes> message_data_header(std::uint32_t subscription_id,
                                                                      std::uint64_t timestamp_ns) {
  std::array<std::uint8_t, kMessageDataHeaderBytes> header{};
  header[0] = 0x01;
  put_le(&header[1], subscription_id, 4);
  put_le(&header[5], timestamp_ns, 8);
  return header;
}

std::array<std::uint8_t, 9> time_message(std::uint64_t timestamp_ns) {
  std::array<std::uint8_t, 9> message{};
  message[0] = 0x02;
  put_le(&message[1], timestamp_ns, 8);
  return message;
}

std::vector<std::uint8_t> encode_playback_state(const PlaybackState& state) {
  std::vector<std::uint8_t> bytes(1 + 1 + 8 + 4 + 1 + 4 + state.request_id.size());
  bytes[0] = 0x05;
  bytes[1] = static_cast<std::uint8_t>(state.status);
  put_le(&bytes[2], state.current_time, 8);
  put_le(&bytes[10], std::bit_cast<std::uint32_t>(state.playback_speed), 4);
  bytes[14] = state.did_seek ? 1 : 0;
  put_le(&bytes[15], state.request_id.size(), 4);
  std::copy(state.request_id.begin(), state.request_id.end(), bytes.begin() + 19);
  return bytes;
}

std::optional<ClientMessage> parse_client_message(std::span<const std::uint8_t> bytes) {
  constexpr std::size_t kHeader = 5;
  if (bytes.size() < kHeader || bytes[0] != 0x01) return std::nullopt;
  ClientMessage message;
  for (int k = 0; k < 4; ++k) message.channel_id |= static_cast<std::uint32_t>(bytes[1 + k]) << (8 * k);
  message.payload = std::string_view(reinterpret_cast<const char*>(bytes.data()) + kHeader, bytes.size() - kHeader);
  return message;
}

std::optional<std::string> choose_subprotocol(std::string_view offered) {
  while (!offered.empty()) {
    const std::size_t comma = offered.find(',');
    const std::string_view name = trim(offered.substr(0, comma));
    if (name == "foxglove.sdk.v1" || name == "foxglove.websocket.v1") return std::string(name);
    if (comma == std::string_view::npos) break;
    offered.remove_prefix(comma + 1);
  }
  return std::nullopt;
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Every byte of the longer string is visited; the lengths' difference counts as a mismatch.
  const std::size_t length = std::max(a.size(), b.size());
  unsigned difference = a.size() != b.size();
  for (std::size_t k = 0; k < length; ++k) {
    const unsigned char x = k < a.size() ? static_cast<unsigned char>(a[k]) : 0;
    const unsigned char y = k < b.size() ? static_cast<unsigned char>(b[k]) : 0;
    difference |= static_cast<unsigned>(x ^ y);
  }
  return difference == 0;
}

std::optional<std::string> query_parameter(std::string_view target, std::string_view key) {
  const std::size_t question = target.find('?');
  if (question == std::string_view::npos) return std::nullopt;
  std::string_view query = target.substr(question + 1);
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    const std::size_t equals = pair.find('=');
    if (pair.substr(0, equals) == key) {
      const std::string_view raw = equals == std::string_view::npos ? std::string_view() : pair.substr(equals + 1);
      std::string value;
      for (std::size_t k = 0; k < raw.size(); ++k) {
        if (raw[k] == '%' && k + 2 < raw.size() && hex_digit(raw[k + 1]) >= 0 && hex_digit(raw[k + 2]) >= 0) {
          value.push_back(static_cast<char>(16 * hex_digit(raw[k + 1]) + hex_digit(raw[k + 2])));
          k += 2;
        } else {
          value.push_back(raw[k] == '+' ? ' ' : raw[k]);
        }
      }
      return value;
    }
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return std::nullopt;
}

}  // namespace stealthcov::serve
