// stealthcov: the command-line program (run a scenario or an experiment's cells, rebuild an
// experiment's report, serve it live or replay its recording, rebuild a run's summary, score a mesh, evaluate one step, benchmark the step).
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/run/experiment.hpp"
#include "stealthcov/run/scenario_runner.hpp"
#include "stealthcov/run/step_benchmark.hpp"
#include "stealthcov/io/step_io.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/session.hpp"
#include "stealthcov/run/summarize.hpp"
#include "stealthcov/serve/server.hpp"

namespace {

using namespace stealthcov;

// One word of a POSIX shell command line: as it is when it holds nothing the shell reads
// specially, else in single quotes.
std::string shell_word(const std::string& word) {
  const bool plain = !word.empty() && word.find_first_not_of(
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-+./:=,@%") == std::string::npos;
  if (plain) return word;
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

// The scenario file with the command's --set overrides applied.
io::ScenarioConfig load_with_settings(const std::string& config_path, const std::vector<std::string>& settings) {
  std::vector<io::Override> overrides;
  for (const std::string& text : settings) overrides.push_back(io::parse_override(text));
  return io::load_scenario(config_path, overrides);
}

// What `run` was asked to do besides the config, its overrides and the output directory.
struct RunRequest {
  std::string program;  // argv[0], for the command lines of --plan
  bool plan = false;
  std::string only;
  bool force = false;
};

void print_experiment_runs(const std::vector<run::ExperimentRun>& runs) {
  std::printf("%-30s %9s %9s %9s %10s %8s\n", "run", "F@5cm", "F@2cm", "final_J", "wall_s", "visits");
  for (const run::ExperimentRun& run : runs) {
    const auto& history = run.reconstruction_history;
    const double f5 = history.empty() ? 0.0 : history.back().metrics.at_5cm.fscore;
    const double f2 = history.empty() ? 0.0 : history.back().metrics.at_2cm.fscore;
    std::printf("%-30s %9.4f %9.4f %9.6f %10.1f %8zu\n", run.name.c_str(), f5, f2,
                run.entry.at("final_J").get<double>(), run.entry.at("wall_s").get<double>(),
                run.entry.at("operator_visits").get<std::size_t>());
  }
}

// The exit status of a report with cells missing.
constexpr int kReportIncomplete = 3;

int report_outcome(const std::filesystem::path& out_dir, const run::ExperimentReport& report) {
  std::printf("%s: %zu run(s), report in %s\n", out_dir.c_str(), report.runs.size(),
              (out_dir / "report.html").c_str());
  print_experiment_runs(report.runs);
  if (report.missing.empty()) return 0;
  std::fprintf(stderr, "stealthcov: report incomplete: %zu run(s) not finished, left out:", report.missing.size());
  for (const std::string& name : report.missing) std::fprintf(stderr, " %s", name.c_str());
  std::fputc('\n', stderr);
  return kReportIncomplete;
}

int experiment_command(const io::ScenarioConfig& config, const std::string& config_path, const std::string& out_dir,
                       const std::vector<std::string>& settings, const RunRequest& request) {
  if (request.plan) {
    std::string common = shell_word(request.program) + " run " + shell_word(config_path) + " --out " + shell_word(out_dir);
    for (const std::string& setting : settings) common += " --set " + shell_word(setting);
    if (request.force) common += " --force";
    const std::vector<run::ExperimentCell> cells =
        request.only.empty() ? run::experiment_cells(config) : run::select_cells(config, request.only);
    for (const run::ExperimentCell& cell : cells) {
      std::printf("%s --only %s\n", common.c_str(), run::cell_selection(cell).c_str());
    }
    return 0;
  }
  run::ExperimentOptions options{.selection = request.only, .force = request.force};
  if (isatty(STDERR_FILENO)) {
    options.progress = [](const std::string& run, double fraction) {
      std::fprintf(stderr, "\r%-20s %5.1f%%", run.c_str(), 100.0 * fraction);
      if (fraction >= 1.0) std::fputc('\n', stderr);
    };
  }
  const run::ExperimentCellsRun outcome = run::run_experiment(config, out_dir, options);
  for (const std::string& name : outcome.skipped) {
    std::printf("%s: finished before, skipped (--force reruns it)\n", name.c_str());
  }
  if (!request.only.empty()) {
    std::printf("%s: %zu run(s) done, %zu skipped; `stealthcov report %s` writes the report\n", config.name.c_str(),
                outcome.ran.size(), outcome.skipped.size(), out_dir.c_str());
    return 0;
  }
  return report_outcome(out_dir, *outcome.report);
}

int run_command(const std::string& config_path, const std::string& out_dir,
                const std::vector<std::string>& settings, const RunRequest& request) {
  const io::ScenarioConfig config = load_with_settings(config_path, settings);
  if (config.experiment.enabled) return experiment_command(config, config_path, out_dir, settings, request);
  if (request.plan || !request.only.empty() || request.force) {
    throw io::ConfigError(config_path + ": --plan, --only and --force need an experiment: section");
  }

  run::ProgressCallback progress;
  if (isatty(STDERR_FILENO)) {
    progress = [&config](std::size_t variant, double fraction) {
      constexpr int kWidth = 40;
      const int filled = static_cast<int>(fraction * kWidth);
      std::fprintf(stderr, "\r%-6s [%s%s] %5.1f%%", io::to_string(config.variants[variant]),
                   std::string(static_cast<std::size_t>(filled), '#').c_str(),
                   std::string(static_cast<std::size_t>(kWidth - filled), ' ').c_str(), 100.0 * fraction);
      if (fraction >= 1.0) std::fputc('\n', stderr);
    };
  }
  const std::vector<run::RunFigures> runs = run::run_scenario(config, out_dir, progress);
  std::printf("%s: %zu variant(s), results in %s\n", config.name.c_str(), runs.size(), out_dir.c_str());
  std::printf("%-7s %7s %9s %13s %14s %15s %8s %9s %10s\n", "variant", "steps", "wall_s",
              "max_pos_dev_m", "max_axis_dev", "max_axis_drift", "relaxed", "fallback", "final_J");
  for (const run::RunFigures& f : runs) {
    std::printf("%-7s %7ld %9.2f %13.3e %14.3e %15.3e %8ld %9ld %10.6f\n", f.name.c_str(), f.steps,
                f.wall_s, f.max_pos_dev_m, f.max_axis_dev_rad, f.max_axis_drift_rad, f.relaxed_steps,
                f.fallback_steps, f.final_J);
  }
  return 0;
}

// SIGINT and SIGTERM, blocked in this thread and so in every thread started after; only the
// waits below take them.
sigset_t block_stop_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  return signals;
}

const timespec kSignalPoll{.tv_sec = 0, .tv_nsec = 200'000'000};

// Runs until SIGINT or SIGTERM, then finishes the recording; a failure of the mission ends it too.
int serve_command(const std::string& config_path, serve::ServeOptions options,
                  const std::vector<std::string>& settings) {
  const io::ScenarioConfig config = load_with_settings(config_path, settings);
  if (options.out_dir.empty()) options.out_dir = std::filesystem::path("out") / (config.name + "-live");

  sigset_t signals = block_stop_signals();
  serve::LiveServer server(config, options);
  server.start();
  std::printf("open %s\n", server.url().c_str());
  std::printf("recording into %s; Ctrl-C ends the mission\n", options.out_dir.c_str());
  std::fflush(stdout);
  bool mission_reported = false;
  while (sigtimedwait(&signals, nullptr, &kSignalPoll) < 0 && !server.mission_failed()) {
    if (server.mission_finished() && !mission_reported) {
      std::printf("mission finished; serving its final state until Ctrl-C\n");
      std::fflush(stdout);
      mission_reported = true;
    }
  }
  server.stop();
  std::printf("recording written to %s\n", options.out_dir.c_str());
  return 0;
}

// Serves the recording until SIGINT or SIGTERM.
int replay_command(const std::filesystem::path& recording, const serve::ServeOptions& options) {
  sigset_t signals = block_stop_signals();
  serve::LiveServer server(recording, options);
  server.start();
  std::printf("open %s\n", server.url().c_str());
  std::printf("replaying %s; Ctrl-C ends it\n", recording.c_str());
  std::fflush(stdout);
  while (sigtimedwait(&signals, nullptr, &kSignalPoll) < 0 && !server.mission_failed()) {
  }
  server.stop();
  return 0;
}

// Scores a mesh against the scenario's scene as a run's evaluations score its model.
int score_command(const std::string& config_path, const std::filesystem::path& mesh_path,
                  const std::vector<std::string>& settings) {
  const io::ScenarioConfig config = load_with_settings(config_path, settings);
  if (!config.reconstruction.enabled) {
    throw io::ConfigError(config_path + ": reconstruction.enabled is false: the scenario has no scene to score against");
  }
  const recon::ReconstructionSession session(config.reconstruction, config.simulation.controller.safety,
                                             config.simulation.grid);
  std::cout << recon::metrics_summary(session.score(recon::read_mesh(mesh_path))).dump(2) << '\n';
  return 0;
}

int summarize_command(const std::filesystem::path& run_dir) {
  const run::RebuiltSummary rebuilt = run::rebuild_summary(run_dir);
  io::write_json(run_dir / "summary.json", rebuilt.summary);
  std::printf("%s: summary.json rebuilt from %s\n", run_dir.c_str(), rebuilt.summary["rebuilt"]["from"].dump().c_str());
  for (const std::string& note : rebuilt.notes) std::printf("note: %s\n", note.c_str());
  for (const std::string& line : run::repair_recordings(run_dir, rebuilt.summary)) {
    std::printf("recording: %s\n", line.c_str());
  }
  if (!rebuilt.missing.empty()) {
    std::printf("missing (null in summary.json):");
    for (const std::string& key : rebuilt.missing) std::printf(" %s", key.c_str());
    std::printf("\n");
  }
  return 0;
}

int step_command(const std::string& state_path) {
  std::ifstream in(state_path);
  if (!in) throw io::ConfigError(state_path + ": cannot open the file");
  nlohmann::json request;
  try {
    request = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& error) {
    throw io::ConfigError(state_path + ": not valid JSON: " + error.what());
  }
  const std::filesystem::path base = std::filesystem::path(state_path).parent_path();
  std::cout << io::evaluate_step(request, state_path, base).dump(2) << '\n';
  return 0;
}

struct SweepRequest {
  std::vector<std::string> sweeps;  // rooms, swarms; empty: the named cases instead
  std::string out_dir = "out/bench_sweep";
  double max_cells = 1e8;
  int max_drones = 128;
};

// The scaling study: each sweep's cases in turn, then bench_sweep.json and bench_sweep.svg.
int sweep_command(const SweepRequest& request, int threads, bool json, bool float_lanes) {
  std::vector<run::BenchmarkResult> rooms, swarms;
  for (const std::string& sweep : request.sweeps) {
    std::vector<run::BenchmarkResult>* results = nullptr;
    std::vector<run::BenchmarkCase> cases;
    if (sweep == "rooms") {
      cases = run::room_size_sweep(static_cast<std::int64_t>(request.max_cells));
      results = &rooms;
    } else if (sweep == "swarms") {
      cases = run::swarm_size_sweep(request.max_drones);
      results = &swarms;
    } else {
      throw io::ConfigError("--sweep: unknown sweep '" + sweep + "' (known: rooms, swarms)");
    }
    for (run::BenchmarkCase& benchmark : cases) {
      benchmark.config.coverage.evaluation.float_lanes = float_lanes;
      if (!json) std::fprintf(stderr, "running %s ...\n", benchmark.name.c_str());
      results->push_back(run::run_benchmark(benchmark, threads));
    }
  }
  std::vector<run::BenchmarkResult> all = rooms;
  all.insert(all.end(), swarms.begin(), swarms.end());
  const std::filesystem::path out_dir = request.out_dir;
  std::filesystem::create_directories(out_dir);
  io::write_json(out_dir / "bench_sweep.json", run::benchmark_json(all));
  run::write_sweep_plot(out_dir / "bench_sweep.svg", rooms, swarms);
  if (json) {
    std::cout << run::benchmark_json(all).dump(2) << '\n';
  } else {
    std::cout << run::benchmark_table(all) << "written to " << out_dir.string() << "/bench_sweep.{json,svg}\n";
  }
  return 0;
}

int bench_command(const std::vector<std::string>& cases, int threads, bool json, int steps, bool float_lanes) {
  std::vector<run::BenchmarkResult> results;
  for (const std::string& name : cases) {
    run::BenchmarkCase benchmark;
    if (name == "paper") {
      benchmark = run::paper_benchmark_case();
    } else if (name == "large") {
      benchmark = run::large_benchmark_case();
    } else {
      throw io::ConfigError("--cases: unknown case '" + name + "' (known: paper, large)");
    }
    if (steps > 0) benchmark.steps = steps;
    benchmark.config.coverage.evaluation.float_lanes = float_lanes;
    if (!json) std::fprintf(stderr, "running %s ...\n", name.c_str());
    results.push_back(run::run_benchmark(benchmark, threads));
  }
  if (json) {
    std::cout << run::benchmark_json(results).dump(2) << '\n';
  } else {
    std::cout << run::benchmark_table(results);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"stealthcov: stealthy coverage control for human-enabled real-time 3D reconstruction"};
  app.require_subcommand(1);

  std::string config_path, out_dir = "out", state_path;
  std::vector<std::string> settings;
  bool ros2 = false;  // the same as --set ros2.enabled=true
  CLI::App* run = app.add_subcommand("run", "run a scenario and write its time series, summary and plots");
  run->add_option("config", config_path, "scenario YAML file")->required()->check(CLI::ExistingFile);
  run->add_option("--out", out_dir, "output directory")->capture_default_str();
  run->add_option("--set", settings, "override a config key: key.path=value (repeatable)");
  run->add_flag("--ros2", ros2, "publish each step to ROS 2 (the key ros2.enabled)");
  RunRequest run_request{.program = argv[0]};
  run->add_flag("--plan", run_request.plan, "print the experiment's cells, one command line each, and run nothing");
  run->add_option("--only", run_request.only, "run only the experiment's cells matching key=value,... (keys: condition, operator, seed)");
  run->add_flag("--force", run_request.force, "rerun the experiment's cells that finished before");

  std::string report_dir;
  CLI::App* report = app.add_subcommand("report", "rebuild an experiment's summary.json and report.html from its run directories");
  report->add_option("dir", report_dir, "the experiment's output directory (holds experiment.json)")->required();

  serve::ServeOptions serve_options{.web_root = serve::default_web_root()};
  std::string serve_out;
  CLI::App* serve = app.add_subcommand("serve", "run a scenario live: the page and the operator's WebSocket on one port");
  serve->add_option("config", config_path, "scenario YAML file")->required()->check(CLI::ExistingFile);
  serve->add_option("--listen", serve_options.listen, "HOST:PORT to listen on")->capture_default_str();
  serve->add_option("--speed", serve_options.speed, "mission seconds per wall second")->capture_default_str();
  serve->add_option("--token", serve_options.token, "secret the page and WebSocket must give (?token=T)");
  serve->add_option("--out", serve_out, "recording directory (default out/<scenario>-live)");
  serve->add_option("--web-root", serve_options.web_root, "directory of the page's files")->capture_default_str();
  serve->add_option("--allow-origin", serve_options.allowed_origins,
                    "also accept WebSockets from pages of this origin (scheme://host[:port], null or *; repeatable)");
  serve->add_option("--allow-host", serve_options.allowed_hosts,
                    "also answer requests for this host name (repeatable)");
  serve->add_option("--set", settings, "override a config key: key.path=value (repeatable)");
  serve->add_flag("--ros2", ros2, "publish each step to ROS 2 (the key ros2.enabled)");

  serve::ServeOptions replay_options{.web_root = serve::default_web_root()};
  std::string recording_path;
  CLI::App* replay = app.add_subcommand("replay", "serve a recording.mcap to the page and to Foxglove, with play, pause and seek");
  replay->add_option("recording", recording_path, "the run's recording.mcap")->required();
  replay->add_option("--listen", replay_options.listen, "HOST:PORT to listen on")->capture_default_str();
  replay->add_option("--speed", replay_options.speed, "recording seconds per wall second (0.01 to 1000)")->capture_default_str();
  replay->add_flag("--loop", replay_options.loop, "start again at the end");
  replay->add_option("--token", replay_options.token, "secret the page and WebSocket must give (?token=T)");
  replay->add_option("--web-root", replay_options.web_root, "directory of the page's files")->capture_default_str();
  replay->add_option("--allow-origin", replay_options.allowed_origins,
                     "also accept WebSockets from pages of this origin (scheme://host[:port], null or *; repeatable)");
  replay->add_option("--allow-host", replay_options.allowed_hosts, "also answer requests for this host name (repeatable)");

  std::string summarize_dir;
  CLI::App* summarize = app.add_subcommand("summarize", "rebuild a run directory's summary.json from its files (a killed run's too) and repair a cut recording.mcap");
  summarize->add_option("dir", summarize_dir, "run directory (holds timeseries.csv)")->required();

  std::string mesh_path;
  CLI::App* score = app.add_subcommand("score", "score a mesh against a scenario's scene as a run scores its model; print JSON");
  score->add_option("config", config_path, "scenario YAML file (its reconstruction section)")->required()->check(CLI::ExistingFile);
  score->add_option("mesh", mesh_path, "the mesh (PLY, OBJ, STL, OFF, glTF)")->required()->check(CLI::ExistingFile);
  score->add_option("--set", settings, "override a config key: key.path=value (repeatable)");

  CLI::App* step = app.add_subcommand("step", "evaluate one controller step from a JSON state and print JSON");
  step->add_option("state", state_path, "STATE.json")->required()->check(CLI::ExistingFile);

  CLI::App* keys = app.add_subcommand("keys", "print every config key as the README's Markdown table");

  std::vector<std::string> bench_cases{"paper", "large"};
  int bench_threads = 0, bench_steps = 0;
  bool bench_json = false, bench_float_lanes = false;
  CLI::App* bench = app.add_subcommand("bench", "time the controller step against the per-cell reference");
  bench->add_option("--cases", bench_cases, "cases to run: paper, large")->delimiter(',')->capture_default_str();
  bench->add_option("--threads", bench_threads, "worker threads (0 = every core)")->check(CLI::Range(0, 1024));
  bench->add_option("--steps", bench_steps, "timed steps per case (0 = the case's default)")->check(CLI::Range(0, 100000));
  bench->add_flag("--json", bench_json, "print machine-readable JSON instead of the table");
  bench->add_flag("--float-lanes", bench_float_lanes,
                  "the coverage pass's per-direction terms in float32 (sums in double; EvaluationParams::float_lanes)");
  SweepRequest sweep_request;
  bench->add_option("--sweep", sweep_request.sweeps,
                    "scaling study instead of the cases: rooms (m from 1e5 up), swarms (n from 1 up), or both")
      ->delimiter(',');
  bench->add_option("--out", sweep_request.out_dir, "the sweep's directory (bench_sweep.json, bench_sweep.svg)")
      ->capture_default_str();
  bench->add_option("--max-cells", sweep_request.max_cells, "largest m of the rooms sweep")
      ->check(CLI::Range(1e5, 1e9))
      ->capture_default_str();
  bench->add_option("--max-drones", sweep_request.max_drones, "largest n of the swarms sweep")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  if (ros2) settings.emplace_back("ros2.enabled=true");
  try {
    if (*run) return run_command(config_path, out_dir, settings, run_request);
    if (*report) return report_outcome(report_dir, run::write_experiment_report(report_dir));
    if (*serve) {
      serve_options.out_dir = serve_out;
      return serve_command(config_path, serve_options, settings);
    }
    if (*replay) return replay_command(recording_path, replay_options);
    if (*summarize) return summarize_command(summarize_dir);
    if (*score) return score_command(config_path, mesh_path, settings);
    if (*step) return step_command(state_path);
    if (*keys) {
      std::cout << io::configuration_keys_markdown();
      return 0;
    }
    if (*bench) {
      if (!sweep_request.sweeps.empty()) return sweep_command(sweep_request, bench_threads, bench_json, bench_float_lanes);
      return bench_command(bench_cases, bench_threads, bench_json, bench_steps, bench_float_lanes);
    }
  } catch (const std::exception& error) {
    std::cerr << "stealthcov: error: " << error.what() << '\n';
    return 2;
  }
  return 1;
}
