// `stealthcov serve` over loopback: a Foxglove protocol client against an in-process server on an
// ephemeral port, running configs/live_small.yaml without reconstruction at 10× speed.
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/io/mcap.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/server.hpp"
#include "../support/run_program.hpp"

namespace stealthcov::serve {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr std::uint32_t kCommandChannel = 1, kControlChannel = 2;

std::filesystem::path temporary_directory(const std::string& stem) {
  std::random_device device;
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / (stem + "-" + std::to_string(device()));
  std::filesystem::create_directories(path);
  return path;
}

io::ScenarioConfig small_config(std::vector<io::Override> extra = {}) {
  std::vector<io::Override> overrides{{"reconstruction.enabled", "false"}, {"scenario.duration", "600"}};
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return io::load_scenario(std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml", overrides);
}

// One message from the server: a text (control) message, or message data on a subscription.
struct Message {
  bool text = false;
  json body;  // the control message, or the payload
  std::uint32_t subscription = 0;
  std::uint64_t timestamp_ns = 0;
};

// A blocking Foxglove client with a timeout on every read.
class Client {
 public:
  // Throws beast::system_error when the handshake fails; `response` receives the server's answer.
  Client(unsigned short port, const std::string& subprotocols, const std::string& target = "/ws")
      : ws_(ioc_) {
    beast::get_lowest_layer(ws_).connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.set_option(websocket::stream_base::decorator([subprotocols](websocket::request_type& request) {
      if (!subprotocols.empty()) request.set(http::field::sec_websocket_protocol, subprotocols);
    }));
    ws_.read_message_max(64 * 1024 * 1024);
    ws_.handshake(response_, "127.0.0.1:" + std::to_string(port), target);
  }

  std::string subprotocol() const { return std::string(response_[http::field::sec_websocket_protocol]); }

  // The next message, or null after `timeout` (the read stays pending for the next call).
  std::optional<Message> next(std::chrono::milliseconds timeout = 5s) {
    if (closed_) return std::nullopt;
    if (!reading_) {
      reading_ = true;
      read_result_.reset();
      buffer_.clear();
      ws_.async_read(buffer_, [this](beast::error_code ec, std::size_t) { read_result_ = ec; });
    }
    ioc_.restart();
    ioc_.run_for(timeout);
    if (!read_result_) return std::nullopt;
    reading_ = false;
    if (*read_result_) {
      closed_ = true;
      return std::nullopt;
    }
    Message message;
    const std::string data = beast::buffers_to_string(buffer_.data());
    if (ws_.got_text()) {
      message.text = true;
      message.body = json::parse(data);
    } else {
      EXPECT_GE(data.size(), 13u);
      EXPECT_EQ(static_cast<std::uint8_t>(data[0]), 0x01);
      for (int k = 0; k < 4; ++k) message.subscription |= std::uint32_t(std::uint8_t(data[1 + k])) << (8 * k);
      for (int k = 0; k < 8; ++k) message.timestamp_ns |= std::uint64_t(std::uint8_t(data[5 + k])) << (8 * k);
      message.body = json::parse(data.substr(13));
    }
    return message;
  }

  // Reads until `accept` holds for a message (others are dropped); null after `timeout` in all.
  std::optional<Message> wait_for(const std::function<bool(const Message&)>& accept,
                                  std::chrono::milliseconds timeout = 10s,
                                  const std::function<void()>& between = {}) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline && !closed_) {
      const std::optional<Message> message = next(between ? 50ms : timeout);
      if (message && accept(*message)) return message;
      if (!message && !between) return std::nullopt;
      if (between) between();
    }
    return std::nullopt;
  }

  std::optional<json> wait_op(const std::string& op) {
    const auto message = wait_for([&](const Message& m) { return m.text && m.body["op"] == op; });
    return message ? std::optional<json>(message->body) : std::nullopt;
  }

  // The next status message of `category`.
  std::optional<json> wait_status(const std::string& category) {
    const auto message =
        wait_for([&](const Message& m) { return m.text && m.body["op"] == "status" && m.body["category"] == category; });
    return message ? std::optional<json>(message->body) : std::nullopt;
  }

  // Reads serverInfo and advertise, subscribes to /state and advertises the client channels.
  void join() {
    ASSERT_TRUE(wait_op("serverInfo"));
    const std::optional<json> advertise = wait_op("advertise");
    ASSERT_TRUE(advertise);
    for (const json& channel : (*advertise)["channels"]) channel_ids_[channel["topic"]] = channel["id"];
    subscribe("/state", kStateSubscription);
    send_text({{"op", "advertise"},
               {"channels", {{{"id", kCommandChannel}, {"topic", "/operator/command"}, {"encoding", "json"},
                              {"schemaName", "stealthcov.OperatorCommand"}},
                             {{"id", kControlChannel}, {"topic", "/operator/control"}, {"encoding", "json"},
                              {"schemaName", "stealthcov.ControlRequest"}}}}});
  }

