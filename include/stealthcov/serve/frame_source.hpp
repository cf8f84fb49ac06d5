#pragma once
// What the server (server.hpp) serves: a source of frames on channels, a live mission or a
// recording. The server owns the sockets, the security checks and the per-connection queues; the
// source names its channels, fills in serverInfo and publishes on its own thread.
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/serve/client_messages.hpp"
#include "stealthcov/serve/protocol.hpp"

namespace stealthcov::serve {

class OperatorLink;

// Where a source's messages go: the network loop, which handles them in the order of the calls
// (from any thread).
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  // A channel's frame, to its subscribers; the latest of each channel also goes to new ones.
  virtual void frame(std::uint32_t channel_id, std::uint64_t timestamp_ns, std::string payload) = 0;
  // To every connection.
  virtual void time(std::uint64_t timestamp_ns) = 0;
  virtual void playback_state(const PlaybackState& state) = 0;
  // Drops the frames kept for new subscribers (a seek makes them another time's).
  virtual void forget_frames() = 0;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;

  // serverInfo without its sessionId.
  virtual nlohmann::json server_info() const = 0;
  virtual std::vector<AdvertisedChannel> channels() const = 0;
  // The live operator that client publications go to; null: the server refuses them.
  virtual OperatorLink* operator_link() { return nullptr; }

  // The playback's state, sent to each new connection; null when the source has no playback control.
  virtual std::optional<PlaybackState> playback_state() const { return std::nullopt; }
  // Applies a request (called on the network thread) and sends `sink` the state it leaves (for
  // every connection), then, after a seek, each channel's latest frame at or before the new time.
  // False when the source has no playback control: the server refuses the request.
  virtual bool control_playback(const PlaybackControlRequest&, FrameSink&) { return false; }

  // Publishes until the source ends or `stop` is set; on a thread of its own.
  virtual void run(const std::atomic<bool>& stop, FrameSink& sink) = 0;
};

}  // namespace stealthcov::serve
