#pragma once
// A small, dependency-free SVG line-plot writer for run reports: stacked panels with nice ticks,
// log y axes, equal-aspect path plots, legends, and per-pixel-column decimation of long series.
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace stealthcov::io {

// One curve. Points are (x[i], y[i]) for i < min(x.size(), y.size()); a point with a non-finite
// coordinate (or a coordinate <= 0 on a log axis) is not plotted and splits the curve into segments. An
// isolated plottable point between two such gaps is drawn as a dot.
struct Series {
  std::string label;  // empty: no legend entry
  std::vector<double> x, y;
  std::string color;  // any SVG colour; empty: from a colour-blind-safe palette by series index
  bool dashed = false;
  bool markers = false;  // a small circle at each point (meant for few points, e.g. start/end)
  bool line = true;      // false with markers: markers only
};

struct Panel {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  bool legend_top_left = false;  // the legend's corner; top right by default
  // Same data units per pixel on x and y; the range of one axis is widened (about its centre) to
  // achieve it, so explicit ranges act as the minimum visible region. Ignored on a log axis.
  bool equal_aspect = false;
  // Explicit axis ranges (lo < hi, and lo > 0 for a log axis); otherwise, or when invalid,
  // automatic: the data range widened to the enclosing ticks.
  std::optional<std::pair<double, double>> x_range, y_range;
  std::vector<Series> series;
};

struct Figure {
  std::string title;
  int width = 800;         // px, at least 200
  int panel_height = 360;  // px per panel, at least 120; panels are stacked vertically
  std::vector<Panel> panels;
};

// The figure as a standalone SVG document. Elements tests and tools can rely on: each panel's
// plot area is a <rect class="plot-area">, each series is a <g class="series"> holding one
// <polyline> per segment (pixel coordinates rounded to 0.1 px, at most four points per pixel
// column and segment: first, minimum, maximum, last), dots as <circle>, and markers in a
// <g class="markers">.
std::string render_svg(const Figure& figure);

// Writes render_svg(figure) to path; throws std::runtime_error naming the path on failure.
void write_svg(const std::filesystem::path& path, const Figure& figure);

// Ticks at multiples of a 1, 2 or 5 × 10^k step, about target_count intervals, the first at or
// below lo and the last at or above hi. A degenerate range (lo == hi) is widened around the value
// first; non-finite input gives no ticks.
std::vector<double> nice_ticks(double lo, double hi, int target_count);

// Decades 10^k, k a multiple of a 1, 2, 5, 10, 20, ... step, at most about target_count
// intervals, covering [lo, hi] with at least two ticks. Needs 0 < lo <= hi, else no ticks.
std::vector<double> log_ticks(double lo, double hi, int target_count);

// Labels for evenly spaced linear ticks: as many decimals as the step needs, so rounding noise
// never shows ("0.3", not "0.30000000000000004"); scientific ("2.5e-9") when the largest
// magnitude is below 1e-3 or at least 1e6.
std::vector<std::string> tick_labels(const std::vector<double>& ticks);

}  // namespace stealthcov::io
