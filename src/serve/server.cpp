#include "stealthcov/serve/server.hpp"

#include <array>
#include <atomic>
#include <cctype>
#include <cmath>
#include <exception>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <variant>
#include <utility>  // before Asio: Boost 1.74's awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "stealthcov/serve/client_messages.hpp"
#include "stealthcov/serve/frame_source.hpp"
#include "stealthcov/serve/http_access.hpp"
#include "stealthcov/serve/http_path.hpp"
#include "stealthcov/serve/live_mission.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/protocol.hpp"
#include "stealthcov/serve/replay.hpp"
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
constexpr std::size_t kMaxLoggedOrigins = 16;         // refused origins reported on stderr, once each
constexpr auto kAcceptRetry = std::chrono::milliseconds(100);  // after a failed accept (out of descriptors)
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

Response text_response(unsigned version, bool keep_alive, http::status status, std::string_view body) {
  Response response{status, version};
  response.set(http::field::server, "stealthcov");
  response.set(http::field::content_type, "text/plain; charset=utf-8");
  response.keep_alive(keep_alive);
  response.body() = std::string(body) + "\n";
  response.prepare_payload();
  return response;
}

Response text_response(const Request& request, http::status status, std::string_view body) {
  return text_response(request.version(), request.keep_alive(), status, body);
}

// An HTTP parser's error as the status that answers it; null when the client is gone (end of
// stream, reset, timeout), so there is nobody to answer.
std::optional<http::status> status_of_read_error(beast::error_code ec) {
  if (ec == http::error::end_of_stream || ec == http::error::partial_message) return std::nullopt;
  if (ec.category() != beast::error_code(http::error::bad_target).category()) return std::nullopt;
  if (ec == http::error::header_limit) return http::status::request_header_fields_too_large;
  if (ec == http::error::body_limit) return http::status::payload_too_large;
  return http::status::bad_request;
}

class WebSocketSession;

// What every connection shares; touched on the network thread only (except `source` and `link`).
struct Hub {
  FrameSource& source;
  FrameSink& sink;
  OperatorLink* link;  // null: no clientPublish
  std::string server_info;
  std::string advertise;
  std::map<std::uint32_t, std::string> topics;  // of the advertised channels, by id
  AccessPolicy access;
  std::map<ConnectionId, std::weak_ptr<WebSocketSession>> sessions;
  struct Frame {
    std::uint64_t timestamp_ns = 0;
    std::shared_ptr<const std::string> payload;
  };
  std::map<std::uint32_t, Frame> latest;  // by channel id: sent to each new subscriber
  ConnectionId next_id = 1;
  std::uint64_t next_status_id = 1;
  std::set<std::string> logged_origins;  // refused origins already reported on stderr

  void broadcast(std::uint32_t channel_id, const Frame& frame);
  void broadcast_time(std::uint64_t timestamp_ns);
  void broadcast_playback_state(const PlaybackState& state);
};

const std::shared_ptr<const std::string>& no_payload() {
  static const auto empty = std::make_shared<const std::string>();
  return empty;
}

