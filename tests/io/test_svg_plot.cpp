#include "stealthcov/io/svg_plot.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace stealthcov::io {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// ---- A minimal XML reader: enough to check well-formedness and to query the emitted SVG. ----

struct Element {
  std::string name;
  std::map<std::string, std::string> attrs;
  std::string text;  // character data of the element and its descendants, entities decoded
  int parent = -1;

  std::string attr(const std::string& key) const {
    const auto it = attrs.find(key);
    return it == attrs.end() ? std::string() : it->second;
  }
};

struct Document {
  std::vector<Element> elements;  // in document order; elements[0] is the root
  std::string error;              // empty when well-formed
};

void append_utf8(std::string& out, unsigned long cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// Decodes character data; false on a raw '<', a bad entity or a forbidden control character.
bool decode(std::string_view raw, std::string& out) {
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const char c = raw[i];
    if (c == '<') return false;
    if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r') return false;
    if (c != '&') {
      out += c;
      continue;
    }
    const std::size_t end = raw.find(';', i);
    if (end == std::string_view::npos || end - i > 12) return false;
    const std::string_view name = raw.substr(i + 1, end - i - 1);
    static const std::map<std::string_view, char> named = {
        {"amp", '&'}, {"lt", '<'}, {"gt", '>'}, {"quot", '"'}, {"apos", '\''}};
    if (const auto it = named.find(name); it != named.end()) {
      out += it->second;
    } else if (name.size() > 1 && name[0] == '#') {
      const bool hex = name[1] == 'x';
      const std::string_view digits = name.substr(hex ? 2 : 1);
      unsigned long cp = 0;
      const auto [ptr, ec] =
          std::from_chars(digits.data(), digits.data() + digits.size(), cp, hex ? 16 : 10);
      if (digits.empty() || ec != std::errc() || ptr != digits.data() + digits.size()) return false;
      append_utf8(out, cp);
    } else {
      return false;
    }
    i = end;
  }
  return true;
}

bool name_start(char c) {
  return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == ':';
}
bool name_char(char c) {
  return name_start(c) || std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '.';
}

Document parse_xml(std::string_view s) {
  Document doc;
  std::vector<int> open;
  std::size_t pos = 0;
  const auto fail = [&](const std::string& why) {
    doc.error = why + " at offset " + std::to_string(pos);
    return doc;
  };
  const auto skip_space = [&] {
    while (pos < s.size() && std::isspace(static_cast<unsigned char>(s[pos]))) ++pos;
  };
  const auto read_name = [&] {
    const std::size_t start = pos;
    if (pos < s.size() && name_start(s[pos])) {
      while (pos < s.size() && name_char(s[pos])) ++pos;
    }
    return std::string(s.substr(start, pos - start));
  };
  if (s.starts_with("<?xml")) {
    pos = s.find("?>");
    if (pos == std::string_view::npos) return fail("unterminated declaration");
    pos += 2;
  }
  bool root_closed = false;
  while (pos < s.size()) {
    if (s.substr(pos).starts_with("<!--")) {
      pos = s.find("-->", pos);
      if (pos == std::string_view::npos) return fail("unterminated comment");
      pos += 3;
    } else if (s.substr(pos).starts_with("</")) {
      pos += 2;
      const std::string name = read_name();
      skip_space();
      if (pos >= s.size() || s[pos] != '>') return fail("bad end tag");
      ++pos;
      if (open.empty() || doc.elements[static_cast<std::size_t>(open.back())].name != name) {
        return fail("mismatched </" + name + ">");
      }
      open.pop_back();
      root_closed = open.empty();
    } else if (s[pos] == '<') {
      ++pos;
      if (root_closed || (open.empty() && !doc.elements.empty())) return fail("second root");
      Element e;
      e.name = read_name();
      if (e.name.empty()) return fail("bad tag name");
      e.parent = open.empty() ? -1 : open.back();
      bool self_closing = false;
      while (true) {
        const std::size_t before = pos;
        skip_space();
        if (pos >= s.size()) return fail("unterminated tag");
        if (s.substr(pos).starts_with("/>")) {
          pos += 2;
          self_closing = true;
          break;
        }
        if (s[pos] == '>') {
          ++pos;
          break;
        }
        if (pos == before) return fail("attributes must be separated by space");
        const std::string key = read_name();
        if (key.empty()) return fail("bad attribute name");
        skip_space();
        if (pos >= s.size() || s[pos] != '=') return fail("attribute without '='");
        ++pos;
        skip_space();
        if (pos >= s.size() || (s[pos] != '"' && s[pos] != '\'')) return fail("unquoted value");
        const char quote = s[pos++];
        const std::size_t end = s.find(quote, pos);
        if (end == std::string_view::npos) return fail("unterminated value");
        std::string value;
        if (!decode(s.substr(pos, end - pos), value)) return fail("bad attribute value");
        if (!e.attrs.emplace(key, value).second) return fail("duplicate attribute " + key);
        pos = end + 1;
      }
      doc.elements.push_back(std::move(e));
      if (self_closing) {
        root_closed = open.empty();
      } else {
        open.push_back(static_cast<int>(doc.elements.size() - 1));
      }
    } else {
      const std::size_t end = std::min(s.find('<', pos), s.size());
      std::string text;
      if (!decode(s.substr(pos, end - pos), text)) return fail("bad character data");
      if (open.empty() && text.find_first_not_of(" \t\r\n") != std::string::npos) {
        return fail("text outside the root");
      }
      for (const int i : open) doc.elements[static_cast<std::size_t>(i)].text += text;
      pos = end;
    }
  }
  if (!open.empty()) {
    return fail("unclosed <" + doc.elements[static_cast<std::size_t>(open.back())].name + ">");
  }
  if (doc.elements.empty()) return fail("no root element");
  return doc;
}

