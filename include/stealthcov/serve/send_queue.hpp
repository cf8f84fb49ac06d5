#pragma once
// One connection's outgoing messages. Frames of a channel are "latest wins": a new frame replaces
// one of the same channel that still waits, so a slow client skips frames instead of falling
// behind; so does the Time. Control messages (text, playback states) are all kept, up to a capacity.
#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stealthcov/serve/protocol.hpp"

namespace stealthcov::serve {

// What replaces a waiting message of the same key: a channel's frame (by channel id) or the Time.
struct LatestWins {
  enum class Kind { Frame, Time };
  Kind kind = Kind::Frame;
  std::uint32_t channel_id = 0;
  bool operator==(const LatestWins&) const = default;
};

struct OutgoingMessage {
  std::optional<LatestWins> replaces;  // null: kept whatever follows
  bool binary = false;
  std::vector<std::uint8_t> header;  // binary messages: the bytes before the payload
  std::shared_ptr<const std::string> payload;
};

class SendQueue {
 public:
  explicit SendQueue(std::size_t capacity) : capacity_(capacity) {}

  enum class Push { Queued, Replaced, Full };
  Push push(OutgoingMessage message);

  // The message to write next, marked as being written (never replaced); the queue is not empty.
  const OutgoingMessage& begin_write();
  void end_write();  // drops the message written
  void drop_frames();  // the channels' frames and the Time that wait (not the one being written)
  bool writing() const { return writing_; }
  bool empty() const { return queue_.empty(); }
  std::size_t size() const { return queue_.size(); }

 private:
  std::size_t capacity_;
  std::deque<OutgoingMessage> queue_;
  bool writing_ = false;
};

}  // namespace stealthcov::serve