  std::optional<json> next_state(const std::function<bool(const json&)>& accept = {},
                                 const std::function<void()>& between = {}) {
    const auto message = wait_for(
        [&](const Message& m) { return !m.text && m.subscription == kStateSubscription && (!accept || accept(m.body)); },
        10s, between);
    return message ? std::optional<json>(message->body) : std::nullopt;
  }

  void subscribe(const std::string& topic, std::uint32_t subscription) {
    ASSERT_TRUE(channel_ids_.contains(topic)) << topic << " was not advertised";
    send_text({{"op", "subscribe"}, {"subscriptions", {{{"id", subscription}, {"channelId", channel_ids_[topic]}}}}});
  }

  void send_text(const json& message) { send_raw_text(message.dump()); }
  void send_raw_text(const std::string& text) {
    ws_.text(true);
    ws_.write(asio::buffer(text));
  }
  void publish_raw(std::uint32_t channel, const std::string& payload) {
    std::string frame(5, '\0');
    frame[0] = 0x01;
    for (int k = 0; k < 4; ++k) frame[1 + k] = static_cast<char>((channel >> (8 * k)) & 0xFF);
    frame += payload;
    ws_.binary(true);
    ws_.write(asio::buffer(frame));
  }
  void publish(std::uint32_t channel, const json& payload) { publish_raw(channel, payload.dump()); }

  void control(const std::string& action, const std::string& client) {
    publish(kControlChannel, {{"action", action}, {"client", client}});
  }
  void command(long long seq, const std::string& client, double vx, double vy) {
    publish(kCommandChannel, {{"seq", seq}, {"client", client}, {"v", {vx, vy, 0.0}}, {"w", {0.0, 0.0}}});
  }

  // Drops the connection, as a page that is closed does.
  void disconnect() {
    beast::get_lowest_layer(ws_).close();
    closed_ = true;
  }

 private:
  static constexpr std::uint32_t kStateSubscription = 7;
  asio::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_;
  websocket::response_type response_;
  beast::flat_buffer buffer_;
  bool reading_ = false;
  std::optional<beast::error_code> read_result_;
  std::map<std::string, std::uint32_t> channel_ids_;  // advertised, by topic
  bool closed_ = false;
};

http::response<http::string_body> http_get(unsigned short port, const std::string& target) {
  asio::io_context ioc;
  beast::tcp_stream stream(ioc);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::empty_body> request{http::verb::get, target, 11};
  request.set(http::field::host, "127.0.0.1");
  http::write(stream, request);
  beast::flat_buffer buffer;
  http::response<http::string_body> response;
  http::read(stream, buffer, response);
  return response;
}

class LiveServerTest : public ::testing::Test {
 protected:
  void start(ServeOptions options = {}, std::vector<io::Override> overrides = {}, double speed = 10.0) {
    out_dir_ = temporary_directory("stealthcov-serve-test");
    web_root_ = temporary_directory("stealthcov-serve-web");
    std::ofstream(web_root_ / "index.html") << "<!doctype html><title>test page</title>\n";
    std::filesystem::create_directories(web_root_ / "js");
    std::ofstream(web_root_ / "js" / "main.mjs") << "export {};\n";
    options.listen = "127.0.0.1:0";
    options.speed = speed;
    options.out_dir = out_dir_;
    options.web_root = web_root_;
    server_.emplace(small_config(overrides), options);
    server_->start();
  }

  void TearDown() override {
    if (server_) server_->stop();
    std::filesystem::remove_all(out_dir_);
    std::filesystem::remove_all(web_root_);
  }

  std::unique_ptr<Client> joined_client() {
    auto client = std::make_unique<Client>(server_->port(), "foxglove.websocket.v1");
    client->join();
    return client;
  }

  std::optional<LiveServer> server_;
  std::filesystem::path out_dir_, web_root_;
};

TEST_F(LiveServerTest, AnswersTheSubprotocolOffered) {
  start();
  for (const std::string name : {"foxglove.sdk.v1", "foxglove.websocket.v1"}) {
    Client client(server_->port(), name);
    EXPECT_EQ(client.subprotocol(), name);
    const std::optional<json> info = client.wait_op("serverInfo");
    ASSERT_TRUE(info);
    EXPECT_EQ((*info)["name"], "stealthcov");
    EXPECT_EQ((*info)["capabilities"], json({"clientPublish"}));
    // The page takes its limits, its stale-input age and its colormap from here.
    const json& metadata = (*info)["metadata"];
    for (const char* key : {"max_linear", "max_angular", "deadman_timeout"}) {
      EXPECT_GT(std::stod(metadata[key].get<std::string>()), 0.0) << key;
    }
    EXPECT_EQ(json::parse(metadata["colormap"].get<std::string>()), io::heat_colormap_stops());
    const std::optional<json> advertise = client.wait_op("advertise");
    ASSERT_TRUE(advertise);
    std::vector<std::string> topics;
    for (const json& channel : (*advertise)["channels"]) topics.push_back(channel["topic"]);
    EXPECT_EQ(topics, (std::vector<std::string>{"/state", "/scene", "/model", "/importance"}));
  }
  EXPECT_THROW(Client(server_->port(), "chat"), beast::system_error);
  EXPECT_THROW(Client(server_->port(), ""), beast::system_error);
}

