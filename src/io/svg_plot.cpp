#include "stealthcov/io/svg_plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string_view>

namespace stealthcov::io {
namespace {

// Okabe–Ito colour-blind-safe palette; yellow last because it is faint on white.
constexpr std::array<std::string_view, 8> kPalette = {"#0072B2", "#D55E00", "#009E73", "#CC79A7",
                                                      "#E69F00", "#56B4E9", "#000000", "#F0E442"};

constexpr double kTickFont = 11;
constexpr double kLabelFont = 12;
constexpr double kPanelTitleFont = 13;
constexpr double kFigureTitleFont = 15;
constexpr double kFigureTitleHeight = 30;
constexpr double kTickLength = 5;
constexpr double kRightMargin = 20;
constexpr double kLineWidth = 1.5;
constexpr double kMarkerRadius = 3.5;
// Far-off points (explicit ranges) are clamped so coordinates stay short; the clip path hides them.
constexpr double kMaxPixel = 1e6;

struct Point {
  double x, y;
};

struct Box {
  double x = 0, y = 0, w = 0, h = 0;
  double right() const { return x + w; }
  double bottom() const { return y + h; }
};

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  std::vector<double> ticks;  // labelled
  std::vector<double> minor;  // grid lines only

  bool plottable(double v) const { return std::isfinite(v) && (!log || v > 0); }
  // Position of v along the axis, 0 at lo and 1 at hi.
  double fraction(double v) const {
    if (log) return (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
    return (v - lo) / (hi - lo);
  }
};

struct PanelLayout {
  Box plot;
  Axis x, y;
};

struct Extent {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
};

// A tick step of mantissa × 10^exponent.
struct Step {
  double mantissa;
  int exponent;
  double size() const { return mantissa * std::pow(10.0, exponent); }
  // k steps, computed so decimal steps give the nearest double (3 × 0.1 → 0.3).
  double multiple(long long k) const {
    const double m = static_cast<double>(k) * mantissa;
    return exponent >= 0 ? m * std::pow(10.0, exponent) : m / std::pow(10.0, -exponent);
  }
};

int floor_div(int a, int b) { return a / b - ((a % b != 0) && ((a < 0) != (b < 0)) ? 1 : 0); }
int ceil_div(int a, int b) { return -floor_div(-a, b); }

// Rough rendered width for layout: 0.6 em per character (UTF-8 continuation bytes not counted).
double text_width(std::string_view text, double font_size) {
  const auto chars = std::count_if(text.begin(), text.end(), [](char c) {
    return (static_cast<unsigned char>(c) & 0xC0) != 0x80;
  });
  return 0.6 * font_size * static_cast<double>(chars);
}

std::string escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        // XML 1.0 forbids control characters other than tab, newline and carriage return.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r') {
          out += ' ';
        } else {
          out += c;
        }
    }
  }
  return out;
}

// A coordinate rounded to 0.1 px, without a trailing ".0"; never "nan" or "inf".
void append_number(std::string& out, double v) {
  if (!std::isfinite(v)) v = std::isnan(v) ? 0 : std::copysign(kMaxPixel, v);
  const long long tenths = std::llround(std::clamp(v, -kMaxPixel, kMaxPixel) * 10);
  const long long magnitude = tenths < 0 ? -tenths : tenths;
  if (tenths < 0) out += '-';
  out += std::to_string(magnitude / 10);
  if (magnitude % 10 != 0) {
    out += '.';
    out += static_cast<char>('0' + magnitude % 10);
  }
}

void append_attr(std::string& out, std::string_view name, double v) {
  out += ' ';
  out += name;
  out += "=\"";
  append_number(out, v);
  out += '"';
}

void append_attr(std::string& out, std::string_view name, std::string_view v) {
  out += ' ';
  out += name;
  out += "=\"";
  out += escape(v);
  out += '"';
}

void append_line(std::string& out, double x1, double y1, double x2, double y2) {
  out += "<line";
  append_attr(out, "x1", x1);
  append_attr(out, "y1", y1);
  append_attr(out, "x2", x2);
  append_attr(out, "y2", y2);
  out += "/>\n";
}

