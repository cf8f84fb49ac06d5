// `stealthcov replay` over loopback: the recording of a real 12 s run of configs/live_small.yaml
// (with its reconstruction: /model at 10 s and 12 s) served by an in-process server on an
// ephemeral port, against a Foxglove client that speaks the playback messages; and the program's
// errors for files that are no recording.
#include <algorithm>
#include <bit>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/mcap.hpp"
#include "stealthcov/run/scenario_runner.hpp"
#include "stealthcov/serve/server.hpp"
#include "../support/run_program.hpp"

namespace stealthcov::serve {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr std::uint64_t kSecond = 1'000'000'000;

std::filesystem::path temporary_directory(const std::string& stem) {
  std::random_device device;
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / (stem + "-" + std::to_string(device()));
  std::filesystem::create_directories(path);
  return path;
}

std::uint64_t get_le(const std::string& bytes, std::size_t offset, int count) {
  std::uint64_t value = 0;
  for (int k = 0; k < count; ++k) value |= std::uint64_t(std::uint8_t(bytes[offset + k])) << (8 * k);
  return value;
}

// One message from the server, by kind.
struct Message {
  enum class Kind { Text, Data, Time, PlaybackState, Other } kind = Kind::Other;
  json body;                      // Text: the message; Data: the payload
  std::string payload;            // Data: as sent
  std::uint32_t subscription = 0;  // Data
  std::uint64_t timestamp = 0;     // Data, Time; PlaybackState: current_time
  // PlaybackState
  int status = -1;
  float speed = 0;
  bool did_seek = false;
  std::string request_id;
};

Message parse(bool text, const std::string& data) {
  Message message;
  if (text) {
    message.kind = Message::Kind::Text;
    message.body = json::parse(data);
    return message;
  }
  switch (std::uint8_t(data.at(0))) {
    case 0x01:
      message.kind = Message::Kind::Data;
      message.subscription = static_cast<std::uint32_t>(get_le(data, 1, 4));
      message.timestamp = get_le(data, 5, 8);
      message.payload = data.substr(13);
      message.body = json::parse(message.payload);
      break;
    case 0x02:
      EXPECT_EQ(data.size(), 9u);
      message.kind = Message::Kind::Time;
      message.timestamp = get_le(data, 1, 8);
      break;
    case 0x05: {
      message.kind = Message::Kind::PlaybackState;
      message.status = std::uint8_t(data.at(1));
      message.timestamp = get_le(data, 2, 8);
      message.speed = std::bit_cast<float>(static_cast<std::uint32_t>(get_le(data, 10, 4)));
      message.did_seek = data.at(14) != 0;
      const std::size_t length = get_le(data, 15, 4);
      EXPECT_EQ(data.size(), 19 + length);
      message.request_id = data.substr(19);
      break;
    }
    default:
      ADD_FAILURE() << "unknown opcode " << int(std::uint8_t(data[0]));
  }
  return message;
}

// A blocking Foxglove client with a timeout on every read.
class Client {
 public:
  explicit Client(unsigned short port) : ws_(ioc_) {
    beast::get_lowest_layer(ws_).connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.set_option(websocket::stream_base::decorator([](websocket::request_type& request) {
      request.set(beast::http::field::sec_websocket_protocol, "foxglove.websocket.v1");
    }));
    ws_.read_message_max(64 * 1024 * 1024);
    ws_.handshake("127.0.0.1:" + std::to_string(port), "/ws");
  }

  // The next message, or null after `timeout`.
  std::optional<Message> next(std::chrono::milliseconds timeout = 5s) {
    if (!reading_) {
      reading_ = true;
      read_result_.reset();
      buffer_.clear();
      ws_.async_read(buffer_, [this](beast::error_code ec, std::size_t) { read_result_ = ec; });
    }
    ioc_.restart();
    ioc_.run_for(timeout);
    if (!read_result_ || *read_result_) return std::nullopt;
    reading_ = false;
    return parse(ws_.got_text(), beast::buffers_to_string(buffer_.data()));
  }

  // Every message until one holds for `until` (which is returned last); fails after 20 s.
  std::vector<Message> read_until(const std::function<bool(const Message&)>& until) {
    std::vector<Message> messages;
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (std::chrono::steady_clock::now() < deadline) {
      std::optional<Message> message = next();
      if (!message) break;
      messages.push_back(std::move(*message));
      if (until(messages.back())) return messages;
    }
    ADD_FAILURE() << "the awaited message did not come";
    return messages;
  }

