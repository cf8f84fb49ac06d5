#include "stealthcov/run/scenario_runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/io/svg_plot.hpp"
#include "stealthcov/statistics.hpp"

namespace stealthcov::run {
namespace {

using Clock = std::chrono::steady_clock;

nlohmann::json guidance_json(const io::GuidanceSpec& g) {
  const operators::PatchOperatorParams& p = g.patrol;
  return {{"start", p.start_time}, {"view_distance", p.view_distance}, {"rescore_period", p.rescore_period},
          {"dwell_timeout", p.dwell_timeout}, {"travel_timeout", p.travel_timeout},
          {"improvement", p.improvement}, {"min_badness", p.min_badness},
          {"revisit_cooldown", p.revisit_cooldown}, {"arrive_distance", p.arrive_distance},
          {"arrive_angle", p.arrive_angle}, {"command_period", p.command_period},
          {"position_gain", p.pilot.position_gain}, {"angle_gain", p.pilot.angle_gain},
          {"patch_size", g.oracle.patch_size}, {"threshold", g.oracle.threshold},
          {"saturation_weight", g.confidence.saturation_weight}};
}

// The keys of reconstruction.stereo as parse_scenario reads them.
nlohmann::json stereo_json(const recon::StereoConfig& sc) {
  constexpr double degree = std::numbers::pi / 180.0;
  const recon::MatchingParams& m = sc.matching;
  return {{"noise_sigma", sc.image.noise_sigma}, {"blur_sigma", sc.image.blur_sigma},
          {"keyframe", {{"translation", sc.keyframes.min_translation},
                        {"rotation_deg", sc.keyframes.min_rotation / degree},
                        {"history", sc.keyframes.max_keyframes}}},
          {"pairs", {{"target_ratio", sc.pairs.target_ratio}, {"min_ratio", sc.pairs.min_ratio},
                     {"max_ratio", sc.pairs.max_ratio}, {"max_rotation_deg", sc.pairs.max_rotation / degree},
                     {"min_overlap", sc.pairs.min_overlap}, {"sources", sc.pairs.max_sources}}},
          {"min_depth", sc.depth_range.min_depth},
          {"prior", {{"model_coverage", sc.depth_range.min_model_coverage}, {"margin", sc.depth_range.model_margin}}},
          {"sgbm", {{"block_size", m.block_size}, {"p1", m.p1}, {"p2", m.p2}, {"uniqueness", m.uniqueness},
                    {"speckle_window", m.speckle_window}, {"speckle_range", m.speckle_range},
                    {"left_right_tolerance", m.left_right_tolerance}, {"pre_filter_cap", m.pre_filter_cap},
                    {"max_disparities", m.max_disparities}}},
          {"texture_threshold", m.texture_threshold},
          {"consistency", sc.consistency}};
}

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


nlohmann::json to_json(const io::ScenarioConfig& config) {
  const sim::SimulationConfig& sim = config.simulation;
  const auto vec = [](const auto& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  nlohmann::json variants = nlohmann::json::array();
  for (core::StealthMode mode : config.variants) variants.push_back(io::to_string(mode));
  nlohmann::json drones = nlohmann::json::array();
  for (const Vector5& pose : sim.initial_poses) drones.push_back(vec(pose));
  const core::GridSpec& g = sim.grid;
  const core::SensingParams& s = sim.coverage.sensing;
  const core::SafetyParams& safety = sim.controller.safety;
  const core::StealthParams& stealth = sim.controller.stealth;
  const recon::ReconstructionConfig& rc = config.reconstruction;
  nlohmann::json input = {{"type", io::to_string(config.input.kind)}};
  switch (config.input.kind) {
    case io::InputKind::Constant: input["value"] = vec(config.input.value); break;
    case io::InputKind::Circle:
      input["omega"] = config.input.angular_frequency;
      input["angular_rate"] = vec(config.input.angular_rate);
      break;
    case io::InputKind::Waypoints:
      input["waypoints"] = nlohmann::json::array();
      for (const sim::Waypoint& w : config.input.waypoints) {
        std::vector<double> row{w.time};
        for (int k = 0; k < 5; ++k) row.push_back(w.pose[k]);
        input["waypoints"].push_back(row);
      }
      break;
    case io::InputKind::Replay: input["file"] = config.input.file.string(); break;
    case io::InputKind::Zero: break;
    case io::InputKind::Oracle:
    case io::InputKind::Confidence: break;  // operator.guidance below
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
                      {"observer", io::to_string(sim.coverage.importance.observer)}}},
      {"evaluation", {{"threads", sim.coverage.evaluation.threads},
                      {"culling", sim.coverage.evaluation.culling},
                      {"cull_epsilon", sim.coverage.evaluation.cull_epsilon}}},
      {"performance", {{"gamma", sim.coverage.performance.gamma},
                       {"a", sim.coverage.performance.alpha_gain},
                       {"slack_weight", sim.controller.slack_weight}}},
      {"safety", {{"flight_lo", vec(safety.flight_lo)}, {"flight_hi", vec(safety.flight_hi)},
                  {"pitch_min", safety.pitch_min}, {"pitch_max", safety.pitch_max},
                  {"barrier_gain", safety.barrier_gain}, {"input_limit", safety.input_limit}}},
      {"stealth", {{"mode", io::to_string(stealth.mode)}, {"basis", io::to_string(stealth.basis)},
                   {"deleted_column", stealth.deleted_column},
                   {"rank_tolerance", stealth.rank_tolerance},
                   {"penalty_weight", stealth.penalty_weight},
                   {"command_weight", stealth.command_weight},
                   {"restoration_iterations", stealth.restoration_iterations}}},
      {"operator", {{"max_linear", sim.command_limits.linear},
                    {"max_angular", sim.command_limits.angular},
                    {"deadman_timeout", sim.command_limits.deadman_timeout},
                    {"input", input},
                    {"guidance", guidance_json(config.input.guidance)}}},
      {"drones", {{"initial", drones}}},
      {"output", {{"record_every", config.record_every}, {"plots", config.plots}}},
      {"reconstruction", {{"enabled", rc.enabled}, {"mode", io::to_string(rc.mode)}, {"scene", rc.scene.string()},
                          {"materials", io::to_string(rc.materials)},
                          {"capture_period", rc.capture_period},
                          {"camera", {{"width", rc.width}, {"height", rc.height}, {"hfov_deg", rc.hfov_deg}}},
                          {"noise", {{"model", io::to_string(rc.noise)}, {"seed", rc.noise_seed}}},
                          {"fusion", {{"voxel", rc.fusion.voxel_length}, {"truncation", rc.fusion.sdf_trunc},
                                      {"depth_max", rc.fusion.depth_max}}},
                          {"metrics_period", rc.metrics_period},
                          {"observable", {{"spacing", rc.observable_spacing},
                                          {"max_range", rc.observable_max_range}}},
                          {"sample_density", rc.sample_density},
                          {"stereo", stereo_json(rc.stereo)}}}};
}

RunResult run_mission(Mission& mission, RunWriter& writer, const std::string& name,
                      const std::filesystem::path& recon_dir, const std::vector<double>& snapshot_times,
                      const std::function<void(double)>& progress) {
  RunResult result;
  const sim::Simulation& simulation = mission.simulation();
  std::size_t next_snapshot = 0;
  const auto take_due_snapshots = [&] {
    for (; next_snapshot < snapshot_times.size() && simulation.time() + 1e-9 >= snapshot_times[next_snapshot];
         ++next_snapshot) {
      const core::AveragePose average = core::average_pose(simulation.swarm());
      result.snapshots.push_back({.time = simulation.time(),
                                  .importance = core::project_importance_xy(simulation.grid(), simulation.importance()),
                                  .average_position = average.position,
                                  .average_axis = average.axis});
    }
  };
  const long num_steps = mission.total_steps();
  writer.begin_run(name, simulation);
  const auto run_start = Clock::now();
  take_due_snapshots();
  for (long k = 0; k < num_steps; ++k) {
    const auto step_start = Clock::now();
    const sim::StepRecord& record = mission.step();
    writer.record(record, std::chrono::duration<double, std::milli>(Clock::now() - step_start).count());
    take_due_snapshots();
    if (progress && (k % 20 == 0 || k + 1 == num_steps)) {
      progress(static_cast<double>(k + 1) / static_cast<double>(num_steps));
    }
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - run_start).count();
  result.reconstruction = mission.finish_reconstruction(recon_dir);
  result.figures = writer.end_run(simulation, wall_s, result.reconstruction);
  result.trace = writer.traces().back();
  if (const recon::ReconstructionSession* reconstruction = mission.reconstruction()) {
    result.reconstruction_history = reconstruction->history();
  }
  result.operator_records = simulation.input().records();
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
    RunResult result = run_mission(mission, writer, name, config.variants.size() == 1 ? out_dir : out_dir / name, {},
                                   [&](double fraction) { if (progress) progress(v, fraction); });
    runs.push_back(result.figures);
  }
  writer.finish();  // last: "finished" means every file is there
  return runs;
}

}  // namespace stealthcov::run
