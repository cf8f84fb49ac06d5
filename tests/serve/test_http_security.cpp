// The live server's HTTP and WebSocket security (issue 10): the path resolver and the Host/Origin
// rules as pure functions, then the same against a running server on 127.0.0.1, and a server that
// survives every kind of hostile client.
#include <chrono>
#include <functional>
#include <fstream>
#include <optional>
#include <random>
#include <string>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it
#include <thread>
#include <vector>

#include <sys/resource.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/serve/http_access.hpp"
#include "stealthcov/serve/http_path.hpp"
#include "stealthcov/serve/server.hpp"

namespace stealthcov::serve {
namespace {

std::filesystem::path temporary_directory(const std::string& stem) {
  std::random_device device;
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / (stem + "-" + std::to_string(device()));
  std::filesystem::create_directories(path);
  return path;
}

// A web root with index.html, js/main.js and js/index.html, next to a secret file outside it.
class WebRoot : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = temporary_directory("stealthcov-web-path");
    root_ = base_ / "web";
    std::filesystem::create_directories(root_ / "js");
    std::ofstream(root_ / "index.html") << "page";
    std::ofstream(root_ / "js" / "main.js") << "script";
    std::ofstream(root_ / "js" / "index.html") << "js page";
    std::ofstream(base_ / "secret.txt") << "secret";
    std::filesystem::create_directories(base_ / "webx");
    std::ofstream(base_ / "webx" / "index.html") << "sibling";
  }
  void TearDown() override { std::filesystem::remove_all(base_); }

  int status(std::string_view target) const { return resolve_web_path(root_, target).status; }

  std::filesystem::path base_, root_;
};

TEST_F(WebRoot, ServesFilesInsideTheRoot) {
  const std::filesystem::path root = std::filesystem::canonical(root_);
  EXPECT_EQ(resolve_web_path(root_, "/").file, root / "index.html");  // the default document
  EXPECT_EQ(resolve_web_path(root_, "/index.html").file, root / "index.html");
  EXPECT_EQ(resolve_web_path(root_, "/js/main.js?v=3&token=x").file, root / "js" / "main.js");
  EXPECT_EQ(resolve_web_path(root_, "/js/").file, root / "js" / "index.html");
  EXPECT_EQ(resolve_web_path(root_, "/js/m%61in.js").file, root / "js" / "main.js");  // decoded once
  EXPECT_EQ(status("/js/main.js"), 200);
  EXPECT_EQ(status("/missing.js"), 404);
  EXPECT_EQ(status("/js"), 404);  // a folder is no file
  EXPECT_EQ(resolve_web_path(base_ / "absent", "/index.html").status, 404);
}

// Every hostile target is refused with the status that fits; none resolves to a file.
TEST_F(WebRoot, RefusesHostilePaths) {
  const std::string long_segment = "/" + std::string(256, 'a');
  const std::string long_target = "/" + std::string(5000, 'a');
  std::string deep_target;  // under both limits, so only not found
  for (int k = 0; k < 7; ++k) deep_target += "/" + std::string(kMaxSegmentBytes, 'a');
  const std::vector<std::pair<std::string, int>> hostile{
      {"//etc/passwd", 400},
      {"/%2fetc%2fpasswd", 403},
      {"/%2Fetc%2Fpasswd", 403},
      {"//proc/self/cmdline", 400},
      {"/..%2f..%2fetc/passwd", 403},
      {"/../secret.txt", 403},
      {"/js/../../secret.txt", 403},
      {"/%2e%2e/secret.txt", 403},
      {"/%2E%2E/secret.txt", 403},
      {"/js/%2e%2e/%2e%2e/etc/passwd", 403},
      {"/%252e%252e/secret.txt", 404},  // double-encoded: decoded once, a name "%2e%2e"
      {"/%252e%252e%252fsecret.txt", 404},
      {"/..\\secret.txt", 403},
      {"/%5c..%5csecret.txt", 403},
      {"/index.html%00.js", 400},
      {"/%00", 400},
      {"/js%0a/main.js", 400},
      {"/./index.html", 403},
      {"/js/./main.js", 403},
      {"/.", 403},
      {"/..", 403},
      {"/js//main.js", 400},
      {"/%", 400},
      {"/%2", 400},
      {"/%zz", 400},
      {"/%2g", 400},
      {"", 400},
      {"index.html", 400},
      {"*", 400},
      {"http://127.0.0.1/index.html", 400},
      {"/../webx/index.html", 403},
      {long_segment, 400},
      {long_target, 414},
      {long_target + "?x", 414},
      {deep_target, 404},
  };
  for (const auto& [target, expected] : hostile) {
    const ResolvedPath resolved = resolve_web_path(root_, target);
    EXPECT_EQ(resolved.status, expected) << target.substr(0, 80);
    EXPECT_TRUE(resolved.file.empty()) << target.substr(0, 80);
    EXPECT_FALSE(resolved.reason.empty()) << target.substr(0, 80);
  }
}

