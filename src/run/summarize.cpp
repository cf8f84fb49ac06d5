#include "stealthcov/run/summarize.hpp"

#include <charconv>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>

#include "stealthcov/io/mcap.hpp"
#include "stealthcov/run/mission.hpp"

namespace stealthcov::run {
namespace {

// The complete lines of a file written by RecordFile: a last line without its '\n' is cut.
struct Lines {
  std::vector<std::string> lines;
  bool cut_last = false;
};

Lines read_lines(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw io::ConfigError(path.string() + ": cannot open the file");
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  Lines result;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1) {
    result.lines.push_back(text.substr(start, end - start));
  }
  result.cut_last = start < text.size();
  return result;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> fields;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma - start));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

// d<i>_<field>, as RunRecorder::header names a drone's columns.
std::string drone_column(Index drone, const char* field) {
  std::string name = "d";
  name.append(std::to_string(drone)).append("_").append(field);
  return name;
}

core::ControlOutcome outcome_named(std::string_view name, const std::string& where) {
  for (core::ControlOutcome outcome :
       {core::ControlOutcome::Optimal, core::ControlOutcome::StealthRelaxed, core::ControlOutcome::Fallback}) {
    if (name == core::to_string(outcome)) return outcome;
  }
  throw io::ConfigError(where + ": unknown outcome '" + std::string(name) + "'");
}

// A row of timeseries.csv as the step record it was written from, as far as the figures need it.
class RowReader {
 public:
  RowReader(const std::string& header, std::string source) : source_(std::move(source)) {
    const std::vector<std::string_view> names = split(header);
    for (std::size_t k = 0; k < names.size(); ++k) column_[std::string(names[k])] = k;
    num_columns_ = names.size();
    while (column_.contains(drone_column(num_drones_, "x"))) ++num_drones_;
    for (const char* name : {"variant", "t", "J", "pos_dev", "axis_dev", "axis_drift", "outcome", "qp_iterations",
                             "kkt_residual", "deadman", "human_clipped", "degenerate_axis"}) {
      if (!column_.contains(name)) throw io::ConfigError(source_ + ": the header has no column " + name);
    }
  }

  Index num_drones() const { return num_drones_; }
  // Time series recorded before the re-seat was flagged have no axis_reseat column.
  bool has_axis_reseat() const { return column_.contains("axis_reseat"); }
  std::size_t num_columns() const { return num_columns_; }

  std::string variant(const std::vector<std::string_view>& fields) const {
    return std::string(fields[column_.at("variant")]);
  }

  sim::StepRecord record(const std::vector<std::string_view>& fields, const std::string& where) const {
    const auto number = [&](const std::string& name) {
      const std::string_view text = fields[column_.at(name)];
      double value = 0.0;
      const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (error != std::errc() || end != text.data() + text.size()) {
        throw io::ConfigError(where + ": column " + name + ": '" + std::string(text) + "' is not a number");
      }
      return value;
    };
    sim::StepRecord r;
    r.time = number("t");
    r.cost = number("J");
    r.position_deviation = number("pos_dev");
    r.axis_deviation = number("axis_dev");
    r.axis_drift = number("axis_drift");
    r.deadman = number("deadman") != 0.0;
    r.state.resize(core::kDroneDofs * num_drones_);
    r.decision.slacks.resize(num_drones_);
    const char* pose[] = {"x", "y", "z", "yaw", "pitch"};
    for (Index i = 0; i < num_drones_; ++i) {
      for (int k = 0; k < 5; ++k) r.state[core::kDroneDofs * i + k] = number(drone_column(i, pose[k]));
      r.decision.slacks[i] = number(drone_column(i, "slack"));
    }
    r.decision.outcome = outcome_named(fields[column_.at("outcome")], where);
    r.decision.qp_iterations = static_cast<int>(number("qp_iterations"));
    r.decision.kkt_residual = number("kkt_residual");
    r.decision.human_clipped = number("human_clipped") != 0.0;
    r.decision.degenerate_axis = number("degenerate_axis") != 0.0;
    if (has_axis_reseat()) r.axis_reseat = number("axis_reseat");
    return r;
  }

 private:
  std::string source_;
  std::map<std::string, std::size_t> column_;
  std::size_t num_columns_ = 0;
  Index num_drones_ = 0;
};

