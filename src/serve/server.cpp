#include "stealthcov/serve/server.hpp"

#include <array>
#include <atomic>
#include <cctype>
#include <cmath>
#include <exception>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <thread>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "stealthcov/serve/live_mission.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/protocol.hpp"
#include "stealthcov/serve/send_queue.hpp"

namespace stealthcov::serve {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using nlohmann::json;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

constexpr std::size_t kMaxClientMessage = 64 * 1024;  // larger ones are refused with a status
constexpr std::size_t kMaxFrame = 1024 * 1024;        // larger ones close the connection
constexpr std::size_t kMaxQueued = 256;               // a client this far behind is dropped
constexpr double kMessagesPerSecond = 100.0;          // per connection, in a bucket as deep
constexpr std::string_view kTokenCookie = "stealthcov_token";

// Beast 1.74 has its own string_view.
std::string_view view(beast::string_view text) { return {text.data(), text.size()}; }

struct ListenAddress {
  asio::ip::address address;
  unsigned short port = 0;
};

ListenAddress parse_listen(const std::string& listen) {
  const auto error = [&](const std::string& why) {
    return io::ConfigError("--listen " + listen + ": " + why + " (want HOST:PORT, e.g. 127.0.0.1:8080)");
  };
  const std::size_t colon = listen.rfind(':');
  if (colon == std::string::npos) throw error("no port");
  std::string host = listen.substr(0, colon);
  const std::string port = listen.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  if (host == "localhost") host = "127.0.0.1";
  ListenAddress result;
  boost::system::error_code ec;
  result.address = asio::ip::make_address(host, ec);
  if (ec) throw error("'" + host + "' is not an IP address");
  std::size_t used = 0;
  int number = -1;
  try {
    number = std::stoi(port, &used);
  } catch (const std::exception&) {
  }
  if (used != port.size() || number < 0 || number > 65535) throw error("'" + port + "' is not a port number");
  result.port = static_cast<unsigned short>(number);
  return result;
}

bool token_characters_ok(const std::string& token) {
  for (char c : token) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.' && c != '~') return false;
  }
  return true;
}

std::string random_hex(int bytes) {
  std::random_device device;
  std::ostringstream out;
  for (int k = 0; k < bytes; ++k) out << std::hex << ((device() >> 4) & 0xF) << (device() & 0xF);
  return out.str();
}

const char* content_type(const std::filesystem::path& path) {
  const std::string extension = path.extension().string();
  if (extension == ".html") return "text/html; charset=utf-8";
  if (extension == ".js" || extension == ".mjs") return "text/javascript; charset=utf-8";
  if (extension == ".css") return "text/css; charset=utf-8";
  if (extension == ".json") return "application/json";
  if (extension == ".png") return "image/png";
  if (extension == ".svg") return "image/svg+xml";
  return "application/octet-stream";
}

// The path of a request target under the web root, percent-decoded; null when it leaves the root
// or is malformed.
std::optional<std::filesystem::path> path_under_root(std::string_view target) {
  target = target.substr(0, target.find('?'));
  if (target.empty() || target.front() != '/') return std::nullopt;
  std::string decoded;
  for (std::size_t k = 0; k < target.size(); ++k) {
    if (target[k] == '%') {
      if (k + 2 >= target.size()) return std::nullopt;
      const std::string hex(target.substr(k + 1, 2));
      if (!std::isxdigit(static_cast<unsigned char>(hex[0])) || !std::isxdigit(static_cast<unsigned char>(hex[1]))) {
        return std::nullopt;
      }
      decoded.push_back(static_cast<char>(std::stoi(hex, nullptr, 16)));
      k += 2;
    } else {
      decoded.push_back(target[k]);
    }
  }
  if (decoded.find('\0') != std::string::npos || decoded.find('\\') != std::string::npos) return std::nullopt;
  if (decoded.back() == '/') decoded += "index.html";
  const std::filesystem::path relative(decoded.substr(1));
  for (const std::filesystem::path& part : relative) {
    if (part == ".." || part == ".") return std::nullopt;
  }
  return relative;
}

std::optional<std::string> cookie_value(std::string_view header, std::string_view name) {
  while (!header.empty()) {
    const std::size_t semicolon = header.find(';');
    std::string_view pair = header.substr(0, semicolon);
    while (!pair.empty() && pair.front() == ' ') pair.remove_prefix(1);
    const std::size_t equals = pair.find('=');
    if (equals != std::string_view::npos && pair.substr(0, equals) == name) return std::string(pair.substr(equals + 1));
    if (semicolon == std::string_view::npos) break;
    header.remove_prefix(semicolon + 1);
  }
  return std::nullopt;
}