TEST_F(WebRoot, SymlinksLeadingOutAreRefused) {
  std::filesystem::create_symlink(base_ / "secret.txt", root_ / "secret.txt");
  std::filesystem::create_symlink("/", root_ / "everything");
  std::filesystem::create_symlink(base_ / "webx", root_ / "sibling");
  std::filesystem::create_symlink(root_ / "js" / "main.js", root_ / "alias.js");
  EXPECT_EQ(status("/secret.txt"), 403);
  EXPECT_EQ(status("/everything/etc/passwd"), 403);
  EXPECT_EQ(status("/sibling/index.html"), 403);  // a sibling whose name starts like the root's
  EXPECT_EQ(resolve_web_path(root_, "/alias.js").file, std::filesystem::canonical(root_ / "js" / "main.js"));
  // A root given through a symlink is compared canonically.
  std::filesystem::create_symlink(root_, base_ / "link-to-web");
  EXPECT_EQ(resolve_web_path(base_ / "link-to-web", "/js/main.js").status, 200);
  EXPECT_EQ(resolve_web_path(base_ / "link-to-web", "/../secret.txt").status, 403);
}

TEST(HttpAccess, HostMustBeTheListenAddressLocalhostOrAllowed) {
  const AccessPolicy policy{.listen_ip = "127.0.0.1", .port = 8080, .allowed_hosts = {"drone.lab"}};
  for (const std::string host : {"127.0.0.1:8080", "127.0.0.1", "localhost:8080", "localhost", "LocalHost:8080",
                                 "drone.lab:8080", "drone.lab"}) {
    EXPECT_TRUE(host_allowed(policy, host)) << host;
  }
  for (const std::string host : {"", "evil.example", "evil.example:8080", "127.0.0.1:8081", "localhost:80",
                                 "127.0.0.2:8080", "[::1]:8080", "127.0.0.1:", ":8080", "localhost.evil.example",
                                 "drone.lab.evil.example", "127.0.0.1:8080:8080", "127.0.0.1:99999999",
                                 "[127.0.0.1]:8080", "[::1"}) {
    EXPECT_FALSE(host_allowed(policy, host)) << host;
  }
  const AccessPolicy v6{.listen_ip = "::1", .port = 8080};
  EXPECT_TRUE(host_allowed(v6, "[::1]:8080"));
  EXPECT_FALSE(host_allowed(v6, "127.0.0.1:8080"));
  // Listening on every address (with a token): any IP address, still no other name.
  const AccessPolicy all{.listen_ip = "0.0.0.0", .port = 8080};
  EXPECT_TRUE(host_allowed(all, "192.168.1.20:8080"));
  EXPECT_FALSE(host_allowed(all, "evil.example:8080"));
}