Document parse_ok(const std::string& svg) {
  Document doc = parse_xml(svg);
  EXPECT_EQ(doc.error, "");
  return doc;
}

std::vector<const Element*> find_all(const Document& doc, const std::string& name,
                                     const std::string& cls = "") {
  std::vector<const Element*> found;
  for (const Element& e : doc.elements) {
    if (e.name == name && (cls.empty() || e.attr("class") == cls)) found.push_back(&e);
  }
  return found;
}

// Elements named `name` whose parent is `parent`.
std::vector<const Element*> children(const Document& doc, const Element* parent,
                                     const std::string& name) {
  std::vector<const Element*> found;
  for (const Element& e : doc.elements) {
    if (e.name == name && e.parent >= 0 &&
        &doc.elements[static_cast<std::size_t>(e.parent)] == parent) {
      found.push_back(&e);
    }
  }
  return found;
}

std::optional<double> number(std::string_view text) {
  double v = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return v;
}

double num(const Element* e, const std::string& key) {
  const std::optional<double> v = number(e->attr(key));
  EXPECT_TRUE(v.has_value()) << key << "=\"" << e->attr(key) << "\"";
  return v.value_or(kNan);
}

struct Pt {
  double x, y;
};

std::vector<Pt> points_of(const Element* polyline) {
  std::vector<Pt> pts;
  std::istringstream in(polyline->attr("points"));
  std::string pair;
  while (in >> pair) {
    const std::size_t comma = pair.find(',');
    const std::optional<double> x = number(std::string_view(pair).substr(0, comma));
    const std::optional<double> y = number(std::string_view(pair).substr(comma + 1));
    EXPECT_TRUE(comma != std::string::npos && x && y) << pair;
    pts.push_back({x.value_or(kNan), y.value_or(kNan)});
  }
  return pts;
}

struct Area {
  double x, y, w, h;
};

Area plot_area(const Document& doc, std::size_t panel = 0) {
  const auto rects = find_all(doc, "rect", "plot-area");
  EXPECT_GT(rects.size(), panel);
  if (rects.size() <= panel) return {kNan, kNan, kNan, kNan};
  const Element* r = rects[panel];
  return {num(r, "x"), num(r, "y"), num(r, "width"), num(r, "height")};
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Every coordinate-like attribute is a finite number.
void expect_finite_numbers(const Document& doc) {
  static const std::set<std::string> keys = {"x",  "y",  "width", "height", "cx", "cy",
                                             "r",  "x1", "y1",    "x2",     "y2"};
  for (const Element& e : doc.elements) {
    for (const auto& [key, value] : e.attrs) {
      if (!keys.contains(key) || value.ends_with('%')) continue;
      const std::optional<double> v = number(value);
      EXPECT_TRUE(v && std::isfinite(*v)) << "<" << e.name << " " << key << "=\"" << value << "\">";
    }
    if (e.name == "polyline") {
      for (const Pt& p : points_of(&e)) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.y));
    }
  }
}

Series series(std::vector<double> x, std::vector<double> y, std::string label = "") {
  Series s;
  s.label = std::move(label);
  s.x = std::move(x);
  s.y = std::move(y);
  return s;
}

Figure one_panel(Panel panel) {
  Figure f;
  f.panels.push_back(std::move(panel));
  return f;
}

Figure one_panel(Series s) {
  Panel panel;
  panel.series.push_back(std::move(s));
  return one_panel(std::move(panel));
}

double step_mantissa(double step) {
  return step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
}

// ---- Tick generation ----