std::optional<core::SafetyParams> safety_of(const nlohmann::json& parameters) {
  try {
    const nlohmann::json& s = parameters.at("safety");
    core::SafetyParams safety;
    for (int k = 0; k < 3; ++k) {
      safety.flight_lo[k] = s.at("flight_lo").at(k);
      safety.flight_hi[k] = s.at("flight_hi").at(k);
    }
    safety.pitch_min = s.at("pitch_min");
    safety.pitch_max = s.at("pitch_max");
    return safety;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

std::vector<std::string> run_subdirectories(const std::filesystem::path& dir) {
  std::vector<std::string> runs;
  for (const std::filesystem::directory_entry& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.is_directory() && std::filesystem::exists(entry.path() / "timeseries.csv")) {
      runs.push_back(entry.path().filename().string());
    }
  }
  return runs;
}

}  // namespace

RebuiltSummary rebuild_summary(const std::filesystem::path& run_dir) {
  const std::string dir = run_dir.string();
  if (!std::filesystem::is_directory(run_dir)) throw io::ConfigError(dir + ": no such directory");
  const std::filesystem::path csv_path = run_dir / "timeseries.csv";
  if (!std::filesystem::exists(csv_path)) {
    std::string message = dir + ": not a run directory (it has no timeseries.csv)";
    const std::vector<std::string> runs = run_subdirectories(run_dir);
    if (!runs.empty()) {
      message += "; it holds the runs";
      for (const std::string& run : runs) message += " " + run;
      message += ": summarize each";
    }
    throw io::ConfigError(message);
  }
  const Lines csv = read_lines(csv_path);
  if (csv.lines.empty() || csv.lines.front().rfind("variant,t,", 0) != 0) {
    throw io::ConfigError(csv_path.string() + ": not a time series of stealthcov (its header is missing)");
  }

  RebuiltSummary rebuilt;
  std::vector<std::string> from{"timeseries.csv"};
  nlohmann::json previous;
  const std::filesystem::path summary_path = run_dir / "summary.json";
  if (std::ifstream in(summary_path); in) {
    try {
      previous = nlohmann::json::parse(in);
      from.push_back("summary.json");
    } catch (const nlohmann::json::parse_error&) {
      rebuilt.notes.push_back("summary.json was not valid JSON and was replaced");
    }
  }
  if (!previous.is_object()) previous = nlohmann::json::object();

  nlohmann::json summary = nlohmann::json::object();
  for (const char* key : {"scenario", "parameters", "duration_s", "dt_s", "m", "n"}) {
    if (previous.contains(key)) {
      summary[key] = previous[key];
    } else {
      rebuilt.missing.push_back(key);
    }
  }
  summary["finished"] = previous.value("finished", false);
  const std::optional<core::SafetyParams> safety =
      previous.contains("parameters") ? safety_of(previous["parameters"]) : std::nullopt;
  const int record_every = previous.contains("parameters")
                               ? previous["parameters"].value(nlohmann::json::json_pointer("/output/record_every"), 1)
                               : 1;

  const RowReader reader(csv.lines.front(), csv_path.string());
  if (!summary.contains("n")) summary["n"] = reader.num_drones();
  std::vector<std::string> order;  // variants as they appear
  std::map<std::string, RunFigureCounter> counters;
  for (std::size_t k = 1; k < csv.lines.size(); ++k) {
    const std::string where = csv_path.string() + ":" + std::to_string(k + 1);
    const std::vector<std::string_view> fields = split(csv.lines[k]);
    if (fields.size() != reader.num_columns()) {
      throw io::ConfigError(where + ": expected " + std::to_string(reader.num_columns()) + " columns, found " +
                        std::to_string(fields.size()));
    }
    const std::string variant = reader.variant(fields);
    auto counter = counters.find(variant);
    if (counter == counters.end()) {
      order.push_back(variant);
      counter = counters.emplace(variant, RunFigureCounter(variant, safety.value_or(core::SafetyParams{}))).first;
    }
    counter->second.add(reader.record(fields, where), 0.0);
  }
  if (csv.cut_last) rebuilt.notes.push_back("timeseries.csv: the last row is cut (the run was killed); ignored");
  if (record_every > 1) {
    rebuilt.notes.push_back("output.record_every is " + std::to_string(record_every) +
                            ": steps and figures are over the recorded rows only");
  }
  if (order.empty()) rebuilt.notes.push_back("timeseries.csv has no rows");
  if (!order.empty() && !summary["finished"].get<bool>()) {
    rebuilt.notes.push_back("the run did not finish: its figures are over the rows it recorded");
  }

  // Figures that no row holds: kept from a finished run's summary, else missing.
  const char* unrecorded[] = {"wall_s", "step_ms_median", "max_restoration_residual_rad", "final_J"};
  summary["runs"] = nlohmann::json::object();
  for (const std::string& name : order) {
    nlohmann::json figures = to_json(counters.at(name).figures());
    const nlohmann::json* kept = previous.contains("runs") && previous["runs"].contains(name) ? &previous["runs"][name] : nullptr;
    if (!safety) figures["inside_flight_field"] = nullptr;
    for (const char* key : unrecorded) figures[key] = nullptr;
    if (!reader.has_axis_reseat()) {
      for (const char* key : {"axis_reseated_steps", "max_axis_reseat_rad"}) figures[key] = nullptr;
    }
    if (kept) {
      for (const auto& [key, value] : kept->items()) {
        if (!figures.contains(key) || figures[key].is_null()) figures[key] = value;
      }
    }
    for (const auto& [key, value] : figures.items()) {
      if (value.is_null()) rebuilt.missing.push_back("runs." + name + "." + key);
    }
    summary["runs"][name] = figures;
  }

  for (const char* key : {"reconstruction", "operator_visits"}) {
    if (previous.contains(key)) summary[key] = previous[key];
  }
  const bool reconstruction_enabled =
      previous.contains("parameters") && previous["parameters"].value(nlohmann::json::json_pointer("/reconstruction/enabled"), false);
  if (reconstruction_enabled && !summary.contains("reconstruction") && order.size() == 1) {
    rebuilt.missing.push_back("reconstruction (the run ended before its final evaluation)");
  }
  if (const std::filesystem::path visits = run_dir / "operator_visits.csv"; std::filesystem::exists(visits)) {
    const Lines rows = read_lines(visits);
    summary["operator_visits"] = rows.lines.empty() ? 0 : rows.lines.size() - 1;
    from.push_back("operator_visits.csv");
  }

  summary["rebuilt"] = {{"from", from}, {"missing", rebuilt.missing}, {"notes", rebuilt.notes}};
  rebuilt.summary = std::move(summary);
  return rebuilt;
}

