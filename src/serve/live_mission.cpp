#include "stealthcov/serve/live_mission.hpp"

#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <numbers>
#include <optional>
#include <thread>

#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/io/scenario_runner.hpp"
#include "stealthcov/recon/display_mesh.hpp"
#include "stealthcov/serve/frames.hpp"

namespace stealthcov::serve {
namespace {

using Seconds = std::chrono::duration<double>;
using std::chrono::milliseconds;

constexpr milliseconds kStatePeriod{100};        // /state and /scene
constexpr milliseconds kImportancePeriod{1000};  // /importance
constexpr milliseconds kModelPeriod{5000};       // re-extraction of the model between evaluations
// Behind schedule by more than this, the schedule restarts from now instead of sprinting to
// catch up (after a stall, e.g. a slow evaluation).
constexpr milliseconds kMaxLag{1000};
constexpr milliseconds kSpeedWindow{1000};

}  // namespace

// Decimates and serialises the model on its own thread (a few hundred ms for a room), so that the
// mission keeps its pace. One mesh waits at most; a newer one replaces it.
class ModelPublisher {
 public:
  explicit ModelPublisher(FramePublisher publish) : publish_(std::move(publish)), thread_([this] { work(); }) {}
  // Publishes whatever still waits, then ends.
  ~ModelPublisher() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }

  void submit(double time, const recon::LabelledMesh& model) {
    {
      std::lock_guard lock(mutex_);
      pending_.emplace(time, model);
    }
    wake_.notify_one();
  }

 private:
  void work() {
    std::unique_lock lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return pending_ || stopping_; });
      if (!pending_) return;
      const auto [time, model] = std::move(*pending_);
      pending_.reset();
      lock.unlock();
      publish_(Channel::Model, time, model_json(time, recon::simplify_for_display(model)).dump());
      lock.lock();
    }
  }

  FramePublisher publish_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<std::pair<double, recon::LabelledMesh>> pending_;
  bool stopping_ = false;
  std::thread thread_;  // last: starts once the members above exist
};

LiveMission::LiveMission(const io::ScenarioConfig& config, OperatorLink& link, FramePublisher publish,
                         double speed, const std::filesystem::path& out_dir)
    : config_(config),
      mode_(config.variants.front()),
      link_(link),
      publish_(std::move(publish)),
      speed_(speed),
      out_dir_(out_dir) {
  std::filesystem::create_directories(out_dir_);
  timeseries_ = io::open_output(out_dir_ / "timeseries.csv");
  commands_ = io::open_output(out_dir_ / "commands.csv");
  states_ = io::open_output(out_dir_ / "state.jsonl");
  auto input = std::make_unique<LiveInput>(link_, commands_);
  input_ = input.get();
  mission_ = std::make_unique<io::Mission>(config_, mode_, std::move(input));
  io::RunRecorder::write_header(timeseries_, static_cast<Index>(config_.simulation.initial_poses.size()));
  recorder_ = std::make_unique<io::RunRecorder>(timeseries_, io::to_string(mode_), mission_->simulation(),
                                                config_.record_every);
  if (mission_->reconstruction()) model_publisher_ = std::make_unique<ModelPublisher>(publish_);
}

LiveMission::~LiveMission() = default;

