#include "stealthcov/run/mission.hpp"

#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

#include <tbb/info.h>
#include <tbb/task_arena.h>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/statistics.hpp"

namespace stealthcov::run {
namespace {

sim::SimulationConfig with_mode(sim::SimulationConfig config, core::StealthMode mode) {
  config.mode = mode;
  return config;
}

std::unique_ptr<recon::ReconstructionSession> make_reconstruction(const io::ScenarioConfig& config) {
  if (!config.reconstruction.enabled) return nullptr;
  return std::make_unique<recon::ReconstructionSession>(
      config.reconstruction, config.simulation.controller.safety, config.simulation.grid);
}

// The reconstruction work due after a step that ended at time t with the drones at swarm.
void reconstruct_after_step(recon::ReconstructionSession& session, double t, const core::Swarm& swarm) {
  // The poses after the step, at its end time (SPEC section 8).
  session.maybe_capture(t, swarm);
  session.maybe_evaluate(t);
}

void write_row(std::ostream& out, const std::string& run_name, const sim::StepRecord& r) {
  const Index n = r.state.size() / core::kDroneDofs;
  const Vector3 virtual_axis = r.virtual_drone.axis();
  out << run_name << ',' << r.time << ',' << r.cost << ',' << r.cost_rate;
  for (const Vector3* v : {&r.average.position, &r.average.axis, &r.virtual_drone.position, &virtual_axis}) {
    out << ',' << (*v)[0] << ',' << (*v)[1] << ',' << (*v)[2];
  }
  out << ',' << r.position_deviation << ',' << r.axis_deviation << ',' << r.axis_drift;
  for (int k = 0; k < 5; ++k) out << ',' << r.human_command[k];
  for (int k = 0; k < 5; ++k) out << ',' << r.u_h_applied[k];
  const Vector total = r.decision.total_input();
  for (Index i = 0; i < n; ++i) {
    for (int k = 0; k < 5; ++k) out << ',' << r.state[core::kDroneDofs * i + k];
    for (int k = 0; k < 5; ++k) out << ',' << r.decision.autonomous_input[core::kDroneDofs * i + k];
    for (int k = 0; k < 5; ++k) out << ',' << total[core::kDroneDofs * i + k];
    out << ',' << r.decision.slacks[i];
  }
  out << ',' << core::to_string(r.decision.outcome) << ',' << qp::to_string(r.decision.qp_status)
      << ',' << r.decision.qp_iterations << ',' << r.decision.kkt_residual << ','
      << r.decision.orientation_rank << ',' << r.deadman << ',' << r.command_saturated << ','
      << r.decision.human_clipped << ',' << r.decision.degenerate_axis << ',' << r.axis_reseat;
}

}  // namespace

// The reconstruction's work for each step, in order, on a thread of its own. Its parallel parts
// (rendering, fusion, extraction) run in an arena one core short of the machine, so that the
// mission's thread always finds a core. The queue is not bounded: a job is one state vector, and a
// worker that falls behind only delays the model.
class ReconstructionWorker {
 public:
  ReconstructionWorker(recon::ReconstructionSession& session, const Mission::ReconstructionObserver& observer)
      : session_(session),
        observer_(observer),
        arena_(std::max(1, tbb::info::default_concurrency() - 1)),
        thread_([this] { work(); }) {}
  // Abandons the work that waits (a mission destroyed without finishing).
  ~ReconstructionWorker() {
    if (!thread_.joinable()) return;  // drained
    {
      std::lock_guard lock(mutex_);
      abandon_ = draining_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }

  // Rethrows the error that stopped the worker, if any.
  void submit(double t, const core::Swarm& swarm) {
    {
      std::lock_guard lock(mutex_);
      if (error_) std::rethrow_exception(error_);
      jobs_.emplace_back(t, swarm);
    }
    wake_.notify_one();
  }

  // Does every job that waits, then ends; rethrows the error that stopped the worker, if any.
  void drain() {
    {
      std::lock_guard lock(mutex_);
      draining_ = true;
    }
    wake_.notify_one();
    thread_.join();
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void work() {
    std::unique_lock lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return !jobs_.empty() || draining_; });
      if (abandon_ || error_ || jobs_.empty()) return;
      const auto job = std::move(jobs_.front());  // (time, swarm): clang 14 cannot capture a structured binding
      jobs_.pop_front();
      lock.unlock();
      try {
        arena_.execute([&] {
          reconstruct_after_step(session_, job.first, job.second);
          if (observer_) observer_(session_, job.first);
        });
      } catch (...) {
        lock.lock();
        error_ = std::current_exception();
        return;
      }
      lock.lock();
    }
  }

  recon::ReconstructionSession& session_;
  const Mission::ReconstructionObserver& observer_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::pair<double, core::Swarm>> jobs_;
  bool draining_ = false, abandon_ = false;
  std::exception_ptr error_;
  tbb::task_arena arena_;
  std::thread thread_;  // last: starts once the members above exist
};

