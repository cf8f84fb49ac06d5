#pragma once
// Decoding what a Foxglove client sends (docs/live_protocol.md, "Client → server"): one text frame
// into a control operation, one binary frame into a control request or an operator command. Pure
// and never throwing; the WebSocket session only applies what these return.
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "stealthcov/fwd.hpp"

namespace stealthcov::serve {

// The client topics the server accepts publications on.
inline constexpr std::string_view kCommandTopic = "/operator/command";
inline constexpr std::string_view kControlTopic = "/operator/control";
enum class ClientTopic { Command, Control };
std::string_view client_topic_name(ClientTopic topic);

// A message that cannot be applied: `category` is the status category it is answered with
// ("protocol" for malformed messages, "command" for a command of the wrong shape).
struct DecodeError {
  std::string category;
  std::string message;
};

// Text frames. Entries of a list that cannot be decoded are left out and described in `refused`;
// the others still apply.
struct Subscription {
  std::uint32_t id = 0;
  std::uint32_t channel_id = 0;
};
struct Subscribe {
  std::vector<Subscription> subscriptions;
  std::vector<std::string> refused;
};
struct Unsubscribe {
  std::vector<std::uint32_t> subscription_ids;
  std::vector<std::string> refused;
};
struct ClientChannel {
  std::uint32_t id = 0;
  ClientTopic topic = ClientTopic::Command;
};
struct Advertise {
  std::vector<ClientChannel> channels;
  std::vector<std::string> refused;
};
struct Unadvertise {
  std::vector<std::uint32_t> channel_ids;
  std::vector<std::string> refused;
};
using TextMessage = std::variant<Subscribe, Unsubscribe, Advertise, Unadvertise, DecodeError>;
TextMessage decode_text_message(std::string_view text) noexcept;

// Binary frames: 0x01, uint32 LE client channel id, a JSON payload on that channel's topic.
struct ControlRequest {
  enum class Action { Take, Release };
  Action action = Action::Take;
  std::string client;
};
struct OperatorCommand {
  long long seq = 0;
  std::string client;
  Vector5 value = Vector5::Zero();  // (vx, vy, vz, ωh, ωv), finite
};
// Binary opcode 0x03 (foxglove-sdk's ws protocol): command (uint8: 0 play, 1 pause), playback
// speed (float32 LE), had_seek (uint8), seek time (uint64 LE ns), request id (uint32 LE length, UTF-8).
struct PlaybackControlRequest {
  enum class Command { Play, Pause };
  Command command = Command::Play;
  float playback_speed = 1.0f;
  std::optional<std::uint64_t> seek_time;  // ns
  std::string request_id;
};
using BinaryMessage = std::variant<ControlRequest, OperatorCommand, PlaybackControlRequest, DecodeError>;
// `advertised`: the connection's client channels by id.
BinaryMessage decode_binary_message(std::span<const std::uint8_t> bytes,
                                    const std::map<std::uint32_t, ClientTopic>& advertised) noexcept;

}  // namespace stealthcov::serve