TEST(NiceTicks, OneTwoFiveStepsCoverTheRange) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::uniform_int_distribution<int> magnitude(-12, 12);
  std::uniform_int_distribution<int> targets(2, 12);
  for (int trial = 0; trial < 2000; ++trial) {
    const double scale = std::pow(10.0, magnitude(rng));
    const double a = unit(rng) * scale;
    const double b = a + std::abs(unit(rng)) * scale * std::pow(10.0, magnitude(rng) % 4);
    if (!(b > a)) continue;
    const int target = targets(rng);
    const std::vector<double> ticks = nice_ticks(a, b, target);
    ASSERT_GE(ticks.size(), 2U) << a << " " << b;
    const double step = ticks[1] - ticks[0];
    const double m = step_mantissa(step);
    EXPECT_TRUE(std::abs(m - 1) < 1e-6 || std::abs(m - 2) < 1e-6 || std::abs(m - 5) < 1e-6)
        << "step " << step;
    for (std::size_t i = 1; i < ticks.size(); ++i) {
      EXPECT_NEAR(ticks[i] - ticks[i - 1], step, 1e-6 * step);
    }
    EXPECT_LE(ticks.front(), a + 1e-8 * step);
    EXPECT_GE(ticks.back(), b - 1e-8 * step);
    EXPECT_LT(ticks.front(), a + step);  // no extra step beyond the data
    EXPECT_GT(ticks.back(), b - step);
    const double multiple = ticks.front() / step;
    EXPECT_NEAR(multiple, std::round(multiple), 1e-6 * std::max(1.0, std::abs(multiple)));
    const double intervals = static_cast<double>(ticks.size() - 1);
    EXPECT_GE(intervals, 0.5 * target);
    EXPECT_LE(intervals, 1.5 * target + 2);
  }
}

TEST(NiceTicks, DecimalTicksAreTheNearestDoubles) {
  const std::vector<double> ticks = nice_ticks(0, 1, 5);
  EXPECT_EQ(ticks, (std::vector<double>{0, 0.2, 0.4, 0.6, 0.8, 1.0}));
  const std::vector<double> tenths = nice_ticks(0.1, 0.7, 6);
  EXPECT_EQ(tenths, (std::vector<double>{0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7}));
  EXPECT_EQ(nice_ticks(-1e-9, 3e-9, 4),
            (std::vector<double>{-1e-9, 0, 1e-9, 2e-9, 3e-9}));
}

TEST(NiceTicks, DegenerateAndInvalidRanges) {
  for (const double v : {0.0, 3.0, -250.0, 1e-12}) {
    const std::vector<double> ticks = nice_ticks(v, v, 5);
    ASSERT_GE(ticks.size(), 2U) << v;
    EXPECT_LT(ticks.front(), v);
    EXPECT_GT(ticks.back(), v);
  }
  EXPECT_EQ(nice_ticks(2, 1, 4), nice_ticks(1, 2, 4));
  EXPECT_TRUE(nice_ticks(kNan, 1, 5).empty());
  EXPECT_TRUE(nice_ticks(0, kInf, 5).empty());
}

TEST(LogTicks, DecadesCoverTheRange) {
  const std::vector<double> ticks = log_ticks(1e-17, 1e-1, 10);
  ASSERT_GE(ticks.size(), 2U);
  EXPECT_LE(ticks.size(), 11U);
  EXPECT_LE(ticks.front(), 1e-17 * (1 + 1e-12));
  EXPECT_GE(ticks.back(), 1e-1 * (1 - 1e-12));
  const double step = std::log10(ticks[1]) - std::log10(ticks[0]);
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    const double k = std::log10(ticks[i]);
    EXPECT_NEAR(k, std::round(k), 1e-9) << "not a power of ten: " << ticks[i];
    if (i > 0) {
      EXPECT_NEAR(k - std::log10(ticks[i - 1]), step, 1e-9);
    }
  }
  EXPECT_EQ(log_ticks(1e-3, 1e2, 10).size(), 6U);  // every decade when they fit
  EXPECT_DOUBLE_EQ(log_ticks(1e-3, 1e2, 10).front(), 1e-3);
}

TEST(LogTicks, NarrowAndInvalidRanges) {
  const std::vector<double> single = log_ticks(3, 3, 5);
  ASSERT_GE(single.size(), 2U);
  EXPECT_LE(single.front(), 3);
  EXPECT_GE(single.back(), 3);
  const std::vector<double> decade = log_ticks(1, 1, 5);
  ASSERT_GE(decade.size(), 2U);
  EXPECT_LT(decade.front(), 1);
  EXPECT_GT(decade.back(), 1);
  EXPECT_TRUE(log_ticks(0, 1, 5).empty());
  EXPECT_TRUE(log_ticks(-1, 1, 5).empty());
  EXPECT_TRUE(log_ticks(1, kInf, 5).empty());
}

