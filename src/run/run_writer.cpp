#include "stealthcov/run/run_writer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/io/live_channels.hpp"
#include "stealthcov/run/scenario_runner.hpp"
#ifdef STEALTHCOV_WITH_ROS2
#include "stealthcov/ros2/bridge.hpp"
#endif

namespace stealthcov::run {
namespace {

std::filesystem::path created(std::filesystem::path dir) {
  std::filesystem::create_directories(dir);
  return dir;
}

std::string csv_header(const std::vector<std::string>& columns) {
  std::string header;
  for (const std::string& column : columns) header += (header.empty() ? "" : ",") + column;
  return header;
}

// The operator's tables as CSV files in dir (numbers as the time series writes them).
void write_operator_tables(const std::filesystem::path& dir, const sim::OperatorRecords& records) {
  if (!records.tables.empty()) std::filesystem::create_directories(dir);
  for (const auto& [file_name, table] : records.tables) {
    io::RecordFile csv(dir / file_name, csv_header(table.columns));
    for (const std::vector<sim::OperatorRecords::Cell>& cells : table.rows) {
      std::ostringstream row = io::record_stream();
      for (std::size_t k = 0; k < cells.size(); ++k) {
        if (k > 0) row << ',';
        std::visit([&](const auto& value) { row << value; }, cells[k]);
      }
      csv.append(row.view());
    }
    csv.close();
  }
}

}  // namespace

#ifdef STEALTHCOV_WITH_ROS2
// The run directory's ROS 2 bridge, joined as its hookup says: each step, φ on x–y at the
// recording's rate, the models and the camera images.
class Ros2Link {
 public:
  Ros2Link(const io::ScenarioConfig& config, Ros2Hookup hookup)
      : importance_every_(io::steps_per(io::kImportancePeriod, config.simulation.dt)),
        floor_z_(config.simulation.grid.lo.z()),
        bridge_(options(config, std::move(hookup))) {}

  void step(const sim::StepRecord& record, const sim::Simulation& simulation) {
    bridge_.publish(record.time, record.state, record.average, record.virtual_drone);
    // At the steps the recording writes /importance at. The projection is made here (an O(m)
    // pass, once a period) and only the x–y map handed over.
    if (simulation.steps() % importance_every_ == 0) {
      bridge_.publish_importance(simulation.time(), core::project_importance_xy(simulation.grid(), simulation.importance()),
                                 floor_z_);
    }
  }
  void model(double time, const recon::LabelledMesh& mesh) { bridge_.publish_model(time, mesh); }
  void images(double time, const std::vector<recon::CapturedView>& views) { bridge_.publish_images(time, views); }
  bool cameras() const { return cameras_; }
  long images_dropped() const { return bridge_.counts().images_dropped; }

 private:
  ros2::BridgeOptions options(const io::ScenarioConfig& config, Ros2Hookup hookup) {
    cameras_ = config.reconstruction.enabled;
    const ros2::DiscoveryRange range = config.ros2_discovery == io::Ros2Discovery::Subnet
                                           ? ros2::DiscoveryRange::Subnet
                                           : ros2::DiscoveryRange::Localhost;
    return {.domain_id = ros2::domain_id_from_environment(),
            .stamps = hookup.system_clock_stamps ? ros2::StampClock::System : ros2::StampClock::Mission,
            .discovery = ros2::discovery_from_environment(range),
            .on_cmd_vel = std::move(hookup.on_command),
            .cameras = cameras_ ? static_cast<int>(config.simulation.initial_poses.size()) : 0,
            .model = cameras_};
  }