  // Every message of the next `period`.
  std::vector<Message> read_for(std::chrono::milliseconds period) {
    std::vector<Message> messages;
    const auto end = std::chrono::steady_clock::now() + period;
    for (auto now = std::chrono::steady_clock::now(); now < end; now = std::chrono::steady_clock::now()) {
      std::optional<Message> message = next(std::chrono::duration_cast<std::chrono::milliseconds>(end - now));
      if (message) messages.push_back(std::move(*message));
    }
    return messages;
  }

  // Reads serverInfo and advertise, and subscribes to every channel (subscription id = channel id + 100).
  void join() {
    const std::vector<Message> head = read_until([](const Message& m) {
      return m.kind == Message::Kind::Text && m.body["op"] == "advertise";
    });
    for (const Message& message : head) {
      if (message.kind == Message::Kind::Text && message.body["op"] == "serverInfo") server_info = message.body;
    }
    advertise = head.back().body;
    json subscriptions = json::array();
    for (const json& channel : advertise["channels"]) {
      const std::uint32_t id = channel["id"];
      topic_of_subscription[id + 100] = channel["topic"];
      subscriptions.push_back({{"id", id + 100}, {"channelId", id}});
    }
    send_text({{"op", "subscribe"}, {"subscriptions", subscriptions}});
  }

  void send_text(const json& message) {
    ws_.text(true);
    ws_.write(asio::buffer(message.dump()));
  }
  void send_binary(const std::string& bytes) {
    ws_.binary(true);
    ws_.write(asio::buffer(bytes));
  }

  // PlaybackControlRequest (0x03): command 0 play / 1 pause, speed, had_seek, seek time, request id.
  void control(int command, float speed, std::optional<std::uint64_t> seek, const std::string& request_id) {
    std::string bytes(1 + 1 + 4 + 1 + 8 + 4, '\0');
    const auto put = [&](std::size_t offset, std::uint64_t value, int count) {
      for (int k = 0; k < count; ++k) bytes[offset + k] = char((value >> (8 * k)) & 0xFF);
    };
    bytes[0] = 0x03;
    bytes[1] = char(command);
    put(2, std::bit_cast<std::uint32_t>(speed), 4);
    bytes[6] = seek ? 1 : 0;
    put(7, seek.value_or(0), 8);
    put(15, request_id.size(), 4);
    send_binary(bytes + request_id);
  }

  json server_info, advertise;
  std::map<std::uint32_t, std::string> topic_of_subscription;

 private:
  asio::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  bool reading_ = false;
  std::optional<beast::error_code> read_result_;
};

bool is_state(const Message& message, const std::string& request_id) {
  return message.kind == Message::Kind::PlaybackState && message.request_id == request_id;
}

constexpr int kPlaying = 0, kPaused = 1, kEnded = 3;

class Replay : public ::testing::Test {
 protected:
  // One real run for every test: 12 s of live_small, reconstruction and all.
  static void SetUpTestSuite() {
    run_dir_ = new std::filesystem::path(temporary_directory("stealthcov-replay-run"));
    const io::ScenarioConfig config = io::load_scenario(
        std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml", {{"scenario.duration", "12"}});
    run::run_scenario(config, *run_dir_, {});
    recording_ = new io::McapContents(io::read_mcap(*run_dir_ / "recording.mcap"));
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*run_dir_);
    delete run_dir_;
    delete recording_;
  }

  void start(double speed, bool loop = false) {
    ASSERT_TRUE(recording_->finished) << recording_->damage;
    web_root_ = temporary_directory("stealthcov-replay-web");
    std::ofstream(web_root_ / "index.html") << "<!doctype html><title>test page</title>\n";
    ServeOptions options{.listen = "127.0.0.1:0", .speed = speed, .loop = loop, .web_root = web_root_};
    server_.emplace(*run_dir_ / "recording.mcap", options);
    server_->start();
  }

  void TearDown() override {
    if (server_) server_->stop();
    std::filesystem::remove_all(web_root_);
  }

  static std::string topic_of(std::uint16_t channel_id) {
    for (const io::McapChannel& channel : recording_->channels) {
      if (channel.id == channel_id) return channel.topic;
    }
    return "?";
  }