TEST_F(LiveServerTest, StreamsStateWithIncreasingTime) {
  start();
  const auto client = joined_client();
  double last_t = -1.0;
  for (int k = 0; k < 5; ++k) {
    const std::optional<json> state = client->next_state();
    ASSERT_TRUE(state);
    EXPECT_GT((*state)["t"].get<double>(), last_t);
    last_t = (*state)["t"];
    EXPECT_EQ((*state)["stealth_mode"], "exact");
    EXPECT_TRUE((*state)["deadman"].get<bool>());  // nobody holds control
    EXPECT_TRUE((*state)["holder"].is_null());
  }
}

// docs/live_protocol.md: /state at 10 Hz of wall time. At speed 1 (steps 50 ms apart), the mean
// period over a few seconds, with a tolerance wide enough for a loaded machine and narrow enough
// for the 7.5–8 Hz that a schedule restarting from each step's end gives.
TEST_F(LiveServerTest, SendsStateAtTenHertz) {
  start({}, {}, 1.0);
  const auto client = joined_client();
  ASSERT_TRUE(client->next_state());
  const auto first = std::chrono::steady_clock::now();
  auto last = first;
  int periods = 0;
  while (last - first < 3s) {
    ASSERT_TRUE(client->next_state());
    last = std::chrono::steady_clock::now();
    ++periods;
  }
  const double mean_period_ms = std::chrono::duration<double, std::milli>(last - first).count() / periods;
  EXPECT_GT(mean_period_ms, 85.0);
  EXPECT_LT(mean_period_ms, 115.0);
}

TEST_F(LiveServerTest, CommandMovesTheVirtualDrone) {
  start();
  const auto client = joined_client();
  client->control("take", "alice");
  const std::optional<json> taken = client->wait_status("control");
  ASSERT_TRUE(taken);
  EXPECT_EQ((*taken)["level"], 0) << (*taken)["message"];
  const std::optional<json> before = client->next_state([](const json& s) { return s["holder"] == "alice"; });
  ASSERT_TRUE(before);
  const double x0 = (*before)["virtual"]["position"][0], y0 = (*before)["virtual"]["position"][1];

  long long seq = 0;
  const auto keep_commanding = [&] { client->command(++seq, "alice", 0.3, -0.2); };
  keep_commanding();
  const std::optional<json> moved = client->next_state(
      [&](const json& s) {
        return s["virtual"]["position"][0].get<double>() > x0 + 0.05 && s["virtual"]["position"][1].get<double>() < y0 - 0.03;
      },
      keep_commanding);
  ASSERT_TRUE(moved) << "the virtual drone did not move in +x and -y";
  EXPECT_FALSE((*moved)["deadman"].get<bool>());
  EXPECT_DOUBLE_EQ((*moved)["command"][0], 0.3);
  EXPECT_DOUBLE_EQ((*moved)["command"][1], -0.2);
  EXPECT_GT((*moved)["last_seq"].get<long long>(), 0);
}

TEST_F(LiveServerTest, RefusesBadMessagesAndKeepsServing) {
  start();
  const auto holder = joined_client();
  const auto watcher = joined_client();
  holder->control("take", "alice");
  ASSERT_TRUE(holder->wait_status("control"));
  holder->command(5, "alice", 0.1, 0.0);

  const auto expect_refused = [&](const std::string& id, const std::string& what) {
    const std::optional<json> status = holder->wait_status(id);
    ASSERT_TRUE(status) << what;
    EXPECT_EQ((*status)["level"], 2) << what;
    EXPECT_FALSE((*status)["message"].get<std::string>().empty()) << what;
  };
  holder->send_raw_text("{\"op\": \"subscribe\", ");
  expect_refused("protocol", "malformed JSON");
  holder->send_raw_text(std::string(100 * 1024, ' '));
  expect_refused("protocol", "oversized message");
  holder->send_text({{"op", "getParameters"}});
  expect_refused("protocol", "unknown op");
  holder->publish_raw(kCommandChannel, R"({"seq": 6, "client": "alice", "v": [NaN, 0, 0], "w": [0, 0]})");
  expect_refused("protocol", "NaN");
  holder->publish_raw(kCommandChannel, R"({"seq": 7, "client": "alice", "v": [1e999, 0, 0], "w": [0, 0]})");
  expect_refused("protocol", "infinity");
  holder->command(3, "alice", 0.4, 0.0);
  expect_refused("command", "out-of-order seq");
  holder->publish(99, {{"seq", 8}});
  expect_refused("protocol", "unknown channel");
  holder->publish_raw(kCommandChannel, R"({"seq": 9, "client": "alice", "v": [0.2, 0], "w": [0, 0]})");
  expect_refused("command", "wrong shape");

  // Nothing changed: the lease's last seq is still 5, and the other client still gets state.
  const std::optional<json> state = watcher->next_state([](const json& s) { return s["holder"] == "alice"; });
  ASSERT_TRUE(state);
  const std::optional<json> later = watcher->next_state();
  ASSERT_TRUE(later);
  EXPECT_GT((*later)["t"].get<double>(), (*state)["t"].get<double>());
  EXPECT_EQ((*later)["last_seq"], 5);
}