TEST(HttpAccess, OriginMustBeTheOwnPageOrAllowed) {
  const AccessPolicy policy{.listen_ip = "127.0.0.1", .port = 8080,
                            .allowed_origins = {"https://app.foxglove.dev", "null"}};
  EXPECT_TRUE(origin_allowed(policy, "", "127.0.0.1:8080"));  // not a browser
  EXPECT_TRUE(origin_allowed(policy, "http://127.0.0.1:8080", "127.0.0.1:8080"));
  EXPECT_TRUE(origin_allowed(policy, "http://localhost:8080", "localhost:8080"));
  EXPECT_TRUE(origin_allowed(policy, "https://app.foxglove.dev", "127.0.0.1:8080"));
  EXPECT_TRUE(origin_allowed(policy, "null", "127.0.0.1:8080"));
  for (const std::string origin : {"http://evil.example", "http://localhost:8080", "https://127.0.0.1:8080",
                                   "http://127.0.0.1:8081", "http://127.0.0.1", "https://app.foxglove.dev.evil.example",
                                   "file://"}) {
    EXPECT_FALSE(origin_allowed(policy, origin, "127.0.0.1:8080")) << origin;
  }
  const AccessPolicy any{.listen_ip = "127.0.0.1", .port = 8080, .allowed_origins = {"*"}};
  EXPECT_TRUE(origin_allowed(any, "http://evil.example", "127.0.0.1:8080"));
}

TEST(HttpAccess, AllowListsAreValidated) {
  EXPECT_EQ(allowed_origin("https://App.Foxglove.dev/"), "https://app.foxglove.dev");
  EXPECT_EQ(allowed_origin("http://localhost:3000"), "http://localhost:3000");
  EXPECT_EQ(allowed_origin("file://"), "file://");
  EXPECT_EQ(allowed_origin("null"), "null");
  EXPECT_EQ(allowed_origin("*"), "*");
  for (const std::string bad : {"", "app.foxglove.dev", "https://", "https://app.foxglove.dev/view",
                                "https://a.dev?x", "https://user@a.dev", "ht tp://a.dev", "https://a.dev:port"}) {
    EXPECT_EQ(allowed_origin(bad), std::nullopt) << bad;
  }
  EXPECT_EQ(allowed_host_name("Drone.Lab"), "drone.lab");
  EXPECT_EQ(allowed_host_name("[::1]"), "::1");
  EXPECT_EQ(allowed_host_name("drone.lab:8080"), std::nullopt);
  EXPECT_EQ(allowed_host_name("a/b"), std::nullopt);
  EXPECT_EQ(allowed_host_name(""), std::nullopt);
}

// ---- against a running server ----------------------------------------------------------------

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

// A raw TCP connection to the server: bytes out, the answer (everything until the server closes
// or goes quiet) in.
class RawConnection {
 public:
  explicit RawConnection(unsigned short port) : socket_(ioc_) {
    socket_.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  }
  // The server may answer and close before all is sent (a body over its limit): that is no error.
  void send(std::string_view bytes) {
    beast::error_code ignored;
    asio::write(socket_, asio::buffer(bytes), ignored);
  }
  // What arrives within `quiet` of the last byte (or until the server closes).
  std::string receive(std::chrono::milliseconds quiet = 1000ms) {
    std::string received;
    std::array<char, 4096> chunk;
    for (;;) {
      std::optional<std::pair<beast::error_code, std::size_t>> result;
      socket_.async_read_some(asio::buffer(chunk), [&](beast::error_code ec, std::size_t n) { result = {ec, n}; });
      ioc_.restart();
      ioc_.run_for(quiet);
      if (!result) {
        socket_.cancel();
        ioc_.restart();
        ioc_.run();
        return received;
      }
      received.append(chunk.data(), result->second);
      if (result->first) {
        closed_ = true;
        return received;
      }
    }
  }
  bool closed() const { return closed_; }
  void close() { socket_.close(); }

 private:
  asio::io_context ioc_;
  tcp::socket socket_;
  bool closed_ = false;
};

int status_of(const std::string& response) {
  if (!response.starts_with("HTTP/1.")) return 0;
  return std::stoi(response.substr(9, 3));
}

std::string get_request(const std::string& target, const std::string& host) {
  return "GET " + target + " HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n";
}

