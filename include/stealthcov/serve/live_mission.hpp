#pragma once
// The mission of `stealthcov serve`: run::Mission stepped in wall-clock pace with the live operator,
// its frames handed to the network, and the same recording as `stealthcov run` (plus the commands
// applied and the state frames sent). The reconstruction works on a thread of its own, so that
// the steps never wait for it.
#include <atomic>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/io/record_file.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/run/run_writer.hpp"
#include "stealthcov/run/scenario_runner.hpp"
#include "stealthcov/serve/frame_source.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/protocol.hpp"
#include "stealthcov/serve/ros2_control.hpp"

namespace stealthcov::serve {

// Hands one channel's payload at mission time `time` to the network; called on the mission thread
// and on the reconstruction's.
using FramePublisher = std::function<void(Channel channel, double time, std::string payload)>;

// The mission's pacing and publishing are its hooks into run::run_mission's step loop.
class LiveMission : private run::MissionHooks {
 public:
  // speed: mission seconds per wall second. The recording goes to out_dir (created here).
  LiveMission(const io::ScenarioConfig& config, OperatorLink& link, FramePublisher publish, double speed,
              const std::filesystem::path& out_dir);
  ~LiveMission() override;
  LiveMission(const LiveMission&) = delete;
  LiveMission& operator=(const LiveMission&) = delete;

  // Steps until the scenario's duration or until `stop`, publishing as it goes, then writes
  // summary.json and the reconstruction's outputs and publishes the final state.
  void run(const std::atomic<bool>& stop);

 private:
  // run::MissionHooks: wait for the step's wall-clock time, then log and publish it.
  bool before_step(long k) override;
  std::optional<io::LiveStatus> step_taken(long k, const sim::StepRecord& record) override;
  void step_recorded(long k, const sim::StepRecord& record) override;
  bool model_refresh_due(const recon::ReconstructionSession& session) override;
  void model_recorded(const recon::ReconstructionSession& session, double time,
                      const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm) override;
  void steps_done() override;

  void log_command(double t);
  void publish_state(const sim::StepRecord& record, bool finished);
  void publish_scene();
  void publish_importance();
  io::LiveStatus live_status() const;

  io::ScenarioConfig config_;
  core::StealthMode mode_;
  OperatorLink& link_;
  FramePublisher publish_;
  double speed_;
  std::filesystem::path out_dir_;
  Ros2ControlSource ros2_control_;  // /cmd_vel where ros2.enabled; before the writer, whose bridge feeds it
  run::RunWriter writer_;
  io::RecordFile& commands_;
  io::RecordFile states_;  // written after the summary: its last line is the final state
  // Written by the reconstruction's thread (declared before the mission, which stops it): the
  // newest F-score, NaN before the first evaluation, and the model's schedule.
  std::atomic<double> f_score_5cm_;
  std::size_t frames_at_extract_ = 0;
  WallClock::time_point next_model_;
  const LiveInput* input_ = nullptr;  // owned by the mission
  std::unique_ptr<run::Mission> mission_;
  // The pace of the current run: step k is due at origin_ + (k − origin_step_) wall steps.
  const std::atomic<bool>* stop_ = nullptr;
  WallClock::time_point origin_, next_state_, next_importance_;
  long origin_step_ = 0;
  long published_generation_ = 0;
  const sim::StepRecord* last_record_ = nullptr;  // the simulation's, of the newest step
  std::deque<std::pair<WallClock::time_point, double>> speed_samples_;
  double achieved_speed_ = 0.0;
  // commands.csv: what the last row logged.
  long logged_generation_ = 0;
  double logged_time_ = 0.0;
  bool live_row_ = false;  // the last row is a live command (not the zero that ended one)
};

// `stealthcov serve`'s frame source: the live mission and its operator (clientPublish).
class LiveMissionSource final : public FrameSource {
 public:
  LiveMissionSource(const io::ScenarioConfig& config, double speed, const std::filesystem::path& out_dir);

  nlohmann::json server_info() const override;
  std::vector<AdvertisedChannel> channels() const override { return live_channels(); }
  OperatorLink* operator_link() override { return &link_; }
  void run(const std::atomic<bool>& stop, FrameSink& sink) override;

 private:
  nlohmann::json server_info_;
  OperatorLink link_;
  std::atomic<FrameSink*> sink_{nullptr};  // while run() runs
  LiveMission mission_;
};

}  // namespace stealthcov::serve