void LiveMission::run(const std::atomic<bool>& stop) {
  const double wall_per_step = config_.simulation.dt / speed_;
  const auto start = WallClock::now();
  auto origin = start;
  long origin_step = 0;
  auto next_state = start, next_importance = start, next_model = start + kModelPeriod;
  std::size_t evaluations_seen = 0, frames_at_extract = 0;
  long published_generation = 0;
  std::deque<std::pair<WallClock::time_point, double>> speed_samples;
  const sim::StepRecord* last = nullptr;

  for (long k = 0; !mission_->finished() && !stop; ++k) {
    const auto due = origin + std::chrono::duration_cast<WallClock::duration>(Seconds((k - origin_step) * wall_per_step));
    for (auto now = WallClock::now(); now < due && !stop; now = WallClock::now()) {
      std::this_thread::sleep_until(std::min(due, now + milliseconds(100)));
    }
    if (stop) break;
    if (WallClock::now() - due > kMaxLag) {
      origin = WallClock::now();
      origin_step = k;
    }

    const auto step_start = WallClock::now();
    const sim::StepRecord& record = mission_->step();
    const auto now = WallClock::now();
    recorder_->record(record, std::chrono::duration<double, std::milli>(now - step_start).count());
    last = &record;

    speed_samples.emplace_back(now, mission_->time());
    while (speed_samples.size() > 2 && now - speed_samples.front().first > kSpeedWindow) speed_samples.pop_front();
    const Seconds span = speed_samples.back().first - speed_samples.front().first;
    if (span.count() > 0) achieved_speed_ = (speed_samples.back().second - speed_samples.front().second) / span.count();

    // A new command is shown at once, so the operator sees the drones answer without waiting for
    // the next period.
    if (now >= next_state || input_->applied_generation() != published_generation) {
      published_generation = input_->applied_generation();
      publish_state(record, false);
      publish_scene();
      next_state = now + kStatePeriod;
    }
    if (now >= next_importance) {
      publish_importance();
      next_importance = now + kImportancePeriod;
    }
    if (recon::ReconstructionSession* reconstruction = mission_->reconstruction()) {
      const std::size_t frames = reconstruction->fusion().frames_integrated();
      if (reconstruction->history().size() != evaluations_seen) {
        evaluations_seen = reconstruction->history().size();
        frames_at_extract = frames;
        model_publisher_->submit(mission_->time(), reconstruction->model());
        next_model = WallClock::now() + kModelPeriod;
      } else if (now >= next_model && frames != frames_at_extract) {
        frames_at_extract = frames;
        model_publisher_->submit(mission_->time(), reconstruction->refresh_model());
        next_model = WallClock::now() + kModelPeriod;
      }
    }
  }

  finish(Seconds(WallClock::now() - start).count(), last);
}

// The pose after the last step (the newest there is), with that step's command and outcome.
void LiveMission::publish_state(const sim::StepRecord& record, bool finished) {
  const recon::ReconstructionSession* reconstruction = mission_->reconstruction();
  StateFrame frame{.time = mission_->time(),
                   .cost = record.cost,
                   .mode = mode_,
                   .outcome = record.decision.outcome,
                   .deadman = record.deadman,
                   .command = record.human_command,
                   .applied_command = record.u_h_applied,
                   .human_clipped = record.decision.human_clipped,
                   .virtual_drone = mission_->simulation().virtual_drone(),
                   .lease = link_.lease(),
                   .speed = achieved_speed_,
                   .finished = finished};
  if (reconstruction && !reconstruction->history().empty()) {
    frame.f_score_5cm = reconstruction->history().back().metrics.at_5cm.fscore;
  }
  std::string payload = state_json(frame).dump();
  states_ << payload << '\n';
  publish_(Channel::State, frame.time, std::move(payload));
}

void LiveMission::publish_scene() {
  FrustumShape frustum{.depth = config_.simulation.coverage.sensing.distance};
  if (config_.reconstruction.enabled) {
    frustum.hfov_rad = config_.reconstruction.hfov_deg * std::numbers::pi / 180.0;
    frustum.aspect = static_cast<double>(config_.reconstruction.height) / config_.reconstruction.width;
  }
  const sim::Simulation& simulation = mission_->simulation();
  publish_(Channel::Scene, simulation.time(),
           scene_json(simulation.time(), simulation.swarm(), simulation.virtual_drone(), frustum).dump());
}

void LiveMission::publish_importance() {
  const sim::Simulation& simulation = mission_->simulation();
  const core::PlanarImportance planar = core::project_importance_xy(simulation.grid(), simulation.importance());
  publish_(Channel::Importance, simulation.time(),
           importance_json(simulation.time(), planar, config_.simulation.grid.lo.z()).dump());
}

void LiveMission::finish(double wall_s, const sim::StepRecord* last) {
  link_.close();
  const io::RunFigures figures = recorder_->finish(mission_->simulation(), wall_s);
  nlohmann::json summary = io::summary_header(config_);
  summary["runs"][figures.name] = io::to_json(figures);
  if (recon::ReconstructionSession* reconstruction = mission_->reconstruction()) {
    summary["reconstruction"] = reconstruction->finish(out_dir_);
    model_publisher_->submit(mission_->time(), reconstruction->model());
  }
  io::write_json(out_dir_ / "summary.json", summary);
  // The final state is the last line of state.jsonl, so it is written after the summary.
  if (last) publish_state(*last, true);
  for (std::ofstream* out : {&timeseries_, &commands_, &states_}) {
    out->close();
    if (!*out) throw std::runtime_error(out_dir_.string() + ": writing the recording failed");
  }
}

}  // namespace stealthcov::serve
