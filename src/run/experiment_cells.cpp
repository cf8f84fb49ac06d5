#include "stealthcov/run/experiment_cells.hpp"

#include <unistd.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "stealthcov/io/record_file.hpp"

namespace stealthcov::run {
namespace {

namespace fs = std::filesystem;

nlohmann::json read_json_file(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the file");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& error) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + error.what());
  }
}

// to_json writes NaN (an undefined mean) as null.
double number(const nlohmann::json& value) { return value.is_null() ? NAN : value.get<double>(); }

nlohmann::json vector_json(const auto& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Index k = 0; k < v.size(); ++k) out.push_back(v[k]);
  return out;
}

template <int N>
Eigen::Matrix<double, N, 1> vector_of(const nlohmann::json& json) {
  Eigen::Matrix<double, N, 1> v;
  for (int k = 0; k < N; ++k) v[k] = json.at(k).get<double>();
  return v;
}

// The reader of what recon::to_json(ReconMetrics) writes.
recon::PrecisionRecall precision_recall_of(const nlohmann::json& json) {
  return {.precision = json.at("precision"), .recall = json.at("recall"), .fscore = json.at("fscore")};
}

recon::FloaterMetrics floaters_of(const nlohmann::json& json) {
  return {.model_area_m2 = json.at("model_area_m2"), .floater_area_m2 = json.at("floater_area_m2"),
          .floater_fraction = json.at("floater_fraction")};
}

recon::ReconMetrics metrics_of(const nlohmann::json& json) {
  recon::ReconMetrics m{.gt_samples = json.at("gt_samples"),
                        .model_samples = json.at("model_samples"),
                        .accuracy = number(json.at("accuracy")),
                        .completeness = number(json.at("completeness")),
                        .chamfer = number(json.at("chamfer")),
                        .at_5cm = precision_recall_of(json.at("at_5cm")),
                        .at_2cm = precision_recall_of(json.at("at_2cm")),
                        .floaters = floaters_of(json.at("floaters"))};
  for (const nlohmann::json& o : json.at("objects")) {
    m.objects.push_back({.name = o.at("name"),
                         .gt_samples = o.at("gt_samples"),
                         .model_samples = o.at("model_samples"),
                         .completeness = number(o.at("completeness")),
                         .accuracy = number(o.at("accuracy")),
                         .recall_5cm = o.at("recall_5cm"),
                         .recall_2cm = o.at("recall_2cm"),
                         .precision_5cm = o.at("precision_5cm"),
                         .precision_2cm = o.at("precision_2cm")});
  }
  for (const nlohmann::json& r : json.at("regions")) {
    m.regions.push_back({.name = r.at("name"), .gt_samples = r.at("gt_samples"), .recall_5cm = r.at("recall_5cm"),
                         .floaters = floaters_of(r)});
  }
  return m;
}

nlohmann::json history_json(const std::vector<recon::ReconstructionSample>& history) {
  nlohmann::json out = nlohmann::json::array();
  for (const recon::ReconstructionSample& s : history) {
    out.push_back({{"time", s.time}, {"frames", s.frames}, {"metrics", recon::to_json(s.metrics)}});
  }
  return out;
}

std::vector<recon::ReconstructionSample> history_of(const nlohmann::json& json) {
  std::vector<recon::ReconstructionSample> history;
  for (const nlohmann::json& s : json) {
    history.push_back({.time = s.at("time"), .frames = s.at("frames"), .metrics = metrics_of(s.at("metrics"))});
  }
  return history;
}

// φ's values are floats: JSON holds each as the double it converts to, which converts back exactly.
nlohmann::json snapshots_json(const std::vector<ImportanceSnapshot>& snapshots) {
  nlohmann::json out = nlohmann::json::array();
  for (const ImportanceSnapshot& s : snapshots) {
    const core::PlanarImportance& map = s.importance;
    out.push_back({{"time", s.time}, {"nx", map.nx}, {"ny", map.ny}, {"cell_size", map.cell_size},
                   {"origin", vector_json(map.origin)}, {"values", map.values},
                   {"average_position", vector_json(s.average_position)},
                   {"average_axis", vector_json(s.average_axis)}});
  }
  return out;
}