// Runs a handler of one connection; what it throws (a bug, memory) ends that connection only.
template <class Handler, class OnFailure>
void guarded(Handler&& handler, OnFailure&& on_failure) noexcept {
  try {
    handler();
    return;
  } catch (const std::exception& error) {
    std::cerr << "stealthcov serve: a connection was closed after an error: " << error.what() << '\n';
  } catch (...) {
    std::cerr << "stealthcov serve: a connection was closed after an unknown error\n";
  }
  try {
    on_failure();
  } catch (...) {  // the connection is dropped with its handlers either way
  }
}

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
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      self->guard([&] { self->on_accept(ec); });
    });
  }

  // Closes with "going away" after the frame being written; frames still queued are dropped.
  void close_going_away() { close(websocket::close_code::going_away); }

  void send_frame(std::uint32_t channel_id, const Hub::Frame& frame) {
    guard([&] {
      const auto subscription = subscription_of_channel_.find(channel_id);
      if (subscription == subscription_of_channel_.end()) return;
      const auto header = message_data_header(subscription->second, frame.timestamp_ns);
      enqueue({.replaces = LatestWins{.kind = LatestWins::Kind::Frame, .channel_id = channel_id},
               .binary = true,
               .header = {header.begin(), header.end()},
               .payload = frame.payload});
    });
  }

  void send_time(std::uint64_t timestamp_ns) {
    guard([&] {
      const auto message = time_message(timestamp_ns);
      enqueue({.replaces = LatestWins{.kind = LatestWins::Kind::Time},
               .binary = true,
               .header = {message.begin(), message.end()},
               .payload = no_payload()});
    });
  }

  // After a seek, the frames and the Time still waiting are of the time before it: they go.
  void send_playback_state(const PlaybackState& state) {
    guard([&] {
      if (state.did_seek) queue_.drop_frames();
      enqueue({.binary = true, .header = encode_playback_state(state), .payload = no_payload()});
    });
  }

 private:
  template <class Handler>
  void guard(Handler&& handler) {
    guarded(handler, [this] { close(websocket::close_code::internal_error); });
  }

  void close(websocket::close_code code) {
    if (closed_) return;
    on_closed();
    ws_.async_close(code, [self = shared_from_this()](beast::error_code) {});
  }

  void on_accept(beast::error_code ec) {
    if (ec) return;
    hub_.sessions[id_] = weak_from_this();
    send_text(hub_.server_info);
    send_text(hub_.advertise);
    if (const std::optional<PlaybackState> playback = hub_.source.playback_state()) send_playback_state(*playback);
    last_refill_ = WallClock::now();
    read();
  }

  void read() {
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t bytes) {
      self->guard([&] { self->on_read(ec, bytes); });
    });
  }

  void on_read(beast::error_code ec, std::size_t bytes) {
    if (ec) {
      on_closed();
      return;
    }
    if (bytes > kMaxClientMessage) {
      status(StatusLevel::Error, "message of " + std::to_string(bytes) + " bytes refused: the limit is " +
                                     std::to_string(kMaxClientMessage), "protocol");
    } else if (!take_rate_token()) {
      status(StatusLevel::Error, "message refused: more than 100 messages per second", "rate");
    } else {
      const auto data = static_cast<const std::uint8_t*>(buffer_.cdata().data());
      if (ws_.got_text()) {
        std::visit([this](const auto& message) { apply(message); },
                   decode_text_message(std::string_view(reinterpret_cast<const char*>(data), buffer_.size())));
      } else if (!hub_.link && buffer_.size() > 0 && data[0] == 0x01) {
        status(StatusLevel::Error, "client message refused: this server takes none (a replay has no clientPublish)",
               "protocol");
      } else {
        std::visit([this](const auto& message) { apply(message); },
                   decode_binary_message(std::span<const std::uint8_t>(data, buffer_.size()), client_topics_));
      }
    }
    buffer_.consume(buffer_.size());
    read();
  }

  void on_closed() {
    if (closed_) return;
    closed_ = true;
    hub_.sessions.erase(id_);
    if (hub_.link) hub_.link->disconnect(id_);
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

  void refuse_each(const std::vector<std::string>& refusals) {
    for (const std::string& refusal : refusals) status(StatusLevel::Error, refusal, "protocol");
  }

  void apply(const DecodeError& error) { status(StatusLevel::Error, error.message, error.category); }

  void apply(const Subscribe& message) {
    refuse_each(message.refused);
    for (const Subscription& entry : message.subscriptions) {
      const auto channel = hub_.topics.find(entry.channel_id);
      if (channel == hub_.topics.end()) {
        status(StatusLevel::Error, "subscribe: no advertised channel " + std::to_string(entry.channel_id), "protocol");
      } else if (channel_of_subscription_.contains(entry.id)) {
        status(StatusLevel::Error, "subscribe: subscription id " + std::to_string(entry.id) + " is in use", "protocol");
      } else if (subscription_of_channel_.contains(entry.channel_id)) {
        status(StatusLevel::Error, "subscribe: already subscribed to " + channel->second, "protocol");
      } else {
        channel_of_subscription_[entry.id] = entry.channel_id;
        subscription_of_channel_[entry.channel_id] = entry.id;
        if (const auto latest = hub_.latest.find(entry.channel_id); latest != hub_.latest.end()) {
          send_frame(entry.channel_id, latest->second);
        }
      }
    }
  }

  void apply(const Unsubscribe& message) {
    refuse_each(message.refused);
    for (const std::uint32_t id : message.subscription_ids) {
      const auto it = channel_of_subscription_.find(id);
      if (it == channel_of_subscription_.end()) {
        status(StatusLevel::Error, "unsubscribe: no subscription " + std::to_string(id), "protocol");
        continue;
      }
      subscription_of_channel_.erase(it->second);
      channel_of_subscription_.erase(it);
    }
  }

  void apply(const Advertise& message) {
    if (!hub_.link) {
      return status(StatusLevel::Error, "advertise refused: this server takes no client messages (a replay has no "
                                        "clientPublish)", "protocol");
    }
    refuse_each(message.refused);
    for (const ClientChannel& channel : message.channels) {
      if (const auto existing = client_topics_.find(channel.id); existing != client_topics_.end()) {
        // As the reference Foxglove server: an id in use is refused, never replaced.
        status(StatusLevel::Error, "advertise: client channel " + std::to_string(channel.id) + " is already " +
                                       std::string(client_topic_name(existing->second)) + " (unadvertise it first)",
               "protocol");
      } else {
        client_topics_[channel.id] = channel.topic;
      }
    }
  }

  void apply(const Unadvertise& message) {
    refuse_each(message.refused);
    for (const std::uint32_t id : message.channel_ids) {
      if (client_topics_.erase(id) == 0) {
        status(StatusLevel::Error, "unadvertise: no client channel " + std::to_string(id), "protocol");
      }
    }
  }

  // Decoded only on channels the connection advertised, which needs the operator link.
  void apply(const ControlRequest& request) {
    const Verdict verdict = request.action == ControlRequest::Action::Take ? hub_.link->take(id_, request.client)
                                                                           : hub_.link->release(id_, request.client);
    status(verdict.accepted ? StatusLevel::Info : StatusLevel::Error, verdict.reason, "control");
  }

  void apply(const OperatorCommand& command) {
    const Verdict verdict = hub_.link->command(id_, command.client, command.seq, command.value, WallClock::now());
    if (!verdict.accepted) status(StatusLevel::Error, verdict.reason, "command");
  }

  void apply(const PlaybackControlRequest& request) {
    if (!hub_.source.control_playback(request, hub_.sink)) {
      status(StatusLevel::Error, "playback control refused: a live mission has no playback (no playbackControl)",
             "protocol");
    }
  }

  void status(StatusLevel level, const std::string& message, std::string_view category) {
    send_text(status_message(level, message, hub_.next_status_id++, category)
                  .dump(-1, ' ', false, json::error_handler_t::replace));
  }

  void send_text(const std::string& text) { enqueue({.payload = std::make_shared<const std::string>(text)}); }

  void enqueue(OutgoingMessage message) {
    if (closed_) return;
    if (queue_.push(std::move(message)) == SendQueue::Push::Full) return close(websocket::close_code::policy_error);
    if (!queue_.writing()) write_next();
  }

  void write_next() {
    const OutgoingMessage& front = queue_.begin_write();
    auto on_write = [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->guard([&] { self->on_write(ec); });
    };
    if (front.binary) {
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
  std::map<std::uint32_t, std::uint32_t> channel_of_subscription_;  // subscription id → channel id
  std::map<std::uint32_t, std::uint32_t> subscription_of_channel_;
  std::map<std::uint32_t, ClientTopic> client_topics_;
  double tokens_ = kMessagesPerSecond;
  WallClock::time_point last_refill_;
};

void Hub::broadcast(std::uint32_t channel_id, const Frame& frame) {
  latest[channel_id] = frame;
  for (const auto& [id, weak] : sessions) {
    if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->send_frame(channel_id, frame);
  }
}

void Hub::broadcast_time(std::uint64_t timestamp_ns) {
  for (const auto& [id, weak] : sessions) {
    if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->send_time(timestamp_ns);
  }
}

void Hub::broadcast_playback_state(const PlaybackState& state) {
  for (const auto& [id, weak] : sessions) {
    if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->send_playback_state(state);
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
    http::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      guarded([&] { self->on_read(ec); }, [&] { self->shut_down(); });
    });
  }

 private:
  void on_read(beast::error_code ec) {
    if (ec) {
      const std::optional<http::status> answer = status_of_read_error(ec);
      if (!answer) return shut_down();
      return respond(text_response(11, false, *answer, "malformed HTTP request: " + ec.message()));
    }
    Request request = parser_->release();
    const std::string_view host = view(request[http::field::host]);
    if (!host_allowed(hub_.access, host)) {
      return respond(text_response(request, http::status::misdirected_request,
                                   "Host '" + std::string(host) + "' is not this server's address " +
                                       "(add --allow-host NAME to serve it under that name)"));
    }
    if (!authorised(request)) {
      return respond(text_response(request, http::status::unauthorized, "missing or wrong token (add ?token=...)"));
    }
    if (websocket::is_upgrade(request)) return upgrade(request, host);
    respond(serve_file(request));
  }

  void upgrade(const Request& request, std::string_view host) {
    const std::string_view origin = view(request[http::field::origin]);
    if (!origin_allowed(hub_.access, origin, host)) {
      const std::string why = "a WebSocket from Origin '" + std::string(origin) +
                              "' is refused: only the server's own page may connect "
                              "(add --allow-origin " + std::string(origin) + " to allow that site)";
      if (hub_.logged_origins.size() < kMaxLoggedOrigins && hub_.logged_origins.insert(std::string(origin)).second) {
        std::cerr << "stealthcov serve: " << why << '\n';
      }
      return respond(text_response(request, http::status::forbidden, why));
    }
    const std::optional<std::string> subprotocol = choose_subprotocol(view(request[http::field::sec_websocket_protocol]));
    if (!subprotocol) {
      return respond(text_response(request, http::status::bad_request,
                                   "offer the subprotocol foxglove.sdk.v1 or foxglove.websocket.v1"));
    }
    stream_.expires_never();
    std::make_shared<WebSocketSession>(stream_.release_socket(), hub_)->start(request, *subprotocol);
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
    const ResolvedPath resolved = resolve_web_path(options_.web_root, view(request.target()));
    std::ifstream file;
    if (resolved.status == 200) file.open(resolved.file, std::ios::binary);
    if (resolved.status != 200 || !file) {
      const int status = resolved.status == 200 ? 404 : resolved.status;
      return text_response(request, static_cast<http::status>(status),
                           resolved.status == 200 ? std::string_view("not found") : resolved.reason);
    }
    std::ostringstream body;
    body << file.rdbuf();
    Response response{http::status::ok, request.version()};
    response.set(http::field::server, "stealthcov");
    response.set(http::field::content_type, content_type(resolved.file));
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
      guarded(
          [&] {
            if (ec || message->need_eof()) return self->shut_down();
            self->read();
          },
          [&] { self->shut_down(); });
    });
  }

  void shut_down() noexcept {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ignored);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  Hub& hub_;
  const ServeOptions& options_;
};