TEST_F(LiveServerTest, RefusesMessagesBeyondTheRate) {
  start();
  const auto holder = joined_client();
  holder->control("take", "alice");
  ASSERT_TRUE(holder->wait_status("control"));
  for (int seq = 1; seq <= 150; ++seq) holder->command(seq, "alice", 0.1, 0.0);
  const std::optional<json> status = holder->wait_status("rate");
  ASSERT_TRUE(status) << "150 commands at once were all accepted";
  EXPECT_EQ((*status)["level"], 2);
  // The ones within the rate were applied, and the connection still works.
  const std::optional<json> state = holder->next_state([](const json& s) { return s["last_seq"].get<long long>() > 0; });
  ASSERT_TRUE(state);
  EXPECT_LT((*state)["last_seq"].get<long long>(), 150);
}

TEST_F(LiveServerTest, ViewersCommandIsRefusedWithAReason) {
  start();
  const auto holder = joined_client();
  const auto viewer = joined_client();
  holder->control("take", "alice");
  ASSERT_TRUE(holder->wait_status("control"));
  viewer->command(1, "bob", 0.3, 0.0);
  const std::optional<json> status = viewer->wait_status("command");
  ASSERT_TRUE(status);
  EXPECT_EQ((*status)["level"], 2);
  EXPECT_NE((*status)["message"].get<std::string>().find("held by alice"), std::string::npos) << (*status)["message"];
}

TEST_F(LiveServerTest, LeasePassesOnlyOnRequest) {
  start();
  const auto a = joined_client();
  const auto b = joined_client();
  a->control("take", "alice");
  ASSERT_EQ((*a->wait_status("control"))["level"], 0);
  b->control("take", "bob");
  const std::optional<json> refused = b->wait_status("control");
  ASSERT_TRUE(refused);
  EXPECT_EQ((*refused)["level"], 2);
  EXPECT_NE((*refused)["message"].get<std::string>().find("alice"), std::string::npos);
  b->control("release", "bob");
  EXPECT_EQ((*b->wait_status("control"))["level"], 2);  // B holds nothing to release
  EXPECT_TRUE(b->next_state([](const json& s) { return s["holder"] == "alice"; }));

  a->control("release", "alice");
  ASSERT_EQ((*a->wait_status("control"))["level"], 0);
  b->control("take", "bob");
  ASSERT_EQ((*b->wait_status("control"))["level"], 0);
  EXPECT_TRUE(a->next_state([](const json& s) { return s["holder"] == "bob"; }));
}

TEST_F(LiveServerTest, DisconnectingTheHolderZeroesTheCommand) {
  start();
  auto holder = joined_client();
  const auto watcher = joined_client();
  holder->control("take", "alice");
  ASSERT_TRUE(holder->wait_status("control"));
  long long seq = 0;
  const auto keep_commanding = [&] { holder->command(++seq, "alice", 0.2, 0.0); };
  keep_commanding();
  ASSERT_TRUE(holder->next_state([](const json& s) { return !s["deadman"].get<bool>(); }, keep_commanding));
  holder->disconnect();
  const std::optional<json> after = watcher->next_state([](const json& s) { return s["holder"].is_null(); });
  ASSERT_TRUE(after);
  EXPECT_TRUE((*after)["deadman"].get<bool>());
  EXPECT_EQ((*after)["command"], json({0.0, 0.0, 0.0, 0.0, 0.0}));
}

TEST_F(LiveServerTest, SilentHolderGetsTheDeadman) {
  start();
  const auto holder = joined_client();
  holder->control("take", "alice");
  ASSERT_TRUE(holder->wait_status("control"));
  holder->command(1, "alice", 0.2, 0.0);
  const std::optional<json> live = holder->next_state([](const json& s) { return !s["deadman"].get<bool>(); });
  ASSERT_TRUE(live) << "the command was never applied";
  EXPECT_DOUBLE_EQ((*live)["command"][0], 0.2);
  const std::optional<json> dead = holder->next_state([](const json& s) { return s["deadman"].get<bool>(); });
  ASSERT_TRUE(dead) << "no deadman after the holder went silent";
  EXPECT_EQ((*dead)["holder"], "alice");  // still holding, but silent
  EXPECT_EQ((*dead)["command"], json({0.0, 0.0, 0.0, 0.0, 0.0}));
}

TEST_F(LiveServerTest, ServesThePageAndRefusesTraversal) {
  start();
  const auto index = http_get(server_->port(), "/");
  EXPECT_EQ(index.result(), http::status::ok);
  EXPECT_EQ(index[http::field::content_type], "text/html; charset=utf-8");
  EXPECT_NE(index.body().find("test page"), std::string::npos);
  EXPECT_EQ(http_get(server_->port(), "/js/main.mjs")[http::field::content_type], "text/javascript; charset=utf-8");
  EXPECT_EQ(http_get(server_->port(), "/missing.js").result(), http::status::not_found);
  EXPECT_EQ(http_get(server_->port(), "/../index.html").result(), http::status::forbidden);
  EXPECT_EQ(http_get(server_->port(), "/js/%2e%2e/%2e%2e/etc/passwd").result(), http::status::forbidden);
}

