#pragma once
// `stealthcov serve` and `stealthcov replay`: a frame source (frame_source.hpp: the live mission, or
// a recording played back) on its own thread and one port for HTTP (the page's files) and
// WebSocket (the Foxglove protocol of docs/live_protocol.md) on an Asio thread.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "stealthcov/io/config.hpp"

namespace stealthcov::serve {

struct ServeOptions {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one
  double speed = 1.0;                     // mission (recording) seconds per wall second
  bool loop = false;                      // replay: start again at the end
  std::string token;                      // required beyond loopback
  std::filesystem::path out_dir;          // the recording
  std::filesystem::path web_root;         // the page's files
  // Besides the listen address and localhost, Host names the server answers to (--allow-host).
  std::vector<std::string> allowed_hosts;
  // Besides the server's own page, the origins whose pages may open a WebSocket (--allow-origin):
  // scheme://host[:port], null (file:// pages, some desktop apps) or * (any).
  std::vector<std::string> allowed_origins;
};

// The page's files in the source tree.
std::filesystem::path default_web_root();

class LiveServer {
 public:
  // Validates the options (throws io::ConfigError naming the option), binds the port and prepares
  // the mission. Nothing runs until start().
  LiveServer(const io::ScenarioConfig& config, const ServeOptions& options);
  // The same for a replay of `recording` (serve/replay.hpp; io::ConfigError naming the file when
  // it is missing or no MCAP file). `out_dir` is not used.
  LiveServer(const std::filesystem::path& recording, const ServeOptions& options);
  ~LiveServer();  // stop()
  LiveServer(const LiveServer&) = delete;
  LiveServer& operator=(const LiveServer&) = delete;

  unsigned short port() const;
  std::string url() const;  // the page's address, with the token when there is one

  void start();
  // Ends the mission (or replay) if it still runs, waits until its recording is written, then
  // closes every connection. Idempotent. Rethrows an error of the source's thread.
  void stop();
  bool mission_finished() const;  // its recording is written (a replay: never before stop())
  bool mission_failed() const;    // stop() rethrows the error

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stealthcov::serve