void append_circle(std::string& out, Point p, double r) {
  out += "<circle";
  append_attr(out, "cx", p.x);
  append_attr(out, "cy", p.y);
  append_attr(out, "r", r);
  out += "/>\n";
}

// Starts a <text> tag; the caller adds attributes, then ">", the content and "</text>".
void open_text(std::string& out, double x, double y, std::string_view anchor) {
  out += "<text";
  append_attr(out, "x", x);
  append_attr(out, "y", y);
  if (!anchor.empty()) append_attr(out, "text-anchor", anchor);
}

bool valid_range(const std::optional<std::pair<double, double>>& range, bool log) {
  return range && std::isfinite(range->first) && std::isfinite(range->second) &&
         range->first < range->second && (!log || range->first > 0);
}

// The ticks that lie in the axis range, up to rounding.
std::vector<double> within(const std::vector<double>& ticks, const Axis& axis) {
  std::vector<double> kept;
  for (const double t : ticks) {
    const double f = axis.fraction(t);
    if (f >= -1e-9 && f <= 1 + 1e-9) kept.push_back(t);
  }
  return kept;
}

Axis make_linear_axis(const Extent& data, const std::optional<std::pair<double, double>>& range,
                      int target) {
  Axis axis;
  if (valid_range(range, false)) {
    axis.lo = range->first;
    axis.hi = range->second;
    axis.ticks = within(nice_ticks(axis.lo, axis.hi, target), axis);
    return axis;
  }
  axis.ticks = data.empty() ? nice_ticks(0, 1, target) : nice_ticks(data.lo, data.hi, target);
  axis.lo = axis.ticks.front();
  axis.hi = axis.ticks.back();
  return axis;
}

Axis make_log_axis(const Extent& positive_data,
                   const std::optional<std::pair<double, double>>& range, int target) {
  Axis axis;
  axis.log = true;
  std::vector<double> decades;
  if (valid_range(range, true)) {
    axis.lo = range->first;
    axis.hi = range->second;
    decades = log_ticks(axis.lo, axis.hi, target);
    axis.ticks = within(decades, axis);
  } else {
    // No positive data (e.g. a deviation that is exactly zero): an arbitrary small-values range.
    decades = positive_data.empty() ? log_ticks(1e-2, 1, target)
                                    : log_ticks(positive_data.lo, positive_data.hi, target);
    axis.lo = decades.front();
    axis.hi = decades.back();
    axis.ticks = decades;
  }
  // Intermediate 2..9 × 10^k grid lines, only when every decade is labelled and there are few.
  if (decades.size() >= 2 && decades.size() <= 7 && decades[1] / decades[0] < 11) {
    for (const double decade : decades) {
      for (int m = 2; m <= 9; ++m) {
        const double v = m * decade;
        const double f = axis.fraction(v);
        if (f > 0 && f < 1) axis.minor.push_back(v);
      }
    }
  }
  return axis;
}

// Widens the range of the axis with more pixels per unit so both axes share one scale.
void equalize(Axis& x, Axis& y, const Box& plot, int x_target, int y_target) {
  const double sx = plot.w / (x.hi - x.lo);
  const double sy = plot.h / (y.hi - y.lo);
  const bool widen_x = sx > sy;
  Axis& wide = widen_x ? x : y;
  const double half = 0.5 * (widen_x ? plot.w : plot.h) / std::min(sx, sy);
  const double centre = 0.5 * (wide.lo + wide.hi);
  wide.lo = centre - half;
  wide.hi = centre + half;
  wide.ticks = within(nice_ticks(wide.lo, wide.hi, widen_x ? x_target : y_target), wide);
}

int tick_target(double pixels, double pixels_per_tick) {
  return std::max(2, static_cast<int>(pixels / pixels_per_tick));
}

double top_margin(const Panel& panel) { return panel.title.empty() ? 14 : 32; }
double bottom_margin(const Panel& panel) { return panel.x_label.empty() ? 28 : 46; }