  // Each topic's latest message at or before `time` in the recording.
  static std::map<std::string, const io::McapMessage*> latest_at(std::uint64_t time) {
    std::map<std::string, const io::McapMessage*> latest;
    for (const io::McapMessage& message : recording_->messages) {
      if (message.log_time > time) continue;
      const io::McapMessage*& entry = latest[topic_of(message.channel_id)];
      if (!entry || message.log_time >= entry->log_time) entry = &message;
    }
    return latest;
  }

  static std::uint64_t first_time() { return recording_->messages.front().log_time; }
  static std::uint64_t last_time() {
    std::uint64_t last = 0;
    for (const io::McapMessage& message : recording_->messages) last = std::max(last, message.log_time);
    return last;
  }

  static inline std::filesystem::path* run_dir_ = nullptr;
  static inline io::McapContents* recording_ = nullptr;
  std::optional<LiveServer> server_;
  std::filesystem::path web_root_;
};

TEST_F(Replay, AdvertisesTheRecordingsChannelsAndItsTimeRange) {
  start(1.0);
  Client client(server_->port());
  client.join();
  EXPECT_EQ(client.server_info["capabilities"], json::array({"time", "playbackControl"}));
  EXPECT_EQ(client.server_info["dataStartTime"], json({{"sec", first_time() / kSecond}, {"nsec", first_time() % kSecond}}));
  EXPECT_EQ(client.server_info["dataEndTime"], json({{"sec", last_time() / kSecond}, {"nsec", last_time() % kSecond}}));
  EXPECT_EQ(last_time(), 12 * kSecond);
  std::map<std::uint16_t, const io::McapSchema*> schemas;
  for (const io::McapSchema& schema : recording_->schemas) schemas[schema.id] = &schema;
  ASSERT_EQ(client.advertise["channels"].size(), recording_->channels.size());
  for (const io::McapChannel& channel : recording_->channels) {
    const auto advertised = std::find_if(client.advertise["channels"].begin(), client.advertise["channels"].end(),
                                         [&](const json& c) { return c["id"] == channel.id; });
    ASSERT_NE(advertised, client.advertise["channels"].end()) << channel.topic;
    EXPECT_EQ((*advertised)["topic"], channel.topic);
    EXPECT_EQ((*advertised)["encoding"], channel.message_encoding);
    EXPECT_EQ((*advertised)["schemaName"], schemas.at(channel.schema_id)->name);
    EXPECT_EQ((*advertised)["schema"], schemas.at(channel.schema_id)->data);
    EXPECT_EQ((*advertised)["schemaEncoding"], schemas.at(channel.schema_id)->encoding);
  }
  std::set<std::string> topics;
  for (const io::McapChannel& channel : recording_->channels) topics.insert(channel.topic);
  EXPECT_EQ(topics, (std::set<std::string>{"/state", "/scene", "/importance", "/model", "/model/scene"}));
}

TEST_F(Replay, SendsTheRecordedPayloadsAtTheirLogTimesToTheEnd) {
  start(1.0);
  Client client(server_->port());
  client.join();
  // From the start at 20× (12 s in 0.6 s).
  client.control(0, 20.0f, first_time(), "restart");
  client.read_until([](const Message& m) { return is_state(m, "restart"); });
  const std::vector<Message> messages = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::PlaybackState && m.status == kEnded;
  });
  EXPECT_EQ(messages.back().timestamp, last_time());
  // By topic and log time, the recording's payloads.
  std::map<std::pair<std::string, std::uint64_t>, std::string> recorded;
  for (const io::McapMessage& message : recording_->messages) {
    recorded[{topic_of(message.channel_id), message.log_time}] = message.data;
  }
  std::map<std::string, std::uint64_t> last_of_topic;
  std::optional<std::uint64_t> last_time_message;
  std::size_t data = 0;
  for (const Message& message : messages) {
    if (message.kind == Message::Kind::Time) {
      if (last_time_message) {
        EXPECT_GE(message.timestamp, *last_time_message);
      }
      last_time_message = message.timestamp;
      continue;
    }
    if (message.kind != Message::Kind::Data) continue;
    ++data;
    const std::string& topic = client.topic_of_subscription.at(message.subscription);
    const auto it = recorded.find({topic, message.timestamp});
    ASSERT_NE(it, recorded.end()) << topic << " at " << message.timestamp << " is not in the recording";
    EXPECT_EQ(message.payload, it->second) << topic << " at " << message.timestamp;
    // Latest wins may skip frames of a slow client, never reorder a channel's.
    if (last_of_topic.contains(topic)) {
      EXPECT_GT(message.timestamp, last_of_topic[topic]) << topic;
    }
    last_of_topic[topic] = message.timestamp;
    ASSERT_TRUE(last_time_message) << "no Time before the first message";
  }
  EXPECT_GT(data, 0u);
  // Each channel's last message (the final model, the final state) is never skipped.
  for (const auto& [topic, latest] : latest_at(last_time())) {
    EXPECT_EQ(last_of_topic[topic], latest->log_time) << topic;
  }
}