AccessPolicy access_policy(const ServeOptions& options, const std::string& listen_ip, unsigned short port) {
  AccessPolicy policy{.listen_ip = listen_ip, .port = port};
  for (const std::string& host : options.allowed_hosts) {
    const std::optional<std::string> name = allowed_host_name(host);
    if (!name) throw io::ConfigError("--allow-host '" + host + "': not a host name or IP address");
    policy.allowed_hosts.push_back(*name);
  }
  for (const std::string& origin : options.allowed_origins) {
    const std::optional<std::string> allowed = allowed_origin(origin);
    if (!allowed) {
      throw io::ConfigError("--allow-origin '" + origin +
                            "': not an origin (want scheme://host[:port] without a path, null or *)");
    }
    policy.allowed_origins.push_back(*allowed);
  }
  return policy;
}

}  // namespace

std::filesystem::path default_web_root() { return STEALTHCOV_WEB_ROOT; }

// The network loop is the sink of the source's messages: each is posted to it, so they go out in
// the order the source made them.
struct LiveServer::Impl final : FrameSink {
  using MakeSource = std::function<std::unique_ptr<FrameSource>()>;

  // The options are checked and the port bound before the source is made (a mission writes its
  // run directory as it is made).
  Impl(const ServeOptions& serve_options, const MakeSource& make_source)
      : options(checked(serve_options)), acceptor(ioc), source(bind_then(make_source)),
        hub{.source = *source,
            .sink = *this,
            .link = source->operator_link(),
            .server_info = "",
            .advertise = advertise_message(source->channels()).dump()} {
    json info = source->server_info();
    info["sessionId"] = random_hex(8);
    hub.server_info = info.dump();
    for (const AdvertisedChannel& channel : source->channels()) hub.topics[channel.id] = channel.topic;
    hub.access = std::move(access);
  }