  long importance_every_;  // steps
  double floor_z_;
  bool cameras_ = false;
  ros2::Bridge bridge_;  // last: its thread may run once it exists
};
#else
class Ros2Link {
 public:
  Ros2Link(const io::ScenarioConfig&, Ros2Hookup) {
    throw std::runtime_error("ros2.enabled: true, but this build has no ROS 2 bridge (configure with "
                             "-DSTEALTHCOV_WITH_ROS2=ON, which needs Fast DDS and fastddsgen)");
  }
  void step(const sim::StepRecord&, const sim::Simulation&) {}
  void model(double, const recon::LabelledMesh&) {}
  void images(double, const std::vector<recon::CapturedView>&) {}
  bool cameras() const { return false; }
  long images_dropped() const { return 0; }
};
#endif

void write_summary(const std::filesystem::path& out_dir, nlohmann::json summary, bool finished) {
  summary["finished"] = finished;
  io::write_json(out_dir / "summary.json", summary);
}

nlohmann::json summary_header(const io::ScenarioConfig& config) {
  return {{"scenario", config.name},
          {"parameters", to_json(config)},
          {"duration_s", config.duration},
          {"dt_s", config.simulation.dt},
          {"m", core::CellGrid(config.simulation.grid).num_cells()},
          {"n", config.simulation.initial_poses.size()}};
}

RunWriter::RunWriter(std::filesystem::path dir, const io::ScenarioConfig& config, std::string title,
                     Ros2Hookup ros2)
    : dir_(created(std::move(dir))),
      config_(config),
      title_(std::move(title)),
      timeseries_(dir_ / "timeseries.csv",
                  RunRecorder::header(static_cast<Index>(config.simulation.initial_poses.size()))),
      ros2_(config.ros2_bridge ? std::make_unique<Ros2Link>(config, std::move(ros2)) : nullptr) {
  write_summary(dir_, summary_header(config_), false);
}

RunWriter::~RunWriter() = default;

std::filesystem::path RunWriter::run_dir(const std::string& name) const {
  return config_.variants.size() == 1 ? dir_ : dir_ / name;
}

void RunWriter::begin_run(std::string name, const sim::Simulation& simulation) {
  if (recorder_) throw std::logic_error("RunWriter::begin_run: the run before has not ended");
  if (config_.mcap_recording) {
    const std::filesystem::path own_dir = created(run_dir(name));
    recording_.emplace(own_dir / "recording.mcap", config_, simulation);
  }
  simulation_ = &simulation;
  recorder_.emplace(timeseries_, std::move(name), simulation, config_.record_every);
}

void RunWriter::record(const sim::StepRecord& record, double step_ms, const std::optional<io::LiveStatus>& live) {
  if (!recorder_) throw std::logic_error("RunWriter::record: no run has begun");
  recorder_->record(record, step_ms);
  if (ros2_) ros2_->step(record, *simulation_);
  if (recording_) {
    const double step_s = 1e-3 * step_ms;
    recording_->record_step(record, live.value_or(io::LiveStatus{
                                        .speed = step_s > 0.0 ? simulation_->config().dt / step_s : 0.0}));
  }
}

void RunWriter::record_model(double time, const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm) {
  if (recording_) recording_->record_model(time, display_mesh, f_score_5cm);
  if (ros2_) ros2_->model(time, display_mesh);
}

bool RunWriter::publishes_images() const { return ros2_ && ros2_->cameras(); }

void RunWriter::record_images(double time, const std::vector<recon::CapturedView>& views) {
  if (ros2_) ros2_->images(time, views);
}

void RunWriter::record_command(double time, const std::string& client, long long seq, const Vector5& sent) {
  if (recording_) recording_->record_command(time, client, seq, sent);
}

io::RecordFile& RunWriter::open_record(const std::string& file_name, std::string_view header,
                                      io::RecordFile::Clock::duration flush_period) {
  return records_.emplace_back(dir_ / file_name, header, flush_period);
}

const RunWriter::EndedRun& RunWriter::end_run(const sim::Simulation& simulation, double wall_s,
                                              const nlohmann::json& reconstruction) {
  if (!recorder_) throw std::logic_error("RunWriter::end_run: no run has begun");
  EndedRun run{.figures = recorder_->finish(simulation, wall_s),
               .trace = recorder_->trace(),
               .reconstruction = reconstruction,
               .operator_records = simulation.input().records()};
  recorder_.reset();
  if (recording_) {
    recording_->close();
    recording_.reset();
  }
  simulation_ = nullptr;
  ended_.push_back(std::move(run));
  return ended_.back();
}

void RunWriter::finish() {
  if (recorder_) throw std::logic_error("RunWriter::finish: a run has not ended");
  timeseries_.close();
  for (io::RecordFile& record : records_) record.close();
  nlohmann::json summary = summary_header(config_);
  const bool one_run = ended_.size() == 1;
  std::vector<std::string> names;
  std::vector<RunTrace> traces;
  for (const EndedRun& run : ended_) {
    names.push_back(run.figures.name);
    traces.push_back(run.trace);
    nlohmann::json& entry = summary["runs"][run.figures.name];
    entry = to_json(run.figures);
    nlohmann::json& own = one_run ? summary : entry;
    if (!run.reconstruction.is_null()) own["reconstruction"] = run.reconstruction;
    for (const auto& [key, count] : run.operator_records.counts) own[key] = count;
    write_operator_tables(run_dir(run.figures.name), run.operator_records);
  }
  if (publishes_images()) summary["ros2_images_dropped"] = ros2_->images_dropped();
  if (config_.plots) write_run_plots(dir_, title_, names, traces);
  write_summary(dir_, summary, true);
}

}  // namespace stealthcov::run