TEST_F(Replay, PauseStopsTheMessagesAndSeekSendsEachChannelsLatestAtThatTime) {
  start(1.0);
  Client client(server_->port());
  client.join();
  client.read_until([](const Message& m) { return m.kind == Message::Kind::Data; });
  client.control(1, 1.0f, std::nullopt, "pause-1");
  const std::vector<Message> until_paused = client.read_until([](const Message& m) { return is_state(m, "pause-1"); });
  EXPECT_EQ(until_paused.back().status, kPaused);
  EXPECT_FALSE(until_paused.back().did_seek);
  for (const Message& message : client.read_for(700ms)) {
    EXPECT_NE(message.kind, Message::Kind::Data) << "a message while paused, at " << message.timestamp;
  }

  // Seek while paused: the state, the new time, then each channel's latest message at 10.5 s
  // (the model of 10 s among them), and nothing more while paused.
  const std::uint64_t seek = 10 * kSecond + kSecond / 2;
  client.control(1, 1.0f, seek, "seek-1");
  const std::vector<Message> until_seeked = client.read_until([](const Message& m) { return is_state(m, "seek-1"); });
  EXPECT_EQ(until_seeked.back().status, kPaused);
  EXPECT_TRUE(until_seeked.back().did_seek);
  EXPECT_EQ(until_seeked.back().timestamp, seek);
  const std::vector<Message> after_seek = client.read_for(700ms);
  ASSERT_FALSE(after_seek.empty());
  EXPECT_EQ(after_seek.front().kind, Message::Kind::Time);
  EXPECT_EQ(after_seek.front().timestamp, seek);
  const auto expected = latest_at(seek);
  ASSERT_TRUE(expected.contains("/model"));
  EXPECT_EQ(expected.at("/model")->log_time, 10 * kSecond);
  std::map<std::string, int> count;
  for (const Message& message : after_seek) {
    if (message.kind != Message::Kind::Data) continue;
    const std::string& topic = client.topic_of_subscription.at(message.subscription);
    ++count[topic];
    ASSERT_TRUE(expected.contains(topic)) << topic;
    EXPECT_EQ(message.timestamp, expected.at(topic)->log_time) << topic;
    EXPECT_EQ(message.payload, expected.at(topic)->data) << topic;
  }
  for (const auto& [topic, message] : expected) EXPECT_EQ(count[topic], 1) << topic;

  // A new client gets the same frames on subscribing.
  Client late(server_->port());
  late.join();
  std::map<std::string, std::uint64_t> late_frames;
  for (const Message& message : late.read_for(700ms)) {
    if (message.kind == Message::Kind::Data) late_frames[late.topic_of_subscription.at(message.subscription)] = message.timestamp;
  }
  EXPECT_EQ(late_frames.size(), expected.size());
  for (const auto& [topic, message] : expected) EXPECT_EQ(late_frames[topic], message->log_time) << topic;

  // Play on from there, at double speed: the next messages are after the seek time.
  client.control(0, 2.0f, std::nullopt, "play-1");
  const std::vector<Message> until_playing = client.read_until([](const Message& m) { return is_state(m, "play-1"); });
  EXPECT_EQ(until_playing.back().status, kPlaying);
  EXPECT_FLOAT_EQ(until_playing.back().speed, 2.0f);
  const std::vector<Message> played = client.read_until([](const Message& m) { return m.kind == Message::Kind::Data; });
  EXPECT_GT(played.back().timestamp, seek);
}

