// The server's protocol pieces and the operator link, without sockets.
#include <algorithm>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/recon/metrics.hpp"
#include "stealthcov/serve/client_messages.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/protocol.hpp"
#include "stealthcov/serve/send_queue.hpp"

namespace stealthcov::serve {
namespace {

using namespace std::chrono_literals;
// The frames the server sends are the live channels' payloads of io.
using io::base64_encode;
using io::heat_colormap_stops;
using io::importance_json;
using io::model_json;
using io::scene_json;
using io::state_json;
using io::StateFrame;

TEST(Protocol, AnswersTheFirstSubprotocolItSpeaks) {
  EXPECT_EQ(choose_subprotocol("foxglove.sdk.v1"), "foxglove.sdk.v1");
  EXPECT_EQ(choose_subprotocol("foxglove.websocket.v1"), "foxglove.websocket.v1");
  EXPECT_EQ(choose_subprotocol("chat, foxglove.websocket.v1 , foxglove.sdk.v1"), "foxglove.websocket.v1");
  EXPECT_EQ(choose_subprotocol("chat, foxglove.websocket.v2"), std::nullopt);
  EXPECT_EQ(choose_subprotocol(""), std::nullopt);
}

TEST(Protocol, FramesMessageDataLittleEndian) {
  const auto header = message_data_header(0x04030201u, 0x0807060504030201ull);
  EXPECT_EQ(header[0], 0x01);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(header[1 + k], k + 1);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(header[5 + k], k + 1);

  const std::uint8_t client[] = {0x01, 0x07, 0x00, 0x00, 0x00, '{', '}'};
  const auto message = parse_client_message(client);
  ASSERT_TRUE(message);
  EXPECT_EQ(message->channel_id, 7u);
  EXPECT_EQ(message->payload, "{}");
  const std::uint8_t wrong_opcode[] = {0x02, 0x07, 0x00, 0x00, 0x00};
  EXPECT_FALSE(parse_client_message(wrong_opcode));
  const std::uint8_t short_header[] = {0x01, 0x07, 0x00};
  EXPECT_FALSE(parse_client_message(short_header));
}

TEST(Protocol, ComparesTokensAndReadsQueries) {
  EXPECT_TRUE(constant_time_equal("s3cret", "s3cret"));
  EXPECT_FALSE(constant_time_equal("s3cret", "s3cres"));
  EXPECT_FALSE(constant_time_equal("s3cret", "s3cret2"));
  EXPECT_FALSE(constant_time_equal("", "x"));
  EXPECT_EQ(query_parameter("/ws?a=1&token=ab%2Dc", "token"), "ab-c");
  EXPECT_EQ(query_parameter("/ws?tokens=1", "token"), std::nullopt);
  EXPECT_EQ(query_parameter("/ws", "token"), std::nullopt);
}

TEST(Protocol, EncodesBase64) {
  const auto encode = [](std::string_view text) {
    return base64_encode({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  };
  EXPECT_EQ(encode(""), "");
  EXPECT_EQ(encode("f"), "Zg==");
  EXPECT_EQ(encode("fo"), "Zm8=");
  EXPECT_EQ(encode("foo"), "Zm9v");
  EXPECT_EQ(encode("foobar"), "Zm9vYmFy");
}

TEST(Protocol, AdvertisesEveryChannelWithAParsableSchema) {
  const nlohmann::json advertise = advertise_message();
  ASSERT_EQ(advertise["channels"].size(), kChannels.size());
  for (const nlohmann::json& channel : advertise["channels"]) {
    EXPECT_EQ(channel["encoding"], "json");
    EXPECT_EQ(channel["schemaEncoding"], "jsonschema");
    const nlohmann::json schema = nlohmann::json::parse(channel["schema"].get<std::string>());
    EXPECT_EQ(schema["title"], channel["schemaName"]);
  }
}

// The decoded message of type T, failing the test with the decoder's error otherwise.
template <class T, class Decoded>
T expect_decoded(const Decoded& decoded) {
  if (const DecodeError* error = std::get_if<DecodeError>(&decoded)) {
    ADD_FAILURE() << "decode error: " << error->message;
    return {};
  }
  const T* message = std::get_if<T>(&decoded);
  if (!message) ADD_FAILURE() << "decoded another message type";
  return message ? *message : T{};
}

template <class Decoded>
DecodeError expect_error(const Decoded& decoded) {
  const DecodeError* error = std::get_if<DecodeError>(&decoded);
  if (!error) ADD_FAILURE() << "decoded a message";
  return error ? *error : DecodeError{};
}

TEST(ClientMessages, DecodesTheFourControlOps) {
  const Subscribe subscribe = expect_decoded<Subscribe>(decode_text_message(
      R"({"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":-1,"channelId":2},{"id":8,"channelId":4294967296},{"id":9,"channelId":4}]})"));
  ASSERT_EQ(subscribe.subscriptions.size(), 2u);
  EXPECT_EQ(subscribe.subscriptions[0].id, 7u);
  EXPECT_EQ(subscribe.subscriptions[0].channel_id, 1u);
  EXPECT_EQ(subscribe.subscriptions[1].channel_id, 4u);
  EXPECT_EQ(subscribe.refused.size(), 2u);  // a negative id and one beyond uint32

  const Unsubscribe unsubscribe =
      expect_decoded<Unsubscribe>(decode_text_message(R"({"op":"unsubscribe","subscriptionIds":[7,"8",9]})"));
  EXPECT_EQ(unsubscribe.subscription_ids, (std::vector<std::uint32_t>{7, 9}));
  EXPECT_EQ(unsubscribe.refused.size(), 1u);

  const Advertise advertise = expect_decoded<Advertise>(decode_text_message(
      R"({"op":"advertise","channels":[{"id":1,"topic":"/operator/command","encoding":"json"},)"
      R"({"id":2,"topic":"/operator/control","encoding":"json"},{"id":3,"topic":"/cmd_vel","encoding":"json"},)"
      R"({"id":4,"topic":"/operator/command","encoding":"cdr"}]})"));
  ASSERT_EQ(advertise.channels.size(), 2u);
  EXPECT_EQ(advertise.channels[0].topic, ClientTopic::Command);
  EXPECT_EQ(advertise.channels[1].topic, ClientTopic::Control);
  EXPECT_EQ(advertise.refused.size(), 2u);

  const Unadvertise unadvertise =
      expect_decoded<Unadvertise>(decode_text_message(R"({"op":"unadvertise","channelIds":[2]})"));
  EXPECT_EQ(unadvertise.channel_ids, (std::vector<std::uint32_t>{2}));
}

TEST(ClientMessages, MalformedTextIsAProtocolError) {
  for (const std::string text : {"", "{", "[]", "null", R"({"op":1})", R"({"op":"getParameters"})",
                                 R"({"op":"subscribe"})", R"({"op":"subscribe","subscriptions":{}})",
                                 R"({"op":"unsubscribe"})", R"({"op":"advertise","channels":"x"})",
                                 R"({"op":"unadvertise","channelIds":7})", "{\"op\":\"subscribe\"\xff}"}) {
    const DecodeError error = expect_error(decode_text_message(text));
    EXPECT_EQ(error.category, "protocol") << text;
    EXPECT_FALSE(error.message.empty()) << text;
  }
}

TEST(ClientMessages, DeeplyNestedJsonIsRefusedNotRecursedInto) {
  // 30 000 levels: quoting it back in a refusal would recurse that deep.
  const std::string deep = R"({"op":"subscribe","subscriptions":[)" + std::string(30000, '[') +
                           std::string(30000, ']') + "]}";
  EXPECT_EQ(expect_error(decode_text_message(deep)).category, "protocol");
  const Subscribe shallow = expect_decoded<Subscribe>(
      decode_text_message(R"({"op":"subscribe","subscriptions":[[[[1]]]]})"));
  EXPECT_EQ(shallow.refused.size(), 1u);
}

std::vector<std::uint8_t> client_frame(std::uint32_t channel, std::string_view payload) {
  std::vector<std::uint8_t> bytes{0x01};
  for (int k = 0; k < 4; ++k) bytes.push_back(static_cast<std::uint8_t>(channel >> (8 * k)));
  bytes.insert(bytes.end(), payload.begin(), payload.end());
  return bytes;
}

TEST(ClientMessages, DecodesControlAndCommandOnAdvertisedChannels) {
  const std::map<std::uint32_t, ClientTopic> advertised{{5, ClientTopic::Command}, {6, ClientTopic::Control}};
  const ControlRequest take =
      expect_decoded<ControlRequest>(decode_binary_message(client_frame(6, R"({"action":"take","client":"a"})"), advertised));
  EXPECT_EQ(take.action, ControlRequest::Action::Take);
  EXPECT_EQ(take.client, "a");
  EXPECT_EQ(expect_decoded<ControlRequest>(
                decode_binary_message(client_frame(6, R"({"action":"release","client":"a"})"), advertised))
                .action,
            ControlRequest::Action::Release);

  const OperatorCommand command = expect_decoded<OperatorCommand>(decode_binary_message(
      client_frame(5, R"({"seq":12,"client":"a","v":[0.1,-0.2,3],"w":[4,-5e-3]})"), advertised));
  EXPECT_EQ(command.seq, 12);
  EXPECT_EQ(command.client, "a");
  EXPECT_EQ(command.value, (Vector5() << 0.1, -0.2, 3, 4, -5e-3).finished());
}

TEST(ClientMessages, RefusesMalformedBinaryWithItsCategory) {
  const std::map<std::uint32_t, ClientTopic> advertised{{5, ClientTopic::Command}, {6, ClientTopic::Control}};
  const auto category = [&](const std::vector<std::uint8_t>& bytes) {
    return expect_error(decode_binary_message(bytes, advertised)).category;
  };
  EXPECT_EQ(category({}), "protocol");
  EXPECT_EQ(category({0x02, 5, 0, 0, 0, '{', '}'}), "protocol");
  EXPECT_EQ(category({0x01, 5, 0}), "protocol");
  EXPECT_EQ(category(client_frame(7, "{}")), "protocol");  // not advertised
  EXPECT_EQ(category(client_frame(5, "[1]")), "protocol");
  EXPECT_EQ(category(client_frame(5, R"({"seq":1,"client":"a","v":[NaN,0,0],"w":[0,0]})")), "protocol");
  EXPECT_EQ(category(client_frame(5, R"({"seq":1,"client":"a","v":[1e999,0,0],"w":[0,0]})")), "protocol");
  for (const std::string payload :
       {R"({"client":"a","v":[0,0,0],"w":[0,0]})", R"({"seq":1.5,"client":"a","v":[0,0,0],"w":[0,0]})",
        R"({"seq":18446744073709551615,"client":"a","v":[0,0,0],"w":[0,0]})",
        R"({"seq":1,"client":7,"v":[0,0,0],"w":[0,0]})", R"({"seq":1,"client":"a","v":[0,0],"w":[0,0]})",
        R"({"seq":1,"client":"a","v":[0,0,0],"w":[0,"0"]})", R"({"seq":1,"client":"a","v":[0,0,0]})"}) {
    EXPECT_EQ(category(client_frame(5, payload)), "command") << payload;
  }
  for (const std::string& payload : std::vector<std::string>{R"({"action":"steal","client":"a"})", R"({"action":"take"})",
                                    R"({"action":"take","client":""})",
                                    R"({"action":"take","client":")" + std::string(129, 'x') + "\"}"}) {
    EXPECT_EQ(category(client_frame(6, payload)), "control") << payload;
  }
}

TEST(Protocol, StatusIdsAreTheCallersAndTheCategoryIsKept) {
  const nlohmann::json status = status_message(StatusLevel::Error, "no", 41, "command");
  EXPECT_EQ(status["op"], "status");
  EXPECT_EQ(status["level"], 2);
  EXPECT_EQ(status["id"], "41");
  EXPECT_EQ(status["category"], "command");
}

// The byte layouts of foxglove-sdk's ws protocol (commit ca8a1ced, rust/foxglove/src/protocol/v1/
// snapshots): its encodings of the same messages, byte for byte.
TEST(Playback, EncodesTimeAndPlaybackStateAsFoxgloveSdk) {
  const auto time = time_message(1234567890);
  EXPECT_EQ(std::vector<std::uint8_t>(time.begin(), time.end()),
            (std::vector<std::uint8_t>{0x02, 0xd2, 0x02, 0x96, 0x49, 0x00, 0x00, 0x00, 0x00}));
  const std::string request_id = "i-am-a-request";
  std::vector<std::uint8_t> expected{0x05, 0x00, 0x39, 0x30, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
                                     0x00, 0x00, 0x80, 0x3f, 0x00, 0x0e, 0x00, 0x00, 0x00};
  expected.insert(expected.end(), request_id.begin(), request_id.end());
  EXPECT_EQ(encode_playback_state({.status = PlaybackStatus::Playing,
                                   .current_time = 12345,
                                   .playback_speed = 1.0f,
                                   .did_seek = false,
                                   .request_id = request_id}),
            expected);
  const std::vector<std::uint8_t> seeked = encode_playback_state(
      {.status = PlaybackStatus::Ended, .current_time = 0, .playback_speed = 2.0f, .did_seek = true});
  EXPECT_EQ(seeked.size(), 19u);
  EXPECT_EQ(seeked[1], 3);
  EXPECT_EQ(seeked[14], 1);
}

TEST(Playback, DecodesTheControlRequestOfFoxgloveSdk) {
  const std::vector<std::uint8_t> play_with_seek{0x03, 0x00, 0x00, 0x00, 0x80, 0x3f, 0x01, 0x15, 0xcd,
                                                 0x5b, 0x07, 0x00, 0x00, 0x00, 0x00, 0x07, 0x00, 0x00,
                                                 0x00, 0x73, 0x6f, 0x6d, 0x65, 0x2d, 0x69, 0x64};
  const PlaybackControlRequest request =
      expect_decoded<PlaybackControlRequest>(decode_binary_message(play_with_seek, {}));
  EXPECT_EQ(request.command, PlaybackControlRequest::Command::Play);
  EXPECT_EQ(request.playback_speed, 1.0f);
  EXPECT_EQ(request.seek_time, std::optional<std::uint64_t>(123456789));
  EXPECT_EQ(request.request_id, "some-id");

  std::vector<std::uint8_t> pause = play_with_seek;
  pause[1] = 1;
  pause[6] = 0;  // no seek: the seek time's bytes are there and ignored
  const PlaybackControlRequest paused = expect_decoded<PlaybackControlRequest>(decode_binary_message(pause, {}));
  EXPECT_EQ(paused.command, PlaybackControlRequest::Command::Pause);
  EXPECT_EQ(paused.seek_time, std::nullopt);

  std::vector<std::uint8_t> unknown_command = play_with_seek;
  unknown_command[1] = 2;
  EXPECT_EQ(expect_error(decode_binary_message(unknown_command, {})).category, "protocol");
  const std::vector<std::uint8_t> cut(play_with_seek.begin(), play_with_seek.end() - 1);
  EXPECT_EQ(expect_error(decode_binary_message(cut, {})).category, "protocol");
  std::vector<std::uint8_t> longer = play_with_seek;
  longer.push_back(0);
  EXPECT_EQ(expect_error(decode_binary_message(longer, {})).category, "protocol");
  EXPECT_EQ(expect_error(decode_binary_message(std::vector<std::uint8_t>{0x03}, {})).category, "protocol");
}

TEST(SendQueue, ASeekDropsTheWaitingFramesAndTime) {
  const auto latest = [](LatestWins key, const std::string& text) {
    return OutgoingMessage{.replaces = key, .binary = true, .payload = std::make_shared<const std::string>(text)};
  };
  SendQueue queue(8);
  queue.push(latest({.channel_id = 1}, "being written"));
  queue.begin_write();
  queue.push(latest({.channel_id = 1}, "old state"));
  queue.push(OutgoingMessage{.payload = std::make_shared<const std::string>("status")});
  queue.push(latest({.kind = LatestWins::Kind::Time}, "old time"));
  EXPECT_EQ(queue.push(latest({.kind = LatestWins::Kind::Time}, "newer time")), SendQueue::Push::Replaced);
  queue.drop_frames();
  EXPECT_EQ(queue.size(), 2u);
  queue.end_write();
  EXPECT_EQ(*queue.begin_write().payload, "status");
}

TEST(SendQueue, LatestFrameOfAChannelWins) {
  const auto frame = [](std::optional<Channel> channel, const std::string& text) {
    std::optional<LatestWins> replaces;
    if (channel) replaces = LatestWins{.channel_id = static_cast<std::uint32_t>(*channel)};
    return OutgoingMessage{.replaces = replaces, .binary = true, .payload = std::make_shared<const std::string>(text)};
  };
  SendQueue queue(3);
  EXPECT_EQ(queue.push(frame(Channel::State, "s1")), SendQueue::Push::Queued);
  EXPECT_EQ(*queue.begin_write().payload, "s1");  // being written: never replaced
  EXPECT_EQ(queue.push(frame(Channel::State, "s2")), SendQueue::Push::Queued);
  EXPECT_EQ(queue.push(frame(std::nullopt, "status")), SendQueue::Push::Queued);
  EXPECT_EQ(queue.push(frame(Channel::State, "s3")), SendQueue::Push::Replaced);
  EXPECT_EQ(queue.push(frame(Channel::Scene, "scene")), SendQueue::Push::Full);
  EXPECT_EQ(queue.push(frame(std::nullopt, "status")), SendQueue::Push::Full);
  queue.end_write();
  EXPECT_EQ(*queue.begin_write().payload, "s3");
  queue.end_write();
  EXPECT_EQ(*queue.begin_write().payload, "status");
  queue.end_write();
  EXPECT_TRUE(queue.empty());
}

TEST(Frames, GridHoldsTheProjectedImportance) {
  core::PlanarImportance planar{.nx = 2, .ny = 1, .cell_size = 0.5, .origin = Vector2(-1.0, 2.0), .values = {1.0f, 0.5f}};
  const nlohmann::json grid = importance_json(1.5, planar, 0.4);
  EXPECT_EQ(grid["column_count"], 2);
  EXPECT_EQ(grid["row_stride"], 8);
  EXPECT_EQ(grid["cell_stride"], 4);
  EXPECT_EQ(grid["fields"][0]["type"], 7);
  EXPECT_EQ(grid["pose"]["position"]["x"], -1.0);
  EXPECT_EQ(grid["timestamp"]["sec"], 1);
  EXPECT_EQ(grid["timestamp"]["nsec"], 500000000);
  // 1.0f = 00 00 80 3F, 0.5f = 00 00 00 3F.
  EXPECT_EQ(grid["data"], "AACAPwAAAD8=");
}

TEST(Frames, VirtualArrowPointsAlongTheAxis) {
  core::VirtualDrone virtual_drone{.position = Vector3(1, 2, 2.2), .yaw = 0.5, .pitch = 0.3};
  const nlohmann::json scene = scene_json(0.0, core::Swarm::from_poses({Vector5(0, 0, 2.2, 0, 1.2)}), virtual_drone, {});
  ASSERT_EQ(scene["entities"].size(), 2u);
  EXPECT_EQ(scene["entities"][0]["id"], "drone/0");
  const nlohmann::json& q = scene["entities"][1]["arrows"][0]["pose"]["orientation"];
  const Eigen::Quaterniond orientation(q["w"].get<double>(), q["x"].get<double>(), q["y"].get<double>(), q["z"].get<double>());
  EXPECT_LT((orientation * Vector3::UnitX() - virtual_drone.axis()).norm(), 1e-9);
}

nlohmann::json read_fixture(const std::string& name) {
  std::ifstream file(STEALTHCOV_SOURCE_DIR "/tests/web/fixtures/" + name);
  if (!file) ADD_FAILURE() << "cannot open the fixture " << name;
  return file ? nlohmann::json::parse(file) : nlohmann::json();
}

// The /model frame of tests/web/fixtures/model_frame.json, which the page's decoder reads back in
// tests/web/unit.mjs: the two sides of the wire format meet in that file.
TEST(Frames, ModelIsTheFixturesTypedArrays) {
  const nlohmann::json fixture = read_fixture("model_frame.json");
  recon::LabelledMesh mesh;
  for (const auto& v : fixture["mesh"]["vertices"]) mesh.vertices.emplace_back(v[0], v[1], v[2]);
  for (const auto& c : fixture["mesh"]["vertex_colors"]) mesh.vertex_colors.emplace_back(c[0], c[1], c[2]);
  for (const auto& t : fixture["mesh"]["triangles"]) mesh.triangles.emplace_back(t[0], t[1], t[2]);
  EXPECT_EQ(model_json(fixture["time"], mesh), fixture["frame"]);

  mesh.vertex_colors.clear();
  const nlohmann::json uncoloured = model_json(0.0, mesh);
  EXPECT_EQ(uncoloured["colors"], "");
  EXPECT_EQ(uncoloured["positions"], fixture["frame"]["positions"]);
  mesh.triangles.emplace_back(0, 4, 1);
  EXPECT_THROW(model_json(0.0, mesh), std::invalid_argument);
}

// The colour at `fraction` of a colormap linear between its stops [[fraction, r, g, b], …].
Eigen::Vector3d between_stops(const nlohmann::json& stops, double fraction) {
  std::size_t k = 1;
  while (k + 1 < stops.size() && stops[k][0].get<double>() < fraction) ++k;
  const double f0 = stops[k - 1][0], f1 = stops[k][0];
  const double w = std::clamp((fraction - f0) / (f1 - f0), 0.0, 1.0);
  Eigen::Vector3d colour;
  for (int c = 0; c < 3; ++c) colour[c] = (1 - w) * stops[k - 1][c + 1].get<double>() + w * stops[k][c + 1].get<double>();
  return colour;
}

// serverInfo's colormap is the figures' heat_color, and tests/web/fixtures/heat_colormap.json holds
// both: the page's heatColor is checked against the same stops and samples in tests/web/unit.mjs.
TEST(Frames, ColormapStopsAreTheFiguresHeatColor) {
  const nlohmann::json stops = heat_colormap_stops();
  ASSERT_GE(stops.size(), 2u);
  EXPECT_EQ(stops.front()[0], 0.0);
  EXPECT_EQ(stops.back()[0], 1.0);
  for (int k = 0; k <= 1000; ++k) {
    const double fraction = k / 1000.0;
    EXPECT_LT((between_stops(stops, fraction) - recon::heat_color(fraction).cast<double>()).norm(), 1e-6) << fraction;
  }
  const nlohmann::json fixture = read_fixture("heat_colormap.json");
  EXPECT_EQ(stops, fixture["stops"]);
  for (const nlohmann::json& sample : fixture["samples"]) {
    const double fraction = sample[0].is_null() ? std::numeric_limits<double>::quiet_NaN() : sample[0].get<double>();
    const Eigen::Vector3d expected(sample[1], sample[2], sample[3]);
    EXPECT_LT((recon::heat_color(fraction).cast<double>() - expected).norm(), 1e-6) << sample;
  }
}

// Whether `value` has one of the JSON Schema types `type` names (a string or a list of them).
bool has_schema_type(const nlohmann::json& value, const nlohmann::json& type) {
  if (type.is_array()) {
    return std::any_of(type.begin(), type.end(), [&](const nlohmann::json& t) { return has_schema_type(value, t); });
  }
  if (type == "integer") return value.is_number_integer();
  return value.type_name() == type.get<std::string>();
}

// The advertised schema of `topic`, parsed.
nlohmann::json advertised_schema(const std::string& topic) {
  const nlohmann::json advertise = advertise_message();
  const auto channel = std::find_if(advertise["channels"].begin(), advertise["channels"].end(),
                                    [&](const nlohmann::json& c) { return c["topic"] == topic; });
  if (channel == advertise["channels"].end()) {
    ADD_FAILURE() << topic << " is not advertised";
    return {};
  }
  return nlohmann::json::parse((*channel)["schema"].get<std::string>());
}

// The frame has exactly the schema's keys, in its order, each of its type.
void expect_matches_schema(const nlohmann::json& frame, const nlohmann::json& schema) {
  std::vector<std::string> keys;
  for (const auto& [key, value] : frame.items()) {
    keys.push_back(key);
    ASSERT_TRUE(schema["properties"].contains(key)) << key;
    EXPECT_TRUE(has_schema_type(value, schema["properties"][key]["type"])) << key << " = " << value;
  }
  EXPECT_EQ(nlohmann::json(keys), schema["required"]);
}

TEST(Frames, ModelIsWhatItsSchemaSays) {
  const recon::LabelledMesh mesh{.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, .triangles = {{0, 1, 2}}};
  const nlohmann::json schema = advertised_schema("/model");
  EXPECT_EQ(schema["title"], "stealthcov.Mesh");
  expect_matches_schema(model_json(0.5, mesh), schema);
}

TEST(Frames, StateCarriesTheCommandBesideTheAppliedCommand) {
  StateFrame frame{.time = 12.5, .command = (Vector5() << 0.5, 0, 0, 0.15, 0).finished(),
                   .applied_command = (Vector5() << 0.21, 0, 0, 0.15, 0).finished(), .human_clipped = true,
                   .axis_reseat = 2e-9};
  const nlohmann::json state = state_json(frame);
  EXPECT_EQ(state["command"], nlohmann::json({0.5, 0.0, 0.0, 0.15, 0.0}));
  EXPECT_EQ(state["applied_command"], nlohmann::json({0.21, 0.0, 0.0, 0.15, 0.0}));
  EXPECT_EQ(state["human_clipped"], true);
  EXPECT_EQ(state["axis_reseat"], 2e-9);

  // The frame is what the advertised schema says: the same keys, each of its type.
  const nlohmann::json schema = advertised_schema("/state");
  expect_matches_schema(state, schema);
  for (const char* key : {"command", "applied_command"}) {
    EXPECT_EQ(state[key].size(), schema["properties"][key]["maxItems"]) << key;
  }
}

class OperatorLinkTest : public ::testing::Test {
 protected:
  sim::CommandLimits limits{.linear = 0.5, .angular = 0.15, .deadman_timeout = 0.3};
  OperatorLink link{limits};
  WallClock::time_point now = WallClock::now();
  Vector5 command = (Vector5() << 0.3, -0.9, 0, 0.2, 0).finished();
};

TEST_F(OperatorLinkTest, OneHolderUntilReleaseOrDisconnect) {
  EXPECT_TRUE(link.take(1, "a").accepted);
  const Verdict refused = link.take(2, "b");
  EXPECT_FALSE(refused.accepted);
  EXPECT_NE(refused.reason.find("held by a"), std::string::npos);
  EXPECT_FALSE(link.release(2, "b").accepted);
  EXPECT_FALSE(link.release(2, "a").accepted);  // the lease's id on another connection
  EXPECT_TRUE(link.release(1, "a").accepted);
  EXPECT_TRUE(link.take(2, "b").accepted);
  link.disconnect(2);
  EXPECT_EQ(link.lease().holder, std::nullopt);
}

TEST_F(OperatorLinkTest, ReleaseNeedsTheLeasesOwnClientId) {
  ASSERT_TRUE(link.take(1, "a").accepted);
  ASSERT_TRUE(link.command(1, "a", 1, command, now).accepted);
  const Verdict refused = link.release(1, "mallory");
  EXPECT_FALSE(refused.accepted);
  EXPECT_NE(refused.reason.find("'a'"), std::string::npos) << refused.reason;
  EXPECT_EQ(link.lease().holder, "a");  // nothing changed: still held, the command still fresh
  EXPECT_TRUE(link.fresh_command(now));
  EXPECT_FALSE(link.take(1, "b").accepted);  // the holder cannot rename its lease either
  EXPECT_TRUE(link.take(1, "a").accepted);
  EXPECT_TRUE(link.release(1, "a").accepted);
  EXPECT_EQ(link.lease().holder, std::nullopt);
  EXPECT_FALSE(link.fresh_command(now));
}

TEST_F(OperatorLinkTest, CommandsFromTheHolderInOrderAndFinite) {
  EXPECT_FALSE(link.command(1, "a", 1, command, now).accepted);  // nobody holds control
  ASSERT_TRUE(link.take(1, "a").accepted);
  EXPECT_FALSE(link.command(2, "b", 1, command, now).accepted);  // a viewer
  EXPECT_FALSE(link.command(1, "someone", 1, command, now).accepted);
  const Verdict accepted = link.command(1, "a", 5, command, now);
  EXPECT_TRUE(accepted.accepted);
  EXPECT_EQ(accepted.reason, "command accepted, saturated");
  EXPECT_FALSE(link.command(1, "a", 5, command, now).accepted);
  EXPECT_FALSE(link.command(1, "a", 4, command, now).accepted);
  Vector5 infinite = command;
  infinite[1] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(link.command(1, "a", 6, infinite, now).accepted);
  EXPECT_EQ(link.lease().last_seq, 5);
  const auto fresh = link.fresh_command(now);
  ASSERT_TRUE(fresh);
  EXPECT_EQ(fresh->value, command);
}

TEST_F(OperatorLinkTest, DeadmanInWallTime) {
  ASSERT_TRUE(link.take(1, "a").accepted);
  ASSERT_TRUE(link.command(1, "a", 1, command, now).accepted);
  EXPECT_TRUE(link.fresh_command(now + 250ms));
  EXPECT_FALSE(link.fresh_command(now + 350ms));
  ASSERT_TRUE(link.command(1, "a", 2, command, now + 350ms).accepted);
  EXPECT_TRUE(link.fresh_command(now + 400ms));
  link.disconnect(1);
  EXPECT_FALSE(link.fresh_command(now + 400ms));
}

TEST_F(OperatorLinkTest, LiveInputHandsOverWhatItApplies) {
  LiveInput input(link, 1.0);
  const core::VirtualDrone virtual_drone;
  EXPECT_FALSE(input.latest(0.0, virtual_drone));  // nobody holds control: the gate's deadman
  EXPECT_FALSE(input.applied());
  ASSERT_TRUE(link.take(1, "a").accepted);
  ASSERT_TRUE(link.command(1, "a", 1, command, WallClock::now()).accepted);
  const auto latest = input.latest(0.05, virtual_drone);
  ASSERT_TRUE(latest);
  EXPECT_EQ(latest->time, 0.05);  // stamped now, so the gate sees it fresh
  EXPECT_EQ(latest->value, command);
  ASSERT_TRUE(input.applied());  // what the live mission logs to commands.csv
  EXPECT_EQ(input.applied()->value, command);
  ASSERT_TRUE(link.release(1, "a").accepted);
  EXPECT_FALSE(input.latest(0.1, virtual_drone));
  EXPECT_FALSE(input.applied());
}

}  // namespace
}  // namespace stealthcov::serve
