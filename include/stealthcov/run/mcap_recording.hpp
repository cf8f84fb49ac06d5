#pragma once
// A run's recording.mcap: the live channels (io/live_channels.hpp) with the live stream's topics,
// schemas and payloads, so that Foxglove and Lichtblick show a recorded run as the live page
// shows a live one. /state once per control step, /scene every 0.1 s and /importance every 1 s
// of mission time (from the start), /model at each model the reconstruction hands over (and the
// same as /model/scene, a foxglove.SceneUpdate with the mesh as glTF, which the 3D panels draw),
// and /operator/command at each command a live operator had applied (the channel only where there
// is one). Log and publish times are mission time in ns.
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/io/mcap.hpp"
#include "stealthcov/recon/types.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::run {

class McapRecording {
 public:
  // Opens path (truncating it) and records the scene and φ of `simulation` at its start;
  // `simulation` must outlive the recording.
  McapRecording(const std::filesystem::path& path, const io::ScenarioConfig& config, const sim::Simulation& simulation);
  McapRecording(const McapRecording&) = delete;
  McapRecording& operator=(const McapRecording&) = delete;

  // The step `record` the simulation has just made.
  void record_step(const sim::StepRecord& record, const io::LiveStatus& live);
  // A model of the reconstruction at mission time `time`, already simplified for display;
  // f_score_5cm: that of the evaluation that produced it (shown on /state from then on), or none
  // for a re-extraction between evaluations. Safe to call from the reconstruction's thread.
  void record_model(double time, const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm);
  // A command the live operator `client` sent as `seq` (its values as sent), applied from mission time `time`.
  void record_command(double time, const std::string& client, long long seq, const Vector5& sent);
  // Writes the summary and the footer.
  void close();

 private:
  void write(std::uint16_t channel, double time, const nlohmann::json& payload);
  void write_text(std::uint16_t channel, double time, std::string_view payload);

  const sim::Simulation& simulation_;
  io::FrustumShape frustum_;
  long scene_every_, importance_every_;  // steps
  std::mutex mutex_;                     // record_model may come from the reconstruction's thread
  io::McapWriter writer_;
  // Channel ids; 0: none yet.
  std::uint16_t state_ = 0, scene_ = 0, model_ = 0, importance_ = 0, model_scene_ = 0, command_ = 0;
  std::optional<double> f_score_5cm_;
};

}  // namespace stealthcov::run