TEST_F(LiveServerTest, TokenIsRequiredWhenGiven) {
  start({.token = "s3cret"});
  EXPECT_EQ(http_get(server_->port(), "/").result(), http::status::unauthorized);
  EXPECT_EQ(http_get(server_->port(), "/?token=wrong").result(), http::status::unauthorized);
  EXPECT_EQ(http_get(server_->port(), "/?token=s3cret").result(), http::status::ok);
  try {
    Client refused(server_->port(), "foxglove.sdk.v1", "/ws?token=wrong");
    ADD_FAILURE() << "a WebSocket with a wrong token was accepted";
  } catch (const beast::system_error&) {
  }
  try {
    Client refused(server_->port(), "foxglove.sdk.v1", "/ws");
    ADD_FAILURE() << "a WebSocket without a token was accepted";
  } catch (const beast::system_error&) {
  }
  Client accepted(server_->port(), "foxglove.sdk.v1", "/ws?token=s3cret");
  EXPECT_TRUE(accepted.wait_op("serverInfo"));
}

// A mission that steps faster than its pace (catching up after a stall) holds a command at most
// the deadman timeout of mission time at the requested speed from the step that first applied it.
TEST(LiveInput, DeadmanHoldsInMissionTimeAcrossACatchUp) {
  const sim::CommandLimits limits{.linear = 0.5, .angular = 0.15, .deadman_timeout = 0.3};
  for (const double speed : {1.0, 2.0}) {
    OperatorLink link(limits);
    ASSERT_TRUE(link.take(1, "alice").accepted);
    ASSERT_TRUE(link.command(1, "alice", 1, Vector5(0.9, 0.1, 0, 0, 0), WallClock::now()).accepted);
    LiveInput input(link, speed);
    const core::VirtualDrone virtual_drone;
    const std::optional<sim::HumanCommand> first = input.latest(10.0, virtual_drone);
    ASSERT_TRUE(first);  // applied at once
    EXPECT_DOUBLE_EQ(first->value[0], 0.9);                  // raw: the simulation's gate saturates it
    EXPECT_DOUBLE_EQ(input.applied()->value[0], 0.9);  // what commands.csv logs; a replay's gate saturates it
    // Steps of 0.05 s of mission time in no wall time at all, as a catching-up mission takes them.
    double last_applied = 10.0;
    for (int k = 1; k <= 40; ++k) {
      const double t = 10.0 + 0.05 * k;
      if (input.latest(t, virtual_drone)) last_applied = t;
    }
    EXPECT_LE(last_applied - 10.0, 0.3 * speed + 1e-9) << "speed " << speed;
    // A new command is fresh again.
    ASSERT_TRUE(link.command(1, "alice", 2, Vector5(0.1, 0, 0, 0, 0), WallClock::now()).accepted);
    EXPECT_TRUE(input.latest(13.0, virtual_drone));
  }
}

TEST(LiveServerOptions, NonLoopbackNeedsAToken) {
  ServeOptions options{.listen = "0.0.0.0:0", .out_dir = temporary_directory("stealthcov-serve-test"),
                       .web_root = default_web_root()};
  try {
    LiveServer server(small_config(), options);
    ADD_FAILURE() << "listening beyond loopback without a token was accepted";
  } catch (const io::ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("--token"), std::string::npos) << error.what();
  }
  std::filesystem::remove_all(options.out_dir);
}

TEST_F(LiveServerTest, SendsTheModelSceneAndImportance) {
  start({}, {{"reconstruction.enabled", "true"}});
  const auto client = joined_client();
  constexpr std::uint32_t kModel = 20, kScene = 21, kImportance = 22;
  client->subscribe("/model", kModel);
  client->subscribe("/scene", kScene);
  client->subscribe("/importance", kImportance);
  const auto on = [&](std::uint32_t subscription) {
    const auto message = client->wait_for([&](const Message& m) { return !m.text && m.subscription == subscription; }, 20s);
    return message ? message->body : json();
  };

  const json model = on(kModel);
  ASSERT_FALSE(model.is_null()) << "no model within 20 s";
  EXPECT_EQ(model["id"], "model");
  const std::size_t vertices = model["vertex_count"], triangles = model["triangle_count"];
  EXPECT_GT(vertices, 100u);
  EXPECT_GT(triangles, 0u);
  // base64 of 12 bytes per vertex (float32 x y z), 3 per vertex (uint8 r g b), 12 per triangle
  EXPECT_EQ(model["positions"].get<std::string>().size(), 16 * vertices);
  EXPECT_EQ(model["colors"].get<std::string>().size(), 4 * vertices);
  EXPECT_EQ(model["indices"].get<std::string>().size(), 16 * triangles);

  const json scene = on(kScene);
  ASSERT_EQ(scene["entities"].size(), 4u);  // three drones and the virtual drone
  EXPECT_EQ(scene["entities"][0]["lines"][0]["points"].size(), 5u);
  EXPECT_EQ(scene["entities"][3]["id"], "virtual");
  EXPECT_EQ(scene["entities"][3]["arrows"].size(), 1u);

  const json grid = on(kImportance);
  EXPECT_EQ(grid["column_count"], 8);  // 4 m of 0.5 m cells
  EXPECT_EQ(grid["data"].get<std::string>().size(), 4 * ((8 * 8 * 4 + 2) / 3));
}

