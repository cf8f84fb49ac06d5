#include "stealthcov/serve/replay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <sstream>

#include "stealthcov/io/config_reader.hpp"
#include "stealthcov/io/live_frames.hpp"

namespace stealthcov::serve {
namespace {

using nlohmann::json;

constexpr double kMinSpeed = 0.01, kMaxSpeed = 1000.0;
constexpr double kTimesPerSecond = 60.0;  // of wall time: Time messages, as foxglove-sdk's player
// The longest the playback thread sleeps before it looks at `stop` again.
constexpr auto kMaxWait = std::chrono::milliseconds(100);

json timestamp(std::uint64_t ns) { return {{"sec", ns / 1'000'000'000}, {"nsec", ns % 1'000'000'000}}; }

std::string number_text(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

RecordingReplay::RecordingReplay(const std::filesystem::path& recording, double speed, bool loop)
    : path_(recording), loop_(loop), speed_(speed) {
  if (!(speed >= kMinSpeed && speed <= kMaxSpeed)) {
    throw io::ConfigError("--speed " + number_text(speed) + ": must be between " + number_text(kMinSpeed) + " and " +
                          number_text(kMaxSpeed));
  }
  if (std::filesystem::is_directory(recording)) {
    throw io::ConfigError(recording.string() + ": a directory; give its recording.mcap (a run of several variants has one "
                                               "in each of its variant directories)");
  }
  if (!std::filesystem::is_regular_file(recording)) throw io::ConfigError(recording.string() + ": no such file");
  io::McapContents contents;
  try {
    contents = io::read_mcap(recording);
  } catch (const std::runtime_error& error) {
    throw io::ConfigError(error.what());
  }
  if (!contents.damage.empty()) {
    std::cerr << "stealthcov replay: warning: " << recording.string() << " is not a finished recording ("
              << contents.damage << "): replaying its " << contents.chunks << " complete chunk(s)\n";
  }
  if (contents.messages.empty()) throw io::ConfigError(recording.string() + ": the recording holds no message");

  std::map<std::uint16_t, const io::McapSchema*> schemas;
  for (const io::McapSchema& schema : contents.schemas) schemas[schema.id] = &schema;
  for (const io::McapChannel& channel : contents.channels) {
    AdvertisedChannel advertised{.id = channel.id, .topic = channel.topic, .encoding = channel.message_encoding};
    if (const auto schema = schemas.find(channel.schema_id); schema != schemas.end()) {
      advertised.schema_name = schema->second->name;
      advertised.schema = schema->second->data;
      advertised.schema_encoding = schema->second->encoding;
    }
    channels_.push_back(std::move(advertised));
  }
  messages_ = std::move(contents.messages);
  std::stable_sort(messages_.begin(), messages_.end(),
                   [](const io::McapMessage& a, const io::McapMessage& b) { return a.log_time < b.log_time; });
  for (std::size_t k = 0; k < messages_.size(); ++k) by_channel_[messages_[k].channel_id].push_back(k);
  anchor_time_ = start_time();
  anchor_wall_ = WallClock::now();
}

json RecordingReplay::server_info() const {
  return {{"op", "serverInfo"},
          {"name", "stealthcov replay"},
          {"capabilities", {"time", "playbackControl"}},
          {"metadata", {{"recording", path_.string()},
                        {"speed", number_text(speed_)},
                        {"loop", loop_ ? "true" : "false"},
                        {"colormap", io::heat_colormap_stops().dump()}}},
          {"dataStartTime", timestamp(start_time())},
          {"dataEndTime", timestamp(end_time())}};
}

std::uint64_t RecordingReplay::current_time(WallClock::time_point now) const {
  if (status_ != PlaybackStatus::Playing) return anchor_time_;
  const double elapsed_ns = std::chrono::duration<double, std::nano>(now - anchor_wall_).count() * speed_;
  return std::min(end_time(), anchor_time_ + static_cast<std::uint64_t>(std::max(elapsed_ns, 0.0)));
}

PlaybackState RecordingReplay::state(bool did_seek, std::string request_id) const {
  return {.status = status_,
          .current_time = current_time(WallClock::now()),
          .playback_speed = static_cast<float>(speed_),
          .did_seek = did_seek,
          .request_id = std::move(request_id)};
}

std::optional<PlaybackState> RecordingReplay::playback_state() const {
  const std::lock_guard lock(mutex_);
  return state(false, "");
}

std::uint64_t RecordingReplay::move_to(std::uint64_t time) {
  time = std::clamp(time, start_time(), end_time());
  next_ = static_cast<std::size_t>(
      std::upper_bound(messages_.begin(), messages_.end(), time,
                       [](std::uint64_t t, const io::McapMessage& message) { return t < message.log_time; }) -
      messages_.begin());
  anchor_time_ = time;
  anchor_wall_ = WallClock::now();
  if (status_ == PlaybackStatus::Ended) status_ = PlaybackStatus::Paused;
  return time;
}

void RecordingReplay::publish_at(std::uint64_t time, FrameSink& sink) {
  sink.forget_frames();
  std::vector<std::size_t> latest;
  for (const auto& [channel, indices] : by_channel_) {
    const auto after = std::upper_bound(indices.begin(), indices.end(), time, [this](std::uint64_t t, std::size_t k) {
      return t < messages_[k].log_time;
    });
    if (after != indices.begin()) latest.push_back(*std::prev(after));
  }
  std::sort(latest.begin(), latest.end());
  sink.time(time);
  last_time_sent_ = time;
  for (const std::size_t k : latest) sink.frame(messages_[k].channel_id, messages_[k].log_time, messages_[k].data);
}

void RecordingReplay::set_speed(double speed) {
  // Not a speed (NaN, zero, negative) leaves it; pausing is how playback stops.
  if (!(speed > 0) || !std::isfinite(speed)) return;
  const WallClock::time_point now = WallClock::now();
  anchor_time_ = current_time(now);
  anchor_wall_ = now;
  speed_ = std::clamp(speed, kMinSpeed, kMaxSpeed);
}

void RecordingReplay::publish(const io::McapMessage& message, FrameSink& sink) {
  const double period_ns = 1e9 * speed_ / kTimesPerSecond;
  if (!last_time_sent_ || message.log_time < *last_time_sent_ ||
      static_cast<double>(message.log_time - *last_time_sent_) >= period_ns) {
    sink.time(message.log_time);
    last_time_sent_ = message.log_time;
  }
  sink.frame(message.channel_id, message.log_time, message.data);
}

bool RecordingReplay::control_playback(const PlaybackControlRequest& request, FrameSink& sink) {
  const std::lock_guard lock(mutex_);
  std::optional<std::uint64_t> seeked;
  if (request.seek_time) seeked = move_to(*request.seek_time);
  set_speed(request.playback_speed);
  const WallClock::time_point now = WallClock::now();
  if (request.command == PlaybackControlRequest::Command::Play) {
    // As foxglove-sdk's player: an ended playback plays again only after a seek.
    if (status_ == PlaybackStatus::Paused) {
      anchor_wall_ = now;
      status_ = PlaybackStatus::Playing;
    }
  } else if (status_ == PlaybackStatus::Playing) {
    anchor_time_ = current_time(now);
    anchor_wall_ = now;
    status_ = PlaybackStatus::Paused;
  }
  // The state first: a client clears its panels on a seek, then gets the frames of the new time.
  sink.playback_state(state(seeked.has_value(), request.request_id));
  if (seeked) publish_at(*seeked, sink);
  changed_.notify_all();
  return true;
}

void RecordingReplay::run(const std::atomic<bool>& stop, FrameSink& sink) {
  std::unique_lock lock(mutex_);
  anchor_wall_ = WallClock::now();
  while (!stop) {
    const WallClock::time_point now = WallClock::now();
    if (status_ != PlaybackStatus::Playing) {
      changed_.wait_until(lock, now + kMaxWait);
      continue;
    }
    if (next_ == messages_.size()) {
      if (loop_) {
        const std::uint64_t start = move_to(start_time());
        sink.playback_state(state(true, ""));
        publish_at(start, sink);
      } else {
        anchor_time_ = end_time();
        status_ = PlaybackStatus::Ended;
        sink.playback_state(state(false, ""));
      }
      continue;
    }
    const io::McapMessage& message = messages_[next_];
    const double wait_ns =
        message.log_time > anchor_time_ ? static_cast<double>(message.log_time - anchor_time_) / speed_ : 0.0;
    const auto due = anchor_wall_ + std::chrono::duration_cast<WallClock::duration>(
                                        std::chrono::duration<double, std::nano>(wait_ns));
    if (now < due) {
      changed_.wait_until(lock, std::min(due, now + kMaxWait));
      continue;
    }
    publish(message, sink);
    ++next_;
  }
}

}  // namespace stealthcov::serve