PanelLayout layout_panel(const Panel& panel, double top, double left, double width,
                         double height) {
  PanelLayout layout;
  layout.plot.x = left;
  layout.plot.y = top + top_margin(panel);
  layout.plot.w = std::max(20.0, width - left - kRightMargin);
  layout.plot.h = std::max(20.0, height - top_margin(panel) - bottom_margin(panel));

  Extent xs, ys;
  for (const Series& s : panel.series) {
    const std::size_t n = std::min(s.x.size(), s.y.size());
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(s.x[i]) || (panel.log_x && s.x[i] <= 0)) continue;
      xs.add(s.x[i]);
      if (std::isfinite(s.y[i]) && (!panel.log_y || s.y[i] > 0)) ys.add(s.y[i]);
    }
  }
  const int x_target = tick_target(layout.plot.w, panel.log_x ? 45 : 90);
  const int y_target = tick_target(layout.plot.h, panel.log_y ? 28 : 45);
  layout.x = panel.log_x ? make_log_axis(xs, panel.x_range, x_target)
                         : make_linear_axis(xs, panel.x_range, x_target);
  layout.y = panel.log_y ? make_log_axis(ys, panel.y_range, y_target)
                         : make_linear_axis(ys, panel.y_range, y_target);
  if (panel.equal_aspect && !panel.log_x && !panel.log_y) {
    equalize(layout.x, layout.y, layout.plot, x_target, y_target);
  }
  return layout;
}

// Tick labels of an axis; for a log axis the decimal exponents.
std::vector<std::string> axis_labels(const Axis& axis) {
  if (!axis.log) return tick_labels(axis.ticks);
  std::vector<std::string> labels;
  for (const double t : axis.ticks) {
    labels.push_back(std::to_string(static_cast<int>(std::lround(std::log10(t)))));
  }
  return labels;
}

double y_label_width(const Axis& axis, std::string_view label) {
  if (!axis.log) return text_width(label, kTickFont);
  return text_width("10", kTickFont) + text_width(label, 0.75 * kTickFont);
}

double left_margin(const std::vector<Panel>& panels, const std::vector<PanelLayout>& layouts) {
  double margin = 30;
  for (std::size_t i = 0; i < panels.size(); ++i) {
    double widest = 0;
    for (const std::string& label : axis_labels(layouts[i].y)) {
      widest = std::max(widest, y_label_width(layouts[i].y, label));
    }
    const double axis_title = panels[i].y_label.empty() ? 0 : 20;
    margin = std::max(margin, 10 + axis_title + widest + kTickLength + 4);
  }
  return margin;
}

Point to_pixel(const PanelLayout& layout, double x, double y) {
  const Box& b = layout.plot;
  return {b.x + layout.x.fraction(x) * b.w, b.bottom() - layout.y.fraction(y) * b.h};
}

// Keeps at most four points of each run of consecutive points in one pixel column: the first,
// the lowest, the highest and the last, in their original order. The drawn line then differs
// from the full one by less than a pixel.
std::vector<Point> decimate(const std::vector<Point>& points) {
  std::vector<Point> kept;
  std::size_t i = 0;
  while (i < points.size()) {
    const double column = std::floor(points[i].x);
    std::size_t last = i, low = i, high = i;
    while (last + 1 < points.size() && std::floor(points[last + 1].x) == column) {
      ++last;
      if (points[last].y < points[low].y) low = last;
      if (points[last].y > points[high].y) high = last;
    }
    const std::array<std::size_t, 4> order = {i, std::min(low, high), std::max(low, high), last};
    for (std::size_t k = 0; k < order.size(); ++k) {
      if (k == 0 || order[k] != order[k - 1]) kept.push_back(points[order[k]]);
    }
    i = last + 1;
  }
  return kept;
}

std::vector<std::vector<Point>> line_segments(const Series& s, const PanelLayout& layout) {
  std::vector<std::vector<Point>> segments;
  std::vector<Point> run;
  const auto flush = [&] {
    if (!run.empty()) segments.push_back(decimate(run));
    run.clear();
  };
  const std::size_t n = std::min(s.x.size(), s.y.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (layout.x.plottable(s.x[i]) && layout.y.plottable(s.y[i])) {
      run.push_back(to_pixel(layout, s.x[i], s.y[i]));
    } else {
      flush();
    }
  }
  flush();
  return segments;
}