std::vector<ImportanceSnapshot> snapshots_of(const nlohmann::json& json) {
  std::vector<ImportanceSnapshot> snapshots;
  for (const nlohmann::json& s : json) {
    snapshots.push_back({.time = s.at("time"),
                         .importance = {.nx = s.at("nx"), .ny = s.at("ny"), .cell_size = s.at("cell_size"),
                                        .origin = vector_of<2>(s.at("origin")),
                                        .values = s.at("values").get<std::vector<float>>()},
                         .average_position = vector_of<3>(s.at("average_position")),
                         .average_axis = vector_of<3>(s.at("average_axis"))});
  }
  return snapshots;
}

// The trace the report draws, from timeseries.csv: its numbers are written with 17 digits, so
// they read back exactly.
RunTrace trace_of(const fs::path& csv_path) {
  std::ifstream in(csv_path);
  if (!in) throw std::runtime_error(csv_path.string() + ": cannot open the file");
  const auto fields_of = [](const std::string& line) {
    std::vector<std::string> fields;
    std::stringstream stream(line);
    for (std::string field; std::getline(stream, field, ',');) fields.push_back(field);
    return fields;
  };
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = fields_of(line);
  RunTrace trace;
  const std::pair<const char*, std::vector<double>*> columns[] = {
      {"t", &trace.t}, {"J", &trace.J}, {"pv_x", &trace.pv_x}, {"pv_y", &trace.pv_y}};
  std::vector<std::size_t> indices;
  for (const auto& [name, values] : columns) {
    const auto found = std::find(header.begin(), header.end(), name);
    if (found == header.end()) throw std::runtime_error(csv_path.string() + ": no column " + name);
    indices.push_back(static_cast<std::size_t>(found - header.begin()));
  }
  for (long row = 2; std::getline(in, line); ++row) {
    const std::vector<std::string> fields = fields_of(line);
    for (std::size_t c = 0; c < indices.size(); ++c) {
      double value = 0;
      const std::string& field = indices[c] < fields.size() ? fields[indices[c]] : std::string();
      const auto [rest, error] = std::from_chars(field.data(), field.data() + field.size(), value);
      if (field.empty() || error != std::errc() || rest != field.data() + field.size()) {
        throw std::runtime_error(csv_path.string() + ": row " + std::to_string(row) + ": column " +
                                 columns[c].first + " is not a number: '" + field + "'");
      }
      columns[c].second->push_back(value);
    }
  }
  return trace;
}

// Without conditions exactly what it was before experiment.conditions, so that such directories
// keep working.
nlohmann::json description_json(const io::ScenarioConfig& config) {
  const core::SafetyParams& flight = config.simulation.controller.safety;
  const bool has_conditions = !config.experiment.conditions.empty();
  nlohmann::json cells = nlohmann::json::array();
  for (const ExperimentCell& cell : experiment_cells(config)) {
    nlohmann::json entry{{"name", cell.name}, {"operator", io::to_string(cell.operator_kind)}, {"seed", cell.seed}};
    if (cell.condition) entry["condition"] = io::to_string(*cell.condition);
    cells.push_back(std::move(entry));
  }
  nlohmann::json operators = nlohmann::json::array();
  for (io::InputKind kind : config.experiment.operators) operators.push_back(io::to_string(kind));
  nlohmann::json description{{"header", summary_header(config)},
                             {"operators", operators},
                             {"seeds", config.experiment.seeds},
                             {"flight_field", {{"lo", vector_json(flight.flight_lo)}, {"hi", vector_json(flight.flight_hi)}}},
                             {"cells", cells}};
  if (has_conditions) {
    nlohmann::json conditions = nlohmann::json::array();
    for (recon::ReconstructionMode mode : config.experiment.conditions) conditions.push_back(io::to_string(mode));
    description["conditions"] = conditions;
  }
  return description;
}

}  // namespace