Response text_response(const Request& request, http::status status, const std::string& body) {
  Response response{status, request.version()};
  response.set(http::field::server, "stealthcov");
  response.set(http::field::content_type, "text/plain; charset=utf-8");
  response.keep_alive(request.keep_alive());
  response.body() = body + "\n";
  response.prepare_payload();
  return response;
}

class WebSocketSession;

// What every connection shares; touched on the network thread only (except `link`).
struct Hub {
  OperatorLink& link;
  std::string server_info;
  std::string advertise;
  std::map<ConnectionId, std::weak_ptr<WebSocketSession>> sessions;
  struct Frame {
    std::uint64_t timestamp_ns = 0;
    std::shared_ptr<const std::string> payload;
  };
  std::map<Channel, Frame> latest;  // sent to each new subscriber
  ConnectionId next_id = 1;

  void broadcast(Channel channel, const Frame& frame);
};

class WebSocketSession : public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(tcp::socket socket, Hub& hub)
      : ws_(std::move(socket)), hub_(hub), id_(hub.next_id++), queue_(kMaxQueued) {}

  void start(const Request& request, const std::string& subprotocol) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator([subprotocol](websocket::response_type& response) {
      response.set(http::field::server, "stealthcov");
      response.set(http::field::sec_websocket_protocol, subprotocol);
    }));
    ws_.read_message_max(kMaxFrame);
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  // Closes with "going away" after the frame being written; frames still queued are dropped.
  void close_going_away() {
    if (closed_) return;
    on_closed();
    ws_.async_close(websocket::close_code::going_away, [self = shared_from_this()](beast::error_code) {});
  }

  void send_frame(Channel channel, const Hub::Frame& frame) {
    const auto subscription = subscription_of_channel_.find(channel);
    if (subscription == subscription_of_channel_.end()) return;
    enqueue({channel, message_data_header(subscription->second, frame.timestamp_ns), frame.payload});
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) return;
    hub_.sessions[id_] = weak_from_this();
    send_text(hub_.server_info);
    send_text(hub_.advertise);
    last_refill_ = WallClock::now();
    read();
  }

  void read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t bytes) {
      self->on_read(ec, bytes);
    });
  }

  void on_read(beast::error_code ec, std::size_t bytes) {
    if (ec) {
      on_closed();
      return;
    }
    try {
      if (bytes > kMaxClientMessage) {
        status(StatusLevel::Error, "message of " + std::to_string(bytes) + " bytes refused: the limit is " +
                                       std::to_string(kMaxClientMessage), "protocol");
      } else if (!take_rate_token()) {
        status(StatusLevel::Error, "message refused: more than 100 messages per second", "rate");
      } else {
        const auto data = static_cast<const std::uint8_t*>(buffer_.cdata().data());
        if (ws_.got_text()) {
          handle_text(std::string_view(reinterpret_cast<const char*>(data), buffer_.size()));
        } else {
          handle_binary(std::span<const std::uint8_t>(data, buffer_.size()));
        }
      }
    } catch (const std::exception& error) {
      status(StatusLevel::Error, std::string("message refused: ") + error.what(), "protocol");
    }
    buffer_.consume(buffer_.size());
    read();
  }

  void on_closed() {
    if (closed_) return;
    closed_ = true;
    hub_.sessions.erase(id_);
    hub_.link.disconnect(id_);
  }

  bool take_rate_token() {
    const auto now = WallClock::now();
    tokens_ = std::min(kMessagesPerSecond,
                       tokens_ + kMessagesPerSecond * std::chrono::duration<double>(now - last_refill_).count());
    last_refill_ = now;
    if (tokens_ < 1.0) return false;
    tokens_ -= 1.0;
    return true;
  }

  void handle_text(std::string_view text) {
    const json message = json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (message.is_discarded()) return status(StatusLevel::Error, "malformed JSON: ignored", "protocol");
    if (!message.is_object() || !message.contains("op") || !message["op"].is_string()) {
      return status(StatusLevel::Error, "a control message needs a string \"op\"", "protocol");
    }
    const std::string op = message["op"];
    if (op == "subscribe") return subscribe(message);
    if (op == "unsubscribe") return unsubscribe(message);
    if (op == "advertise") return advertise(message);
    if (op == "unadvertise") return unadvertise(message);
    status(StatusLevel::Error, "unknown op '" + op + "': ignored", "protocol");
  }

  static const json* array_member(const json& message, const char* key) {
    const auto it = message.find(key);
    return it != message.end() && it->is_array() ? &*it : nullptr;
  }

  static std::optional<std::uint32_t> id_member(const json& object, const char* key) {
    if (!object.is_object()) return std::nullopt;
    const auto it = object.find(key);
    if (it == object.end() || !it->is_number_unsigned() || it->get<std::uint64_t>() > 0xFFFFFFFFu) return std::nullopt;
    return it->get<std::uint32_t>();
  }

  void subscribe(const json& message) {
    const json* subscriptions = array_member(message, "subscriptions");
    if (!subscriptions) return status(StatusLevel::Error, "subscribe needs \"subscriptions\"", "protocol");
    for (const json& entry : *subscriptions) {
      const std::optional<std::uint32_t> id = id_member(entry, "id"), channel_id = id_member(entry, "channelId");
      const std::optional<Channel> channel = channel_id ? channel_from_id(*channel_id) : std::nullopt;
      if (!id || !channel) {
        status(StatusLevel::Error, "subscribe: " + entry.dump() + " names no advertised channel", "protocol");
      } else if (channel_of_subscription_.contains(*id)) {
        status(StatusLevel::Error, "subscribe: subscription id " + std::to_string(*id) + " is in use", "protocol");
      } else if (subscription_of_channel_.contains(*channel)) {
        status(StatusLevel::Error, std::string("subscribe: already subscribed to ") + topic(*channel), "protocol");
      } else {
        channel_of_subscription_[*id] = *channel;
        subscription_of_channel_[*channel] = *id;
        if (const auto latest = hub_.latest.find(*channel); latest != hub_.latest.end()) send_frame(*channel, latest->second);
      }
    }
  }

  void unsubscribe(const json& message) {
    const json* ids = array_member(message, "subscriptionIds");
    if (!ids) return status(StatusLevel::Error, "unsubscribe needs \"subscriptionIds\"", "protocol");
    for (const json& entry : *ids) {
      const auto it = entry.is_number_unsigned() ? channel_of_subscription_.find(entry.get<std::uint32_t>())
                                                 : channel_of_subscription_.end();
      if (it == channel_of_subscription_.end()) {
        status(StatusLevel::Error, "unsubscribe: no subscription " + entry.dump(), "protocol");
        continue;
      }
      subscription_of_channel_.erase(it->second);
      channel_of_subscription_.erase(it);
    }
  }

  void advertise(const json& message) {
    const json* channels = array_member(message, "channels");
    if (!channels) return status(StatusLevel::Error, "advertise needs \"channels\"", "protocol");
    for (const json& entry : *channels) {
      const std::optional<std::uint32_t> id = id_member(entry, "id");
      const std::string topic_name = entry.is_object() ? entry.value("topic", "") : "";
      const std::string encoding = entry.is_object() ? entry.value("encoding", "") : "";
      if (!id || (topic_name != kCommandTopic && topic_name != kControlTopic)) {
        status(StatusLevel::Error, "advertise: " + entry.dump() + " is not " + std::string(kCommandTopic) +
                                       " or " + std::string(kControlTopic) + " with an id", "protocol");
      } else if (encoding != "json") {
        status(StatusLevel::Error, "advertise: " + topic_name + " must have encoding json", "protocol");
      } else {
        client_topics_[*id] = topic_name;
      }
    }
  }

  void unadvertise(const json& message) {
    const json* ids = array_member(message, "channelIds");
    if (!ids) return status(StatusLevel::Error, "unadvertise needs \"channelIds\"", "protocol");
    for (const json& entry : *ids) {
      if (!entry.is_number_unsigned() || client_topics_.erase(entry.get<std::uint32_t>()) == 0) {
        status(StatusLevel::Error, "unadvertise: no client channel " + entry.dump(), "protocol");
      }
    }
  }

  void handle_binary(std::span<const std::uint8_t> bytes) {
    const std::optional<ClientMessage> message = parse_client_message(bytes);
    if (!message) {
      return status(StatusLevel::Error, "malformed binary message (want 0x01, uint32 channel id, JSON)", "protocol");
    }
    const auto topic_it = client_topics_.find(message->channel_id);
    if (topic_it == client_topics_.end()) {
      return status(StatusLevel::Error, "unknown client channel " + std::to_string(message->channel_id) +
                                            " (advertise it first)", "protocol");
    }
    const json payload = json::parse(message->payload, nullptr, /*allow_exceptions=*/false);
    if (payload.is_discarded() || !payload.is_object()) {
      return status(StatusLevel::Error, "malformed JSON on " + topic_it->second + ": ignored", "protocol");
    }
    if (topic_it->second == kControlTopic) return control(payload);
    command(payload);
  }

  void control(const json& request) {
    const std::string action = request.value("action", json()).is_string() ? request["action"].get<std::string>() : "";
    const std::string client = request.value("client", json()).is_string() ? request["client"].get<std::string>() : "";
    Verdict verdict;
    if (action == "take") {
      verdict = hub_.link.take(id_, client);
    } else if (action == "release") {
      verdict = hub_.link.release(id_);
    } else {
      verdict = {false, "control request refused: \"action\" must be \"take\" or \"release\""};
    }
    status(verdict.accepted ? StatusLevel::Info : StatusLevel::Error, verdict.reason, "control");
  }

  void command(const json& request) {
    const auto refuse = [this](const std::string& why) { status(StatusLevel::Error, "command refused: " + why, "command"); };
    const json& seq = request.value("seq", json());
    if (!seq.is_number_integer()) return refuse("\"seq\" must be an integer");
    if (!request.value("client", json()).is_string()) return refuse("\"client\" must be a string");
    const json& v = request.value("v", json());
    const json& w = request.value("w", json());
    if (!v.is_array() || v.size() != 3 || !w.is_array() || w.size() != 2) {
      return refuse("\"v\" must hold 3 numbers and \"w\" 2");
    }
    Vector5 value;
    for (int k = 0; k < 5; ++k) {
      const json& component = k < 3 ? v[k] : w[k - 3];
      if (!component.is_number()) return refuse("\"v\" and \"w\" must hold numbers");
      value[k] = component.get<double>();
    }
    const Verdict verdict = hub_.link.command(id_, request["client"].get<std::string>(), seq.get<long long>(),
                                              value, WallClock::now());
    if (!verdict.accepted) status(StatusLevel::Error, verdict.reason, "command");
  }

  void status(StatusLevel level, const std::string& message, const std::string& id) {
    send_text(status_message(level, message, id).dump());
  }

  void send_text(const std::string& text) { enqueue({std::nullopt, {}, std::make_shared<const std::string>(text)}); }

  void enqueue(OutgoingMessage message) {
    if (closed_) return;
    if (queue_.push(std::move(message)) == SendQueue::Push::Full) {
      on_closed();
      ws_.async_close(websocket::close_code::policy_error, [self = shared_from_this()](beast::error_code) {});
      return;
    }
    if (!queue_.writing()) write_next();
  }

  void write_next() {
    const OutgoingMessage& front = queue_.begin_write();
    auto on_write = [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); };
    if (front.channel) {
      ws_.binary(true);
      ws_.async_write(std::array<asio::const_buffer, 2>{asio::buffer(front.header), asio::buffer(*front.payload)},
                      std::move(on_write));
    } else {
      ws_.text(true);
      ws_.async_write(asio::buffer(*front.payload), std::move(on_write));
    }
  }

  void on_write(beast::error_code ec) {
    queue_.end_write();
    if (ec) return;  // the pending read reports the closed connection
    if (!queue_.empty() && !closed_) write_next();
  }

  websocket::stream<beast::tcp_stream> ws_;
  Hub& hub_;
  const ConnectionId id_;
  beast::flat_buffer buffer_;
  SendQueue queue_;
  bool closed_ = false;
  std::map<std::uint32_t, Channel> channel_of_subscription_;
  std::map<Channel, std::uint32_t> subscription_of_channel_;
  std::map<std::uint32_t, std::string> client_topics_;
  double tokens_ = kMessagesPerSecond;
  WallClock::time_point last_refill_;
};

