// The experiment's report: summary.json with every run and the mean ± sd per operator model, and
// report.html with its tables and figures; with conditions, one such report per condition and the
// comparison of their final models.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <optional>
#include <sstream>

#include "stealthcov/run/experiment.hpp"
#include "stealthcov/run/experiment_cells.hpp"
#include "stealthcov/io/svg_plot.hpp"
#include "stealthcov/recon/metrics.hpp"

namespace stealthcov::run {
namespace {

// A metric of a finished run, by name.
struct Metric {
  const char* key;
  const char* label;
  double (*of)(const recon::ReconMetrics&);
};
const Metric kMetrics[] = {
    {"accuracy_mm", "accuracy [mm]", [](const recon::ReconMetrics& m) { return 1e3 * m.accuracy; }},
    {"completeness_mm", "completeness [mm]", [](const recon::ReconMetrics& m) { return 1e3 * m.completeness; }},
    {"chamfer_mm", "Chamfer [mm]", [](const recon::ReconMetrics& m) { return 1e3 * m.chamfer; }},
    {"precision_5cm", "precision@5cm", [](const recon::ReconMetrics& m) { return m.at_5cm.precision; }},
    {"recall_5cm", "recall@5cm", [](const recon::ReconMetrics& m) { return m.at_5cm.recall; }},
    {"f_score_5cm", "F@5cm", [](const recon::ReconMetrics& m) { return m.at_5cm.fscore; }},
    {"f_score_2cm", "F@2cm", [](const recon::ReconMetrics& m) { return m.at_2cm.fscore; }},
    {"floater_area_m2", "floaters [m²]", [](const recon::ReconMetrics& m) { return m.floaters.floater_area_m2; }},
    {"floater_fraction", "floater fraction", [](const recon::ReconMetrics& m) { return m.floaters.floater_fraction; }},
};

struct ObjectMetric {
  const char* key;
  const char* label;
  double (*of)(const recon::ObjectMetrics&);
};
double object_f5(const recon::ObjectMetrics& o) {
  const double sum = o.precision_5cm + o.recall_5cm;
  return sum > 0 ? 2 * o.precision_5cm * o.recall_5cm / sum : 0.0;
}
// Fractions over no samples are undefined here (NaN, shown as –), e.g. the recall of an object no
// camera in the flight field can see.
double over_model(const recon::ObjectMetrics& o, double value) { return o.model_samples ? value : NAN; }
double over_truth(const recon::ObjectMetrics& o, double value) { return o.gt_samples ? value : NAN; }
const ObjectMetric kObjectMetrics[] = {
    {"accuracy_mm", "accuracy [mm]", [](const recon::ObjectMetrics& o) { return 1e3 * o.accuracy; }},
    {"completeness_mm", "completeness [mm]", [](const recon::ObjectMetrics& o) { return 1e3 * o.completeness; }},
    {"precision_5cm", "precision@5cm", [](const recon::ObjectMetrics& o) { return over_model(o, o.precision_5cm); }},
    {"recall_5cm", "recall@5cm", [](const recon::ObjectMetrics& o) { return over_truth(o, o.recall_5cm); }},
    {"f_score_5cm", "F@5cm", [](const recon::ObjectMetrics& o) { return over_truth(o, over_model(o, object_f5(o))); }},
};

struct RegionMetric {
  const char* key;
  const char* label;
  double (*of)(const recon::RegionMetrics&);
};
const RegionMetric kRegionMetrics[] = {
    {"recall_5cm", "recall@5cm",
     [](const recon::RegionMetrics& r) { return r.gt_samples ? r.recall_5cm : NAN; }},
    {"model_area_m2", "model area [m²]", [](const recon::RegionMetrics& r) { return r.floaters.model_area_m2; }},
    {"floater_area_m2", "floaters [m²]", [](const recon::RegionMetrics& r) { return r.floaters.floater_area_m2; }},
    {"floater_fraction", "floater fraction",
     [](const recon::RegionMetrics& r) { return r.floaters.model_area_m2 > 0 ? r.floaters.floater_fraction : NAN; }},
};

// A metric over the seeds of one operator: the finite values' mean, sample sd and range.
struct SeedStats {
  double mean = NAN, sd = NAN, min = NAN, max = NAN;
  std::size_t n = 0;
};

SeedStats seed_stats(const std::vector<double>& values) {
  SeedStats stats;
  double sum = 0;
  for (double v : values) {
    if (std::isfinite(v)) {
      sum += v;
      stats.min = stats.n ? std::min(stats.min, v) : v;
      stats.max = stats.n ? std::max(stats.max, v) : v;
      ++stats.n;
    }
  }
  if (stats.n == 0) return stats;
  stats.mean = sum / double(stats.n);
  if (stats.n > 1) {
    double squares = 0;
    for (double v : values) if (std::isfinite(v)) squares += (v - stats.mean) * (v - stats.mean);
    stats.sd = std::sqrt(squares / double(stats.n - 1));
  }
  return stats;
}

nlohmann::json to_json(const SeedStats& s) {
  return {{"mean", s.mean}, {"sd", s.sd}, {"min", s.min}, {"max", s.max}, {"n", s.n}};  // NaN becomes null
}

std::string format(const SeedStats& s, int precision) {
  if (s.n == 0) return "–";
  std::ostringstream out;
  out << std::fixed << std::setprecision(precision) << s.mean;
  if (s.n > 1) out << " ± " << std::setprecision(precision) << s.sd;
  return out.str();
}

// The mean, and below it the range where there are several seeds.
std::string format_range(const SeedStats& s, int precision) {
  if (s.n == 0) return "–";
  std::ostringstream out;
  out << std::fixed << std::setprecision(precision) << s.mean;
  if (s.n > 1) out << "<br><small>" << s.min << " – " << s.max << "</small>";
  return out.str();
}

int precision_of(const std::string& key) { return key.find("_mm") != std::string::npos ? 2 : 4; }

std::string escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string heat_color(double fraction) {
  const Eigen::Vector3f c = recon::heat_color(fraction);
  std::ostringstream out;
  out << "rgb(" << std::lround(255 * c.x()) << ',' << std::lround(255 * c.y()) << ',' << std::lround(255 * c.z()) << ')';
  return out.str();
}

// The colour scale of the error pictures: 0 to 5 cm, red beyond.
std::string error_scale_svg() {
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"360\" height=\"40\" font-family=\"sans-serif\" "
         "font-size=\"12\">";
  for (int k = 0; k < 50; ++k) {
    svg << "<rect x=\"" << 30 + 6 * k << "\" y=\"4\" width=\"6.3\" height=\"14\" fill=\"" << heat_color((k + 0.5) / 50.0)
        << "\"/>";
  }
  svg << "<text x=\"30\" y=\"34\">0</text><text x=\"165\" y=\"34\">2.5 cm</text>"
         "<text x=\"300\" y=\"34\">≥ 5 cm</text></svg>";
  return svg.str();
}

// φ on x–y as coloured cells (x right, y up) with the average pose as an arrow and a colour bar.
std::string heatmap_svg(const ImportanceSnapshot& snapshot, double lo, double hi, const std::string& title) {
  const core::PlanarImportance& map = snapshot.importance;
  constexpr double kPlot = 300.0, kMargin = 30.0, kBar = 14.0;
  const double scale = kPlot / (std::max(map.nx, map.ny) * map.cell_size);  // px per metre
  const double width = map.nx * map.cell_size * scale, height = map.ny * map.cell_size * scale;
  const auto px = [&](double x) { return kMargin + (x - map.origin.x()) * scale; };
  const auto py = [&](double y) { return kMargin + height - (y - map.origin.y()) * scale; };
  std::ostringstream svg;
  svg << std::fixed << std::setprecision(1);
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width + 2 * kMargin + 60 << "\" height=\""
      << height + 2 * kMargin << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  svg << "<text x=\"" << kMargin << "\" y=\"18\">" << escape(title) << "</text>\n";
  const double cell = map.cell_size * scale;
  for (int iy = 0; iy < map.ny; ++iy) {
    for (int ix = 0; ix < map.nx; ++ix) {
      const double value = map.values[static_cast<std::size_t>(iy) * map.nx + ix];
      svg << "<rect class=\"cell\" x=\"" << px(map.origin.x() + ix * map.cell_size) << "\" y=\""
          << py(map.origin.y() + (iy + 1) * map.cell_size) << "\" width=\"" << cell + 0.3 << "\" height=\""
          << cell + 0.3 << "\" fill=\"" << heat_color(hi > lo ? (value - lo) / (hi - lo) : 0.5) << "\"/>\n";
    }
  }
  const Vector2 start = snapshot.average_position.head<2>();
  const Vector2 horizontal = snapshot.average_axis.head<2>();
  svg << "<circle class=\"average-pose\" cx=\"" << px(start.x()) << "\" cy=\"" << py(start.y()) << "\" r=\"4\" fill=\"black\"/>\n";
  if (horizontal.norm() > 1e-6) {
    const Vector2 end = start + 1.0 * horizontal.normalized();
    svg << "<line class=\"average-axis\" x1=\"" << px(start.x()) << "\" y1=\"" << py(start.y()) << "\" x2=\""
        << px(end.x()) << "\" y2=\"" << py(end.y()) << "\" stroke=\"black\" stroke-width=\"3\"/>\n";
    const Vector2 back = -0.25 * horizontal.normalized();
    const Vector2 side(-back.y(), back.x());
    for (const Vector2& wing : {Vector2(end + back + 0.6 * side), Vector2(end + back - 0.6 * side)}) {
      svg << "<line x1=\"" << px(end.x()) << "\" y1=\"" << py(end.y()) << "\" x2=\"" << px(wing.x())
          << "\" y2=\"" << py(wing.y()) << "\" stroke=\"black\" stroke-width=\"3\"/>\n";
    }
  }
  const double bar_x = kMargin + width + 12;
  for (int k = 0; k < 50; ++k) {
    svg << "<rect x=\"" << bar_x << "\" y=\"" << kMargin + height * (1 - (k + 1) / 50.0) << "\" width=\"" << kBar
        << "\" height=\"" << height / 50.0 + 0.3 << "\" fill=\"" << heat_color((k + 0.5) / 50.0) << "\"/>\n";
  }
  svg << std::setprecision(3);
  svg << "<text x=\"" << bar_x + kBar + 3 << "\" y=\"" << kMargin + 10 << "\">" << hi << "</text>\n";
  svg << "<text x=\"" << bar_x + kBar + 3 << "\" y=\"" << kMargin + height << "\">" << lo << "</text>\n";
  svg << "</svg>\n";
  return svg.str();
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream file(path);
  if (!file) throw std::runtime_error(path.string() + ": cannot open for writing");
  file << text;
  file.close();
  if (!file) throw std::runtime_error(path.string() + ": write failed");
}

const recon::ReconMetrics* final_metrics(const ExperimentRun& run) {
  const auto& history = run.reconstruction_history;
  return history.empty() ? nullptr : &history.back().metrics;
}

std::string time_label(double t) {
  std::ostringstream out;
  out << std::setw(4) << std::setfill('0') << std::lround(t);
  return out.str();
}

// The opening of a report page, up to its body.
std::string page_head(const std::string& title) {
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + escape(title) +
         "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1400px}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
         "th:first-child,td:first-child{text-align:left}.row{display:flex;flex-wrap:wrap;gap:8px}"
         ".row img{max-width:32%}</style></head><body>\n";
}

std::string missing_paragraph(const std::vector<std::string>& missing) {
  if (missing.empty()) return "";
  std::string text = "<p id=\"missing\">Not finished, so left out: ";
  for (std::size_t k = 0; k < missing.size(); ++k) text += (k ? ", " : "") + escape(missing[k]);
  return text + ".</p>\n";
}

// Operator → metric key → its statistics over seeds.
using OperatorStats = std::map<std::string, std::map<std::string, SeedStats>>;

struct ConditionReport {
  ExperimentReport report;
  OperatorStats overall;  // of the final models, every metric of kMetrics
};

// The report of one condition (of the whole experiment where it has no conditions) in out_dir.
ConditionReport write_condition_report(const std::filesystem::path& out_dir, const ExperimentDescription& experiment) {
  ConditionReport result;
  ExperimentReport& report = result.report;
  for (const ExperimentDescription::Cell& cell : experiment.cells) {
    if (std::optional<ExperimentRun> run = read_finished_cell(out_dir, cell)) {
      report.runs.push_back(std::move(*run));
    } else {
      report.missing.push_back(cell.name);
    }
  }
  const std::vector<ExperimentRun>& runs = report.runs;
  const std::vector<std::string>& operator_names = experiment.operators;
  std::vector<std::string> object_names, region_names;
  for (const ExperimentRun& run : runs) {
    if (const recon::ReconMetrics* m = final_metrics(run); m && object_names.empty()) {
      for (const recon::ObjectMetrics& o : m->objects) object_names.push_back(o.name);
      for (const recon::RegionMetrics& r : m->regions) region_names.push_back(r.name);
    }
  }

  // Mean ± sd over seeds, per operator: overall and per object.
  OperatorStats& overall = result.overall;
  std::map<std::string, std::map<std::string, std::map<std::string, SeedStats>>> per_object, per_region;
  for (const std::string& op : operator_names) {
    for (const Metric& metric : kMetrics) {
      std::vector<double> values;
      for (const ExperimentRun& run : runs) {
        if (const recon::ReconMetrics* m = final_metrics(run); run.operator_name == op && m) values.push_back(metric.of(*m));
      }
      overall[op][metric.key] = seed_stats(values);
    }
    for (std::size_t o = 0; o < object_names.size(); ++o) {
      for (const ObjectMetric& metric : kObjectMetrics) {
        std::vector<double> values;
        for (const ExperimentRun& run : runs) {
          const recon::ReconMetrics* m = final_metrics(run);
          if (run.operator_name == op && m && o < m->objects.size()) values.push_back(metric.of(m->objects[o]));
        }
        per_object[op][object_names[o]][metric.key] = seed_stats(values);
      }
    }
    for (std::size_t r = 0; r < region_names.size(); ++r) {
      for (const RegionMetric& metric : kRegionMetrics) {
        std::vector<double> values;
        for (const ExperimentRun& run : runs) {
          const recon::ReconMetrics* m = final_metrics(run);
          if (run.operator_name == op && m && r < m->regions.size()) values.push_back(metric.of(m->regions[r]));
        }
        per_region[op][region_names[r]][metric.key] = seed_stats(values);
      }
    }
  }

  nlohmann::json summary = experiment.header;
  summary["runs"] = nlohmann::json::object();
  for (const ExperimentRun& run : runs) summary["runs"][run.name] = run.entry;
  summary["missing_runs"] = report.missing;
  for (const std::string& op : operator_names) {
    for (const auto& [key, stats] : overall[op]) summary["aggregate"][op][key] = to_json(stats);
    for (const auto& [object, metrics] : per_object[op]) {
      for (const auto& [key, stats] : metrics) summary["aggregate_per_object"][op][object][key] = to_json(stats);
    }
    for (const auto& [region, metrics] : per_region[op]) {
      for (const auto& [key, stats] : metrics) summary["aggregate_per_region"][op][region][key] = to_json(stats);
    }
  }
  io::write_json(out_dir / "summary.json", summary);

  // J(t) and F@5cm(t), one series per run.
  io::Figure cost_figure{.title = experiment.name + ": coverage cost J(t)"};
  io::Panel cost_panel{.title = "", .x_label = "t [s]", .y_label = "J"};
  io::Figure fscore_figure{.title = experiment.name + ": F-score at 5 cm over time"};
  io::Panel fscore_panel{.title = "", .x_label = "t [s]", .y_label = "F@5cm"};
  // One colour per operator model in every figure.
  const auto color_of = [&operator_names](const std::string& op) {
    const char* palette[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"};
    return std::string(palette[(std::find(operator_names.begin(), operator_names.end(), op) - operator_names.begin()) % 6]);
  };
  for (const ExperimentRun& run : runs) {
    const std::string color = color_of(run.operator_name);
    cost_panel.series.push_back({.label = run.name, .x = run.trace.t, .y = run.trace.J, .color = color});
    io::Series fscore{.label = run.name, .color = color, .markers = true};
    for (const recon::ReconstructionSample& s : run.reconstruction_history) {
      fscore.x.push_back(s.time);
      fscore.y.push_back(s.metrics.at_5cm.fscore);
    }
    fscore_panel.series.push_back(std::move(fscore));
  }
  cost_figure.panels.push_back(std::move(cost_panel));
  fscore_figure.panels.push_back(std::move(fscore_panel));
  io::write_svg(out_dir / "cost.svg", cost_figure);
  io::write_svg(out_dir / "fscore.svg", fscore_figure);

  // The first seed's run of each operator: φ maps, paths, pictures.
  std::vector<const ExperimentRun*> shown;
  for (const std::string& op : operator_names) {
    for (const ExperimentRun& run : runs) {
      if (run.operator_name == op) {
        shown.push_back(&run);
        break;
      }
    }
  }
  double lo = INFINITY, hi = -INFINITY;
  for (const ExperimentRun* run : shown) {
    for (const ImportanceSnapshot& s : run->snapshots) {
      for (float v : s.importance.values) {
        lo = std::min(lo, double(v));
        hi = std::max(hi, double(v));
      }
    }
  }
  std::ostringstream maps_html;
  for (const ExperimentRun* run : shown) {
    maps_html << "<h3>" << escape(run->name) << "</h3>\n<div class=\"row\">\n";
    for (const ImportanceSnapshot& s : run->snapshots) {
      const std::string file = "importance_" + run->name + "_t" + time_label(s.time) + ".svg";
      write_text(out_dir / file, heatmap_svg(s, lo, hi, run->name + ", t = " + time_label(s.time) + " s"));
      maps_html << "<img src=\"" << escape(file) << "\" alt=\"phi at " << s.time << " s\">\n";
    }
    maps_html << "</div>\n";
  }

  const Vector3& flight_lo = experiment.flight_lo;
  const Vector3& flight_hi = experiment.flight_hi;
  io::Figure path_figure{.title = experiment.name + ": virtual drone path over the room (x–y)"};
  io::Panel path_panel{.title = "", .x_label = "x [m]", .y_label = "y [m]", .equal_aspect = true};
  path_panel.series.push_back({.label = "flight field P",
                               .x = {flight_lo.x(), flight_hi.x(), flight_hi.x(), flight_lo.x(), flight_lo.x()},
                               .y = {flight_lo.y(), flight_lo.y(), flight_hi.y(), flight_hi.y(), flight_lo.y()},
                               .color = "#999999", .dashed = true});
  for (const ExperimentRun* run : shown) {
    path_panel.series.push_back({.label = run->name, .x = run->trace.pv_x, .y = run->trace.pv_y,
                                 .color = color_of(run->operator_name)});
  }
  path_figure.panels.push_back(std::move(path_panel));
  io::write_svg(out_dir / "virtual_path.svg", path_figure);

  std::ostringstream html;
  html << page_head(experiment.name + " report");
  html << "<h1>" << escape(experiment.name) << ": operator models</h1>\n<p>" << runs.size() << " runs: operators ";
  for (std::size_t k = 0; k < operator_names.size(); ++k) html << (k ? ", " : "") << escape(operator_names[k]);
  html << "; seeds";
  for (int seed : experiment.seeds) html << ' ' << seed;
  html << "; " << experiment.duration << " s each. Metrics are of the final model against the observable ground truth; "
          "mean ± sample sd over seeds.</p>\n";
  html << missing_paragraph(report.missing);

  html << "<h2>Final model</h2>\n<table id=\"overall\"><tr><th>operator</th>";
  for (const Metric& metric : kMetrics) html << "<th>" << metric.label << "</th>";
  html << "</tr>\n";
  for (const std::string& op : operator_names) {
    html << "<tr><td>" << escape(op) << "</td>";
    for (const Metric& metric : kMetrics) html << "<td>" << format(overall[op][metric.key], precision_of(metric.key)) << "</td>";
    html << "</tr>\n";
  }
  html << "</table>\n<h2>Per object</h2>\n<table id=\"per-object\"><tr><th>object</th><th>operator</th>";
  for (const ObjectMetric& metric : kObjectMetrics) html << "<th>" << metric.label << "</th>";
  html << "</tr>\n";
  for (const std::string& object : object_names) {
    for (const std::string& op : operator_names) {
      html << "<tr><td>" << escape(object) << "</td><td>" << escape(op) << "</td>";
      for (const ObjectMetric& metric : kObjectMetrics) {
        html << "<td>" << format(per_object[op][object][metric.key], precision_of(metric.key)) << "</td>";
      }
      html << "</tr>\n";
    }
  }
  html << "</table>\n";
  if (!region_names.empty()) {
    html << "<h2>Per region</h2>\n<p>The air over an object (regions of the scene file): recall@5cm of the "
            "ground truth in it, and the model area in it farther than 5 cm from every true surface (floaters).</p>\n"
            "<table id=\"per-region\"><tr><th>region</th><th>operator</th>";
    for (const RegionMetric& metric : kRegionMetrics) html << "<th>" << metric.label << "</th>";
    html << "</tr>\n";
    for (const std::string& region : region_names) {
      for (const std::string& op : operator_names) {
        html << "<tr><td>" << escape(region) << "</td><td>" << escape(op) << "</td>";
        for (const RegionMetric& metric : kRegionMetrics) {
          html << "<td>" << format(per_region[op][region][metric.key], 4) << "</td>";
        }
        html << "</tr>\n";
      }
    }
    html << "</table>\n";
  }
  html << "<h2>Every run</h2>\n<table id=\"runs\"><tr><th>run</th><th>F@5cm</th><th>F@2cm</th>"
          "<th>final J</th><th>max ‖p̄−p̄_v‖ [m]</th><th>patches visited</th><th>wall [s]</th></tr>\n";
  for (const ExperimentRun& run : runs) {
    const recon::ReconMetrics* m = final_metrics(run);
    html << "<tr><td><a href=\"" << escape(run.name) << "/summary.json\">" << escape(run.name) << "</a></td><td>"
         << (m ? std::to_string(m->at_5cm.fscore) : "–") << "</td><td>" << (m ? std::to_string(m->at_2cm.fscore) : "–")
         << "</td><td>" << run.entry.at("final_J").get<double>() << "</td><td>"
         << run.entry.at("max_pos_dev_m").get<double>() << "</td><td>"
         << run.entry.at("operator_visits").get<std::size_t>() << "</td><td>" << run.entry.at("wall_s").get<double>()
         << "</td></tr>\n";
  }
  html << "</table>\n<h2>Over time</h2>\n<div class=\"row\"><img src=\"cost.svg\" alt=\"J(t)\">"
          "<img src=\"fscore.svg\" alt=\"F@5cm(t)\"></div>\n";
  html << "<h2>Importance φ on the x–y plane (mean over z and directions; red high, blue low; arrow: average pose)</h2>\n"
       << maps_html.str();
  html << "<h2>Virtual drone path</h2>\n<img src=\"virtual_path.svg\" alt=\"virtual drone path\">\n";
  html << "<h2>Final models and the ground truth (same viewpoints)</h2>\n<h3>ground truth</h3>\n<div class=\"row\">";
  const std::string first_dir = runs.empty() ? std::string() : runs.front().name;
  for (int k = 0; k < 3; ++k) html << "<img src=\"" << escape(first_dir) << "/scene_view" << k << ".png\" alt=\"scene\">";
  html << "</div>\n";
  for (const ExperimentRun* run : shown) {
    html << "<h3>" << escape(run->name) << "</h3>\n<div class=\"row\">";
    for (int k = 0; k < 3; ++k) html << "<img src=\"" << escape(run->name) << "/model_view" << k << ".png\" alt=\"model\">";
    html << "</div>\n";
  }
  html << "<h2>Distance to the truth (the paper's Fig. 9, measured)</h2>\n<p>Each final model coloured by the "
          "distance of its surface to the ground truth (floaters red), and the ground truth coloured by its distance "
          "to that model (what it missed red), from the same viewpoints.</p>\n"
       << error_scale_svg() << "\n";
  for (const ExperimentRun* run : shown) {
    html << "<h3>" << escape(run->name) << ": model</h3>\n<div class=\"row\">";
    for (int k = 0; k < 3; ++k) {
      html << "<img src=\"" << escape(run->name) << "/model_error_view" << k << ".png\" alt=\"model by distance\">";
    }
    html << "</div>\n<h3>" << escape(run->name) << ": ground truth</h3>\n<div class=\"row\">";
    for (int k = 0; k < 3; ++k) {
      html << "<img src=\"" << escape(run->name) << "/scene_error_view" << k << ".png\" alt=\"truth by distance\">";
    }
    html << "</div>\n";
  }
  html << "</body></html>\n";
  write_text(out_dir / "report.html", html.str());
  return result;
}

// out_dir's summary.json and report.html of an experiment with conditions: the final models of
// every condition and operator side by side, in the statistics of the conditions' own reports.
void write_comparison(const std::filesystem::path& out_dir, const ExperimentDescription& experiment,
                      const std::vector<ConditionReport>& conditions, const std::vector<std::string>& missing) {
  std::vector<const Metric*> compared;
  for (const char* key : {"f_score_5cm", "accuracy_mm", "completeness_mm"}) {
    for (const Metric& metric : kMetrics) {
      if (std::string(metric.key) == key) compared.push_back(&metric);
    }
  }
  const auto runs_of = [](const ConditionReport& condition, const std::string& op) {
    return std::count_if(condition.report.runs.begin(), condition.report.runs.end(),
                         [&op](const ExperimentRun& run) { return run.operator_name == op; });
  };
  const auto stats_of = [](const OperatorStats& overall, const std::string& op, const std::string& key) {
    const auto of_operator = overall.find(op);
    if (of_operator == overall.end()) return SeedStats{};
    const auto found = of_operator->second.find(key);
    return found == of_operator->second.end() ? SeedStats{} : found->second;
  };

  nlohmann::json summary = experiment.header;
  summary["conditions"] = experiment.conditions;
  summary["operators"] = experiment.operators;
  summary["seeds"] = experiment.seeds;
  summary["missing_runs"] = missing;
  summary["comparison"] = nlohmann::json::object();
  for (std::size_t c = 0; c < experiment.conditions.size(); ++c) {
    for (const std::string& op : experiment.operators) {
      nlohmann::json& entry = summary["comparison"][experiment.conditions[c]][op];
      entry["runs"] = runs_of(conditions[c], op);
      for (const Metric* metric : compared) entry[metric->key] = to_json(stats_of(conditions[c].overall, op, metric->key));
    }
  }
  io::write_json(out_dir / "summary.json", summary);

  std::ostringstream html;
  html << page_head(experiment.name + " conditions");
  html << "<h1>" << escape(experiment.name) << ": reconstruction conditions</h1>\n<p>Conditions ";
  for (std::size_t c = 0; c < experiment.conditions.size(); ++c) {
    html << (c ? ", " : "") << "<a href=\"" << escape(experiment.conditions[c]) << "/report.html\">"
         << escape(experiment.conditions[c]) << "</a>";
  }
  html << " (each its own report); operators ";
  for (std::size_t k = 0; k < experiment.operators.size(); ++k) html << (k ? ", " : "") << escape(experiment.operators[k]);
  html << "; seeds";
  for (int seed : experiment.seeds) html << ' ' << seed;
  html << "; " << experiment.duration << " s each. Metrics are of the final model against the observable ground "
          "truth: the mean over seeds, below it their range (least – greatest).</p>\n";
  html << missing_paragraph(missing);
  html << "<table id=\"comparison\"><tr><th>condition</th><th>operator</th><th>runs</th>";
  for (const Metric* metric : compared) html << "<th>" << metric->label << "</th>";
  html << "</tr>\n";
  for (std::size_t c = 0; c < experiment.conditions.size(); ++c) {
    for (const std::string& op : experiment.operators) {
      html << "<tr><td>" << escape(experiment.conditions[c]) << "</td><td>" << escape(op) << "</td><td>"
           << runs_of(conditions[c], op) << "</td>";
      for (const Metric* metric : compared) {
        html << "<td>" << format_range(stats_of(conditions[c].overall, op, metric->key), precision_of(metric->key))
             << "</td>";
      }
      html << "</tr>\n";
    }
  }
  html << "</table>\n</body></html>\n";
  write_text(out_dir / "report.html", html.str());
}

}  // namespace

ExperimentReport write_experiment_report(const std::filesystem::path& out_dir) {
  const ExperimentDescription experiment = read_experiment_description(out_dir);
  if (experiment.conditions.empty()) return write_condition_report(out_dir, experiment).report;
  std::vector<ConditionReport> conditions;
  ExperimentReport merged;
  for (const std::string& condition : experiment.conditions) {
    const std::filesystem::path condition_dir = out_dir / condition;
    conditions.push_back(write_condition_report(condition_dir, read_experiment_description(condition_dir)));
    for (ExperimentRun run : conditions.back().report.runs) {
      run.name = condition + "/" + run.name;
      merged.runs.push_back(std::move(run));
    }
    for (const std::string& name : conditions.back().report.missing) merged.missing.push_back(condition + "/" + name);
  }
  write_comparison(out_dir, experiment, conditions, merged.missing);
  return merged;
}

}  // namespace stealthcov::run
