#include "stealthcov/run/scenario_runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/io/svg_plot.hpp"
#include "stealthcov/recon/display_mesh.hpp"
#include "stealthcov/statistics.hpp"

namespace stealthcov::run {
namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

void write_run_plots(const std::filesystem::path& out_dir, const std::string& title,
                     const std::vector<std::string>& names, const std::vector<RunTrace>& traces) {
  io::Figure path_figure{.title = title + ": average position and virtual drone (x–y)"};
  io::Panel path_panel{.title = "", .x_label = "x [m]", .y_label = "y [m]", .equal_aspect = true};
  io::Figure deviation_figure{.title = title + ": deviation from the virtual drone"};
  io::Panel position_panel{.title = "position", .x_label = "t [s]", .y_label = "‖p̄ − p̄_v‖ [m]", .log_y = true};
  io::Panel axis_panel{.title = "axis", .x_label = "t [s]", .y_label = "∠(ō, ō_v) [rad]", .log_y = true};
  io::Figure drift_figure{.title = title + ": deviation of ō from its initial value (Figs. 6–7)"};
  io::Figure cost_figure{.title = title + ": coverage cost J"};
  io::Panel cost_panel{.title = "", .x_label = "t [s]", .y_label = "J"};

  for (std::size_t v = 0; v < traces.size(); ++v) {
    const RunTrace& trace = traces[v];
    const std::string& name = names[v];
    path_panel.series.push_back({.label = "p̄ (" + name + ")", .x = trace.pbar_x, .y = trace.pbar_y});
    position_panel.series.push_back({.label = name, .x = trace.t, .y = trace.pos_dev});
    axis_panel.series.push_back({.label = name, .x = trace.t, .y = trace.axis_dev});
    cost_panel.series.push_back({.label = name, .x = trace.t, .y = trace.J});
    io::Panel drift_panel{.title = name, .x_label = "t [s]", .y_label = "ō − ō(0)"};
    const char* components[] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      drift_panel.series.push_back(
          {.label = std::string("ō_") + components[k], .x = trace.t, .y = trace.axis_change[k]});
    }
    drift_figure.panels.push_back(std::move(drift_panel));
  }
  if (!traces.empty()) {
    path_panel.series.push_back({.label = "virtual drone", .x = traces[0].pv_x, .y = traces[0].pv_y,
                                 .color = "#000000", .dashed = true});
  }
  path_figure.panels.push_back(std::move(path_panel));
  deviation_figure.panels.push_back(std::move(position_panel));
  deviation_figure.panels.push_back(std::move(axis_panel));
  cost_figure.panels.push_back(std::move(cost_panel));
  io::write_svg(out_dir / "path_xy.svg", path_figure);
  io::write_svg(out_dir / "deviation.svg", deviation_figure);
  io::write_svg(out_dir / "axis_drift.svg", drift_figure);
  io::write_svg(out_dir / "cost.svg", cost_figure);
}


BatchHooks::BatchHooks(const Mission& mission, std::vector<double> snapshot_times,
                       std::function<void(double)> progress)
    : mission_(mission), snapshot_times_(std::move(snapshot_times)), progress_(std::move(progress)) {}

bool BatchHooks::before_step(long k) {
  if (k == 0) take_due_snapshots();
  return true;
}

void BatchHooks::step_recorded(long k, const sim::StepRecord& /*record*/) {
  take_due_snapshots();
  const long num_steps = mission_.total_steps();
  if (progress_ && (k % 20 == 0 || k + 1 == num_steps)) {
    progress_(static_cast<double>(k + 1) / static_cast<double>(num_steps));
  }
}

void BatchHooks::take_due_snapshots() {
  const sim::Simulation& simulation = mission_.simulation();
  while (snapshots_.size() < snapshot_times_.size() &&
         simulation.time() + 1e-9 >= snapshot_times_[snapshots_.size()]) {
    const core::AveragePose average = core::average_pose(simulation.swarm());
    snapshots_.push_back({.time = simulation.time(),
                          .importance = core::project_importance_xy(simulation.grid(), simulation.importance()),
                          .average_position = average.position,
                          .average_axis = average.axis});
  }
}

RunResult run_mission(Mission& mission, RunWriter& writer, const std::filesystem::path& recon_dir,
                      MissionHooks& hooks) {
  const sim::Simulation& simulation = mission.simulation();
  const auto record_model = [&](const recon::ReconstructionSession& session, double time,
                                const recon::LabelledMesh& model, std::optional<double> f_score_5cm) {
    const recon::LabelledMesh display_mesh = recon::simplify_for_display(model);
    writer.record_model(time, display_mesh, f_score_5cm);
    hooks.model_recorded(session, time, display_mesh, f_score_5cm);
  };
  // The model after each evaluation, and between them when the hooks ask for it.
  std::size_t evaluations_recorded = 0;
  mission.set_reconstruction_observer([&](recon::ReconstructionSession& session, double time) {
    if (session.history().size() != evaluations_recorded) {
      evaluations_recorded = session.history().size();
      record_model(session, time, session.model(), session.history().back().metrics.at_5cm.fscore);
    } else if (hooks.model_refresh_due(session)) {
      record_model(session, time, session.refresh_model(), std::nullopt);
    }
  });

  if (recon::ReconstructionSession* reconstruction = mission.reconstruction(); reconstruction && writer.publishes_images()) {
    reconstruction->set_image_observer(
        [&writer](double time, const std::vector<recon::CapturedView>& views) { writer.record_images(time, views); });
  }

  const auto run_start = Clock::now();
  for (long k = 0; k < mission.total_steps() && hooks.before_step(k); ++k) {
    const auto step_start = Clock::now();
    const sim::StepRecord& record = mission.step();
    const double step_ms = std::chrono::duration<double, std::milli>(Clock::now() - step_start).count();
    writer.record(record, step_ms, hooks.step_taken(k, record));
    hooks.step_recorded(k, record);
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - run_start).count();
  hooks.steps_done();

  RunResult result;
  result.reconstruction = mission.finish_reconstruction(recon_dir);
  if (const recon::ReconstructionSession* reconstruction = mission.reconstruction()) {
    if (reconstruction->history().size() != evaluations_recorded) {
      record_model(*reconstruction, simulation.time(), reconstruction->model(),
                   reconstruction->history().back().metrics.at_5cm.fscore);
    }
    result.reconstruction_history = reconstruction->history();
  }
  const RunWriter::EndedRun& ended = writer.end_run(simulation, wall_s, result.reconstruction);
  result.figures = ended.figures;
  result.trace = ended.trace;
  result.operator_records = ended.operator_records;
  return result;
}

std::vector<RunFigures> run_scenario(const io::ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress) {
  RunWriter writer(out_dir, config, config.name);
  std::vector<RunFigures> runs;
  for (std::size_t v = 0; v < config.variants.size(); ++v) {
    const std::string name = io::to_string(config.variants[v]);
    Mission mission(config, config.variants[v]);
    BatchHooks hooks(mission, {}, [&](double fraction) { if (progress) progress(v, fraction); });
    writer.begin_run(name, mission.simulation());
    RunResult result = run_mission(mission, writer, config.variants.size() == 1 ? out_dir : out_dir / name, hooks);
    runs.push_back(result.figures);
  }
  writer.finish();  // last: "finished" means every file is there
  return runs;
}

}  // namespace stealthcov::run