std::string upgrade_request(const std::string& host, const std::string& origin) {
  std::string request = "GET /ws HTTP/1.1\r\nHost: " + host +
                        "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                        "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n";
  if (!origin.empty()) request += "Origin: " + origin + "\r\n";
  return request + "\r\n";
}

// A masked client frame (mask 0, so the payload goes as it is) with the first byte `first`.
std::string masked_frame(std::uint8_t first, const std::string& payload) {
  std::string frame(1, static_cast<char>(first));
  if (payload.size() < 126) {
    frame += static_cast<char>(0x80 | payload.size());
  } else if (payload.size() < 65536) {
    frame += static_cast<char>(0x80 | 126);
    frame += static_cast<char>(payload.size() >> 8);
    frame += static_cast<char>(payload.size() & 0xFF);
  } else {
    frame += static_cast<char>(0x80 | 127);
    for (int k = 7; k >= 0; --k) frame += static_cast<char>((payload.size() >> (8 * k)) & 0xFF);
  }
  return frame + std::string(4, '\0') + payload;
}

// A Foxglove client: it joins (subscribes to /state, advertises the two client channels) and
// reads the server's messages with a timeout.
class FoxgloveConnection {
 public:
  static constexpr std::uint32_t kCommand = 1, kControl = 2;

  explicit FoxgloveConnection(unsigned short port) : ws_(ioc_) {
    beast::get_lowest_layer(ws_).connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.set_option(websocket::stream_base::decorator([](websocket::request_type& request) {
      request.set(http::field::sec_websocket_protocol, "foxglove.websocket.v1");
    }));
    ws_.handshake("127.0.0.1:" + std::to_string(port), "/ws");
    send_text({{"op", "subscribe"}, {"subscriptions", {{{"id", 1}, {"channelId", 1}}}}});
    send_text({{"op", "advertise"},
               {"channels", {{{"id", kCommand}, {"topic", "/operator/command"}, {"encoding", "json"}},
                             {{"id", kControl}, {"topic", "/operator/control"}, {"encoding", "json"}}}}});
  }

  void send_text(const json& message) {
    ws_.text(true);
    ws_.write(asio::buffer(message.dump()));
  }
  void publish(std::uint32_t channel, const json& payload) { publish_raw(channel, payload.dump()); }
  void publish_raw(std::uint32_t channel, const std::string& payload) {
    std::string frame(5, '\0');
    frame[0] = 0x01;
    for (int k = 0; k < 4; ++k) frame[1 + k] = static_cast<char>((channel >> (8 * k)) & 0xFF);
    ws_.binary(true);
    ws_.write(asio::buffer(frame + payload));
  }

  // The next text message for which `accept` holds, or the next /state payload when `state`;
  // null when none comes within 5 s.
  std::optional<json> next(bool state, const std::function<bool(const json&)>& accept = {}) {
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while (std::chrono::steady_clock::now() < deadline) {
      buffer_.clear();
      std::optional<beast::error_code> result;
      ws_.async_read(buffer_, [&](beast::error_code ec, std::size_t) { result = ec; });
      ioc_.restart();
      ioc_.run_for(5s);
      if (!result || *result) return std::nullopt;
      const std::string data = beast::buffers_to_string(buffer_.data());
      if (ws_.got_text() == state) continue;
      const json message = json::parse(state ? data.substr(13) : data);
      if (!accept || accept(message)) return message;
    }
    return std::nullopt;
  }
  std::optional<json> next_state(const std::function<bool(const json&)>& accept = {}) { return next(true, accept); }
  std::optional<double> next_state_time() {
    const std::optional<json> state = next_state();
    return state ? std::optional((*state)["t"].get<double>()) : std::nullopt;
  }
  std::optional<json> next_status(const std::string& category) {
    return next(false, [&](const json& m) { return m["op"] == "status" && m["category"] == category; });
  }

 private:
  asio::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
};