void Hub::broadcast(Channel channel, const Frame& frame) {
  latest[channel] = frame;
  for (const auto& [id, weak] : sessions) {
    if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->send_frame(channel, frame);
  }
}

// One TCP connection's HTTP requests, until it upgrades to a WebSocket.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Hub& hub, const ServeOptions& options)
      : stream_(std::move(socket)), hub_(hub), options_(options) {}

  void read() {
    parser_.emplace();
    parser_->body_limit(kMaxClientMessage);
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

 private:
  void on_read(beast::error_code ec) {
    if (ec) {
      stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
      return;
    }
    Request request = parser_->release();
    if (!authorised(request)) {
      return respond(text_response(request, http::status::unauthorized, "missing or wrong token (add ?token=...)"));
    }
    if (websocket::is_upgrade(request)) {
      const std::optional<std::string> subprotocol =
          choose_subprotocol(view(request[http::field::sec_websocket_protocol]));
      if (!subprotocol) {
        return respond(text_response(request, http::status::bad_request,
                                     "offer the subprotocol foxglove.sdk.v1 or foxglove.websocket.v1"));
      }
      stream_.expires_never();
      std::make_shared<WebSocketSession>(stream_.release_socket(), hub_)->start(request, *subprotocol);
      return;
    }
    respond(serve_file(request));
  }

  bool authorised(const Request& request) const {
    if (options_.token.empty()) return true;
    const std::optional<std::string> query = query_parameter(view(request.target()), "token");
    const std::optional<std::string> cookie = cookie_value(view(request[http::field::cookie]), kTokenCookie);
    return (query && constant_time_equal(*query, options_.token)) ||
           (cookie && constant_time_equal(*cookie, options_.token));
  }

  Response serve_file(const Request& request) const {
    if (request.method() != http::verb::get && request.method() != http::verb::head) {
      return text_response(request, http::status::method_not_allowed, "only GET and HEAD");
    }
    const std::optional<std::filesystem::path> relative = path_under_root(view(request.target()));
    if (!relative) return text_response(request, http::status::forbidden, "path outside the web root");
    const std::filesystem::path path = options_.web_root / *relative;
    std::ifstream file(path, std::ios::binary);
    if (!std::filesystem::is_regular_file(path) || !file) {
      return text_response(request, http::status::not_found, std::string(view(request.target())) + ": not found");
    }
    std::ostringstream body;
    body << file.rdbuf();
    Response response{http::status::ok, request.version()};
    response.set(http::field::server, "stealthcov");
    response.set(http::field::content_type, content_type(path));
    response.set(http::field::cache_control, "no-cache");
    response.set("X-Content-Type-Options", "nosniff");
    // The page's own requests (scripts, modules) carry the token as a cookie.
    if (!options_.token.empty()) {
      response.set(http::field::set_cookie,
                   std::string(kTokenCookie) + "=" + options_.token + "; Path=/; HttpOnly; SameSite=Strict");
    }
    response.keep_alive(request.keep_alive());
    response.body() = body.str();
    response.prepare_payload();
    if (request.method() == http::verb::head) response.body().clear();
    return response;
  }

  void respond(Response response) {
    auto message = std::make_shared<Response>(std::move(response));
    http::async_write(stream_, *message, [self = shared_from_this(), message](beast::error_code ec, std::size_t) {
      if (ec || message->need_eof()) {
        self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
        return;
      }
      self->read();
    });
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  Hub& hub_;
  const ServeOptions& options_;
};

json server_info(const io::ScenarioConfig& config, double speed) {
  const sim::CommandLimits& limits = config.simulation.command_limits;
  return {{"op", "serverInfo"},
          {"name", "stealthcov"},
          {"capabilities", {"clientPublish"}},
          {"supportedEncodings", {"json"}},
          {"metadata", {{"scenario", config.name},
                        {"stealth_mode", io::to_string(config.variants.front())},
                        {"duration", std::to_string(config.duration)},
                        {"dt", std::to_string(config.simulation.dt)},
                        {"speed", std::to_string(speed)},
                        {"max_linear", std::to_string(limits.linear)},
                        {"max_angular", std::to_string(limits.angular)},
                        {"deadman_timeout", std::to_string(limits.deadman_timeout)}}},
          {"sessionId", random_hex(8)}};
}

}  // namespace

