#pragma once
// The mission of `stealthcov serve`: io::Mission stepped in wall-clock pace with the live operator,
// its frames handed to the network, and the same recording as `stealthcov run` (plus the accepted
// commands and the state frames sent).
#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>

#include "stealthcov/recon/types.hpp"

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/mission.hpp"
#include "stealthcov/serve/operator_link.hpp"
#include "stealthcov/serve/protocol.hpp"

namespace stealthcov::serve {

class ModelPublisher;

// Hands one channel's payload at mission time `time` to the network; called on the mission thread.
using FramePublisher = std::function<void(Channel channel, double time, std::string payload)>;

class LiveMission {
 public:
  // speed: mission seconds per wall second. The recording goes to out_dir (created here).
  LiveMission(const io::ScenarioConfig& config, OperatorLink& link, FramePublisher publish, double speed,
              const std::filesystem::path& out_dir);
  ~LiveMission();
  LiveMission(const LiveMission&) = delete;
  LiveMission& operator=(const LiveMission&) = delete;

  // Steps until the scenario's duration or until `stop`, publishing as it goes, then writes
  // summary.json and the reconstruction's outputs and publishes the final state.
  void run(const std::atomic<bool>& stop);

 private:
  void publish_state(const sim::StepRecord& record, bool finished);
  void publish_scene();
  void publish_importance();
  void finish(double wall_s, const sim::StepRecord* last);

  io::ScenarioConfig config_;
  core::StealthMode mode_;
  OperatorLink& link_;
  FramePublisher publish_;
  double speed_;
  std::filesystem::path out_dir_;
  std::ofstream timeseries_, commands_, states_;
  std::unique_ptr<io::Mission> mission_;
  const LiveInput* input_ = nullptr;  // owned by the mission
  std::unique_ptr<io::RunRecorder> recorder_;
  std::unique_ptr<ModelPublisher> model_publisher_;
  double achieved_speed_ = 0.0;
};

}  // namespace stealthcov::serve