  static const ServeOptions& checked(const ServeOptions& options) {
    if (!(options.speed > 0) || !std::isfinite(options.speed)) {
      std::ostringstream speed;
      speed << options.speed;
      throw io::ConfigError("--speed " + speed.str() + ": must be a positive number");
    }
    if (!token_characters_ok(options.token)) {
      throw io::ConfigError("--token: use only letters, digits and - _ . ~");
    }
    if (!std::filesystem::is_directory(options.web_root)) {
      throw io::ConfigError("--web-root " + options.web_root.string() + ": no such directory");
    }
    return options;
  }

  std::unique_ptr<FrameSource> bind_then(const MakeSource& make_source) {
    address = parse_listen(options.listen);
    if (!address.address.is_loopback() && options.token.empty()) {
      throw io::ConfigError("--listen " + options.listen +
                            ": not a loopback address, so anyone on the network could connect (and steer the "
                            "drones of a live mission); give --token T (then open the page with ?token=T)");
    }
    const tcp::endpoint endpoint(address.address, address.port);
    boost::system::error_code ec;
    acceptor.open(endpoint.protocol(), ec);
    if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor.bind(endpoint, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) throw io::ConfigError("--listen " + options.listen + ": cannot listen: " + ec.message());
    host = address.address.is_v6() ? "[" + address.address.to_string() + "]" : address.address.to_string();
    access = access_policy(options, address.address.to_string(), acceptor.local_endpoint().port());
    return make_source();
  }