std::filesystem::path default_web_root() { return STEALTHCOV_WEB_ROOT; }

struct LiveServer::Impl {
  Impl(const io::ScenarioConfig& config, const ServeOptions& serve_options)
      : options(serve_options),
        link(config.simulation.command_limits),
        hub{.link = link, .server_info = server_info(config, options.speed).dump(), .advertise = advertise_message().dump()},
        acceptor(ioc) {
    if (!(options.speed > 0) || !std::isfinite(options.speed)) {
      std::ostringstream speed;
      speed << options.speed;
      throw io::ConfigError("--speed " + speed.str() + ": must be a positive number");
    }
    if (!token_characters_ok(options.token)) {
      throw io::ConfigError("--token: use only letters, digits and - _ . ~");
    }
    const ListenAddress address = parse_listen(options.listen);
    if (!address.address.is_loopback() && options.token.empty()) {
      throw io::ConfigError("--listen " + options.listen +
                            ": not a loopback address, so anyone on the network could steer the drones; "
                            "give --token T (then open the page with ?token=T)");
    }
    if (!std::filesystem::is_directory(options.web_root)) {
      throw io::ConfigError("--web-root " + options.web_root.string() + ": no such directory");
    }
    const tcp::endpoint endpoint(address.address, address.port);
    boost::system::error_code ec;
    acceptor.open(endpoint.protocol(), ec);
    if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor.bind(endpoint, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) throw io::ConfigError("--listen " + options.listen + ": cannot listen: " + ec.message());
    host = address.address.is_v6() ? "[" + address.address.to_string() + "]" : address.address.to_string();
    mission = std::make_unique<LiveMission>(
        config, link,
        [this](Channel channel, double time, std::string payload) {
          Hub::Frame frame{static_cast<std::uint64_t>(std::llround(std::max(time, 0.0) * 1e9)),
                           std::make_shared<const std::string>(std::move(payload))};
          asio::post(ioc, [this, channel, frame] { hub.broadcast(channel, frame); });
        },
        options.speed, options.out_dir);
  }