std::unique_ptr<sim::OperatorInput> make_operator_input(const io::OperatorInputSpec& spec,
                                                        const recon::ReconstructionSession* reconstruction) {
  if (io::looks_at_the_model(spec.kind) && !reconstruction) {
    throw std::invalid_argument(std::string("the ") + io::to_string(spec.kind) +
                                " operator looks at the live model: the run needs a reconstruction");
  }
  switch (spec.kind) {
    case io::InputKind::Zero: return std::make_unique<sim::ZeroInput>();
    case io::InputKind::Constant: return std::make_unique<sim::ConstantInput>(spec.value);
    case io::InputKind::Circle:
      return std::make_unique<sim::CircleInput>(spec.angular_frequency, spec.angular_rate);
    case io::InputKind::Waypoints: return std::make_unique<sim::WaypointInput>(spec.waypoints);
    case io::InputKind::Replay: return std::make_unique<sim::ReplayInput>(spec.commands);
    case io::InputKind::Oracle:
      return std::make_unique<operators::PatchOperator>(
          spec.guidance.patrol, operators::oracle_scorer(*reconstruction, spec.guidance.oracle));
    case io::InputKind::Confidence:
      return std::make_unique<operators::PatchOperator>(
          spec.guidance.patrol, operators::confidence_scorer(reconstruction->fusion(), spec.guidance.confidence));
  }
  return std::make_unique<sim::ZeroInput>();
}

Mission::Mission(const io::ScenarioConfig& config, core::StealthMode mode,
                 std::unique_ptr<sim::OperatorInput> input, ReconstructionThread thread)
    : config_(config),
      reconstruction_(make_reconstruction(config)),
      simulation_(with_mode(config.simulation, mode),
                  input ? std::move(input)
                        : make_operator_input(config.input, reconstruction_.get())),
      total_steps_(std::lround(config.duration / config.simulation.dt)) {
  if (reconstruction_ && thread == ReconstructionThread::Background) {
    worker_ = std::make_unique<ReconstructionWorker>(*reconstruction_, observer_);
  }
}

Mission::~Mission() = default;

const sim::StepRecord& Mission::step() {
  const sim::StepRecord& record = simulation_.step();
  if (worker_) {
    worker_->submit(simulation_.time(), simulation_.swarm());
  } else if (reconstruction_) {
    reconstruct_after_step(*reconstruction_, simulation_.time(), simulation_.swarm());
    if (observer_) observer_(*reconstruction_, simulation_.time());
  }
  return record;
}

nlohmann::json Mission::finish_reconstruction(const std::filesystem::path& out_dir) {
  if (!reconstruction_) return nullptr;
  if (worker_) {
    worker_->drain();
    worker_.reset();
  }
  // Written beside out_dir's files and moved into place at the end: a crash leaves each of them
  // whole or absent (Open3D writes to a path, not to a RecordFile).
  const std::filesystem::path staging = out_dir / ".reconstruction.partial";
  std::filesystem::remove_all(staging);
  nlohmann::json summary = reconstruction_->finish(staging);
  io::publish_directory(staging, out_dir);
  return summary;
}

nlohmann::json to_json(const RunFigures& f) {
  return {{"steps", f.steps},
          {"wall_s", f.wall_s},
          {"step_ms_median", f.step_ms_median},
          {"max_pos_dev_m", f.max_pos_dev_m},
          {"max_axis_dev_rad", f.max_axis_dev_rad},
          {"max_axis_drift_rad", f.max_axis_drift_rad},
          {"max_restoration_residual_rad", f.max_restoration_residual_rad},
          {"relaxed_steps", f.relaxed_steps},
          {"fallback_steps", f.fallback_steps},
          {"slack_active_steps", f.slack_active_steps},
          {"human_clipped_steps", f.human_clipped_steps},
          {"axis_reseated_steps", f.axis_reseated_steps},
          {"max_axis_reseat_rad", f.max_axis_reseat_rad},
          {"deadman_steps", f.deadman_steps},
          {"degenerate_axis_steps", f.degenerate_axis_steps},
          {"max_kkt_residual", f.max_kkt_residual},
          {"mean_qp_iterations", f.mean_qp_iterations},
          {"max_slack", f.max_slack},
          {"initial_J", f.initial_J},
          {"final_J", f.final_J},
          {"inside_flight_field", f.inside_flight_field}};
}

bool inside_flight_field(const Vector& state, const core::SafetyParams& safety) {
  constexpr double kRounding = 1e-12;
  for (Index i = 0; i < state.size() / core::kDroneDofs; ++i) {
    for (int k = 0; k < 3; ++k) {
      const double p = state[core::kDroneDofs * i + k];
      if (p < safety.flight_lo[k] - kRounding || p > safety.flight_hi[k] + kRounding) return false;
    }
    const double pitch = state[core::kDroneDofs * i + 4];
    if (pitch < safety.pitch_min - kRounding || pitch > safety.pitch_max + kRounding) return false;
  }
  return state.allFinite();
}

RunFigureCounter::RunFigureCounter(std::string run_name, const core::SafetyParams& safety) : safety_(safety) {
  figures_.name = std::move(run_name);
}