std::string_view series_color(const Series& s, std::size_t index) {
  return s.color.empty() ? kPalette[index % kPalette.size()] : std::string_view(s.color);
}

void append_grid(std::string& out, const PanelLayout& layout) {
  const Box& b = layout.plot;
  const auto horizontal = [&](double v) {
    const double y = b.bottom() - layout.y.fraction(v) * b.h;
    append_line(out, b.x, y, b.right(), y);
  };
  const auto vertical = [&](double v) {
    const double x = b.x + layout.x.fraction(v) * b.w;
    append_line(out, x, b.y, x, b.bottom());
  };
  if (!layout.x.minor.empty() || !layout.y.minor.empty()) {
    out += "<g class=\"minor-grid\" stroke=\"#f0f0f0\" stroke-width=\"1\">\n";
    for (const double v : layout.x.minor) vertical(v);
    for (const double v : layout.y.minor) horizontal(v);
    out += "</g>\n";
  }
  out += "<g class=\"grid\" stroke=\"#dddddd\" stroke-width=\"1\">\n";
  for (const double v : layout.x.ticks) vertical(v);
  for (const double v : layout.y.ticks) horizontal(v);
  out += "</g>\n";
}

void append_series(std::string& out, const Series& s, std::size_t index, const PanelLayout& layout,
                   std::string_view clip_id) {
  const std::string_view color = series_color(s, index);
  const std::string clip = "url(#" + std::string(clip_id) + ")";
  if (s.line) {
    out += "<g class=\"series\" fill=\"none\"";
    append_attr(out, "stroke", color);
    append_attr(out, "stroke-width", kLineWidth);
    out += " stroke-linejoin=\"round\"";
    if (s.dashed) out += " stroke-dasharray=\"6 4\"";
    append_attr(out, "clip-path", clip);
    out += ">\n";
    for (const std::vector<Point>& segment : line_segments(s, layout)) {
      if (segment.size() == 1) {
        // An isolated point between gaps would be invisible as a polyline.
        out += "<circle";
        append_attr(out, "cx", segment[0].x);
        append_attr(out, "cy", segment[0].y);
        append_attr(out, "r", kLineWidth);
        append_attr(out, "fill", color);
        out += " stroke=\"none\"/>\n";
        continue;
      }
      out += "<polyline points=\"";
      for (std::size_t k = 0; k < segment.size(); ++k) {
        if (k > 0) out += ' ';
        append_number(out, segment[k].x);
        out += ',';
        append_number(out, segment[k].y);
      }
      out += "\"/>\n";
    }
    out += "</g>\n";
  }
  if (s.markers) {
    out += "<g class=\"markers\"";
    append_attr(out, "fill", color);
    out += " stroke=\"white\" stroke-width=\"1\"";
    append_attr(out, "clip-path", clip);
    out += ">\n";
    const std::size_t n = std::min(s.x.size(), s.y.size());
    for (std::size_t i = 0; i < n; ++i) {
      if (layout.x.plottable(s.x[i]) && layout.y.plottable(s.y[i])) {
        append_circle(out, to_pixel(layout, s.x[i], s.y[i]), kMarkerRadius);
      }
    }
    out += "</g>\n";
  }
}

