#pragma once
// One run of a scenario (one stealth mode, one operator) and its recording: the loop shared by
// `stealthcov run`, the experiment mode and the live server.
#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/record_file.hpp"

namespace stealthcov::run {

class ReconstructionWorker;

// The operator input a spec describes; the operators that look at the model need the run's
// reconstruction (null when it has none).
std::unique_ptr<sim::OperatorInput> make_operator_input(const io::OperatorInputSpec& spec,
                                                        const recon::ReconstructionSession* reconstruction);

// Where a mission's reconstruction work (the captures and evaluations due after each step) runs:
// on the mission's thread, as the batch run needs (its operators look at the model between
// steps), or on a thread of its own, so that a paced mission never waits for it. The work and
// its order are the same either way.
enum class ReconstructionThread { Inline, Background };

// The simulation, the live reconstruction when the scenario enables it, and the operator, which
// may look at that reconstruction.
class Mission {
 public:
  // Called after each step's reconstruction work, with the session and the step's end time, on
  // the thread that did the work.
  using ReconstructionObserver = std::function<void(recon::ReconstructionSession&, double time)>;

  // input: the operator; null builds the one config.input describes.
  Mission(const io::ScenarioConfig& config, core::StealthMode mode,
          std::unique_ptr<sim::OperatorInput> input = nullptr,
          ReconstructionThread thread = ReconstructionThread::Inline);
  ~Mission();
  Mission(const Mission&) = delete;
  Mission& operator=(const Mission&) = delete;

  // One simulation step, then the capture and the evaluation due at the new time (or their
  // hand-over to the background thread, whose failure is rethrown here).
  const sim::StepRecord& step();

  // Before the first step only: the background thread reads it from then on.
  void set_reconstruction_observer(ReconstructionObserver observer) { observer_ = std::move(observer); }

  // Waits for the reconstruction's work, then writes its outputs into out_dir, each file whole or
  // absent, and returns its summary; null without reconstruction.
  nlohmann::json finish_reconstruction(const std::filesystem::path& out_dir);

  double time() const { return simulation_.time(); }
  long total_steps() const { return total_steps_; }  // duration / dt
  bool finished() const { return simulation_.steps() >= total_steps_; }
  const io::ScenarioConfig& config() const { return config_; }
  const sim::Simulation& simulation() const { return simulation_; }
  // Null when the scenario has no reconstruction. With ReconstructionThread::Background, only
  // the observer and, after finish_reconstruction, the mission's thread may look at it.
  recon::ReconstructionSession* reconstruction() { return reconstruction_.get(); }
  const recon::ReconstructionSession* reconstruction() const { return reconstruction_.get(); }

 private:
  io::ScenarioConfig config_;
  std::unique_ptr<recon::ReconstructionSession> reconstruction_;  // before the operator that reads it
  sim::Simulation simulation_;
  long total_steps_ = 0;
  ReconstructionObserver observer_;
  std::unique_ptr<ReconstructionWorker> worker_;  // Background only; last, so it stops first
};

// Figures of one run (the keys of summary.json's `runs`).
struct RunFigures {
  std::string name;
  long steps = 0;
  double wall_s = 0.0;
  double step_ms_median = 0.0;
  double max_pos_dev_m = 0.0;
  double max_axis_dev_rad = 0.0;
  double max_axis_drift_rad = 0.0;
  double max_restoration_residual_rad = 0.0;
  long relaxed_steps = 0;
  long fallback_steps = 0;
  long slack_active_steps = 0;
  long human_clipped_steps = 0;
  long axis_reseated_steps = 0;      // the virtual drone took the swarm's axis (StepRecord::axis_reseat)
  double max_axis_reseat_rad = 0.0;
  long deadman_steps = 0;
  long degenerate_axis_steps = 0;
  double max_kkt_residual = 0.0;
  double mean_qp_iterations = 0.0;
  double initial_J = 0.0;
  double final_J = 0.0;
  double max_slack = 0.0;
  bool inside_flight_field = true;  // every drone in P and its pitch in limits at every step
};

nlohmann::json to_json(const RunFigures& figures);

// What the plots need of one run, sampled every recorded step.
struct RunTrace {
  std::vector<double> t, J, pbar_x, pbar_y, pv_x, pv_y, pv_yaw, pos_dev, axis_dev, axis_drift;
  std::array<std::vector<double>, 3> axis_change;  // ō − ō(0), per component
};

// The figures of a run, accumulated step by step: from the steps themselves while a run records,
// or from the rows of its timeseries.csv when a summary is rebuilt.
class RunFigureCounter {
 public:
  RunFigureCounter(std::string run_name, const core::SafetyParams& safety);

  // The record of the next step, which took step_ms.
  void add(const sim::StepRecord& record, double step_ms);
  // Figures over the steps added (final_J is the last step's J, wall_s 0).
  RunFigures figures() const;
  long steps() const { return steps_; }
  const std::string& name() const { return figures_.name; }
  const core::SafetyParams& safety() const { return safety_; }

 private:
  core::SafetyParams safety_;
  long steps_ = 0;
  RunFigures figures_;
  std::vector<double> step_ms_;
  double qp_iterations_ = 0.0;
};

// Writes a run's steps as rows of timeseries.csv and accumulates its figures and trace.
class RunRecorder {
 public:
  // run_name fills the `variant` column; every record_every-th step is written.
  RunRecorder(io::RecordFile& csv, std::string run_name, const sim::Simulation& simulation, int record_every);

  // The header line of timeseries.csv for n drones.
  static std::string header(Index num_drones);

  // The record of the next step, which took step_ms.
  void record(const sim::StepRecord& record, double step_ms);
  // Figures of the whole run, the state after the last step included.
  RunFigures finish(const sim::Simulation& simulation, double wall_s);

  const RunTrace& trace() const { return trace_; }

 private:
  io::RecordFile& csv_;
  Vector3 initial_axis_;
  int record_every_;
  RunFigureCounter counter_;
  RunTrace trace_;
  std::ostringstream row_ = io::record_stream();  // reused for every row
};

// Whether every drone of a 5n state is inside P with its pitch within limits (to rounding).
bool inside_flight_field(const Vector& state, const core::SafetyParams& safety);

}  // namespace stealthcov::run