TEST(TickLabels, ReadableDecimalsAndScientific) {
  EXPECT_EQ(tick_labels({0.1, 0.2, 0.1 + 0.2}), (std::vector<std::string>{"0.1", "0.2", "0.3"}));
  EXPECT_EQ(tick_labels({0, 5, 10, 15}), (std::vector<std::string>{"0", "5", "10", "15"}));
  EXPECT_EQ(tick_labels({-1, -0.5, 0, 0.5}),
            (std::vector<std::string>{"-1.0", "-0.5", "0", "0.5"}));
  EXPECT_EQ(tick_labels({0, 2e-9, 4e-9, 6e-9}),
            (std::vector<std::string>{"0", "2e-9", "4e-9", "6e-9"}));
  EXPECT_EQ(tick_labels({1e-9, 1.5e-9, 2e-9}),
            (std::vector<std::string>{"1e-9", "1.5e-9", "2e-9"}));
  EXPECT_EQ(tick_labels({0, 5e5, 1e6, 1.5e6}),
            (std::vector<std::string>{"0", "5e5", "1e6", "1.5e6"}));
  // A zero that picked up rounding noise is still "0".
  EXPECT_EQ(tick_labels({-0.2, -0.1, 0.1 - 0.1 * 1.0000000000000002, 0.1})[2], "0");
  for (const std::string& label : tick_labels(nice_ticks(0, 0.7, 7))) {
    EXPECT_LE(label.size(), 3U) << label;
  }
}

// ---- Rendering ----

Figure example_figure() {
  Figure f;
  f.title = "Run <demo> & \"report\"";
  Panel path;
  path.title = "Average position vs reference";
  path.x_label = "x [m]";
  path.y_label = "y [m]";
  path.equal_aspect = true;
  Series avg, ref, ends;
  for (int i = 0; i <= 2000; ++i) {
    const double t = 0.01 * i;
    ref.x.push_back(10 * std::cos(0.3 * t));
    ref.y.push_back(5 * std::sin(0.3 * t));
    avg.x.push_back(ref.x.back() + 0.3 * std::exp(-t));
    avg.y.push_back(ref.y.back() - 0.2 * std::exp(-t));
  }
  avg.label = "drones' average";
  ref.label = "virtual reference";
  ref.dashed = true;
  ends.label = "start / end";
  ends.x = {avg.x.front(), avg.x.back()};
  ends.y = {avg.y.front(), avg.y.back()};
  ends.markers = true;
  ends.line = false;
  path.series = {avg, ref, ends};

  Panel deviation;
  deviation.title = "Deviation";
  deviation.x_label = "t [s]";
  deviation.y_label = "|e|";
  deviation.log_y = true;
  Series e;
  e.label = "|p - r|";
  for (int i = 0; i < 20000; ++i) {
    e.x.push_back(0.001 * i);
    e.y.push_back(i % 997 == 0 ? 0.0 : 1e-1 * std::exp(-0.0019 * i));
  }
  deviation.series = {e};

  f.panels = {path, deviation};
  return f;
}

TEST(RenderSvg, IsWellFormedWithSizeAndViewBox) {
  const std::string svg = render_svg(example_figure());
  const Document doc = parse_ok(svg);
  ASSERT_FALSE(doc.elements.empty());
  const Element& root = doc.elements[0];
  EXPECT_EQ(root.name, "svg");
  EXPECT_EQ(root.attr("xmlns"), "http://www.w3.org/2000/svg");
  EXPECT_EQ(root.attr("width"), "800");
  EXPECT_EQ(root.attr("height"), std::to_string(30 + 2 * 360));
  EXPECT_EQ(root.attr("viewBox"), "0 0 800 750");
  EXPECT_EQ(find_all(doc, "rect", "plot-area").size(), 2U);
  EXPECT_EQ(find_all(doc, "g", "legend").size(), 2U);
  expect_finite_numbers(doc);
}

TEST(RenderSvg, TheCheckerRejectsBrokenXml) {
  EXPECT_NE(parse_xml("<svg><g></svg>").error, "");
  EXPECT_NE(parse_xml("<svg a=\"1\" a=\"2\"/>").error, "");
  EXPECT_NE(parse_xml("<svg>a & b</svg>").error, "");
  EXPECT_NE(parse_xml("<svg></svg><svg/>").error, "");
  EXPECT_EQ(parse_xml("<svg a='&lt;'>x &amp; y<g/></svg>").error, "");
}

