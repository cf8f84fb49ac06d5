#include "stealthcov/serve/send_queue.hpp"

#include <algorithm>
#include <cassert>

namespace stealthcov::serve {

SendQueue::Push SendQueue::push(OutgoingMessage message) {
  if (message.replaces) {
    for (std::size_t k = writing_ ? 1 : 0; k < queue_.size(); ++k) {
      if (queue_[k].replaces == message.replaces) {
        queue_[k] = std::move(message);
        return Push::Replaced;
      }
    }
  }
  if (queue_.size() >= capacity_) return Push::Full;
  queue_.push_back(std::move(message));
  return Push::Queued;
}

const OutgoingMessage& SendQueue::begin_write() {
  assert(!queue_.empty() && !writing_);
  writing_ = true;
  return queue_.front();
}

void SendQueue::end_write() {
  assert(writing_);
  queue_.pop_front();
  writing_ = false;
}

void SendQueue::drop_frames() {
  const auto first = queue_.begin() + (writing_ ? 1 : 0);
  queue_.erase(std::remove_if(first, queue_.end(),
                              [](const OutgoingMessage& message) { return message.replaces.has_value(); }),
               queue_.end());
}

}  // namespace stealthcov::serve