TEST_F(LiveServerTest, KeepsServingTheFinalStateAfterTheDuration) {
  start({}, {{"scenario.duration", "2"}});
  const auto client = joined_client();
  const std::optional<json> final_state = client->next_state([](const json& s) { return s["finished"].get<bool>(); });
  ASSERT_TRUE(final_state);
  EXPECT_DOUBLE_EQ((*final_state)["t"], 2.0);
  // The final frame is sent just before the mission's thread ends (state.jsonl closes after it).
  for (int k = 0; k < 100 && !server_->mission_finished(); ++k) std::this_thread::sleep_for(50ms);
  EXPECT_TRUE(server_->mission_finished());
  const json summary = json::parse(std::ifstream(out_dir_ / "summary.json"));
  EXPECT_TRUE(summary["finished"].get<bool>());
  EXPECT_EQ(summary["runs"]["exact"]["steps"], 40);
  const auto late = joined_client();  // a page opened after the end still gets the final state
  const std::optional<json> seen = late->next_state();
  ASSERT_TRUE(seen);
  EXPECT_TRUE((*seen)["finished"].get<bool>());
  late->control("take", "carol");
  const std::optional<json> refused = late->wait_status("control");
  ASSERT_TRUE(refused);
  EXPECT_EQ((*refused)["level"], 2);
}

// The recording replays: commands.csv through operator.input replay gives the live virtual drone.
TEST_F(LiveServerTest, RecordingReplaysTheLiveRun) {
  start();
  {
    const auto client = joined_client();
    client->control("take", "alice");
    ASSERT_TRUE(client->wait_status("control"));
    long long seq = 0;
    const auto keep_commanding = [&] {
      ++seq;
      client->command(seq, "alice", 0.3, seq % 20 < 10 ? 0.2 : -0.2);
    };
    keep_commanding();
    ASSERT_TRUE(client->next_state([](const json& s) { return s["t"].get<double>() > 0 && !s["deadman"].get<bool>(); },
                                   keep_commanding));
    for (int k = 0; k < 30; ++k) {
      keep_commanding();
      client->next(50ms);
    }
  }
  server_->stop();
  ASSERT_TRUE(std::filesystem::exists(out_dir_ / "summary.json"));
  const json summary = json::parse(std::ifstream(out_dir_ / "summary.json"));
  const long steps = summary["runs"]["exact"]["steps"];
  ASSERT_GT(steps, 0);

  // The live run's last recorded virtual drone position.
  std::ifstream timeseries(out_dir_ / "timeseries.csv");
  std::string header, line, last;
  std::getline(timeseries, header);
  while (std::getline(timeseries, line)) last = line;
  std::vector<std::string> columns, values;
  for (std::stringstream in(header); std::getline(in, line, ',');) columns.push_back(line);
  for (std::stringstream in(last); std::getline(in, line, ',');) values.push_back(line);
  const auto column = [&](const std::string& name) {
    return std::stod(values[std::find(columns.begin(), columns.end(), name) - columns.begin()]);
  };

  io::ScenarioConfig replay = small_config(
      {{"operator.input", "{type: replay, file: " + (out_dir_ / "commands.csv").string() + "}"}});
  run::Mission mission(replay, core::StealthMode::Exact);
  const sim::StepRecord* record = nullptr;
  for (long k = 0; k < steps; ++k) record = &mission.step();
  ASSERT_TRUE(record);
  EXPECT_EQ(record->time, column("t"));
  EXPECT_GT(column("pv_x"), 0.05);  // the commands moved it
  EXPECT_NEAR(record->virtual_drone.position.x(), column("pv_x"), 1e-9);
  EXPECT_NEAR(record->virtual_drone.position.y(), column("pv_y"), 1e-9);

  // recording.mcap: a /state per step, and each command the mission applied, at the time of the
  // row commands.csv logged for it when it was first applied.
  const io::McapContents recording = io::read_mcap(out_dir_ / "recording.mcap");
  EXPECT_TRUE(recording.finished) << recording.damage;
  std::map<std::uint16_t, std::string> topic_of;
  for (const io::McapChannel& channel : recording.channels) topic_of[channel.id] = channel.topic;
  std::map<double, std::vector<double>> command_rows;  // t → vx, vy, vz, wh, wv
  {
    std::ifstream commands(out_dir_ / "commands.csv");
    std::string row_text, field;
    std::getline(commands, row_text);
    while (std::getline(commands, row_text)) {
      std::vector<double> row;
      for (std::stringstream in(row_text); std::getline(in, field, ',');) row.push_back(std::stod(field));
      command_rows[row[0]] = {row.begin() + 1, row.end()};
    }
  }
  long states = 0, commands = 0;
  long long last_seq = 0;
  for (const io::McapMessage& message : recording.messages) {
    const std::string& topic = topic_of.at(message.channel_id);
    if (topic == "/state") ++states;
    if (topic != "/operator/command") continue;
    ++commands;
    const json command = json::parse(message.data);
    EXPECT_EQ(command["client"], "alice");
    EXPECT_GT(command["seq"].get<long long>(), last_seq);
    last_seq = command["seq"];
    const double t = 1e-9 * static_cast<double>(message.log_time);
    const auto row = command_rows.lower_bound(t - 1e-6);
    ASSERT_NE(row, command_rows.end()) << t;
    EXPECT_NEAR(row->first, t, 1e-6);
    EXPECT_EQ(row->second[0], command["v"][0].get<double>());
    EXPECT_EQ(row->second[1], command["v"][1].get<double>());
  }
  EXPECT_EQ(states, steps);
  EXPECT_GT(commands, 5);
}