std::vector<std::string> repair_recordings(const std::filesystem::path& run_dir, const nlohmann::json& summary) {
  // A variant killed before its first row reached the time series has a recording all the same.
  std::set<std::string> run_names;
  if (summary.contains("runs")) {
    for (const auto& [name, figures] : summary["runs"].items()) run_names.insert(name);
  }
  const nlohmann::json::json_pointer variants("/parameters/scenario/variants");
  if (summary.contains(variants) && summary[variants].is_array()) {
    for (const nlohmann::json& name : summary[variants]) {
      if (name.is_string()) run_names.insert(name.get<std::string>());
    }
  }
  std::vector<std::filesystem::path> recordings{run_dir / "recording.mcap"};
  for (const std::string& name : run_names) recordings.push_back(run_dir / name / "recording.mcap");
  std::vector<std::string> lines;
  for (const std::filesystem::path& recording : recordings) {
    if (!std::filesystem::exists(recording)) continue;
    const std::string name = std::filesystem::relative(recording, run_dir).string();
    try {
      if (io::read_mcap(recording).finished) continue;
      // Recovered beside it first, so that a crash here leaves the cut file as it was.
      std::filesystem::path recovered = recording, cut = recording;
      recovered += ".recovered";
      cut += ".cut";
      const io::McapContents kept = io::recover_mcap(recording, recovered);
      std::filesystem::rename(recording, cut);
      std::filesystem::rename(recovered, recording);
      lines.push_back(name + ": cut (" + kept.damage + "); its " + std::to_string(kept.chunks) + " complete chunks (" +
                      std::to_string(kept.messages.size()) + " messages) rewritten as a finished file, the cut file kept as " +
                      name + ".cut");
    } catch (const std::runtime_error& error) {
      lines.push_back(name + ": not readable, left as it is (" + error.what() + ")");
    }
  }
  return lines;
}

}  // namespace stealthcov::run
