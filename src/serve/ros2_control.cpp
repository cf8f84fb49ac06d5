#include "stealthcov/serve/ros2_control.hpp"

namespace stealthcov::serve {

void Ros2ControlSource::command(const Vector5& value, WallClock::time_point received) {
  std::lock_guard lock(mutex_);
  if (!link_.take(kConnection, kClient).accepted || !link_.command(kConnection, kClient, ++seq_, value, received).accepted) {
    ++refused_;
    return;
  }
  last_received_ = received;
}

void Ros2ControlSource::release_if_silent(WallClock::time_point now) {
  std::lock_guard lock(mutex_);
  if (link_.lease().holder != kClient) return;
  if (std::chrono::duration<double>(now - last_received_).count() > link_.limits().deadman_timeout) {
    link_.release(kConnection, kClient);
  }
}

long Ros2ControlSource::refused() const {
  std::lock_guard lock(mutex_);
  return refused_;
}

}  // namespace stealthcov::serve