void append_axes(std::string& out, const Panel& panel, const PanelLayout& layout, double top) {
  const Box& b = layout.plot;
  out += "<rect class=\"plot-area\"";
  append_attr(out, "x", b.x);
  append_attr(out, "y", b.y);
  append_attr(out, "width", b.w);
  append_attr(out, "height", b.h);
  out += " fill=\"none\" stroke=\"#333333\" stroke-width=\"1\"/>\n";

  std::vector<double> xs, ys;
  for (const double v : layout.x.ticks) xs.push_back(b.x + layout.x.fraction(v) * b.w);
  for (const double v : layout.y.ticks) ys.push_back(b.bottom() - layout.y.fraction(v) * b.h);

  out += "<g class=\"ticks\" stroke=\"#333333\" stroke-width=\"1\">\n";
  for (const double x : xs) append_line(out, x, b.bottom(), x, b.bottom() + kTickLength);
  for (const double y : ys) append_line(out, b.x - kTickLength, y, b.x, y);
  out += "</g>\n";

  out += "<g class=\"tick-labels\" fill=\"#222222\"";
  append_attr(out, "font-size", kTickFont);
  out += ">\n";
  const auto append_label = [&](const Axis& axis, const std::string& label) {
    out += '>';
    if (axis.log) {
      // 10 with a raised exponent; U+2212 is the typographic minus sign.
      const std::string exponent = label.starts_with('-') ? "&#8722;" + label.substr(1) : label;
      out += "10<tspan dy=\"-0.45em\"";
      append_attr(out, "font-size", 0.75 * kTickFont);
      out += ">" + exponent + "</tspan>";
    } else {
      out += escape(label);
    }
    out += "</text>\n";
  };
  const std::vector<std::string> x_labels = axis_labels(layout.x);
  for (std::size_t i = 0; i < xs.size(); ++i) {
    open_text(out, xs[i], b.bottom() + kTickLength + kTickFont + 2, "middle");
    append_label(layout.x, x_labels[i]);
  }
  const std::vector<std::string> y_labels = axis_labels(layout.y);
  for (std::size_t i = 0; i < ys.size(); ++i) {
    open_text(out, b.x - kTickLength - 3, ys[i] + 0.35 * kTickFont, "end");
    append_label(layout.y, y_labels[i]);
  }
  out += "</g>\n";

  const double centre_x = b.x + 0.5 * b.w;
  if (!panel.x_label.empty()) {
    open_text(out, centre_x, b.bottom() + kTickLength + kTickFont + 8 + kLabelFont, "middle");
    append_attr(out, "font-size", kLabelFont);
    out += '>' + escape(panel.x_label) + "</text>\n";
  }
  if (!panel.y_label.empty()) {
    const double x = 6 + kLabelFont;
    const double y = b.y + 0.5 * b.h;
    open_text(out, x, y, "middle");
    append_attr(out, "font-size", kLabelFont);
    out += " transform=\"rotate(-90 ";
    append_number(out, x);
    out += ' ';
    append_number(out, y);
    out += ")\">" + escape(panel.y_label) + "</text>\n";
  }
  if (!panel.title.empty()) {
    open_text(out, centre_x, top + top_margin(panel) - 10, "middle");
    append_attr(out, "font-size", kPanelTitleFont);
    out += " font-weight=\"bold\">" + escape(panel.title) + "</text>\n";
  }
}

