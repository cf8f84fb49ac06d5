#include "stealthcov/serve/live_mission.hpp"

#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <thread>

#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/run/scenario_runner.hpp"

namespace stealthcov::serve {
namespace {

using Seconds = std::chrono::duration<double>;
using std::chrono::milliseconds;

constexpr milliseconds kStatePeriod{100};        // /state and /scene
constexpr milliseconds kImportancePeriod{1000};  // /importance
constexpr milliseconds kModelPeriod{5000};       // re-extraction of the model between evaluations
// Behind schedule by more than this, the schedule restarts from now instead of sprinting to
// catch up (after a stall of the whole machine).
constexpr milliseconds kMaxLag{1000};
constexpr milliseconds kSpeedWindow{1000};

// The next time of a periodic schedule after `now`: on the schedule's own grid, so that the
// period holds on average whatever the grid of steps it is checked on; a schedule that fell more
// than a period behind restarts from now.
WallClock::time_point next_on_grid(WallClock::time_point due, WallClock::time_point now, WallClock::duration period) {
  due += period;
  return due > now ? due : now + period;
}

// A live mission runs the first of the modes: its parameters name that one.
io::ScenarioConfig with_first_mode_only(io::ScenarioConfig config) {
  config.variants.resize(1);
  return config;
}

}  // namespace

LiveMission::LiveMission(const io::ScenarioConfig& config, OperatorLink& link, FramePublisher publish,
                         double speed, const std::filesystem::path& out_dir)
    : config_(with_first_mode_only(config)),
      mode_(config.variants.front()),
      link_(link),
      publish_(std::move(publish)),
      speed_(speed),
      out_dir_(out_dir),
      ros2_control_(link),
      writer_(out_dir_, config_, config_.name,
              run::Ros2Hookup{
                  .on_command = [this](const Vector5& command) { ros2_control_.command(command, WallClock::now()); },
                  // At the wall clock's pace mission time is real time: ROS 2's own.
                  .system_clock_stamps = speed == 1.0}),
      // Each command reaches the file at once: a crashed live mission still replays.
      commands_(writer_.open_record("commands.csv", "t,vx,vy,vz,wh,wv", io::RecordFile::Clock::duration::zero())),
      states_(out_dir_ / "state.jsonl", ""),
      f_score_5cm_(std::numeric_limits<double>::quiet_NaN()),
      next_model_(WallClock::now() + kModelPeriod) {
  auto input = std::make_unique<LiveInput>(link_, speed_, config_.ros2_bridge ? &ros2_control_ : nullptr);
  input_ = input.get();
  mission_ = std::make_unique<run::Mission>(config_, mode_, std::move(input), run::ReconstructionThread::Background);
  writer_.begin_run(io::to_string(mode_), mission_->simulation());
}

LiveMission::~LiveMission() = default;

void LiveMission::run(const std::atomic<bool>& stop) {
  stop_ = &stop;
  origin_ = next_state_ = next_importance_ = WallClock::now();
  run::run_mission(*mission_, writer_, out_dir_, *this);
  writer_.finish();
  // The final state is the last line of state.jsonl, so it is written after the summary.
  if (last_record_) publish_state(*last_record_, true);
  states_.close();
}

bool LiveMission::before_step(long k) {
  const double wall_per_step = config_.simulation.dt / speed_;
  const auto due = origin_ + std::chrono::duration_cast<WallClock::duration>(Seconds((k - origin_step_) * wall_per_step));
  for (auto now = WallClock::now(); now < due && !*stop_; now = WallClock::now()) {
    std::this_thread::sleep_until(std::min(due, now + milliseconds(100)));
  }
  if (*stop_) return false;
  if (WallClock::now() - due > kMaxLag) {
    origin_ = WallClock::now();
    origin_step_ = k;
  }
  return true;
}

std::optional<io::LiveStatus> LiveMission::step_taken(long /*k*/, const sim::StepRecord& /*record*/) {
  const auto now = WallClock::now();
  speed_samples_.emplace_back(now, mission_->time());
  while (speed_samples_.size() > 2 && now - speed_samples_.front().first > kSpeedWindow) speed_samples_.pop_front();
  const Seconds span = speed_samples_.back().first - speed_samples_.front().first;
  if (span.count() > 0) achieved_speed_ = (speed_samples_.back().second - speed_samples_.front().second) / span.count();
  return live_status();
}

void LiveMission::step_recorded(long /*k*/, const sim::StepRecord& record) {
  last_record_ = &record;
  ros2_control_.release_if_silent(WallClock::now());
  log_command(record.time);
  // A new command is shown at once, so the operator sees the drones answer without waiting for
  // the next period.
  const auto now = WallClock::now();
  const long applied_generation = input_->applied() ? input_->applied()->generation : published_generation_;
  if (now >= next_state_ || applied_generation != published_generation_) {
    published_generation_ = applied_generation;
    publish_state(record, false);
    publish_scene();
    if (now >= next_state_) next_state_ = next_on_grid(next_state_, now, kStatePeriod);
  }
  if (now >= next_importance_) {
    publish_importance();
    next_importance_ = next_on_grid(next_importance_, now, kImportancePeriod);
  }
}

void LiveMission::steps_done() { link_.close(); }

// commands.csv: a row when a command is first applied, the held one again every half deadman
// timeout of simulation time, so that a replay's deadman (in simulation time) sees it as fresh
// as the live one did, and a zero row at the step where it stopped being applied.
void LiveMission::log_command(double t) {
  const std::optional<OperatorLink::FreshCommand>& applied = input_->applied();
  Vector5 value = Vector5::Zero();
  if (applied) {
    if (applied->generation == logged_generation_ && live_row_ &&
        t - logged_time_ < 0.5 * link_.limits().deadman_timeout) {
      return;
    }
    value = applied->value;
    if (applied->generation != logged_generation_) {
      writer_.record_command(t, link_.lease().holder.value_or(""), applied->seq, value);
    }
    logged_generation_ = applied->generation;
  } else if (!live_row_) {
    return;
  }
  live_row_ = applied.has_value();
  logged_time_ = t;
  std::ostringstream row = io::record_stream();
  row << t;
  for (int k = 0; k < 5; ++k) row << ',' << value[k];
  commands_.append(row.view());
}

io::LiveStatus LiveMission::live_status() const {
  const LeaseState lease = link_.lease();
  return {.holder = lease.holder, .last_seq = lease.last_seq, .speed = achieved_speed_};
}

// The pose after the last step (the newest there is), with that step's command and outcome.
void LiveMission::publish_state(const sim::StepRecord& record, bool finished) {
  io::StateFrame frame = io::state_frame(record, mission_->simulation());
  frame.live = live_status();
  frame.finished = finished;
  if (const double f_score = f_score_5cm_; !std::isnan(f_score)) frame.f_score_5cm = f_score;
  std::string payload = io::state_json(frame).dump();
  states_.append(payload);
  publish_(Channel::State, frame.time, std::move(payload));
}

void LiveMission::publish_scene() {
  const sim::Simulation& simulation = mission_->simulation();
  publish_(Channel::Scene, simulation.time(), io::scene_json(simulation, io::frustum_shape(config_)).dump());
}

void LiveMission::publish_importance() {
  const sim::Simulation& simulation = mission_->simulation();
  publish_(Channel::Importance, simulation.time(), io::importance_json(simulation).dump());
}

// On the thread that made the model: the reconstruction's, or the mission's for the final one.
void LiveMission::model_recorded(const recon::ReconstructionSession& session, double time,
                                 const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm) {
  if (f_score_5cm) f_score_5cm_ = *f_score_5cm;
  frames_at_extract_ = session.fusion().frames_integrated();
  next_model_ = WallClock::now() + kModelPeriod;
  publish_(Channel::Model, time, io::model_json(time, display_mesh).dump());
}

// Between evaluations the model is re-extracted every kModelPeriod of wall time when frames were
// fused since.
bool LiveMission::model_refresh_due(const recon::ReconstructionSession& session) {
  return WallClock::now() >= next_model_ && session.fusion().frames_integrated() != frames_at_extract_;
}

namespace {

nlohmann::json live_server_info(const io::ScenarioConfig& config, double speed) {
  const sim::CommandLimits& limits = config.simulation.command_limits;
  return {{"op", "serverInfo"},
          {"name", "stealthcov"},
          {"capabilities", {"clientPublish"}},
          {"supportedEncodings", {"json"}},
          {"metadata", {{"scenario", config.name},
                        {"stealth_mode", io::to_string(config.variants.front())},
                        {"duration", std::to_string(config.duration)},
                        {"dt", std::to_string(config.simulation.dt)},
                        {"speed", std::to_string(speed)},
                        {"max_linear", std::to_string(limits.linear)},
                        {"max_angular", std::to_string(limits.angular)},
                        {"deadman_timeout", std::to_string(limits.deadman_timeout)},
                        {"colormap", io::heat_colormap_stops().dump()}}}};
}

}  // namespace

LiveMissionSource::LiveMissionSource(const io::ScenarioConfig& config, double speed,
                                     const std::filesystem::path& out_dir)
    : server_info_(live_server_info(config, speed)),
      link_(config.simulation.command_limits),
      mission_(
          config, link_,
          [this](Channel channel, double time, std::string payload) {
            if (FrameSink* sink = sink_.load()) {
              sink->frame(static_cast<std::uint32_t>(channel),
                          static_cast<std::uint64_t>(std::llround(std::max(time, 0.0) * 1e9)), std::move(payload));
            }
          },
          speed, out_dir) {}

nlohmann::json LiveMissionSource::server_info() const { return server_info_; }

void LiveMissionSource::run(const std::atomic<bool>& stop, FrameSink& sink) {
  sink_ = &sink;
  mission_.run(stop);
}

}  // namespace stealthcov::serve