TEST(RenderSvg, NoNanOrInfForDegenerateData) {
  Figure f;
  Panel linear;
  linear.series = {series({0, 1, 2, 3, 4, 5, kNan, 7}, {1, kNan, kInf, -kInf, 2, 3, 4, 5}, "a"),
                   series({kInf, kNan}, {kNan, kNan}, "only non-finite"), series({}, {}, "empty"),
                   series({0, 1, 2}, {4, 4, 4}, "constant")};
  Panel log;
  log.log_y = true;
  log.series = {series({0, 1, 2, 3}, {0, 1e-17, 0, 1e-1}), series({0, 1}, {-1, kInf})};
  Panel zeros;
  zeros.log_y = true;
  zeros.series = {series({0, 1, 2}, {0, 0, 0}, "all zero")};
  Panel empty;
  Panel aspect;
  aspect.equal_aspect = true;
  aspect.series = {series({1, 1}, {2, 2})};
  Panel bad_ranges;
  bad_ranges.log_y = true;
  bad_ranges.x_range = std::pair{kNan, 1.0};
  bad_ranges.y_range = std::pair{-1.0, 1.0};
  bad_ranges.series = {series({0, 1}, {1e300, 1e-300})};
  Panel overflow;  // the span of the data is not a finite double
  overflow.series = {series({-1e308, 1e308}, {1e308, -1e308})};
  f.panels = {linear, log, zeros, empty, aspect, bad_ranges, overflow};

  const std::string svg = render_svg(f);
  const Document doc = parse_ok(svg);
  const std::string text = lower(svg);
  EXPECT_EQ(text.find("nan"), std::string::npos);
  EXPECT_EQ(text.find("inf"), std::string::npos);
  EXPECT_EQ(find_all(doc, "rect", "plot-area").size(), 7U);
  expect_finite_numbers(doc);
  for (std::size_t i = 0; i < 7; ++i) {
    const Area a = plot_area(doc, i);
    EXPECT_GT(a.w, 100);
    EXPECT_GT(a.h, 100);
  }
}

TEST(RenderSvg, EmptyFigureIsAValidDocument) {
  const Document doc = parse_ok(render_svg(Figure{}));
  ASSERT_FALSE(doc.elements.empty());
  EXPECT_EQ(doc.elements[0].name, "svg");
  EXPECT_GT(number(doc.elements[0].attr("height")).value_or(0), 0);
}

TEST(RenderSvg, NonFiniteValuesBreakTheLine) {
  const Document doc =
      parse_ok(render_svg(one_panel(series({0, 1, 2, 3, 4, 5, 6}, {1, kNan, 3, 4, kInf, 6, 7}))));
  const auto groups = find_all(doc, "g", "series");
  ASSERT_EQ(groups.size(), 1U);
  const auto lines = children(doc, groups[0], "polyline");
  ASSERT_EQ(lines.size(), 2U);
  EXPECT_EQ(points_of(lines[0]).size(), 2U);
  EXPECT_EQ(points_of(lines[1]).size(), 2U);
  EXPECT_EQ(children(doc, groups[0], "circle").size(), 1U);  // the isolated first point
}

TEST(RenderSvg, LogAxisSkipsNonPositiveValuesAndLabelsDecades) {
  Panel p;
  p.log_y = true;
  p.series = {series({0, 1, 2, 3}, {1e-3, 0, 1e-2, 1e-1})};
  const Document doc = parse_ok(render_svg(one_panel(p)));
  const auto groups = find_all(doc, "g", "series");
  ASSERT_EQ(groups.size(), 1U);
  const auto lines = children(doc, groups[0], "polyline");
  ASSERT_EQ(lines.size(), 1U);
  const std::vector<Pt> pts = points_of(lines[0]);
  ASSERT_EQ(pts.size(), 2U);

  // Auto range: exactly the decades 1e-3 .. 1e-1, so 1e-2 is half-way up and 1e-1 at the top.
  const Area a = plot_area(doc);
  EXPECT_NEAR(pts[0].y, a.y + 0.5 * a.h, 0.051);
  EXPECT_NEAR(pts[1].y, a.y, 0.051);
  const auto dots = children(doc, groups[0], "circle");
  ASSERT_EQ(dots.size(), 1U);
  EXPECT_NEAR(num(dots[0], "cy"), a.y + a.h, 0.051);

  const auto label_groups = find_all(doc, "g", "tick-labels");
  ASSERT_EQ(label_groups.size(), 1U);
  std::set<std::string> labels;
  for (const Element* t : children(doc, label_groups[0], "text")) labels.insert(t->text);
  const std::string minus = "\xE2\x88\x92";  // U+2212
  EXPECT_TRUE(labels.contains("10" + minus + "3"));
  EXPECT_TRUE(labels.contains("10" + minus + "2"));
  EXPECT_TRUE(labels.contains("10" + minus + "1"));
}

