#pragma once
// One run of a scenario (one stealth mode, one operator) and its recording: the loop shared by
// `stealthcov run`, the experiment mode and the live server.
#include <array>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"

namespace stealthcov::io {

// The simulation, the live reconstruction when the scenario enables it, and the operator, which
// may look at that reconstruction.
class Mission {
 public:
  // input: the operator; null builds the one config.input describes.
  Mission(const ScenarioConfig& config, core::StealthMode mode,
          std::unique_ptr<sim::OperatorInput> input = nullptr);
  Mission(const Mission&) = delete;
  Mission& operator=(const Mission&) = delete;

  // One simulation step, then the capture and the evaluation due at the new time.
  const sim::StepRecord& step();

  double time() const { return simulation_.time(); }
  long total_steps() const { return total_steps_; }  // duration / dt
  bool finished() const { return simulation_.steps() >= total_steps_; }
  const ScenarioConfig& config() const { return config_; }
  const sim::Simulation& simulation() const { return simulation_; }
  // Null when the scenario has no reconstruction.
  recon::ReconstructionSession* reconstruction() { return reconstruction_.get(); }
  const recon::ReconstructionSession* reconstruction() const { return reconstruction_.get(); }

 private:
  ScenarioConfig config_;
  std::unique_ptr<recon::ReconstructionSession> reconstruction_;  // before the operator that reads it
  sim::Simulation simulation_;
  long total_steps_ = 0;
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

// Writes a run's steps as rows of timeseries.csv and accumulates its figures and trace.
class RunRecorder {
 public:
  // run_name fills the `variant` column; every record_every-th step is written.
  RunRecorder(std::ostream& csv, std::string run_name, const sim::Simulation& simulation, int record_every);

  // The header line of timeseries.csv for n drones.
  static void write_header(std::ostream& csv, Index num_drones);

  // The record of the next step, which took step_ms.
  void record(const sim::StepRecord& record, double step_ms);
  // Figures of the whole run, the state after the last step included.
  RunFigures finish(const sim::Simulation& simulation, double wall_s);

  const RunTrace& trace() const { return trace_; }

 private:
  std::ostream& csv_;
  core::SafetyParams safety_;
  Vector3 initial_axis_;
  int record_every_;
  long steps_ = 0;
  RunFigures figures_;
  RunTrace trace_;
  std::vector<double> step_ms_;
  double qp_iterations_ = 0.0;
};

// Whether every drone of a 5n state is inside P with its pitch within limits (to rounding).
bool inside_flight_field(const Vector& state, const core::SafetyParams& safety);

// Opens path for writing, numbers at full double precision; throws std::runtime_error naming it.
std::ofstream open_output(const std::filesystem::path& path);

// Writes json (indented) to path; throws std::runtime_error naming the file on failure.
void write_json(const std::filesystem::path& path, const nlohmann::json& json);

}  // namespace stealthcov::io
