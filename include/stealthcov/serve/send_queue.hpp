#pragma once
// One connection's outgoing messages. Frames of a channel are "latest wins": a new frame replaces
// one of the same channel that still waits, so a slow client skips frames instead of falling
// behind; control (text) messages are all kept, up to a capacity.
#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "stealthcov/serve/protocol.hpp"

namespace stealthcov::serve {

struct OutgoingMessage {
  std::optional<Channel> channel;  // null for a text (control) message
  std::array<std::uint8_t, kMessageDataHeaderBytes> header{};  // of message data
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
  bool writing() const { return writing_; }
  bool empty() const { return queue_.empty(); }
  std::size_t size() const { return queue_.size(); }

 private:
  std::size_t capacity_;
  std::deque<OutgoingMessage> queue_;
  bool writing_ = false;
};

}  // namespace stealthcov::serve
