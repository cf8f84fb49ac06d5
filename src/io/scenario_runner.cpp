#include "stealthcov/io/scenario_runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <optional>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/io/svg_plot.hpp"
#include "stealthcov/statistics.hpp"

namespace stealthcov::io {
namespace {

using Clock = std::chrono::steady_clock;

// The columns of timeseries.csv (README documents them).
void write_header(std::ostream& out, Index num_drones) {
  out << "variant,t,J,Jdot,pbar_x,pbar_y,pbar_z,obar_x,obar_y,obar_z,"
         "pv_x,pv_y,pv_z,ov_x,ov_y,ov_z,pos_dev,axis_dev,axis_drift,"
         "uh_vx,uh_vy,uh_vz,uh_wh,uh_wv";
  for (Index i = 0; i < num_drones; ++i) {
    for (const char* field : {"x", "y", "z", "yaw", "pitch", "ua_x", "ua_y", "ua_z", "ua_yaw",
                              "ua_pitch", "u_x", "u_y", "u_z", "u_yaw", "u_pitch", "slack"}) {
      out << ",d" << i << "_" << field;
    }
  }
  out << ",outcome,qp_status,qp_iterations,kkt_residual,orientation_rank,deadman,"
         "command_saturated,human_clipped,degenerate_axis\n";
}

void write_row(std::ostream& out, const std::string& variant, const sim::StepRecord& r) {
  const Index n = r.state.size() / core::kDroneDofs;
  const Vector3 virtual_axis = r.virtual_drone.axis();
  out << variant << ',' << r.time << ',' << r.cost << ',' << r.cost_rate;
  for (const Vector3* v : {&r.average.position, &r.average.axis, &r.virtual_drone.position, &virtual_axis}) {
    out << ',' << (*v)[0] << ',' << (*v)[1] << ',' << (*v)[2];
  }
  out << ',' << r.position_deviation << ',' << r.axis_deviation << ',' << r.axis_drift;
  for (int k = 0; k < 5; ++k) out << ',' << r.human_command[k];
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
      << r.decision.human_clipped << ',' << r.decision.degenerate_axis << '\n';
}

bool inside_limits(const Vector& state, const core::SafetyParams& safety) {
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

// What the plots need of one variant, sampled every recorded step.
struct PlotTrace {
  std::vector<double> t, J, pbar_x, pbar_y, pv_x, pv_y, pos_dev, axis_dev, axis_drift;
  std::array<std::vector<double>, 3> axis_change;  // ō − ō(0), per component
};

void write_plots(const std::filesystem::path& out_dir, const ScenarioConfig& config,
                 const std::vector<PlotTrace>& traces) {
  Figure path_figure{.title = config.name + ": average position and virtual drone (x–y)"};
  Panel path_panel{.title = "", .x_label = "x [m]", .y_label = "y [m]", .equal_aspect = true};
  Figure deviation_figure{.title = config.name + ": deviation from the virtual drone"};
  Panel position_panel{.title = "position", .x_label = "t [s]", .y_label = "‖p̄ − p̄_v‖ [m]", .log_y = true};
  Panel axis_panel{.title = "axis", .x_label = "t [s]", .y_label = "∠(ō, ō_v) [rad]", .log_y = true};
  Figure drift_figure{.title = config.name + ": deviation of ō from its initial value (Figs. 6–7)"};
  Figure cost_figure{.title = config.name + ": coverage cost J"};
  Panel cost_panel{.title = "", .x_label = "t [s]", .y_label = "J"};

  for (std::size_t v = 0; v < traces.size(); ++v) {
    const PlotTrace& trace = traces[v];
    const std::string name = to_string(config.variants[v]);
    path_panel.series.push_back({.label = "p̄ (" + name + ")", .x = trace.pbar_x, .y = trace.pbar_y});
    position_panel.series.push_back({.label = name, .x = trace.t, .y = trace.pos_dev});
    axis_panel.series.push_back({.label = name, .x = trace.t, .y = trace.axis_dev});
    cost_panel.series.push_back({.label = name, .x = trace.t, .y = trace.J});
    Panel drift_panel{.title = name, .x_label = "t [s]", .y_label = "ō − ō(0)"};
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
  write_svg(out_dir / "path_xy.svg", path_figure);
  write_svg(out_dir / "deviation.svg", deviation_figure);
  write_svg(out_dir / "axis_drift.svg", drift_figure);
  write_svg(out_dir / "cost.svg", cost_figure);
}

}  // namespace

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
          {"deadman_steps", f.deadman_steps},
          {"degenerate_axis_steps", f.degenerate_axis_steps},
          {"max_kkt_residual", f.max_kkt_residual},
          {"mean_qp_iterations", f.mean_qp_iterations},
          {"max_slack", f.max_slack},
          {"initial_J", f.initial_J},
          {"final_J", f.final_J},
          {"inside_flight_field", f.inside_flight_field}};
}

nlohmann::json to_json(const ScenarioConfig& config) {
  const sim::SimulationConfig& sim = config.simulation;
  const auto vec = [](const auto& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  nlohmann::json variants = nlohmann::json::array();
  for (core::StealthMode mode : config.variants) variants.push_back(to_string(mode));
  nlohmann::json drones = nlohmann::json::array();
  for (const Vector5& pose : sim.initial_poses) drones.push_back(vec(pose));
  const core::GridSpec& g = sim.grid;
  const core::SensingParams& s = sim.coverage.sensing;
  const core::SafetyParams& safety = sim.controller.safety;
  const core::StealthParams& stealth = sim.controller.stealth;
  const recon::ReconstructionConfig& rc = config.reconstruction;
  nlohmann::json input = {{"type", to_string(config.input.kind)}};
  switch (config.input.kind) {
    case InputKind::Constant: input["value"] = vec(config.input.value); break;
    case InputKind::Circle:
      input["omega"] = config.input.angular_frequency;
      input["angular_rate"] = vec(config.input.angular_rate);
      break;
    case InputKind::Waypoints:
      input["waypoints"] = nlohmann::json::array();
      for (const sim::Waypoint& w : config.input.waypoints) {
        std::vector<double> row{w.time};
        for (int k = 0; k < 5; ++k) row.push_back(w.pose[k]);
        input["waypoints"].push_back(row);
      }
      break;
    case InputKind::Replay: input["file"] = config.input.file.string(); break;
    case InputKind::Zero: break;
  }
  return {
      {"scenario", {{"name", config.name}, {"duration", config.duration}, {"dt", sim.dt}, {"variants", variants}}},
      {"grid", {{"lo", vec(g.lo)}, {"hi", vec(g.hi)}, {"cell_size", g.cell_size},
                {"yaw_bins", g.num_yaw_bins}, {"pitch_bins", g.num_pitch_bins},
                {"pitch_range", {g.pitch_lo, g.pitch_hi}}}},
      {"sensing", {{"D", s.distance}, {"sigma1", s.sigma_axis}, {"sigma2", s.sigma_direction},
                   {"sigma3", s.sigma_distance}, {"sigma_bar1", s.sigma_bar_axis},
                   {"sigma_bar2", s.sigma_bar_direction}}},
      {"importance", {{"delta", sim.coverage.importance.delta},
                      {"initial", sim.coverage.importance.initial},
                      {"observer", to_string(sim.coverage.importance.observer)}}},
      {"evaluation", {{"threads", sim.coverage.evaluation.threads},
                      {"culling", sim.coverage.evaluation.culling},
                      {"cull_epsilon", sim.coverage.evaluation.cull_epsilon}}},
      {"performance", {{"gamma", sim.coverage.performance.gamma},
                       {"a", sim.coverage.performance.alpha_gain},
                       {"slack_weight", sim.controller.slack_weight}}},
      {"safety", {{"flight_lo", vec(safety.flight_lo)}, {"flight_hi", vec(safety.flight_hi)},
                  {"pitch_min", safety.pitch_min}, {"pitch_max", safety.pitch_max},
                  {"barrier_gain", safety.barrier_gain}, {"input_limit", safety.input_limit}}},
      {"stealth", {{"mode", to_string(stealth.mode)}, {"basis", to_string(stealth.basis)},
                   {"deleted_column", stealth.deleted_column},
                   {"rank_tolerance", stealth.rank_tolerance},
                   {"penalty_weight", stealth.penalty_weight},
                   {"restoration_iterations", stealth.restoration_iterations}}},
      {"operator", {{"max_linear", sim.command_limits.linear},
                    {"max_angular", sim.command_limits.angular},
                    {"deadman_timeout", sim.command_limits.deadman_timeout},
                    {"input", input}}},
      {"drones", {{"initial", drones}}},
      {"output", {{"record_every", config.record_every}, {"plots", config.plots}}},
      {"reconstruction", {{"enabled", rc.enabled}, {"scene", rc.scene.string()},
                          {"capture_period", rc.capture_period},
                          {"camera", {{"width", rc.width}, {"height", rc.height}, {"hfov_deg", rc.hfov_deg}}},
                          {"noise", {{"model", to_string(rc.noise)}, {"seed", rc.noise_seed}}},
                          {"fusion", {{"voxel", rc.fusion.voxel_length}, {"truncation", rc.fusion.sdf_trunc},
                                      {"depth_max", rc.fusion.depth_max}}},
                          {"metrics_period", rc.metrics_period},
                          {"observable", {{"spacing", rc.observable_spacing},
                                          {"max_range", rc.observable_max_range}}},
                          {"sample_density", rc.sample_density}}}};
}

std::vector<RunFigures> run_scenario(const ScenarioConfig& config,
                                     const std::filesystem::path& out_dir,
                                     const ProgressCallback& progress) {
  std::filesystem::create_directories(out_dir);
  const std::filesystem::path csv_path = out_dir / "timeseries.csv";
  std::ofstream csv(csv_path);
  if (!csv) throw std::runtime_error(csv_path.string() + ": cannot open for writing");
  csv << std::setprecision(17);
  write_header(csv, static_cast<Index>(config.simulation.initial_poses.size()));

  const long num_steps = std::lround(config.duration / config.simulation.dt);
  std::vector<RunFigures> runs;
  std::vector<PlotTrace> traces;
  std::vector<nlohmann::json> reconstructions;
  for (std::size_t v = 0; v < config.variants.size(); ++v) {
    sim::SimulationConfig sim_config = config.simulation;
    sim_config.mode = config.variants[v];
    sim::Simulation simulation(sim_config, make_operator_input(config.input));
    const Vector3 initial_axis = simulation.initial_axis();
    std::optional<recon::ReconstructionSession> reconstruction;
    if (config.reconstruction.enabled) {
      reconstruction.emplace(config.reconstruction, sim_config.controller.safety, sim_config.grid);
    }

    RunFigures figures;
    figures.name = to_string(sim_config.mode);
    PlotTrace trace;
    std::vector<double> step_ms;
    step_ms.reserve(static_cast<std::size_t>(num_steps));
    double qp_iterations = 0.0;
    const auto run_start = Clock::now();
    for (long k = 0; k < num_steps; ++k) {
      const auto step_start = Clock::now();
      const sim::StepRecord& r = simulation.step();
      step_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - step_start).count());
      if (reconstruction) {
        // The poses after the step, at its end time (SPEC section 8).
        reconstruction->maybe_capture(simulation.time(), simulation.swarm());
        reconstruction->maybe_evaluate(simulation.time());
      }

      if (k == 0) figures.initial_J = r.cost;
      figures.max_pos_dev_m = std::max(figures.max_pos_dev_m, r.position_deviation);
      figures.max_axis_dev_rad = std::max(figures.max_axis_dev_rad, r.axis_deviation);
      figures.max_axis_drift_rad = std::max(figures.max_axis_drift_rad, r.axis_drift);
      figures.max_restoration_residual_rad =
          std::max(figures.max_restoration_residual_rad, r.restoration_residual);
      figures.relaxed_steps += r.decision.outcome == core::ControlOutcome::StealthRelaxed;
      figures.fallback_steps += r.decision.outcome == core::ControlOutcome::Fallback;
      figures.slack_active_steps += r.decision.slacks.maxCoeff() > 1e-9;
      figures.max_slack = std::max(figures.max_slack, r.decision.slacks.maxCoeff());
      figures.human_clipped_steps += r.decision.human_clipped;
      figures.deadman_steps += r.deadman;
      figures.degenerate_axis_steps += r.decision.degenerate_axis;
      figures.max_kkt_residual = std::max(figures.max_kkt_residual, r.decision.kkt_residual);
      qp_iterations += r.decision.qp_iterations;
      figures.inside_flight_field =
          figures.inside_flight_field && inside_limits(r.state, sim_config.controller.safety);

      if (k % config.record_every == 0) {
        write_row(csv, figures.name, r);
        trace.t.push_back(r.time);
        trace.J.push_back(r.cost);
        trace.pbar_x.push_back(r.average.position.x());
        trace.pbar_y.push_back(r.average.position.y());
        trace.pv_x.push_back(r.virtual_drone.position.x());
        trace.pv_y.push_back(r.virtual_drone.position.y());
        trace.pos_dev.push_back(r.position_deviation);
        trace.axis_dev.push_back(r.axis_deviation);
        trace.axis_drift.push_back(r.axis_drift);
        for (int c = 0; c < 3; ++c) trace.axis_change[c].push_back(r.average.axis[c] - initial_axis[c]);
      }
      if (progress && (k % 20 == 0 || k + 1 == num_steps)) {
        progress(v, static_cast<double>(k + 1) / static_cast<double>(num_steps));
      }
    }
    figures.wall_s = std::chrono::duration<double>(Clock::now() - run_start).count();
    figures.steps = num_steps;
    figures.step_ms_median = median(step_ms);
    figures.mean_qp_iterations = num_steps > 0 ? qp_iterations / static_cast<double>(num_steps) : 0.0;
    // The state after the last step counts too.
    const sim::Deviations last = simulation.current_deviations();
    figures.max_pos_dev_m = std::max(figures.max_pos_dev_m, last.position);
    figures.max_axis_dev_rad = std::max(figures.max_axis_dev_rad, last.axis);
    figures.max_axis_drift_rad = std::max(figures.max_axis_drift_rad, last.drift);
    figures.inside_flight_field = figures.inside_flight_field &&
                                  inside_limits(simulation.swarm().state(), sim_config.controller.safety);
    figures.final_J = simulation.importance().mean();
    if (reconstruction) {
      reconstructions.push_back(
          reconstruction->finish(config.variants.size() == 1 ? out_dir : out_dir / figures.name));
    }
    runs.push_back(figures);
    traces.push_back(std::move(trace));
  }
  csv.close();
  if (!csv) throw std::runtime_error(csv_path.string() + ": write failed");

  nlohmann::json summary;
  summary["scenario"] = config.name;
  summary["parameters"] = to_json(config);
  summary["duration_s"] = config.duration;
  summary["dt_s"] = config.simulation.dt;
  summary["m"] = core::CellGrid(config.simulation.grid).num_cells();
  summary["n"] = config.simulation.initial_poses.size();
  for (const RunFigures& figures : runs) summary["runs"][figures.name] = to_json(figures);
  if (reconstructions.size() == 1 && runs.size() == 1) {
    summary["reconstruction"] = reconstructions.front();
  } else {
    for (std::size_t v = 0; v < reconstructions.size(); ++v) {
      summary["runs"][runs[v].name]["reconstruction"] = reconstructions[v];
    }
  }
  const std::filesystem::path summary_path = out_dir / "summary.json";
  std::ofstream summary_file(summary_path);
  if (!summary_file) throw std::runtime_error(summary_path.string() + ": cannot open for writing");
  summary_file << summary.dump(2) << '\n';

  if (config.plots) write_plots(out_dir, config, traces);
  return runs;
}

}  // namespace stealthcov::io