class ServerSecurity : public ::testing::Test {
 protected:
  void start(ServeOptions options = {}) {
    out_dir_ = temporary_directory("stealthcov-security-out");
    web_root_ = temporary_directory("stealthcov-security-web");
    std::ofstream(web_root_ / "index.html") << "<!doctype html><title>test page</title>\n";
    std::ofstream(web_root_.parent_path() / (web_root_.filename().string() + "-secret.txt")) << "secret";
    options.listen = "127.0.0.1:0";
    options.speed = 10.0;
    options.out_dir = out_dir_;
    options.web_root = web_root_;
    const io::ScenarioConfig config = io::load_scenario(
        std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml",
        {{"reconstruction.enabled", "false"}, {"scenario.duration", "600"}});
    server_.emplace(config, options);
    server_->start();
    host_ = "127.0.0.1:" + std::to_string(server_->port());
  }

  void TearDown() override {
    if (server_) {
      EXPECT_FALSE(server_->mission_failed());
      server_->stop();
    }
    std::filesystem::remove_all(out_dir_);
    std::filesystem::remove_all(web_root_);
    std::filesystem::remove(web_root_.parent_path() / (web_root_.filename().string() + "-secret.txt"));
  }

  std::string exchange(const std::string& request, std::chrono::milliseconds quiet = 1000ms) {
    RawConnection connection(server_->port());
    connection.send(request);
    return connection.receive(quiet);
  }
  int get(const std::string& target) { return status_of(exchange(get_request(target, host_))); }
  // An upgrade's answer; the connection stays open either way, so only its first bytes are read.
  std::string upgrade_answer(const std::string& host, const std::string& origin) {
    return exchange(upgrade_request(host, origin), 200ms);
  }
  int upgrade(const std::string& host, const std::string& origin) { return status_of(upgrade_answer(host, origin)); }

  // The server still serves the page, and `watcher` still gets /state with increasing time.
  void expect_still_serving(FoxgloveConnection& watcher, const std::string& after) {
    EXPECT_EQ(get("/"), 200) << "after " << after;
    const std::optional<double> t0 = watcher.next_state_time();
    const std::optional<double> t1 = watcher.next_state_time();
    ASSERT_TRUE(t0 && t1) << "the other client's stream stopped after " << after;
    EXPECT_GT(*t1, *t0) << "after " << after;
  }

  std::optional<LiveServer> server_;
  std::filesystem::path out_dir_, web_root_;
  std::string host_;
};

TEST_F(ServerSecurity, RefusesHostilePathsAndKeepsServing) {
  start();
  FoxgloveConnection watcher(server_->port());
  const std::string secret = "/../" + web_root_.filename().string() + "-secret.txt";
  const std::vector<std::pair<std::string, int>> hostile{
      {"//etc/passwd", 400},         {"/%2fetc%2fpasswd", 403},       {"//proc/self/cmdline", 400},
      {"/..%2f..%2fetc/passwd", 403}, {"/%252e%252e/etc/passwd", 404}, {"/%2e%2e/%2e%2e/etc/passwd", 403},
      {"/..\\..\\etc\\passwd", 403},  {"/%5c..%5cetc%5cpasswd", 403},  {"/index.html%00.js", 400},
      {"/./index.html", 403},         {secret, 403},                   {"/" + std::string(256, 'a'), 400},
      {"/" + std::string(5000, 'a'), 414},
  };
  for (const auto& [target, expected] : hostile) {
    const std::string response = exchange(get_request(target, host_));
    EXPECT_EQ(status_of(response), expected) << target.substr(0, 60);
    EXPECT_EQ(response.find("root:"), std::string::npos) << target.substr(0, 60);
    EXPECT_EQ(response.find("secret"), std::string::npos) << target.substr(0, 60);
  }
  expect_still_serving(watcher, "hostile paths");
}

