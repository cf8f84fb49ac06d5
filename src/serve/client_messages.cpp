#include "stealthcov/serve/client_messages.hpp"

#include <bit>
#include <limits>
#include <optional>

#include <nlohmann/json.hpp>

#include "stealthcov/serve/protocol.hpp"

namespace stealthcov::serve {
namespace {

using nlohmann::json;

constexpr std::size_t kMaxClientIdBytes = 128;  // it is echoed in every /state
constexpr std::size_t kMaxQuotedBytes = 200;    // of a client's JSON quoted back in a refusal
constexpr int kMaxDepth = 16;                   // of a client's JSON: quoting it back recurses as deep

// The JSON in `text`; discarded when malformed or nested deeper than kMaxDepth.
json parse_shallow(std::string_view text) {
  bool too_deep = false;
  json value = json::parse(
      text,
      [&too_deep](int depth, json::parse_event_t, json&) {
        too_deep = too_deep || depth > kMaxDepth;
        return !too_deep;
      },
      /*allow_exceptions=*/false);
  return too_deep ? json(json::value_t::discarded) : value;
}

// A client's JSON as it is quoted in a refusal: short, and valid UTF-8 whatever it held.
std::string quote(const json& value) {
  std::string text = value.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > kMaxQuotedBytes) text = text.substr(0, kMaxQuotedBytes) + "…";
  return text;
}

const json* array_member(const json& message, const char* key) {
  const auto it = message.find(key);
  return it != message.end() && it->is_array() ? &*it : nullptr;
}

std::optional<std::uint32_t> as_id(const json& value) {
  if (!value.is_number_unsigned() || value.get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max()) {
    return std::nullopt;
  }
  return value.get<std::uint32_t>();
}

std::optional<std::uint32_t> id_member(const json& object, const char* key) {
  if (!object.is_object()) return std::nullopt;
  const auto it = object.find(key);
  return it == object.end() ? std::nullopt : as_id(*it);
}

std::string string_member(const json& object, const char* key) {
  const auto it = object.find(key);
  return it != object.end() && it->is_string() ? it->get<std::string>() : std::string();
}

DecodeError protocol_error(std::string message) { return {"protocol", std::move(message)}; }

TextMessage decode_subscribe(const json& message) {
  const json* entries = array_member(message, "subscriptions");
  if (!entries) return protocol_error("subscribe needs \"subscriptions\"");
  Subscribe subscribe;
  for (const json& entry : *entries) {
    const std::optional<std::uint32_t> id = id_member(entry, "id"), channel = id_member(entry, "channelId");
    if (id && channel) {
      subscribe.subscriptions.push_back({*id, *channel});
    } else {
      subscribe.refused.push_back("subscribe: " + quote(entry) + " needs integer \"id\" and \"channelId\"");
    }
  }
  return subscribe;
}

// The ids of unsubscribe and unadvertise, and the entries that are none.
struct IdList {
  std::vector<std::uint32_t> ids;
  std::vector<std::string> refused;
};

std::optional<IdList> decode_ids(const json& message, const char* key, const std::string& op) {
  const json* entries = array_member(message, key);
  if (!entries) return std::nullopt;
  IdList list;
  for (const json& entry : *entries) {
    if (const std::optional<std::uint32_t> id = as_id(entry)) {
      list.ids.push_back(*id);
    } else {
      list.refused.push_back(op + ": " + quote(entry) + " is not an id");
    }
  }
  return list;
}

TextMessage decode_advertise(const json& message) {
  const json* entries = array_member(message, "channels");
  if (!entries) return protocol_error("advertise needs \"channels\"");
  Advertise advertise;
  for (const json& entry : *entries) {
    const std::optional<std::uint32_t> id = id_member(entry, "id");
    const std::string topic = entry.is_object() ? string_member(entry, "topic") : "";
    const std::optional<ClientTopic> known = topic == kCommandTopic   ? std::optional(ClientTopic::Command)
                                             : topic == kControlTopic ? std::optional(ClientTopic::Control)
                                                                      : std::nullopt;
    if (!id || !known) {
      advertise.refused.push_back("advertise: " + quote(entry) + " is not " + std::string(kCommandTopic) + " or " +
                                  std::string(kControlTopic) + " with an id");
    } else if (string_member(entry, "encoding") != "json") {
      advertise.refused.push_back("advertise: " + topic + " must have encoding json");
    } else {
      advertise.channels.push_back({*id, *known});
    }
  }
  return advertise;
}

TextMessage decode_text(std::string_view text) {
  const json message = parse_shallow(text);
  if (message.is_discarded()) return protocol_error("malformed or too deeply nested JSON: ignored");
  if (!message.is_object() || !message.contains("op") || !message["op"].is_string()) {
    return protocol_error("a control message needs a string \"op\"");
  }
  const std::string op = message["op"];
  if (op == "subscribe") return decode_subscribe(message);
  if (op == "advertise") return decode_advertise(message);
  if (op == "unsubscribe") {
    auto ids = decode_ids(message, "subscriptionIds", op);
    if (!ids) return protocol_error("unsubscribe needs \"subscriptionIds\"");
    return Unsubscribe{std::move(ids->ids), std::move(ids->refused)};
  }
  if (op == "unadvertise") {
    auto ids = decode_ids(message, "channelIds", op);
    if (!ids) return protocol_error("unadvertise needs \"channelIds\"");
    return Unadvertise{std::move(ids->ids), std::move(ids->refused)};
  }
  return protocol_error("unknown op " + quote(op) + ": ignored");
}

BinaryMessage decode_control(const json& request) {
  const std::string action = string_member(request, "action");
  ControlRequest control;
  control.client = string_member(request, "client");
  if (action == "take") {
    control.action = ControlRequest::Action::Take;
  } else if (action == "release") {
    control.action = ControlRequest::Action::Release;
  } else {
    return DecodeError{"control", "control request refused: \"action\" must be \"take\" or \"release\""};
  }
  if (control.client.empty() || control.client.size() > kMaxClientIdBytes) {
    return DecodeError{"control", "control request refused: \"client\" must be a string of 1 to " +
                                      std::to_string(kMaxClientIdBytes) + " bytes"};
  }
  return control;
}

BinaryMessage decode_command(const json& request) {
  const auto refuse = [](const std::string& why) { return DecodeError{"command", "command refused: " + why}; };
  const auto seq = request.find("seq");
  if (seq == request.end() || !seq->is_number_integer() ||
      (seq->is_number_unsigned() && seq->get<std::uint64_t>() > std::numeric_limits<long long>::max())) {
    return refuse("\"seq\" must be an integer");
  }
  const auto client = request.find("client");
  if (client == request.end() || !client->is_string()) return refuse("\"client\" must be a string");
  const auto v = request.find("v"), w = request.find("w");
  if (v == request.end() || w == request.end() || !v->is_array() || v->size() != 3 || !w->is_array() ||
      w->size() != 2) {
    return refuse("\"v\" must hold 3 numbers and \"w\" 2");
  }
  OperatorCommand command{seq->get<long long>(), client->get<std::string>(), Vector5::Zero()};
  for (int k = 0; k < 5; ++k) {
    const json& component = k < 3 ? (*v)[k] : (*w)[k - 3];
    if (!component.is_number()) return refuse("\"v\" and \"w\" must hold numbers");
    command.value[k] = component.get<double>();
  }
  return command;
}

std::uint64_t get_le(std::span<const std::uint8_t> bytes, std::size_t offset, int count) {
  std::uint64_t value = 0;
  for (int k = 0; k < count; ++k) value |= static_cast<std::uint64_t>(bytes[offset + k]) << (8 * k);
  return value;
}

BinaryMessage decode_playback_control(std::span<const std::uint8_t> bytes) {
  constexpr std::size_t kFixed = 1 + 1 + 4 + 1 + 8 + 4;
  if (bytes.size() < kFixed || bytes.size() != kFixed + get_le(bytes, 15, 4)) {
    return protocol_error("malformed playback control request (want 0x03, command, speed, had_seek, seek time, "
                          "request id length and bytes)");
  }
  if (bytes[1] > 1) return protocol_error("playback control request: unknown command " + std::to_string(bytes[1]));
  PlaybackControlRequest request;
  request.command = bytes[1] == 0 ? PlaybackControlRequest::Command::Play : PlaybackControlRequest::Command::Pause;
  request.playback_speed = std::bit_cast<float>(static_cast<std::uint32_t>(get_le(bytes, 2, 4)));
  if (bytes[6] != 0) request.seek_time = get_le(bytes, 7, 8);
  request.request_id.assign(reinterpret_cast<const char*>(bytes.data()) + kFixed, bytes.size() - kFixed);
  return request;
}

BinaryMessage decode_binary(std::span<const std::uint8_t> bytes, const std::map<std::uint32_t, ClientTopic>& advertised) {
  if (!bytes.empty() && bytes[0] == 0x03) return decode_playback_control(bytes);
  const std::optional<ClientMessage> message = parse_client_message(bytes);
  if (!message) return protocol_error("malformed binary message (want 0x01, uint32 channel id, JSON)");
  const auto topic = advertised.find(message->channel_id);
  if (topic == advertised.end()) {
    return protocol_error("unknown client channel " + std::to_string(message->channel_id) + " (advertise it first)");
  }
  const json payload = parse_shallow(message->payload);
  if (payload.is_discarded() || !payload.is_object()) {
    return protocol_error("malformed or too deeply nested JSON on " + std::string(client_topic_name(topic->second)) + ": ignored");
  }
  return topic->second == ClientTopic::Control ? decode_control(payload) : decode_command(payload);
}

}  // namespace

std::string_view client_topic_name(ClientTopic topic) {
  return topic == ClientTopic::Control ? kControlTopic : kCommandTopic;
}

TextMessage decode_text_message(std::string_view text) noexcept {
  try {
    return decode_text(text);
  } catch (...) {  // std::bad_alloc: the decoders report everything else. Short strings: no allocation.
    return DecodeError{"protocol", "out of memory"};
  }
}

BinaryMessage decode_binary_message(std::span<const std::uint8_t> bytes,
                                    const std::map<std::uint32_t, ClientTopic>& advertised) noexcept {
  try {
    return decode_binary(bytes, advertised);
  } catch (...) {
    return DecodeError{"protocol", "out of memory"};
  }
}

}  // namespace stealthcov::serve
