#pragma once
// Runs every variant of a scenario and writes its outputs: timeseries.csv, summary.json, plots.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/recon/session.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/run/run_writer.hpp"

namespace stealthcov::run {

// φ on the x–y plane and the drones' average pose at one time of a run.
struct ImportanceSnapshot {
  double time = 0.0;
  core::PlanarImportance importance;
  Vector3 average_position = Vector3::Zero();
  Vector3 average_axis = Vector3::UnitX();
};

// Everything one run produced besides its files.
struct RunResult {
  RunFigures figures;
  RunTrace trace;
  nlohmann::json reconstruction;  // the session's summary; null without reconstruction
  std::vector<recon::ReconstructionSample> reconstruction_history;
  std::vector<ImportanceSnapshot> snapshots;  // an experiment's (BatchHooks::snapshots)
  sim::OperatorRecords operator_records;
};

// What a runner adds to run_mission's one step loop. The batch runs take snapshots and report
// progress (BatchHooks); the live mission paces the steps by the wall clock, publishes them, and
// stops on request.
class MissionHooks {
 public:
  virtual ~MissionHooks() = default;
  // Before step k (from 0) is taken; false ends the mission there.
  virtual bool before_step(long /*k*/) { return true; }
  // Right after step k, before it is recorded: the live status its record carries.
  virtual std::optional<io::LiveStatus> step_taken(long /*k*/, const sim::StepRecord& /*record*/) {
    return std::nullopt;
  }
  // After step k is recorded.
  virtual void step_recorded(long /*k*/, const sim::StepRecord& /*record*/) {}
  // On the reconstruction's thread after a step's work that made no new evaluation: whether to
  // re-extract the model now and record it.
  virtual bool model_refresh_due(const recon::ReconstructionSession& /*session*/) { return false; }
  // A model was recorded (after an evaluation, a refresh or the final evaluation), on the thread
  // that made it; f_score_5cm is that evaluation's, none for a refresh.
  virtual void model_recorded(const recon::ReconstructionSession& /*session*/, double /*time*/,
                              const recon::LabelledMesh& /*display_mesh*/, std::optional<double> /*f_score_5cm*/) {}
  // After the last step, before the reconstruction's final work.
  virtual void steps_done() {}
};

// The hooks of a batch run: φ snapshots at the requested times (the first before any step), and
// the fraction done every 20 steps and at the end.
class BatchHooks final : public MissionHooks {
 public:
  explicit BatchHooks(const Mission& mission, std::vector<double> snapshot_times = {},
                      std::function<void(double)> progress = {});
  bool before_step(long k) override;
  void step_recorded(long k, const sim::StepRecord& record) override;
  // One per requested time reached, in order.
  std::vector<ImportanceSnapshot>& snapshots() { return snapshots_; }

 private:
  void take_due_snapshots();

  const Mission& mission_;
  std::vector<double> snapshot_times_;
  std::function<void(double)> progress_;
  std::vector<ImportanceSnapshot> snapshots_;
};

// The one step loop of every runner: runs the mission to its end (or until hooks stop it) as the
// run writer has begun (RunWriter::begin_run, which the caller does when the run's files should
// open: the live mission before it serves, so that a recording it cannot create stops it at once),
// recording every step and every model the reconstruction makes; the reconstruction (if any)
// writes its outputs into recon_dir. Installs the mission's reconstruction observer, so the
// mission must not have taken a step yet.
RunResult run_mission(Mission& mission, RunWriter& writer, const std::filesystem::path& recon_dir,
                      MissionHooks& hooks);

// Writes path_xy.svg, deviation.svg, axis_drift.svg and cost.svg of runs named names.
void write_run_plots(const std::filesystem::path& out_dir, const std::string& title,
                     const std::vector<std::string>& names, const std::vector<RunTrace>& traces);

// Called with (variant index, fraction of that variant done).
using ProgressCallback = std::function<void(std::size_t, double)>;

// Runs the scenario, writing into out_dir (created if missing). Returns the figures per variant.
std::vector<RunFigures> run_scenario(const io::ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress = {});

}  // namespace stealthcov::run