void append_legend(std::string& out, const Panel& panel, const PanelLayout& layout) {
  std::vector<std::size_t> entries;
  double widest = 0;
  for (std::size_t i = 0; i < panel.series.size(); ++i) {
    if (panel.series[i].label.empty()) continue;
    entries.push_back(i);
    widest = std::max(widest, text_width(panel.series[i].label, kTickFont));
  }
  if (entries.empty()) return;
  constexpr double pad = 6, sample = 22, gap = 6, row = 16;
  const double w = pad + sample + gap + widest + pad;
  const double h = row * static_cast<double>(entries.size()) + 2 * pad - 4;
  const double x = panel.legend_top_left ? layout.plot.x + 8 : layout.plot.right() - 8 - w;
  const double y = layout.plot.y + 8;
  out += "<g class=\"legend\"";
  append_attr(out, "font-size", kTickFont);
  out += ">\n<rect";
  append_attr(out, "x", x);
  append_attr(out, "y", y);
  append_attr(out, "width", w);
  append_attr(out, "height", h);
  out += " rx=\"3\" fill=\"white\" fill-opacity=\"0.85\" stroke=\"#bbbbbb\"/>\n";
  for (std::size_t r = 0; r < entries.size(); ++r) {
    const Series& s = panel.series[entries[r]];
    const std::string_view color = series_color(s, entries[r]);
    const double cy = y + pad - 2 + row * (static_cast<double>(r) + 0.5);
    if (s.line) {
      out += "<line";
      append_attr(out, "x1", x + pad);
      append_attr(out, "y1", cy);
      append_attr(out, "x2", x + pad + sample);
      append_attr(out, "y2", cy);
      append_attr(out, "stroke", color);
      append_attr(out, "stroke-width", kLineWidth);
      if (s.dashed) out += " stroke-dasharray=\"6 4\"";
      out += "/>\n";
    }
    if (s.markers) {
      out += "<circle";
      append_attr(out, "cx", x + pad + 0.5 * sample);
      append_attr(out, "cy", cy);
      append_attr(out, "r", kMarkerRadius);
      append_attr(out, "fill", color);
      out += " stroke=\"white\" stroke-width=\"1\"/>\n";
    }
    open_text(out, x + pad + sample + gap, cy + 0.35 * kTickFont, "");
    out += '>' + escape(s.label) + "</text>\n";
  }
  out += "</g>\n";
}

}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target_count) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {};
  if (lo > hi) std::swap(lo, hi);
  if (lo == hi) {
    const double pad = lo != 0 ? 0.1 * std::abs(lo) : 1;
    lo -= pad;
    hi += pad;
  }
  const double span = hi - lo;
  const double raw = span / std::max(target_count, 1);
  if (!std::isfinite(span) || !(raw > 0)) return {lo, hi};
  Step step{1, static_cast<int>(std::floor(std::log10(raw)))};
  const double fraction = raw / std::pow(10.0, step.exponent);
  if (fraction >= 7) {
    ++step.exponent;
  } else if (fraction >= 3) {
    step.mantissa = 5;
  } else if (fraction >= 1.5) {
    step.mantissa = 2;
  }
  // The tolerance keeps a bound that is a multiple up to rounding from adding a whole step.
  const double first = std::floor(lo / step.size() + 1e-9);
  const double last = std::ceil(hi / step.size() - 1e-9);
  // Beyond 2^53 consecutive multiples are no longer distinct doubles.
  if (!(std::abs(first) < 1e15 && std::abs(last) < 1e15)) return {lo, hi};
  std::vector<double> ticks;
  for (auto k = static_cast<long long>(first); k <= static_cast<long long>(last); ++k) {
    ticks.push_back(step.multiple(k));
  }
  return ticks;
}

std::vector<double> log_ticks(double lo, double hi, int target_count) {
  if (!(lo > 0) || !(hi >= lo) || !std::isfinite(hi)) return {};
  // The tolerance keeps an exact power of ten, whose log10 may be off by an ulp, from widening.
  int k_lo = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  int k_hi = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  if (k_lo >= k_hi) {  // lo == hi == 10^k: a decade either side
    --k_lo;
    k_hi = k_lo + 2;
  }
  const int target = std::max(target_count, 1);
  constexpr std::array<int, 3> mantissas = {1, 2, 5};
  int step = 1, first = k_lo, last = k_hi;
  int decade = 1;
  for (std::size_t i = 0;; ++i) {
    if (i > 0 && i % 3 == 0) decade *= 10;
    step = mantissas[i % 3] * decade;
    first = floor_div(k_lo, step) * step;
    last = ceil_div(k_hi, step) * step;
    if ((last - first) / step <= target) break;
  }
  std::vector<double> ticks;
  for (int k = first; k <= last; k += step) ticks.push_back(std::pow(10.0, k));
  return ticks;
}

