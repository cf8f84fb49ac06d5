#include "stealthcov/run/mcap_recording.hpp"

#include <algorithm>
#include <cmath>

#include "stealthcov/io/live_channels.hpp"

namespace stealthcov::run {
namespace {

constexpr double kScenePeriod = 0.1;  // s of mission time: the live stream's 10 Hz

std::uint64_t nanoseconds(double time) { return static_cast<std::uint64_t>(std::llround(std::max(time, 0.0) * 1e9)); }

}  // namespace

McapRecording::McapRecording(const std::filesystem::path& path, const io::ScenarioConfig& config,
                             const sim::Simulation& simulation)
    : simulation_(simulation),
      frustum_(io::frustum_shape(config)),
      scene_every_(io::steps_per(kScenePeriod, config.simulation.dt)),
      importance_every_(io::steps_per(io::kImportancePeriod, config.simulation.dt)),
      writer_(path) {
  // In the order of the live channels, so that the MCAP channel ids are the advertised ones.
  std::uint16_t scene_schema = 0;
  for (io::LiveChannel channel : io::kLiveChannels) {
    const std::uint16_t schema = writer_.add_schema(io::schema_name(channel), "jsonschema", io::schema(channel).dump());
    const std::uint16_t id = writer_.add_channel(schema, io::topic(channel), "json");
    switch (channel) {
      case io::LiveChannel::State: state_ = id; break;
      case io::LiveChannel::Scene: scene_ = id, scene_schema = schema; break;
      case io::LiveChannel::Model: model_ = id; break;
      case io::LiveChannel::Importance: importance_ = id; break;
    }
  }
  model_scene_ = writer_.add_channel(scene_schema, io::kModelSceneTopic, "json");
  write(scene_, simulation_.time(), io::scene_json(simulation_, frustum_));
  write(importance_, simulation_.time(), io::importance_json(simulation_));
}

void McapRecording::write(std::uint16_t channel, double time, const nlohmann::json& payload) {
  write_text(channel, time, payload.dump());
}

void McapRecording::write_text(std::uint16_t channel, double time, std::string_view payload) {
  writer_.write(channel, nanoseconds(time), payload);
}

void McapRecording::record_step(const sim::StepRecord& record, const io::LiveStatus& live) {
  io::StateFrame frame = io::state_frame(record, simulation_);
  frame.live = live;
  const long step = simulation_.steps();
  const std::string scene = step % scene_every_ == 0 ? io::scene_json(simulation_, frustum_).dump() : "";
  const std::string importance = step % importance_every_ == 0 ? io::importance_json(simulation_).dump() : "";
  const std::lock_guard lock(mutex_);
  frame.f_score_5cm = f_score_5cm_;
  write(state_, frame.time, io::state_json(frame));
  if (!scene.empty()) write_text(scene_, frame.time, scene);
  if (!importance.empty()) write_text(importance_, frame.time, importance);
}

void McapRecording::record_model(double time, const recon::LabelledMesh& display_mesh,
                                 std::optional<double> f_score_5cm) {
  // Built before the lock: the mission's steps wait only for the writing.
  const std::string model = io::model_json(time, display_mesh).dump();
  const std::string model_scene = io::model_scene_json(time, display_mesh).dump();
  const std::lock_guard lock(mutex_);
  if (f_score_5cm && std::isfinite(*f_score_5cm)) f_score_5cm_ = f_score_5cm;
  write_text(model_, time, model);
  write_text(model_scene_, time, model_scene);
}

void McapRecording::record_command(double time, const std::string& client, long long seq, const Vector5& sent) {
  const std::lock_guard lock(mutex_);
  if (command_ == 0) {
    const std::uint16_t schema =
        writer_.add_schema(io::kOperatorCommandSchemaName, "jsonschema", io::operator_command_schema().dump());
    command_ = writer_.add_channel(schema, io::kOperatorCommandTopic, "json");
  }
  write(command_, time, io::operator_command_json(client, seq, sent));
}

void McapRecording::close() {
  const std::lock_guard lock(mutex_);
  writer_.close();
}

}  // namespace stealthcov::run