TEST_F(ServerSecurity, RefusesOtherHosts) {
  start({.allowed_hosts = {"drone.lab"}});
  EXPECT_EQ(status_of(exchange(get_request("/", host_))), 200);
  EXPECT_EQ(status_of(exchange(get_request("/", "localhost:" + std::to_string(server_->port())))), 200);
  EXPECT_EQ(status_of(exchange(get_request("/", "drone.lab:" + std::to_string(server_->port())))), 200);
  const std::string refused = exchange(get_request("/", "evil.example:" + std::to_string(server_->port())));
  EXPECT_EQ(status_of(refused), 421);
  EXPECT_NE(refused.find("--allow-host"), std::string::npos) << refused;
  EXPECT_EQ(status_of(exchange("GET / HTTP/1.1\r\nConnection: close\r\n\r\n")), 421);  // no Host at all
  // A DNS-rebinding page: its WebSocket carries its own name as Host (and as Origin).
  const std::string rebound = "evil.example:" + std::to_string(server_->port());
  EXPECT_EQ(upgrade(rebound, "http://" + rebound), 421);
}

TEST_F(ServerSecurity, WebSocketsOnlyFromTheOwnPageOrAllowedOrigins) {
  start({.allowed_origins = {"https://app.foxglove.dev"}});
  const std::string own_page = upgrade_answer(host_, "http://" + host_);
  EXPECT_EQ(status_of(own_page), 101);
  EXPECT_NE(own_page.find("serverInfo"), std::string::npos);
  EXPECT_EQ(upgrade(host_, ""), 101);                 // no Origin: not a browser (Foxglove desktop, scripts)
  EXPECT_EQ(upgrade(host_, "https://app.foxglove.dev"), 101);
  const std::string refused = upgrade_answer(host_, "http://evil.example");
  EXPECT_EQ(status_of(refused), 403);
  EXPECT_NE(refused.find("--allow-origin http://evil.example"), std::string::npos) << refused;
  EXPECT_EQ(refused.find("serverInfo"), std::string::npos);  // it never joins, so never takes control
  EXPECT_EQ(upgrade(host_, "null"), 403);
  EXPECT_EQ(upgrade(host_, "http://localhost:" + std::to_string(server_->port())), 403);  // another origin
  EXPECT_EQ(upgrade("localhost:" + std::to_string(server_->port()),
                    "http://localhost:" + std::to_string(server_->port())), 101);
}

TEST_F(ServerSecurity, AllowListsAreCheckedAtStart) {
  EXPECT_THROW(start({.allowed_origins = {"https://app.foxglove.dev/view"}}), io::ConfigError);
  server_.reset();
  EXPECT_THROW(start({.allowed_hosts = {"a/b"}}), io::ConfigError);
  server_.reset();
}

// One test per class of broken client; in each, the page is still served and another client's
// /state stream goes on (and TearDown checks the mission did not fail).