void write_experiment_description(const io::ScenarioConfig& config, const fs::path& out_dir) {
  const fs::path path = out_dir / "experiment.json";
  const nlohmann::json description = description_json(config);
  if (fs::exists(path)) {
    if (read_json_file(path) != description) {
      throw io::ConfigError(path.string() + " describes another experiment (other parameters, conditions, operators "
                            "or seeds); give this one another --out");
    }
  } else {
    // Each job its own temporary name, so that concurrent jobs never write into one file.
    fs::path temporary = path;
    temporary += "." + std::to_string(getpid());
    io::write_json(temporary, description);
    fs::rename(temporary, path);
  }
  for (recon::ReconstructionMode condition : config.experiment.conditions) {
    const fs::path condition_dir = out_dir / io::to_string(condition);
    fs::create_directories(condition_dir);
    write_experiment_description(condition_config(config, condition), condition_dir);
  }
}

ExperimentDescription read_experiment_description(const fs::path& out_dir) {
  const fs::path path = out_dir / "experiment.json";
  if (!fs::exists(path)) {
    throw io::ConfigError(path.string() + ": not found; `stealthcov run CONFIG --out " + out_dir.string() +
                          "` of an experiment writes it");
  }
  const nlohmann::json json = read_json_file(path);
  try {
    ExperimentDescription description{.header = json.at("header"),
                                      .name = json.at("header").at("scenario"),
                                      .duration = json.at("header").at("duration_s"),
                                      .operators = json.at("operators"),
                                      .seeds = json.at("seeds"),
                                      .flight_lo = vector_of<3>(json.at("flight_field").at("lo")),
                                      .flight_hi = vector_of<3>(json.at("flight_field").at("hi"))};
    description.conditions = json.value("conditions", std::vector<std::string>{});
    for (const nlohmann::json& cell : json.at("cells")) {
      description.cells.push_back({.condition = cell.value("condition", ""), .name = cell.at("name"),
                                   .operator_name = cell.at("operator"), .seed = cell.at("seed")});
    }
    return description;
  } catch (const nlohmann::json::exception& error) {
    throw io::ConfigError(path.string() + ": not an experiment description: " + error.what());
  }
}

std::optional<nlohmann::json> finished_cell_parameters(const fs::path& run_dir) {
  const fs::path path = run_dir / "summary.json";
  std::ifstream in(path);
  if (!in) return std::nullopt;
  const nlohmann::json summary = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!summary.is_object() || summary.value("finished", false) != true || !summary.contains("parameters")) {
    return std::nullopt;
  }
  return summary["parameters"];
}

void write_report_inputs(const fs::path& run_dir, const RunResult& result) {
  io::write_json(run_dir / "reconstruction_history.json", history_json(result.reconstruction_history));
  io::write_json(run_dir / "importance_snapshots.json", snapshots_json(result.snapshots));
}

std::optional<ExperimentRun> read_finished_cell(const fs::path& out_dir, const ExperimentDescription::Cell& cell) {
  const fs::path run_dir = out_dir / cell.name;
  if (!finished_cell_parameters(run_dir)) return std::nullopt;
  const nlohmann::json summary = read_json_file(run_dir / "summary.json");
  ExperimentRun run{.name = cell.name, .operator_name = cell.operator_name, .seed = cell.seed};
  const auto read_part = [&run_dir](const char* file, auto&& reader) {
    const nlohmann::json json = read_json_file(run_dir / file);
    try {
      return reader(json);
    } catch (const nlohmann::json::exception& error) {
      throw std::runtime_error((run_dir / file).string() + ": " + error.what());
    }
  };
  try {
    run.entry = summary.at("runs").at(cell.name);
    run.entry["operator"] = cell.operator_name;
    run.entry["seed"] = cell.seed;
    // A cell's summary holds only the counts its operator keeps; the experiment's entry always one.
    run.entry["operator_visits"] = summary.value("operator_visits", 0L);
    if (summary.contains("reconstruction")) run.entry["reconstruction"] = summary["reconstruction"];
  } catch (const nlohmann::json::exception& error) {
    throw std::runtime_error((run_dir / "summary.json").string() + ": " + error.what());
  }
  run.reconstruction_history = read_part("reconstruction_history.json", history_of);
  run.snapshots = read_part("importance_snapshots.json", snapshots_of);
  run.trace = trace_of(run_dir / "timeseries.csv");
  return run;
}

}  // namespace stealthcov::run
