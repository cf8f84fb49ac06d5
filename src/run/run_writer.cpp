#include "stealthcov/run/run_writer.hpp"

#include <stdexcept>

#include "stealthcov/core/grid.hpp"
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

// Hands a step to a ROS 2 bridge of its own, joined as `hookup` says; none where the configuration
// has no bridge.
std::function<void(const sim::StepRecord&)> ros2_publisher(const io::ScenarioConfig& config, Ros2Hookup hookup) {
  if (!config.ros2_bridge) return {};
#ifdef STEALTHCOV_WITH_ROS2
  const ros2::DiscoveryRange range = config.ros2_discovery == io::Ros2Discovery::Subnet
                                         ? ros2::DiscoveryRange::Subnet
                                         : ros2::DiscoveryRange::Localhost;
  auto bridge = std::make_shared<ros2::Bridge>(ros2::BridgeOptions{
      .domain_id = ros2::domain_id_from_environment(),
      .stamps = hookup.system_clock_stamps ? ros2::StampClock::System : ros2::StampClock::Mission,
      .discovery = ros2::discovery_from_environment(range),
      .on_cmd_vel = std::move(hookup.on_command)});
  return [bridge](const sim::StepRecord& record) {
    bridge->publish(record.time, record.state, record.average, record.virtual_drone);
  };
#else
  throw std::runtime_error("ros2.enabled: true, but this build has no ROS 2 bridge (configure with "
                           "-DSTEALTHCOV_WITH_ROS2=ON, which needs Fast DDS and fastddsgen)");
#endif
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
      publish_to_ros2_(ros2_publisher(config, std::move(ros2))) {
  write_summary(dir_, summary_header(config_), false);
}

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
  if (publish_to_ros2_) publish_to_ros2_(record);
  if (recording_) {
    const double step_s = 1e-3 * step_ms;
    recording_->record_step(record, live.value_or(io::LiveStatus{
                                        .speed = step_s > 0.0 ? simulation_->config().dt / step_s : 0.0}));
  }
}

void RunWriter::record_model(double time, const recon::LabelledMesh& display_mesh, std::optional<double> f_score_5cm) {
  if (recording_) recording_->record_model(time, display_mesh, f_score_5cm);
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
  if (config_.plots) write_run_plots(dir_, title_, names, traces);
  write_summary(dir_, summary, true);
}

}  // namespace stealthcov::run