std::vector<std::string> tick_labels(const std::vector<double>& ticks) {
  double largest = 0;
  for (const double t : ticks) {
    if (std::isfinite(t)) largest = std::max(largest, std::abs(t));
  }
  double step = ticks.size() > 1 ? std::abs(ticks[1] - ticks[0]) : 0;
  if (!(step > 0) || !std::isfinite(step)) step = largest > 0 ? largest : 1;
  const int step_exponent = static_cast<int>(std::floor(std::log10(step) + 1e-9));
  const bool scientific = largest > 0 && (largest < 1e-3 || largest >= 1e6);

  std::vector<std::string> labels;
  std::array<char, 64> buffer{};
  for (double t : ticks) {
    if (!std::isfinite(t)) {
      labels.emplace_back();
      continue;
    }
    if (std::abs(t) < 1e-9 * step) t = 0;  // no "-0" or "1e-17" for a rounded zero
    if (t == 0) {
      labels.emplace_back("0");
    } else if (scientific) {
      const int own_exponent = static_cast<int>(std::floor(std::log10(std::abs(t))));
      const int decimals = std::max(0, own_exponent - step_exponent);
      std::snprintf(buffer.data(), buffer.size(), "%.*e", decimals, t);
      std::string text(buffer.data());
      const std::size_t e = text.find('e');
      std::string mantissa = text.substr(0, e);
      if (mantissa.find('.') != std::string::npos) {
        mantissa.erase(mantissa.find_last_not_of('0') + 1);
        if (mantissa.back() == '.') mantissa.pop_back();
      }
      labels.push_back(mantissa + "e" + std::to_string(std::stoi(text.substr(e + 1))));
    } else {
      std::snprintf(buffer.data(), buffer.size(), "%.*f", std::max(0, -step_exponent), t);
      labels.emplace_back(buffer.data());
    }
  }
  return labels;
}

std::string render_svg(const Figure& figure) {
  const double width = std::max(figure.width, 200);
  const double panel_height = std::max(figure.panel_height, 120);
  const double title_height = figure.title.empty() ? 0 : kFigureTitleHeight;
  const double height =
      std::max(40.0, title_height + panel_height * static_cast<double>(figure.panels.size()));

  // The left margin fits the widest y tick label, and the labels depend on the plot width only
  // through equal-aspect panels, so one provisional layout is enough.
  const auto layout_all = [&](double left) {
    std::vector<PanelLayout> layouts;
    for (std::size_t i = 0; i < figure.panels.size(); ++i) {
      const double top = title_height + panel_height * static_cast<double>(i);
      layouts.push_back(layout_panel(figure.panels[i], top, left, width, panel_height));
    }
    return layouts;
  };
  const std::vector<PanelLayout> layouts =
      layout_all(left_margin(figure.panels, layout_all(70)));

  std::string out = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out += "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\"";
  append_attr(out, "width", width);
  append_attr(out, "height", height);
  out += " viewBox=\"0 0 ";
  append_number(out, width);
  out += ' ';
  append_number(out, height);
  out += "\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n";
  out += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!figure.title.empty()) {
    open_text(out, 0.5 * width, 0.5 * kFigureTitleHeight + 0.35 * kFigureTitleFont + 2, "middle");
    append_attr(out, "font-size", kFigureTitleFont);
    out += " font-weight=\"bold\">" + escape(figure.title) + "</text>\n";
  }
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const Panel& panel = figure.panels[i];
    const PanelLayout& layout = layouts[i];
    const std::string clip_id = "plot-clip-" + std::to_string(i);
    // The clip reaches a line width past the frame so curves on the border stay whole.
    out += "<g class=\"panel\">\n<defs><clipPath";
    append_attr(out, "id", clip_id);
    out += "><rect";
    append_attr(out, "x", layout.plot.x - kLineWidth);
    append_attr(out, "y", layout.plot.y - kLineWidth);
    append_attr(out, "width", layout.plot.w + 2 * kLineWidth);
    append_attr(out, "height", layout.plot.h + 2 * kLineWidth);
    out += "/></clipPath></defs>\n";
    append_grid(out, layout);
    for (std::size_t k = 0; k < panel.series.size(); ++k) {
      append_series(out, panel.series[k], k, layout, clip_id);
    }
    append_axes(out, panel, layout, title_height + panel_height * static_cast<double>(i));
    append_legend(out, panel, layout);
    out += "</g>\n";
  }
  out += "</svg>\n";
  return out;
}

void write_svg(const std::filesystem::path& path, const Figure& figure) {
  const std::string svg = render_svg(figure);
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  if (!file) throw std::runtime_error("write_svg: cannot open '" + path.string() + "' for writing");
  file.write(svg.data(), static_cast<std::streamsize>(svg.size()));
  file.close();
  if (!file) throw std::runtime_error("write_svg: failed writing '" + path.string() + "'");
}

}  // namespace stealthcov::io
