#pragma once
// `stealthcov replay`'s frame source: a recording.mcap played back over the same server as
// `serve`, each message at its log time scaled by the speed, with the playback control of
// foxglove-sdk's ws protocol (play, pause, seek, speed; docs/live_protocol.md, "Replay").
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "stealthcov/io/mcap.hpp"
#include "stealthcov/serve/frame_source.hpp"
#include "stealthcov/serve/operator_link.hpp"

namespace stealthcov::serve {

class RecordingReplay final : public FrameSource {
 public:
  // Reads the whole recording; a cut one is read to its last complete chunk, with a warning on
  // stderr. Throws io::ConfigError naming the file when it is missing, not an MCAP file or holds
  // no message. speed: recording seconds per wall second; loop: start again at the end.
  RecordingReplay(const std::filesystem::path& recording, double speed, bool loop);

  nlohmann::json server_info() const override;
  std::vector<AdvertisedChannel> channels() const override { return channels_; }
  std::optional<PlaybackState> playback_state() const override;
  bool control_playback(const PlaybackControlRequest& request, FrameSink& sink) override;
  void run(const std::atomic<bool>& stop, FrameSink& sink) override;

  std::uint64_t start_time() const { return messages_.front().log_time; }
  std::uint64_t end_time() const { return messages_.back().log_time; }

 private:
  // Behind the mutex.
  std::uint64_t current_time(WallClock::time_point now) const;
  PlaybackState state(bool did_seek, std::string request_id) const;
  // Moves the clock to `time` (clamped to the recording); returns the time it moved to.
  std::uint64_t move_to(std::uint64_t time);
  // The Time and each channel's latest message at or before `time`.
  void publish_at(std::uint64_t time, FrameSink& sink);
  void set_speed(double speed);
  void publish(const io::McapMessage& message, FrameSink& sink);

  std::filesystem::path path_;
  std::vector<AdvertisedChannel> channels_;
  std::vector<io::McapMessage> messages_;  // by log time
  std::map<std::uint16_t, std::vector<std::size_t>> by_channel_;  // indices into messages_, by log time
  bool loop_;

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  PlaybackStatus status_ = PlaybackStatus::Playing;
  double speed_;
  std::size_t next_ = 0;  // the next message to send
  // The playback clock: at wall time anchor_wall_ it stood at anchor_time_ (ns), and runs at
  // speed_ while playing.
  WallClock::time_point anchor_wall_;
  std::uint64_t anchor_time_ = 0;
  std::optional<std::uint64_t> last_time_sent_;  // of the Time messages
};

}  // namespace stealthcov::serve