// Both axes logarithmic (a cost against problem size): x is placed by log10 like y, a point with
// x <= 0 splits the line, and the x ticks are labelled as decades too.
TEST(RenderSvg, LogXAxisPlacesByDecadesAndSkipsNonPositiveX) {
  Panel p;
  p.log_x = true;
  p.log_y = true;
  p.series = {series({1e5, 0, 1e6, 1e7}, {1, 2, 10, 100})};
  const Document doc = parse_ok(render_svg(one_panel(p)));
  const auto groups = find_all(doc, "g", "series");
  ASSERT_EQ(groups.size(), 1U);
  const auto lines = children(doc, groups[0], "polyline");
  ASSERT_EQ(lines.size(), 1U);
  const std::vector<Pt> pts = points_of(lines[0]);
  ASSERT_EQ(pts.size(), 2U);  // 1e6 and 1e7; 1e5 is isolated by the x = 0 point
  const Area a = plot_area(doc);
  // Auto x range: the decades 1e5 .. 1e7, so 1e6 is half-way and 1e7 at the right edge (the
  // plot area's x and width are each rounded to 0.1 px).
  EXPECT_NEAR(pts[0].x, a.x + 0.5 * a.w, 0.11);
  EXPECT_NEAR(pts[1].x, a.x + a.w, 0.11);
  EXPECT_NEAR(pts[0].y, a.y + 0.5 * a.h, 0.051);
  const auto dots = children(doc, groups[0], "circle");
  ASSERT_EQ(dots.size(), 1U);
  EXPECT_NEAR(num(dots[0], "cx"), a.x, 0.051);

  const auto label_groups = find_all(doc, "g", "tick-labels");
  ASSERT_EQ(label_groups.size(), 1U);
  std::set<std::string> labels;
  for (const Element* t : children(doc, label_groups[0], "text")) labels.insert(t->text);
  EXPECT_TRUE(labels.contains("105"));  // 10 with the exponent 5 in a raised tspan
  EXPECT_TRUE(labels.contains("107"));
  expect_finite_numbers(doc);
}

// The legend's box sits in the corner the panel asks for, inside the plot area.
TEST(RenderSvg, LegendGoesToTheCornerAsked) {
  for (const bool top_left : {false, true}) {
    Panel p;
    p.legend_top_left = top_left;
    p.series = {series({0, 1}, {0, 1}, "rising")};
    const Document doc = parse_ok(render_svg(one_panel(p)));
    const auto legends = find_all(doc, "g", "legend");
    ASSERT_EQ(legends.size(), 1U);
    const auto boxes = children(doc, legends[0], "rect");
    ASSERT_FALSE(boxes.empty());
    const Area a = plot_area(doc);
    const double left = num(boxes[0], "x"), right = left + num(boxes[0], "width");
    EXPECT_GT(left, a.x);
    EXPECT_LT(right, a.x + a.w);
    if (top_left) {
      EXPECT_NEAR(left, a.x + 8, 0.11);
    } else {
      EXPECT_NEAR(right, a.x + a.w - 8, 0.11);
    }
  }
}

TEST(RenderSvg, AllZeroLogSeriesStillHasAnAxis) {
  Panel p;
  p.log_y = true;
  p.series = {series({0, 1, 2}, {0, 0, 0})};
  const std::string svg = render_svg(one_panel(p));
  const Document doc = parse_ok(svg);
  EXPECT_EQ(find_all(doc, "polyline").size(), 0U);
  const auto label_groups = find_all(doc, "g", "tick-labels");
  ASSERT_EQ(label_groups.size(), 1U);
  EXPECT_GE(children(doc, label_groups[0], "text").size(), 4U);  // x and y ticks
  EXPECT_EQ(lower(svg).find("nan"), std::string::npos);
  EXPECT_EQ(lower(svg).find("inf"), std::string::npos);
}

TEST(RenderSvg, DataMapsToThePlotArea) {
  // Auto ranges are exactly [0, 10] on both axes.
  const Document doc =
      parse_ok(render_svg(one_panel(series({0, 5, 10}, {0, 2.5, 10}))));
  const Area a = plot_area(doc);
  const auto lines = find_all(doc, "polyline");
  ASSERT_EQ(lines.size(), 1U);
  const std::vector<Pt> pts = points_of(lines[0]);
  ASSERT_EQ(pts.size(), 3U);
  EXPECT_NEAR(pts[0].x, a.x, 0.051);
  EXPECT_NEAR(pts[0].y, a.y + a.h, 0.051);
  EXPECT_NEAR(pts[1].x, a.x + 0.5 * a.w, 0.051);
  EXPECT_NEAR(pts[1].y, a.y + 0.75 * a.h, 0.051);
  EXPECT_NEAR(pts[2].x, a.x + a.w, 0.051);
  EXPECT_NEAR(pts[2].y, a.y, 0.051);
}

TEST(RenderSvg, ExplicitRangesAreHonoured) {
  Panel p;
  p.x_range = std::pair{0.0, 20.0};
  p.y_range = std::pair{-10.0, 10.0};
  p.series = {series({10, 15}, {0, 5})};
  const Document doc = parse_ok(render_svg(one_panel(p)));
  const Area a = plot_area(doc);
  const std::vector<Pt> pts = points_of(find_all(doc, "polyline").at(0));
  ASSERT_EQ(pts.size(), 2U);
  EXPECT_NEAR(pts[0].x, a.x + 0.5 * a.w, 0.051);
  EXPECT_NEAR(pts[0].y, a.y + 0.5 * a.h, 0.051);
  EXPECT_NEAR(pts[1].x, a.x + 0.75 * a.w, 0.051);
  EXPECT_NEAR(pts[1].y, a.y + 0.25 * a.h, 0.051);
}

