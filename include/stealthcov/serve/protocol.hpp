#pragma once
// The Foxglove WebSocket protocol (v1) as docs/live_protocol.md narrows it: the advertisement of
// the server's channels (io/live_channels.hpp), the framing of binary messages, the choice of
// subprotocol and the token check. No sockets here.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/live_channels.hpp"

namespace stealthcov::serve {

// The server's channels are the live channels; the value is the advertised channel id.
using Channel = io::LiveChannel;
inline constexpr auto kChannels = io::kLiveChannels;
using io::topic;

// A channel as the server advertises it.
struct AdvertisedChannel {
  std::uint32_t id = 0;
  std::string topic, encoding, schema_name, schema, schema_encoding;
};
std::vector<AdvertisedChannel> live_channels();  // kChannels with their JSON schemas

// {"op":"advertise","channels":[…]}: of `channels`, or of every live channel.
nlohmann::json advertise_message(const std::vector<AdvertisedChannel>& channels);
nlohmann::json advertise_message();
// {"op":"status","level":…,"message":…,"id":"<id>","category":…}: `id` is unique per message (the
// protocol's handle of a status), `category` says what it answers ("control", "command",
// "protocol", "rate").
enum class StatusLevel { Info = 0, Warning = 1, Error = 2 };
nlohmann::json status_message(StatusLevel level, const std::string& message, std::uint64_t id,
                              std::string_view category);

// Server message data: 0x01, uint32 LE subscription id, uint64 LE timestamp (ns).
inline constexpr std::size_t kMessageDataHeaderBytes = 13;
std::array<std::uint8_t, kMessageDataHeaderBytes> message_data_header(std::uint32_t subscription_id,
                                                                      std::uint64_t timestamp_ns);

// Playback (foxglove-sdk's ws protocol, which docs/live_protocol.md cites): the server's Time
// (0x02, uint64 LE ns) and PlaybackState (0x05) binary messages.
std::array<std::uint8_t, 9> time_message(std::uint64_t timestamp_ns);
enum class PlaybackStatus : std::uint8_t { Playing = 0, Paused = 1, Buffering = 2, Ended = 3 };
struct PlaybackState {
  PlaybackStatus status = PlaybackStatus::Paused;
  std::uint64_t current_time = 0;  // ns
  float playback_speed = 1.0f;
  bool did_seek = false;
  std::string request_id;  // of the request it answers; empty when none
};
// 0x05, status (1), current_time (uint64 LE), playback_speed (float32 LE), did_seek (1),
// request_id length (uint32 LE), request_id.
std::vector<std::uint8_t> encode_playback_state(const PlaybackState& state);

// Client message data: 0x01, uint32 LE client channel id, payload. Null when malformed.
struct ClientMessage {
  std::uint32_t channel_id = 0;
  std::string_view payload;
};
std::optional<ClientMessage> parse_client_message(std::span<const std::uint8_t> bytes);

// The subprotocol answered to a client's Sec-WebSocket-Protocol header (comma-separated): the
// first one offered that the server speaks; null when it speaks none of them.
std::optional<std::string> choose_subprotocol(std::string_view offered);

// Equality that takes the same time wherever the strings differ.
bool constant_time_equal(std::string_view a, std::string_view b);

// The value of `key` in the query of an HTTP target ("/ws?token=abc"), percent-decoded.
std::optional<std::string> query_parameter(std::string_view target, std::string_view key);

}  // namespace stealthcov::serve
