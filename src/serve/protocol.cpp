#include "stealthcov/serve/protocol.hpp"

#include <algorithm>
#include <cctype>

namespace stealthcov::serve {
namespace {

using nlohmann::json;

json number() { return {{"type", "number"}}; }
json integer() { return {{"type", "integer"}}; }

json object(const std::string& title, json properties) {
  json required = json::array();
  for (const auto& [key, value] : properties.items()) required.push_back(key);
  return {{"title", title}, {"type", "object"}, {"properties", std::move(properties)}, {"required", required}};
}

json array_of(json items) { return {{"type", "array"}, {"items", std::move(items)}}; }

json fixed_numbers(int count) {
  return {{"type", "array"}, {"items", number()}, {"minItems", count}, {"maxItems", count}};
}

json described(json schema, const std::string& description) {
  schema["description"] = description;
  return schema;
}

json vector3(const std::string& title = "foxglove.Vector3") {
  return object(title, {{"x", number()}, {"y", number()}, {"z", number()}});
}

json time_schema(const std::string& title) {
  return object(title, {{"sec", integer()}, {"nsec", {{"type", "integer"}, {"minimum", 0}, {"maximum", 999999999}}}});
}

json color() { return object("foxglove.Color", {{"r", number()}, {"g", number()}, {"b", number()}, {"a", number()}}); }

json pose() {
  return object("foxglove.Pose",
                {{"position", vector3()},
                 {"orientation", object("foxglove.Quaternion",
                                        {{"x", number()}, {"y", number()}, {"z", number()}, {"w", number()}})}});
}

// The primitives this server sends; the others are listed as arrays the server leaves empty.
json scene_update_schema() {
  const json point = vector3("foxglove.Point3");
  json line = object("foxglove.LinePrimitive",
                     {{"type", {{"type", "integer"}, {"enum", {0, 1, 2}}, {"description", "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}}},
                      {"pose", pose()},
                      {"thickness", number()},
                      {"scale_invariant", {{"type", "boolean"}}},
                      {"points", array_of(point)},
                      {"color", color()},
                      {"colors", array_of(color())},
                      {"indices", array_of(integer())}});
  json arrow = object("foxglove.ArrowPrimitive", {{"pose", pose()},
                                                  {"shaft_length", number()},
                                                  {"shaft_diameter", number()},
                                                  {"head_length", number()},
                                                  {"head_diameter", number()},
                                                  {"color", color()}});
  json cube = object("foxglove.CubePrimitive", {{"pose", pose()}, {"size", vector3()}, {"color", color()}});
  const json unused = array_of({{"type", "object"}});
  json entity = object("foxglove.SceneEntity",
                       {{"timestamp", time_schema("time")},
                        {"frame_id", {{"type", "string"}}},
                        {"id", {{"type", "string"}}},
                        {"lifetime", time_schema("duration")},
                        {"frame_locked", {{"type", "boolean"}}},
                        {"metadata", array_of(object("foxglove.KeyValuePair",
                                                     {{"key", {{"type", "string"}}}, {"value", {{"type", "string"}}}}))},
                        {"arrows", array_of(arrow)},
                        {"cubes", array_of(cube)},
                        {"spheres", unused},
                        {"cylinders", unused},
                        {"lines", array_of(line)},
                        {"triangles", unused},
                        {"texts", unused},
                        {"models", unused}});
  json deletion = object("foxglove.SceneEntityDeletion",
                         {{"timestamp", time_schema("time")},
                          {"type", {{"type", "integer"}, {"enum", {0, 1}}, {"description", "0 MATCHING_ID, 1 ALL"}}},
                          {"id", {{"type", "string"}}}});
  return object("foxglove.SceneUpdate", {{"deletions", array_of(deletion)}, {"entities", array_of(entity)}});
}

json grid_schema() {
  json field = object("foxglove.PackedElementField",
                      {{"name", {{"type", "string"}}},
                       {"offset", integer()},
                       {"type", {{"type", "integer"}, {"minimum", 0}, {"maximum", 8}, {"description", "foxglove.NumericType; 7 FLOAT32"}}}});
  return object("foxglove.Grid",
                {{"timestamp", time_schema("time")},
                 {"frame_id", {{"type", "string"}}},
                 {"pose", pose()},
                 {"column_count", integer()},
                 {"cell_size", object("foxglove.Vector2", {{"x", number()}, {"y", number()}})},
                 {"row_stride", integer()},
                 {"cell_stride", integer()},
                 {"fields", array_of(field)},
                 {"data", {{"type", "string"}, {"contentEncoding", "base64"}}}});
}

json mesh_schema() {
  const auto typed_array = [](const std::string& layout) {
    return json{{"type", "string"}, {"contentEncoding", "base64"}, {"description", layout}};
  };
  json schema = object("stealthcov.Mesh",
                       {{"timestamp", time_schema("time")},
                        {"frame_id", {{"type", "string"}}},
                        {"id", {{"type", "string"}}},
                        {"vertex_count", {{"type", "integer"}, {"minimum", 0}}},
                        {"triangle_count", {{"type", "integer"}, {"minimum", 0}}},
                        {"positions", typed_array("float32 little-endian, x y z per vertex (m, frame_id): 12 bytes per vertex")},
                        {"colors", typed_array("uint8 r g b per vertex (sRGB, 255 = 1): 3 bytes per vertex, or empty when the mesh has no colours")},
                        {"indices", typed_array("uint32 little-endian, three vertex indices per triangle: 12 bytes per triangle")}});
  schema["description"] = "A triangle mesh as typed arrays (the live model)";
  return schema;
}

json state_schema() {
  json schema = object(
      "stealthcov.State",
      {{"t", {{"type", "number"}, {"description", "mission time, s"}}},
       {"J", {{"type", "number"}, {"description", "coverage cost"}}},
       {"f_score_5cm", {{"type", {"number", "null"}}, {"description", "F-score at 5 cm of the last evaluation; null before the first or without reconstruction"}}},
       {"stealth_mode", {{"type", "string"}, {"enum", {"off", "paper", "exact"}}}},
       {"outcome", {{"type", "string"}, {"enum", {"optimal", "stealth_relaxed", "fallback"}}}},
       {"deadman", {{"type", "boolean"}, {"description", "no fresh command: u_h = 0"}}},
       {"command", described(fixed_numbers(5), "u_h, the operator's command after deadman, saturation and the virtual drone's safety clip: vx, vy, vz (m/s), wh, wv (rad/s)")},
       {"applied_command", described(fixed_numbers(5), "u_h', the command the drones' average followed (the QP's choice, SPEC 7): vx, vy, vz (m/s), wh, wv (rad/s)")},
       {"human_clipped", {{"type", "boolean"}, {"description", "u_h' differs from u_h: the swarm could not follow the command in full (mode off: a drone's share was clipped at its barrier)"}}},
       {"axis_reseat", {{"type", "number"}, {"description", "rad by which the virtual drone's axis was moved onto the drones' average axis after the restoration (mode exact, where it left more than 1e-12 rad: every camera at a gimbal limit, a large dt); 0 on other steps"}}},
       {"virtual", object("stealthcov.VirtualDrone", {{"position", fixed_numbers(3)}, {"yaw", number()}, {"pitch", number()}})},
       {"holder", {{"type", {"string", "null"}}, {"description", "client id of the control holder"}}},
       {"last_seq", {{"type", "integer"}, {"description", "last accepted command seq of the current lease"}}},
       {"speed", {{"type", "number"}, {"description", "achieved mission seconds per wall second"}}},
       {"finished", {{"type", "boolean"}, {"description", "the mission reached its duration"}}}});
  schema["description"] = "State of the live mission";
  return schema;
}

const char* schema_name(Channel channel) {
  switch (channel) {
    case Channel::State: return "stealthcov.State";
    case Channel::Scene: return "foxglove.SceneUpdate";
    case Channel::Model: return "stealthcov.Mesh";
    case Channel::Importance: return "foxglove.Grid";
  }
  return "";
}

json schema(Channel channel) {
  switch (channel) {
    case Channel::State: return state_schema();
    case Channel::Scene: return scene_update_schema();
    case Channel::Model: return mesh_schema();
    case Channel::Importance: return grid_schema();
  }
  return {};
}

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

const char* topic(Channel channel) {
  switch (channel) {
    case Channel::State: return "/state";
    case Channel::Scene: return "/scene";
    case Channel::Model: return "/model";
    case Channel::Importance: return "/importance";
  }
  return "";
}

std::optional<Channel> channel_from_id(std::uint32_t id) {
  for (Channel channel : kChannels) {
    if (static_cast<std::uint32_t>(channel) == id) return channel;
  }
  return std::nullopt;
}

json advertise_message() {
  json channels = json::array();
  for (Channel channel : kChannels) {
    channels.push_back({{"id", static_cast<std::uint32_t>(channel)},
                        {"topic", topic(channel)},
                        {"encoding", "json"},
                        {"schemaName", schema_name(channel)},
                        {"schema", schema(channel).dump()},
                        {"schemaEncoding", "jsonschema"}});
  }
  return {{"op", "advertise"}, {"channels", channels}};
}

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

std::string base64_encode(std::span<const std::uint8_t> bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t k = 0;
  for (; k + 3 <= bytes.size(); k += 3) {
    const std::uint32_t triple = (bytes[k] << 16) | (bytes[k + 1] << 8) | bytes[k + 2];
    for (int shift : {18, 12, 6, 0}) out.push_back(kAlphabet[(triple >> shift) & 0x3F]);
  }
  const std::size_t rest = bytes.size() - k;
  if (rest > 0) {
    const std::uint32_t triple = (bytes[k] << 16) | (rest == 2 ? bytes[k + 1] << 8 : 0);
    out.push_back(kAlphabet[(triple >> 18) & 0x3F]);
    out.push_back(kAlphabet[(triple >> 12) & 0x3F]);
    out.push_back(rest == 2 ? kAlphabet[(triple >> 6) & 0x3F] : '=');
    out.push_back('=');
  }
  return out;
}

}  // namespace stealthcov::serve