  void frame(std::uint32_t channel_id, std::uint64_t timestamp_ns, std::string payload) override {
    Hub::Frame frame{timestamp_ns, std::make_shared<const std::string>(std::move(payload))};
    asio::post(ioc, [this, channel_id, frame] { hub.broadcast(channel_id, frame); });
  }
  void time(std::uint64_t timestamp_ns) override {
    asio::post(ioc, [this, timestamp_ns] { hub.broadcast_time(timestamp_ns); });
  }
  void playback_state(const PlaybackState& state) override {
    asio::post(ioc, [this, state] { hub.broadcast_playback_state(state); });
  }
  void forget_frames() override {
    asio::post(ioc, [this] { hub.latest.clear(); });
  }

  void accept() {
    acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
      if (ec == asio::error::operation_aborted || !acceptor.is_open()) return;  // stop()
      if (ec) {  // out of file descriptors, say: the server keeps serving those it has
        accept_retry.expires_after(kAcceptRetry);
        accept_retry.async_wait([this](beast::error_code wait_error) {
          if (!wait_error) accept();
        });
        return;
      }
      guarded([&] { std::make_shared<HttpSession>(std::move(socket), hub, options)->read(); }, [] {});
      accept();
    });
  }

  // Runs the network loop until it is stopped; an exception that escaped a handler (none should)
  // is reported, and the loop goes on serving the other connections.
  void run_network() {
    for (;;) {
      try {
        ioc.run();
        return;
      } catch (const std::exception& error) {
        std::cerr << "stealthcov serve: " << error.what() << '\n';
      } catch (...) {
        std::cerr << "stealthcov serve: unknown error in a connection\n";
      }
    }
  }

  ServeOptions options;
  asio::io_context ioc;
  tcp::acceptor acceptor;
  ListenAddress address;
  std::string host;
  AccessPolicy access;  // checked before the source is made; then the hub's
  std::unique_ptr<FrameSource> source;
  Hub hub;
  asio::steady_timer accept_retry{ioc};
  std::atomic<bool> stop_source{false};
  std::atomic<bool> finished{false};
  std::atomic<bool> failed{false};
  std::exception_ptr source_error;
  std::thread network_thread, source_thread;
  bool stopped = false;
};

LiveServer::LiveServer(const io::ScenarioConfig& config, const ServeOptions& options)
    : impl_(std::make_unique<Impl>(options, [&] {
        return std::make_unique<LiveMissionSource>(config, options.speed, options.out_dir);
      })) {}

LiveServer::LiveServer(const std::filesystem::path& recording, const ServeOptions& options)
    : impl_(std::make_unique<Impl>(options, [&] {
        return std::make_unique<RecordingReplay>(recording, options.speed, options.loop);
      })) {}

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
  impl.network_thread = std::thread([&impl] { impl.run_network(); });
  impl.source_thread = std::thread([&impl] {
    try {
      impl.source->run(impl.stop_source, impl);
    } catch (...) {
      impl.source_error = std::current_exception();
      impl.failed = true;
    }
    impl.finished = true;
  });
}

void LiveServer::stop() {
  Impl& impl = *impl_;
  if (impl.stopped) return;
  impl.stopped = true;
  impl.stop_source = true;
  if (impl.source_thread.joinable()) impl.source_thread.join();
  // Every WebSocket is closed properly, within a grace period; then the loop ends whatever is left
  // (idle keep-alive HTTP connections).
  asio::steady_timer grace(impl.ioc, std::chrono::milliseconds(500));
  asio::post(impl.ioc, [&impl, &grace] {
    impl.acceptor.close();
    for (const auto& [id, weak] : std::map(impl.hub.sessions)) {
      if (const std::shared_ptr<WebSocketSession> session = weak.lock()) session->close_going_away();
    }
    impl.accept_retry.cancel();
    grace.async_wait([&impl](beast::error_code) { impl.ioc.stop(); });
  });
  if (impl.network_thread.joinable()) impl.network_thread.join();
  impl.ioc.stop();
  if (impl.source_error) std::rethrow_exception(impl.source_error);
}

bool LiveServer::mission_finished() const { return impl_->finished; }
bool LiveServer::mission_failed() const { return impl_->failed; }

}  // namespace stealthcov::serve