TEST_F(ServerSecurity, MalformedHttpIsAnsweredAndClosed) {
  start();
  FoxgloveConnection watcher(server_->port());
  EXPECT_EQ(status_of(exchange("GARBAGE\r\n\r\n")), 400);
  EXPECT_EQ(status_of(exchange("GET / HTTP/9.9\r\nHost: " + host_ + "\r\n\r\n")), 400);
  EXPECT_EQ(status_of(exchange("GET / HTTP/1.1\r\nHost: " + host_ + "\r\nContent-Length: x\r\n\r\n")), 400);
  EXPECT_EQ(status_of(exchange("GET / HTTP/1.1\r\nHost: " + host_ + "\r\nX: " + std::string(20000, 'x') + "\r\n\r\n")),
            431);
  // A body announced over the limit is refused before it is sent.
  EXPECT_EQ(status_of(exchange("POST / HTTP/1.1\r\nHost: " + host_ + "\r\nContent-Length: 100000\r\n\r\n")), 413);
  EXPECT_EQ(status_of(exchange("DELETE / HTTP/1.1\r\nHost: " + host_ + "\r\nConnection: close\r\n\r\n")), 405);
  // An upgrade without its WebSocket headers.
  EXPECT_EQ(status_of(exchange("GET /ws HTTP/1.1\r\nHost: " + host_ + "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                               "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n")),
            400);
  expect_still_serving(watcher, "malformed HTTP");
}

TEST_F(ServerSecurity, AbruptDisconnectsMidRequestAndMidFrame) {
  start();
  FoxgloveConnection watcher(server_->port());
  {
    RawConnection cut(server_->port());
    cut.send("GET /index.html HTTP/1.1\r\nHo");
    cut.close();
  }
  {
    RawConnection cut(server_->port());
    cut.send(upgrade_request(host_, ""));
    cut.receive(200ms);
    cut.send(masked_frame(0x81, std::string(1000, ' ')).substr(0, 100));
    cut.close();
  }
  {  // the holder vanishes mid-frame: its lease is freed
    FoxgloveConnection holder(server_->port());
    holder.publish(FoxgloveConnection::kControl, {{"action", "take"}, {"client", "alice"}});
    ASSERT_TRUE(holder.next_status("control"));
  }
  EXPECT_TRUE(watcher.next_state([](const json& s) { return s["holder"].is_null(); }));
  expect_still_serving(watcher, "abrupt disconnects");
}

TEST_F(ServerSecurity, MalformedWebSocketFramesCloseOnlyTheirConnection) {
  start();
  FoxgloveConnection watcher(server_->port());
  const auto closes = [&](const std::string& frames) {
    RawConnection connection(server_->port());
    connection.send(upgrade_request(host_, ""));
    EXPECT_EQ(status_of(connection.receive(200ms)), 101);
    connection.send(frames);
    connection.receive(500ms);
    return connection.closed();
  };
  EXPECT_TRUE(closes("\x81\x05hello")) << "an unmasked client frame";
  EXPECT_TRUE(closes(masked_frame(0x83, "x"))) << "a reserved opcode";
  EXPECT_TRUE(closes(masked_frame(0xF1, "x"))) << "reserved bits";
  EXPECT_TRUE(closes(masked_frame(0x89, std::string(200, 'p')))) << "a ping over 125 bytes";
  EXPECT_TRUE(closes(masked_frame(0x81, "\xff\xfe{\"op\""))) << "text that is not UTF-8";
  EXPECT_TRUE(closes(masked_frame(0x00, "x"))) << "a continuation with nothing to continue";
  expect_still_serving(watcher, "malformed WebSocket frames");
}

TEST_F(ServerSecurity, OversizedMessagesAreRefusedOrCloseTheirConnection) {
  start();
  FoxgloveConnection watcher(server_->port());
  {  // over 64 KiB: refused with a status, the connection kept
    FoxgloveConnection client(server_->port());
    client.send_text({{"op", "subscribe"}, {"pad", std::string(100 * 1024, ' ')}});
    const std::optional<json> status = client.next_status("protocol");
    ASSERT_TRUE(status);
    EXPECT_NE((*status)["message"].get<std::string>().find("limit"), std::string::npos) << *status;
    EXPECT_TRUE(client.next_state());
  }
  {  // a frame announcing 2^63 bytes
    RawConnection connection(server_->port());
    connection.send(upgrade_request(host_, ""));
    connection.receive(200ms);
    connection.send(std::string("\x82\xFF\x7F\xFF\xFF\xFF\xFF\xFF\xFF\xFF", 10) + std::string(4, '\0'));
    connection.receive(500ms);
    EXPECT_TRUE(connection.closed());
  }
  {  // over 1 MiB in fragments
    RawConnection connection(server_->port());
    connection.send(upgrade_request(host_, ""));
    connection.receive(200ms);
    const std::string fragment(60000, ' ');
    std::string frames = masked_frame(0x01, fragment);
    for (int k = 0; k < 20; ++k) frames += masked_frame(0x00, fragment);
    connection.send(frames + masked_frame(0x80, fragment));
    connection.receive(500ms);
    EXPECT_TRUE(connection.closed());
  }
  expect_still_serving(watcher, "oversized messages");
}

TEST_F(ServerSecurity, MalformedJsonGetsAStatusAndTheConnectionStays) {
  start();
  FoxgloveConnection client(server_->port());
  for (const std::string text : {std::string("{\"op\": \"subscribe\", "), std::string(20000, '['), std::string("[]"),
                                 std::string("{\"op\":\"subscribe\",\"subscriptions\":[") + std::string(5000, '[') +
                                     std::string(5000, ']') + "]}"}) {
    RawConnection raw(server_->port());
    raw.send(upgrade_request(host_, ""));
    raw.receive(200ms);
    raw.send(masked_frame(0x81, text));
    EXPECT_NE(raw.receive(300ms).find("\"category\":\"protocol\""), std::string::npos) << text.substr(0, 40);
    EXPECT_FALSE(raw.closed()) << text.substr(0, 40);
  }
  client.publish_raw(FoxgloveConnection::kCommand, "{\"seq\": " + std::string(20, '[') + "1" + std::string(20, ']') + "}");
  EXPECT_TRUE(client.next_status("protocol"));
  expect_still_serving(client, "malformed JSON");
}

// A process-wide descriptor limit reached: the server refuses nothing for good, it accepts again
// once descriptors are free.
TEST_F(ServerSecurity, AcceptsAgainAfterRunningOutOfDescriptors) {
  start();
  FoxgloveConnection watcher(server_->port());
  rlimit limit{};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &limit), 0);
  const auto open_descriptors = std::distance(std::filesystem::directory_iterator("/proc/self/fd"), {});
  rlimit tight = limit;
  tight.rlim_cur = static_cast<rlim_t>(open_descriptors + 24);
  {
    asio::io_context ioc;  // made before the limit is tightened: it needs a descriptor of its own
    std::vector<tcp::socket> flood;
    ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &tight), 0);
    for (int k = 0; k < 40; ++k) {  // until this process (and so the server) has no descriptor left
      tcp::socket socket(ioc);
      beast::error_code ec;
      socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), server_->port()), ec);
      if (!ec) flood.push_back(std::move(socket));
    }
    std::this_thread::sleep_for(300ms);  // the server's accepts fail meanwhile
    ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &limit), 0);
  }
  std::this_thread::sleep_for(300ms);
  expect_still_serving(watcher, "running out of descriptors");
}

