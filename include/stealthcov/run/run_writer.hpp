#pragma once
// The one writer of a run directory, used by `run` (each stealth-mode variant), every experiment
// cell and the live mission: summary.json, written unfinished when the directory opens and
// finished last (so `finished: true` means every file is there); timeseries.csv, a row every
// record_every steps of each run the directory holds; the figures of each run; the records its
// operator keeps; and each run's recording.mcap (run/mcap_recording.hpp; `recording.mcap: false`
// turns it off), in the directory when it holds one run, else in the run's own subdirectory, as
// its operator's tables and its reconstruction are. With `ros2.enabled`, each step also goes to
// ROS 2 (ros2/bridge.hpp) as it is recorded, and φ on x–y every io::kImportancePeriod of mission
// time, each model recorded and, with a reconstruction, each capture's images.
#include <filesystem>
#include <functional>
#include <list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/live_frames.hpp"
#include "stealthcov/io/record_file.hpp"
#include "stealthcov/run/mcap_recording.hpp"
#include "stealthcov/run/mission.hpp"

namespace stealthcov::run {

// summary.json's members shared by every kind of run: scenario, parameters, duration_s, dt_s, m, n.
nlohmann::json summary_header(const io::ScenarioConfig& config);

// Writes out_dir/summary.json with "finished": at a run's start false (a killed run keeps its
// parameters, and `stealthcov summarize` fills in the rest), at its end true.
void write_summary(const std::filesystem::path& out_dir, nlohmann::json summary, bool finished);

// How a live mission joins ROS 2 where the configuration enables the bridge (a batch run takes
// the defaults: no /cmd_vel, mission-time stamps on /clock).
struct Ros2Hookup {
  // Where set, gets each /cmd_vel command (on a thread of the bridge's).
  std::function<void(const Vector5&)> on_command;
  bool system_clock_stamps = false;  // real time (serve at speed 1): no /clock
};

class Ros2Link;  // run_writer.cpp: the bridge, in a build with one

class RunWriter {
 public:
  // What the writer keeps of an ended run until finish() files it.
  struct EndedRun {
    RunFigures figures;
    RunTrace trace;
    nlohmann::json reconstruction;
    sim::OperatorRecords operator_records;
  };

  // Creates dir, its unfinished summary.json and the header of timeseries.csv; `title` heads the
  // plots. Joins ROS 2's domain as `ros2` says where the configuration enables the bridge
  // (std::runtime_error where this build has none).
  RunWriter(std::filesystem::path dir, const io::ScenarioConfig& config, std::string title, Ros2Hookup ros2 = {});
  ~RunWriter();

  // Starts recording the run `name` (the time series' `variant` column) of `simulation`, which
  // must outlive the run.
  void begin_run(std::string name, const sim::Simulation& simulation);
  // The current run's next step, which took step_ms; `live`: what a live mission knows of it
  // (without, the recording's speed is that of the step).
  void record(const sim::StepRecord& record, double step_ms, const std::optional<io::LiveStatus>& live = std::nullopt);
  // The current run's reconstruction handed over a model at mission time `time` (see
  // McapRecording::record_model; safe from the reconstruction's thread).
  void record_model(double time, const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm);
  // Whether the camera images of a capture go anywhere (ROS 2 with a reconstruction).
  bool publishes_images() const;
  // One capture's views at mission time `time`, to ROS 2 (safe from the reconstruction's thread;
  // never waits for DDS).
  void record_images(double time, const std::vector<recon::CapturedView>& views);
  // A live operator's command as sent, applied from mission time `time`.
  void record_command(double time, const std::string& client, long long seq, const Vector5& sent);
  // Ends the current run: its figures (the state after the last step included), its
  // reconstruction's summary (null without one) and its operator's records. In a directory of one
  // run they are summary keys of their own; with several, keys of the run's entry in `runs`.
  const EndedRun& end_run(const sim::Simulation& simulation, double wall_s, const nlohmann::json& reconstruction);
  // A further record file of the directory (e.g. the live mission's commands.csv), closed by
  // finish() before the summary.
  io::RecordFile& open_record(const std::string& file_name, std::string_view header,
                              io::RecordFile::Clock::duration flush_period = io::RecordFile::kDefaultFlushPeriod);

  // Closes the time series, writes the plots the configuration asks for, then the finished summary.
  void finish();

  const std::filesystem::path& dir() const { return dir_; }
  // Where the run `name` keeps its own files: dir() when the scenario runs one variant, else
  // dir()/name.
  std::filesystem::path run_dir(const std::string& name) const;

 private:
  std::filesystem::path dir_;
  io::ScenarioConfig config_;
  std::string title_;
  io::RecordFile timeseries_;
  std::list<io::RecordFile> records_;  // a list: open_record hands out references
  std::optional<RunRecorder> recorder_;
  const sim::Simulation* simulation_ = nullptr;  // of the current run
  std::optional<McapRecording> recording_;       // of the current run, unless turned off
  std::unique_ptr<Ros2Link> ros2_;  // where ros2.enabled
  std::vector<EndedRun> ended_;
};

}  // namespace stealthcov::run