// `stealthcov serve` as its own process, killed (SIGKILL) at seeded random moments while an
// operator steers it: every file it leaves holds whole lines (but for a last one that the kill cut
// at a page boundary), `summarize` rebuilds the summary, and the commands it recorded replay
// through `stealthcov run` to the virtual drone it recorded last.
class KilledServeTest : public ::testing::Test {
 protected:
  void TearDown() override {
    if (child_ > 0) {
      ::kill(child_, SIGKILL);
      ::waitpid(child_, nullptr, 0);
    }
    if (!out_dir_.empty()) std::filesystem::remove_all(out_dir_);
  }

  // Starts the server into out_dir_ and returns its port (read from its "open http://…" line).
  unsigned short start_server() {
    int output[2];
    EXPECT_EQ(::pipe(output), 0);
    const std::string binary = STEALTHCOV_BINARY;
    const std::string config = std::string(STEALTHCOV_SOURCE_DIR) + "/configs/live_small.yaml";
    const std::string out = out_dir_.string();
    child_ = ::fork();
    if (child_ == 0) {
      ::dup2(output[1], STDOUT_FILENO);
      ::close(output[0]);
      ::execl(binary.c_str(), binary.c_str(), "serve", config.c_str(), "--listen", "127.0.0.1:0", "--speed", "10",
              "--out", out.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(output[1]);
    std::string text;
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    std::size_t at = std::string::npos;
    while ((at = text.find("open http://127.0.0.1:")) == std::string::npos || text.find('/', at + 22) == std::string::npos) {
      pollfd ready{.fd = output[0], .events = POLLIN, .revents = 0};
      if (std::chrono::steady_clock::now() > deadline || ::poll(&ready, 1, 1000) < 0) break;
      char buffer[256];
      if (ready.revents == 0) continue;
      const ssize_t n = ::read(output[0], buffer, sizeof buffer);
      if (n <= 0) break;
      text.append(buffer, static_cast<std::size_t>(n));
    }
    ::close(output[0]);
    if (at == std::string::npos) {
      ADD_FAILURE() << "the server printed no address: " << text;
      return 0;
    }
    return static_cast<unsigned short>(std::stoi(text.substr(at + 22)));
  }

  void kill_server() {
    ASSERT_EQ(::kill(child_, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(child_, &status, 0), child_);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the server ended before the kill";
    child_ = -1;
  }

  pid_t child_ = -1;
  std::filesystem::path out_dir_;
};

enum class Writer { Killed, Finished };

// The file's complete lines. The writer hands the kernel whole lines only, but a SIGKILL during a
// write(2) stops it before a page (folio) boundary, so a killed writer's file may end in part of a
// line at a multiple of the page size, and nowhere else; that part is dropped. A finished writer's
// file ends with a whole line.
std::vector<std::string> complete_lines(const std::filesystem::path& path, Writer writer) {
  std::ifstream in(path, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  EXPECT_FALSE(text.empty()) << path << " is empty";
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const bool cut_by_a_kill = writer == Writer::Killed && text.size() % page == 0;
  EXPECT_TRUE(text.empty() || text.back() == '\n' || cut_by_a_kill)
      << path << " ends in part of a line at byte " << text.size();
  std::vector<std::string> lines;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1) {
    lines.push_back(text.substr(start, end - start));
  }
  return lines;
}

std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  for (std::string field; std::getline(stream, field, ',');) fields.push_back(field);
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

TEST_F(KilledServeTest, EveryFileIsWholeAndTheCommandsReplay) {
  std::mt19937 random(20261216);
  constexpr int kKills = 5;
  for (int kill = 0; kill < kKills; ++kill) {
    SCOPED_TRACE("kill " + std::to_string(kill));
    out_dir_ = temporary_directory("stealthcov-killed");
    const unsigned short port = start_server();
    ASSERT_NE(port, 0);
    {
      Client client(port, "foxglove.websocket.v1");
      client.join();
      client.control("take", "alice");
      ASSERT_TRUE(client.wait_status("control"));
      long long seq = 0;
      const auto steer = [&] { ++seq, client.command(seq, "alice", 0.3, seq % 16 < 8 ? 0.2 : -0.2); };
      steer();
      ASSERT_TRUE(client.next_state([](const json& s) { return !s["deadman"].get<bool>(); }, steer));
      // Steering at 20 Hz until a moment drawn from 0.2–2.5 s, then the kill.
      const auto kill_at = std::chrono::steady_clock::now() +
                           std::chrono::milliseconds(std::uniform_int_distribution<int>(200, 2500)(random));
      while (std::chrono::steady_clock::now() < kill_at) {
        steer();
        client.next(50ms);
      }
      kill_server();
    }

    // Only the recording's own files, each whole: no half-written summary or staging directory.
    for (const auto& entry : std::filesystem::directory_iterator(out_dir_)) {
      const std::string name = entry.path().filename().string();
      EXPECT_TRUE(name == "summary.json" || name == "timeseries.csv" || name == "commands.csv" ||
                  name == "state.jsonl" || name == "recording.mcap")
          << "unexpected " << name;
    }
    // The recording reads up to its last complete chunk (closed at least every second).
    const io::McapContents cut = io::read_mcap(out_dir_ / "recording.mcap");
    EXPECT_FALSE(cut.finished);
    const json started = json::parse(std::ifstream(out_dir_ / "summary.json"));
    EXPECT_FALSE(started["finished"].get<bool>());
    EXPECT_EQ(started["parameters"]["scenario"]["name"], "live_small");

    const std::vector<std::string> rows = complete_lines(out_dir_ / "timeseries.csv", Writer::Killed);
    ASSERT_GE(rows.size(), 1u);
    const std::vector<std::string> columns = fields_of(rows.front());
    EXPECT_EQ(columns.front(), "variant");
    for (std::size_t k = 1; k < rows.size(); ++k) ASSERT_EQ(fields_of(rows[k]).size(), columns.size()) << "row " << k;
    for (const std::string& line : complete_lines(out_dir_ / "state.jsonl", Writer::Killed)) {
      ASSERT_TRUE(json::accept(line)) << line;
    }
    const std::vector<std::string> commands = complete_lines(out_dir_ / "commands.csv", Writer::Killed);
    ASSERT_GE(commands.size(), 2u) << "no command recorded";
    EXPECT_EQ(commands.front(), "t,vx,vy,vz,wh,wv");
    for (std::size_t k = 1; k < commands.size(); ++k) ASSERT_EQ(fields_of(commands[k]).size(), 6u) << commands[k];
    if (rows.size() < 2) continue;  // killed before the first row reached the file

    std::string output;
    ASSERT_EQ(stealthcov::test_support::run_program("summarize " + out_dir_.string(), output), 0) << output;
    const json rebuilt = json::parse(std::ifstream(out_dir_ / "summary.json"));
    EXPECT_EQ(rebuilt["runs"]["exact"]["steps"], rows.size() - 1);
    EXPECT_FALSE(rebuilt["finished"].get<bool>());
    EXPECT_TRUE(rebuilt["runs"]["exact"]["inside_flight_field"].get<bool>());
    // summarize made it a finished file of the same messages, and kept the cut one.
    const io::McapContents repaired = io::read_mcap(out_dir_ / "recording.mcap");
    EXPECT_TRUE(repaired.finished) << repaired.damage;
    EXPECT_EQ(repaired.messages.size(), cut.messages.size());
    EXPECT_TRUE(std::filesystem::exists(out_dir_ / "recording.mcap.cut"));

    // The replay of the commands up to the last recorded row's time gives its virtual drone.
    const std::vector<std::string> last = fields_of(rows.back());
    const auto column = [&](const std::vector<std::string>& row, const std::string& name) {
      return row[static_cast<std::size_t>(std::find(columns.begin(), columns.end(), name) - columns.begin())];
    };
    const std::filesystem::path replay_dir = out_dir_ / "replay";
    output.clear();
    ASSERT_EQ(stealthcov::test_support::run_program("run " + std::string(STEALTHCOV_SOURCE_DIR) + "/configs/live_small.yaml --out " +
                          replay_dir.string() + " --set reconstruction.enabled=false --set output.plots=false" +
                          " --set scenario.duration=" + std::to_string(0.05 * static_cast<double>(rows.size() - 1)) +
                          " --set 'operator.input={type: replay, file: " + (out_dir_ / "commands.csv").string() + "}'",
                      output),
              0)
        << output;
    const std::vector<std::string> replayed = complete_lines(replay_dir / "timeseries.csv", Writer::Finished);
    ASSERT_EQ(replayed.size(), rows.size());
    const std::vector<std::string> replay_last = fields_of(replayed.back());
    EXPECT_EQ(column(replay_last, "t"), column(last, "t"));
    EXPECT_NEAR(std::stod(column(replay_last, "pv_x")), std::stod(column(last, "pv_x")), 1e-9);
    EXPECT_NEAR(std::stod(column(replay_last, "pv_y")), std::stod(column(last, "pv_y")), 1e-9);
    std::filesystem::remove_all(out_dir_);
  }
}

}  // namespace
}  // namespace stealthcov::serve