TEST(RenderSvg, TicksOfExplicitRangesStayInside) {
  for (const bool log : {false, true}) {
    Panel p;
    p.log_y = log;
    p.x_range = std::pair{0.55, 9.3};
    p.y_range = log ? std::pair{3e-7, 2e-2} : std::pair{-3.3, 7.7};
    p.series = {series({0, 10}, {1e-3, 1e-3})};
    const Document doc = parse_ok(render_svg(one_panel(p)));
    const Area a = plot_area(doc);
    const auto grid = children(doc, find_all(doc, "g", "grid").at(0), "line");
    EXPECT_GE(grid.size(), 6U);
    for (const Element* line : grid) {
      for (const char* key : {"x1", "x2"}) {
        EXPECT_GE(num(line, key), a.x - 0.05);
        EXPECT_LE(num(line, key), a.x + a.w + 0.05);
      }
      for (const char* key : {"y1", "y2"}) {
        EXPECT_GE(num(line, key), a.y - 0.05);
        EXPECT_LE(num(line, key), a.y + a.h + 0.05);
      }
    }
  }
}

TEST(RenderSvg, ConstantSeriesGetsASensibleRange) {
  const Document doc =
      parse_ok(render_svg(one_panel(series({0, 1, 2}, {4, 4, 4}))));
  const Area a = plot_area(doc);
  const std::vector<Pt> pts = points_of(find_all(doc, "polyline").at(0));
  ASSERT_EQ(pts.size(), 3U);
  EXPECT_GT(pts[0].y, a.y + 0.1 * a.h);
  EXPECT_LT(pts[0].y, a.y + 0.9 * a.h);
  std::vector<std::string> y_labels;  // right-aligned, left of the axis
  for (const Element* t : children(doc, find_all(doc, "g", "tick-labels").at(0), "text")) {
    if (t->attr("text-anchor") == "end") y_labels.push_back(t->text);
  }
  EXPECT_GE(y_labels.size(), 3U);
  EXPECT_EQ(std::set<std::string>(y_labels.begin(), y_labels.end()).size(), y_labels.size());
}

// The pixel extent of the first polyline of a figure.
Area extent(const Document& doc) {
  const std::vector<Pt> pts = points_of(find_all(doc, "polyline").at(0));
  Area e{kInf, kInf, -kInf, -kInf};
  for (const Pt& p : pts) {
    e.x = std::min(e.x, p.x);
    e.y = std::min(e.y, p.y);
    e.w = std::max(e.w, p.x);
    e.h = std::max(e.h, p.y);
  }
  return {e.x, e.y, e.w - e.x, e.h - e.y};
}

TEST(RenderSvg, EqualAspectUsesOneScale) {
  Panel square;
  square.equal_aspect = true;
  square.series = {series({0, 1, 1, 0, 0}, {0, 0, 1, 1, 0})};
  const Document doc = parse_ok(render_svg(one_panel(square)));
  const Area a = plot_area(doc);
  const Area e = extent(doc);
  EXPECT_GT(e.w, 100);
  EXPECT_NEAR(e.w, e.h, 0.2);
  EXPECT_NEAR(e.h, a.h, 0.2);                        // the tall axis is filled
  EXPECT_NEAR(e.x + 0.5 * e.w, a.x + 0.5 * a.w, 0.2);  // the wide one is centred

  // A wide rectangle (10 × 1) in a 800 × 360 figure widens the y axis instead.
  Panel wide;
  wide.equal_aspect = true;
  wide.series = {series({0, 10, 10, 0, 0}, {0, 0, 1, 1, 0})};
  const Document wide_doc = parse_ok(render_svg(one_panel(wide)));
  const Area wa = plot_area(wide_doc);
  const Area we = extent(wide_doc);
  EXPECT_NEAR(we.w, wa.w, 0.2);
  EXPECT_NEAR(we.w, 10 * we.h, 2.0);
  EXPECT_NEAR(we.y + 0.5 * we.h, wa.y + 0.5 * wa.h, 0.2);

  // Without equal_aspect the square is stretched to the plot area.
  square.equal_aspect = false;
  const Area stretched = extent(parse_ok(render_svg(one_panel(square))));
  EXPECT_GT(stretched.w, 1.5 * stretched.h);
}