TEST_F(ServerSecurity, LeaseRulesOverTheSocket) {
  start();
  FoxgloveConnection holder(server_->port());
  holder.publish(FoxgloveConnection::kControl, {{"action", "take"}, {"client", "alice"}});
  const std::optional<json> taken = holder.next_status("control");
  ASSERT_TRUE(taken);
  EXPECT_EQ((*taken)["level"], 0);

  holder.publish(FoxgloveConnection::kControl, {{"action", "release"}, {"client", "mallory"}});
  const std::optional<json> refused = holder.next_status("control");
  ASSERT_TRUE(refused);
  EXPECT_EQ((*refused)["level"], 2) << *refused;
  EXPECT_TRUE(holder.next_state([](const json& s) { return s["holder"] == "alice"; }));

  // Re-advertising a client channel id in use is refused; the channel keeps its topic.
  holder.send_text({{"op", "advertise"},
                    {"channels", {{{"id", FoxgloveConnection::kControl}, {"topic", "/operator/command"},
                                   {"encoding", "json"}}}}});
  const std::optional<json> duplicate = holder.next_status("protocol");
  ASSERT_TRUE(duplicate);
  EXPECT_NE((*duplicate)["message"].get<std::string>().find("already"), std::string::npos) << *duplicate;
  holder.publish(FoxgloveConnection::kControl, {{"action", "release"}, {"client", "alice"}});
  const std::optional<json> released = holder.next_status("control");
  ASSERT_TRUE(released);
  EXPECT_EQ((*released)["level"], 0) << *released;
  EXPECT_TRUE(holder.next_state([](const json& s) { return s["holder"].is_null(); }));

  // Every status carries its own id.
  EXPECT_NE((*taken)["id"], (*refused)["id"]);
  EXPECT_NE((*refused)["id"], (*duplicate)["id"]);
  EXPECT_NE((*duplicate)["id"], (*released)["id"]);
}

}  // namespace
}  // namespace stealthcov::serve