TEST_F(Replay, LoopsBackToTheStartAsASeek) {
  start(40.0, /*loop=*/true);  // 12 s in 0.3 s
  Client client(server_->port());
  client.join();
  const std::vector<Message> until_loop = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::PlaybackState && m.did_seek;
  });
  EXPECT_EQ(until_loop.back().status, kPlaying);
  EXPECT_EQ(until_loop.back().request_id, "");
  EXPECT_LT(until_loop.back().timestamp, first_time() + kSecond / 10);  // the clock runs on from the start
  for (const Message& message : until_loop) {
    EXPECT_FALSE(message.kind == Message::Kind::PlaybackState && message.status == kEnded) << "ended despite --loop";
  }
  // The frames at the start, then the recording plays again.
  const std::vector<Message> again = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::Data && m.timestamp > kSecond;
  });
  EXPECT_EQ(again.front().kind, Message::Kind::Time);
  EXPECT_EQ(again.front().timestamp, first_time());
}

TEST_F(Replay, RefusesClientPublicationsWithAStatus) {
  start(1.0);
  Client client(server_->port());
  client.join();
  client.send_text({{"op", "advertise"},
                    {"channels", {{{"id", 1}, {"topic", "/operator/control"}, {"encoding", "json"},
                                   {"schemaName", "stealthcov.ControlRequest"}}}}});
  const std::vector<Message> refused_advertise = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::Text && m.body["op"] == "status";
  });
  EXPECT_EQ(refused_advertise.back().body["level"], 2);
  EXPECT_NE(refused_advertise.back().body["message"].get<std::string>().find("clientPublish"), std::string::npos);
  client.send_binary(std::string("\x01\x01\x00\x00\x00", 5) + R"({"action":"take","client":"x"})");
  const std::vector<Message> refused_publish = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::Text && m.body["op"] == "status";
  });
  EXPECT_EQ(refused_publish.back().body["level"], 2);
  EXPECT_NE(refused_publish.back().body["message"].get<std::string>().find("clientPublish"), std::string::npos);
  // A malformed playback request is refused too, and the replay goes on.
  client.send_binary(std::string("\x03\x00", 2));
  const std::vector<Message> refused_request = client.read_until([](const Message& m) {
    return m.kind == Message::Kind::Text && m.body["op"] == "status";
  });
  EXPECT_EQ(refused_request.back().body["category"], "protocol");
  client.read_until([](const Message& m) { return m.kind == Message::Kind::Data; });
}

TEST_F(Replay, ReadsACutRecordingToItsLastCompleteChunkWithAWarning) {
  ASSERT_GT(recording_->chunks, 1u);
  const std::filesystem::path cut = *run_dir_ / "cut.mcap";
  std::filesystem::copy_file(*run_dir_ / "recording.mcap", cut, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(cut, std::filesystem::file_size(cut) * 2 / 3);
  web_root_ = temporary_directory("stealthcov-replay-web");
  testing::internal::CaptureStderr();
  server_.emplace(cut, ServeOptions{.listen = "127.0.0.1:0", .web_root = web_root_});
  const std::string warning = testing::internal::GetCapturedStderr();
  EXPECT_NE(warning.find("warning: " + cut.string() + " is not a finished recording"), std::string::npos) << warning;
  server_->start();
  Client client(server_->port());
  client.join();
  const io::McapContents contents = io::read_mcap(cut);
  std::uint64_t end = 0;
  for (const io::McapMessage& message : contents.messages) end = std::max(end, message.log_time);
  EXPECT_LT(end, last_time());
  EXPECT_EQ(client.server_info["dataEndTime"], json({{"sec", end / kSecond}, {"nsec", end % kSecond}}));
}

TEST(ReplayCommand, NamesAFileThatIsMissingOrNoRecording) {
  using test_support::run_program;
  const std::filesystem::path dir = temporary_directory("stealthcov-replay-cli");
  std::string output;
  EXPECT_EQ(run_program("replay " + (dir / "missing.mcap").string(), output), 2);
  EXPECT_NE(output.find((dir / "missing.mcap").string() + ": no such file"), std::string::npos) << output;
  output.clear();
  EXPECT_EQ(run_program("replay " + dir.string(), output), 2);
  EXPECT_NE(output.find(dir.string() + ": a directory; give its recording.mcap"), std::string::npos) << output;
  std::ofstream(dir / "notes.mcap") << "not a recording\n";
  output.clear();
  EXPECT_EQ(run_program("replay " + (dir / "notes.mcap").string(), output), 2);
  EXPECT_NE(output.find((dir / "notes.mcap").string() + ": not an MCAP file"), std::string::npos) << output;
  output.clear();
  EXPECT_EQ(run_program("replay " + (dir / "notes.mcap").string() + " --speed 0", output), 2);
  EXPECT_NE(output.find("--speed 0"), std::string::npos) << output;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace stealthcov::serve