TEST(RenderSvg, DecimationKeepsExtremesAndBoundsPointCount) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 1);
  Series s;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    s.x.push_back(i);
    s.y.push_back(std::clamp(noise(rng), -3.0, 3.0));
  }
  s.y[4321] = 4.5;
  s.y[12345] = -4.25;
  Panel p;
  p.y_range = std::pair{-5.0, 5.0};
  p.series = {s};
  const Document doc = parse_ok(render_svg(one_panel(p)));
  const Area a = plot_area(doc);
  const auto lines = find_all(doc, "polyline");
  ASSERT_EQ(lines.size(), 1U);
  const std::vector<Pt> pts = points_of(lines[0]);
  EXPECT_LE(pts.size(), 4 * static_cast<std::size_t>(a.w + 1));
  EXPECT_GE(pts.size(), static_cast<std::size_t>(a.w));  // every column is still drawn

  double top = kInf, bottom = -kInf;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    top = std::min(top, pts[i].y);
    bottom = std::max(bottom, pts[i].y);
    if (i > 0) {
      EXPECT_GE(pts[i].x, pts[i - 1].x);  // order is kept
    }
  }
  EXPECT_NEAR(top, a.y + a.h * (5 - 4.5) / 10, 0.051);
  EXPECT_NEAR(bottom, a.y + a.h * (5 + 4.25) / 10, 0.051);
  EXPECT_NEAR(pts.front().x, a.x, 0.051);
  EXPECT_NEAR(pts.back().x, a.x + a.w, 0.051);
}

TEST(RenderSvg, StackedFigureOfLongSeriesStaysSmall) {
  Figure f;
  f.title = "Modes";
  f.panel_height = 220;
  for (int mode = 0; mode < 4; ++mode) {
    Panel p;
    p.title = "mode " + std::to_string(mode);
    p.y_label = "u";
    for (int c = 0; c < 3; ++c) {
      Series s;
      s.label = "component " + std::to_string(c);
      for (int i = 0; i < 20000; ++i) {
        s.x.push_back(0.0005 * i);
        s.y.push_back(std::sin(0.001 * i * (c + 1) + mode) + 0.01 * std::sin(0.7 * i));
      }
      p.series.push_back(s);
    }
    f.panels.push_back(p);
  }
  const std::string svg = render_svg(f);
  const Document doc = parse_ok(svg);
  EXPECT_EQ(doc.elements[0].attr("height"), std::to_string(30 + 4 * 220));
  EXPECT_EQ(find_all(doc, "rect", "plot-area").size(), 4U);
  EXPECT_LT(svg.size(), 400'000U);
  // Panels share the left edge of their plot areas.
  EXPECT_EQ(plot_area(doc, 0).x, plot_area(doc, 3).x);
}

TEST(RenderSvg, TextIsEscaped) {
  const std::string nasty = "a < b && c > \"d\" 'e'";
  Figure f;
  f.title = nasty;
  Panel p;
  p.title = nasty + " panel";
  p.x_label = nasty + " x";
  p.y_label = nasty + " y";
  p.series = {series({0, 1}, {0, 1}, nasty + " series")};
  p.series[0].color = "#123456\"><script>";
  f.panels = {p};
  const Document doc = parse_ok(render_svg(f));
  std::set<std::string> texts;
  for (const Element* t : find_all(doc, "text")) texts.insert(t->text);
  EXPECT_TRUE(texts.contains(nasty));
  EXPECT_TRUE(texts.contains(nasty + " panel"));
  EXPECT_TRUE(texts.contains(nasty + " x"));
  EXPECT_TRUE(texts.contains(nasty + " y"));
  EXPECT_TRUE(texts.contains(nasty + " series"));
  EXPECT_TRUE(find_all(doc, "script").empty());
  EXPECT_EQ(find_all(doc, "g", "series").at(0)->attr("stroke"), "#123456\"><script>");
}

TEST(RenderSvg, PaletteAndStyles) {
  Panel p;
  for (int i = 0; i < 3; ++i) p.series.push_back(series({0, 1}, {0, 1.0 * i}));
  p.series[1].dashed = true;
  p.series[2].color = "red";
  p.series[2].markers = true;
  const Document doc = parse_ok(render_svg(one_panel(p)));
  const auto groups = find_all(doc, "g", "series");
  ASSERT_EQ(groups.size(), 3U);
  EXPECT_NE(groups[0]->attr("stroke"), "");
  EXPECT_NE(groups[0]->attr("stroke"), groups[1]->attr("stroke"));
  EXPECT_EQ(groups[2]->attr("stroke"), "red");
  EXPECT_EQ(groups[0]->attr("stroke-dasharray"), "");
  EXPECT_NE(groups[1]->attr("stroke-dasharray"), "");
  const auto markers = find_all(doc, "g", "markers");
  ASSERT_EQ(markers.size(), 1U);
  EXPECT_EQ(children(doc, markers[0], "circle").size(), 2U);
  EXPECT_TRUE(find_all(doc, "g", "legend").empty());  // no labels, no legend
}

TEST(WriteSvg, WritesTheRenderedFileAndNamesThePathOnFailure) {
  const Figure f = example_figure();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "svg_plot_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "figure.svg";
  write_svg(file, f);
  std::ifstream in(file, std::ios::binary);
  const std::string written((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(written, render_svg(f));
  std::filesystem::remove_all(dir);

  const std::filesystem::path missing = dir / "no" / "such" / "dir" / "figure.svg";
  try {
    write_svg(missing, f);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find(missing.string()), std::string::npos);
  }
}

}  // namespace
}  // namespace stealthcov::io