void RunFigureCounter::add(const sim::StepRecord& r, double step_ms) {
  RunFigures& figures = figures_;
  if (steps_ == 0) figures.initial_J = r.cost;
  step_ms_.push_back(step_ms);
  figures.max_pos_dev_m = std::max(figures.max_pos_dev_m, r.position_deviation);
  figures.max_axis_dev_rad = std::max(figures.max_axis_dev_rad, r.axis_deviation);
  figures.max_axis_drift_rad = std::max(figures.max_axis_drift_rad, r.axis_drift);
  figures.max_restoration_residual_rad = std::max(figures.max_restoration_residual_rad, r.restoration_residual);
  figures.relaxed_steps += r.decision.outcome == core::ControlOutcome::StealthRelaxed;
  figures.fallback_steps += r.decision.outcome == core::ControlOutcome::Fallback;
  figures.slack_active_steps += r.decision.slacks.maxCoeff() > 1e-9;
  figures.max_slack = std::max(figures.max_slack, r.decision.slacks.maxCoeff());
  figures.human_clipped_steps += r.decision.human_clipped;
  figures.axis_reseated_steps += r.axis_reseat > 0.0;
  figures.max_axis_reseat_rad = std::max(figures.max_axis_reseat_rad, r.axis_reseat);
  figures.deadman_steps += r.deadman;
  figures.degenerate_axis_steps += r.decision.degenerate_axis;
  figures.max_kkt_residual = std::max(figures.max_kkt_residual, r.decision.kkt_residual);
  qp_iterations_ += r.decision.qp_iterations;
  figures.inside_flight_field = figures.inside_flight_field && inside_flight_field(r.state, safety_);
  figures.final_J = r.cost;
  ++steps_;
}

RunFigures RunFigureCounter::figures() const {
  RunFigures figures = figures_;
  figures.steps = steps_;
  figures.step_ms_median = median(step_ms_);
  figures.mean_qp_iterations = steps_ > 0 ? qp_iterations_ / static_cast<double>(steps_) : 0.0;
  return figures;
}

RunRecorder::RunRecorder(io::RecordFile& csv, std::string run_name, const sim::Simulation& simulation,
                         int record_every)
    : csv_(csv),
      initial_axis_(simulation.initial_axis()),
      record_every_(record_every),
      counter_(std::move(run_name), simulation.config().controller.safety) {}

// The columns of timeseries.csv (README documents them).
std::string RunRecorder::header(Index num_drones) {
  std::string out =
      "variant,t,J,Jdot,pbar_x,pbar_y,pbar_z,obar_x,obar_y,obar_z,"
      "pv_x,pv_y,pv_z,ov_x,ov_y,ov_z,pos_dev,axis_dev,axis_drift,"
      "uh_vx,uh_vy,uh_vz,uh_wh,uh_wv,uha_vx,uha_vy,uha_vz,uha_wh,uha_wv";
  for (Index i = 0; i < num_drones; ++i) {
    for (const char* field : {"x", "y", "z", "yaw", "pitch", "ua_x", "ua_y", "ua_z", "ua_yaw",
                              "ua_pitch", "u_x", "u_y", "u_z", "u_yaw", "u_pitch", "slack"}) {
      out += ",d" + std::to_string(i) + "_" + field;
    }
  }
  return out + ",outcome,qp_status,qp_iterations,kkt_residual,orientation_rank,deadman,"
               "command_saturated,human_clipped,degenerate_axis,axis_reseat";
}

void RunRecorder::record(const sim::StepRecord& r, double step_ms) {
  if (counter_.steps() % record_every_ == 0) {
    row_.str("");
    write_row(row_, counter_.name(), r);
    csv_.append(row_.view());
    trace_.t.push_back(r.time);
    trace_.J.push_back(r.cost);
    trace_.pbar_x.push_back(r.average.position.x());
    trace_.pbar_y.push_back(r.average.position.y());
    trace_.pv_x.push_back(r.virtual_drone.position.x());
    trace_.pv_y.push_back(r.virtual_drone.position.y());
    trace_.pv_yaw.push_back(r.virtual_drone.yaw);
    trace_.pos_dev.push_back(r.position_deviation);
    trace_.axis_dev.push_back(r.axis_deviation);
    trace_.axis_drift.push_back(r.axis_drift);
    for (int c = 0; c < 3; ++c) trace_.axis_change[c].push_back(r.average.axis[c] - initial_axis_[c]);
  }
  counter_.add(r, step_ms);
}

RunFigures RunRecorder::finish(const sim::Simulation& simulation, double wall_s) {
  RunFigures figures = counter_.figures();
  figures.wall_s = wall_s;
  const sim::Deviations last = simulation.current_deviations();
  figures.max_pos_dev_m = std::max(figures.max_pos_dev_m, last.position);
  figures.max_axis_dev_rad = std::max(figures.max_axis_dev_rad, last.axis);
  figures.max_axis_drift_rad = std::max(figures.max_axis_drift_rad, last.drift);
  figures.inside_flight_field =
      figures.inside_flight_field && inside_flight_field(simulation.swarm().state(), counter_.safety());
  figures.final_J = simulation.importance().mean();
  return figures;
}

}  // namespace stealthcov::run