  void accept() {
    acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
      if (ec) return;  // the acceptor was closed
      std::make_shared<HttpSession>(std::move(socket), hub, options)->read();
      accept();
    });
  }

  ServeOptions options;
  OperatorLink link;
  asio::io_context ioc;
  Hub hub;
  tcp::acceptor acceptor;
  std::string host;
  std::unique_ptr<LiveMission> mission;
  std::atomic<bool> stop_mission{false};
  std::atomic<bool> finished{false};
  std::atomic<bool> failed{false};
  std::exception_ptr mission_error;
  std::thread network_thread, mission_thread;
  bool stopped = false;
};

LiveServer::LiveServer(const io::ScenarioConfig& config, const ServeOptions& options)
    : impl_(std::make_unique<Impl>(config, options)) {}

LiveServer::~LiveServer() {
  try {
    stop();
  } catch (const std::exception& error) {
    std::cerr << "stealthcov serve: " << error.what() << '\n';
  }
}

unsigned short LiveServer::port() const { return impl_->acceptor.local_endpoint().port(); }

std::string LiveServer::url() const {
  std::string url = "http://" + impl_->host + ":" + std::to_string(port()) + "/";
  if (!impl_->options.token.empty()) url += "?token=" + impl_->options.token;
  return url;
}

void LiveServer::start() {
  Impl& impl = *impl_;
  impl.accept();
  impl.network_thread = std::thread([&impl] { impl.ioc.run(); });
  impl.mission_thread = std::thread([&impl] {
    try {
      impl.mission->run(impl.stop_mission);
    } catch (...) {
      impl.mission_error = std::current_exception();
      impl.failed = true;
    }
    impl.finished = true;
  });
}

void LiveServer::stop() {
  Impl& impl = *impl_;
  if (impl.stopped) return;
  impl.stopped = true;
  impl.stop_mission = true;
  if (impl.mission_thread.joinable()) impl.mission_thread.join();
  // Every WebSocket is closed properly, within a grace period; then the loop ends whatever is left
  // (idle keep-alive HTTP connections).
  asio::steady_timer grace(impl.ioc, std::chrono::milliseconds(500));
  asio::post(impl.ioc, [&impl, &grace] {
    impl.acceptor.close();
    for (const auto& [id, weak] : std::map(impl.hub.sessions)) {
      if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->close_going_away();
    }
    grace.async_wait([&impl](beast::error_code) { impl.ioc.stop(); });
  });
  if (impl.network_thread.joinable()) impl.network_thread.join();
  impl.ioc.stop();
  if (impl.mission_error) std::rethrow_exception(impl.mission_error);
}

bool LiveServer::mission_finished() const { return impl_->finished; }
bool LiveServer::mission_failed() const { return impl_->failed; }

}  // namespace stealthcov::serve
