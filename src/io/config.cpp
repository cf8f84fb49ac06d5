#include "stealthcov/io/config.hpp"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <system_error>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <variant>

#include <yaml-cpp/yaml.h>

namespace stealthcov::io {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "null";
  YAML::Emitter emitter;
  emitter << YAML::Flow << node;
  return emitter.c_str();
}

struct Range {
  double lo = -kInf, hi = kInf;
  bool lo_open = false, hi_open = false;

  bool contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string text() const {
    std::ostringstream out;
    out << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
    return out.str();
  }
};
constexpr Range kPositive{0.0, kInf, true, true};
constexpr Range kNonNegative{0.0, kInf, false, true};
constexpr Range kAny{-kInf, kInf, true, true};

// Reads one mapping of the tree, remembering which keys were read so that any other key is
// reported as unknown.
class Section {
 public:
  Section(YAML::Node node, std::string path, const std::string& source)
      : node_(std::move(node)), path_(std::move(path)), source_(source) {
    if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
      fail_at(path_, "must be a mapping", node_);
    }
  }

  bool has(const std::string& key) const { return present() && node_[key].IsDefined(); }

  Section section(const std::string& key) {
    known_.insert(key);
    return Section(present() ? node_[key] : YAML::Node(), key_path(key), source_);
  }

  double number(const std::string& key, double fallback, Range range = kAny) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    const double number = scalar_number(value, key_path(key));
    if (!range.contains(number)) {
      fail_at(key_path(key), "is out of range " + range.text(), value);
    }
    return number;
  }

  int integer(const std::string& key, int fallback, int lo, int hi) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    const double number = scalar_number(value, key_path(key));
    if (number != std::floor(number)) fail_at(key_path(key), "must be an integer", value);
    if (number < lo || number > hi) {
      fail_at(key_path(key),
              "is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", value);
    }
    return static_cast<int>(number);
  }

  bool boolean(const std::string& key, bool fallback) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    bool result = false;
    if (!value.IsScalar() || !YAML::convert<bool>::decode(value, result)) {
      fail_at(key_path(key), "must be true or false", value);
    }
    return result;
  }

  std::string text(const std::string& key, const std::string& fallback) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    if (!value.IsScalar()) fail_at(key_path(key), "must be a string", value);
    return value.Scalar();
  }

  template <typename Enum>
  Enum choice(const std::string& key, Enum fallback, const std::map<std::string, Enum>& allowed) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    if (value.IsScalar()) {
      const auto found = allowed.find(value.Scalar());
      if (found != allowed.end()) return found->second;
    }
    fail_at(key_path(key), "must be one of " + join_keys(allowed), value);
  }

  template <typename Enum>
  std::vector<Enum> choices(const std::string& key, const std::map<std::string, Enum>& allowed) {
    const YAML::Node value = get(key);
    std::vector<Enum> result;
    if (!value.IsDefined() || value.IsNull()) return result;
    if (!value.IsSequence() || value.size() == 0) {
      fail_at(key_path(key), "must be a non-empty list of " + join_keys(allowed), value);
    }
    for (std::size_t k = 0; k < value.size(); ++k) {
      const auto found = value[k].IsScalar() ? allowed.find(value[k].Scalar()) : allowed.end();
      if (found == allowed.end()) {
        fail_at(key_path(key) + "[" + std::to_string(k) + "]", "must be one of " + join_keys(allowed),
                value[k]);
      }
      result.push_back(found->second);
    }
    return result;
  }

  // A fixed-length list of numbers, each in range.
  Vector numbers(const std::string& key, const Vector& fallback, Range range = kAny) {
    const YAML::Node value = get(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    return number_list(value, key_path(key), fallback.size(), range);
  }

  // A non-empty list of any length of numbers, each in range (and whole when integers is set).
  std::vector<double> list(const std::string& key, Range range, bool integers = false) {
    const YAML::Node value = get(key);
    std::vector<double> result;
    if (!value.IsDefined() || value.IsNull()) return result;
    if (!value.IsSequence() || value.size() == 0) fail_at(key_path(key), "must be a non-empty list of numbers", value);
    for (std::size_t k = 0; k < value.size(); ++k) {
      const std::string entry = key_path(key) + "[" + std::to_string(k) + "]";
      const double number = scalar_number(value[k], entry);
      if (!range.contains(number)) fail_at(entry, "is out of range " + range.text(), value[k]);
      if (integers && number != std::floor(number)) fail_at(entry, "must be an integer", value[k]);
      result.push_back(number);
    }
    return result;
  }

  // A list of fixed-length rows of numbers.
  std::vector<Vector> rows(const std::string& key, Index row_length, std::size_t min_rows) {
    const YAML::Node value = get(key);
    std::vector<Vector> result;
    if (!value.IsDefined() || value.IsNull()) return result;
    if (!value.IsSequence() || value.size() < min_rows) {
      fail_at(key_path(key),
              "must be a list of at least " + std::to_string(min_rows) + " rows of " +
                  std::to_string(row_length) + " numbers",
              value);
    }
    for (std::size_t k = 0; k < value.size(); ++k) {
      result.push_back(
          number_list(value[k], key_path(key) + "[" + std::to_string(k) + "]", row_length, kAny));
    }
    return result;
  }

  // Reports keys present in the file that no one read.
  void finish() const {
    if (!present()) return;
    for (const auto& entry : node_) {
      if (!entry.first.IsScalar()) fail_at(key_path("?"), "has a key that is not a name", entry.first);
      const std::string key = entry.first.as<std::string>();
      if (!known_.count(key)) {
        std::string known;
        for (const std::string& k : known_) known += (known.empty() ? "" : ", ") + k;
        fail_at(key_path(key), "is not a known key (known here: " + known + ")", entry.second);
      }
    }
  }

  [[noreturn]] void fail_at(const std::string& key, const std::string& problem,
                            const YAML::Node& value) const {
    throw ConfigError(source_ + ": key '" + key + "' " + problem + " (value: " + describe(value) +
                      ")");
  }
  [[noreturn]] void fail(const std::string& key, const std::string& problem) {
    fail_at(key_path(key), problem, get(key));
  }

 private:
  bool present() const { return node_.IsDefined() && node_.IsMap(); }
  YAML::Node get(const std::string& key) {
    known_.insert(key);
    return present() ? node_[key] : YAML::Node();
  }
  std::string key_path(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  double scalar_number(const YAML::Node& value, const std::string& path) const {
    double number = 0.0;
    if (!value.IsScalar() || !YAML::convert<double>::decode(value, number) || !std::isfinite(number)) {
      fail_at(path, "must be a finite number", value);
    }
    return number;
  }
  Vector number_list(const YAML::Node& value, const std::string& path, Index length,
                     Range range) const {
    if (!value.IsSequence() || static_cast<Index>(value.size()) != length) {
      fail_at(path, "must be a list of " + std::to_string(length) + " numbers", value);
    }
    Vector result(length);
    for (Index k = 0; k < length; ++k) {
      result[k] = scalar_number(value[static_cast<std::size_t>(k)], path);
      if (!range.contains(result[k])) fail_at(path, "has an entry out of range " + range.text(), value);
    }
    return result;
  }
  template <typename Enum>
  static std::string join_keys(const std::map<std::string, Enum>& allowed) {
    std::string joined;
    for (const auto& entry : allowed) joined += (joined.empty() ? "" : ", ") + entry.first;
    return joined;
  }

  YAML::Node node_;
  std::string path_;
  const std::string& source_;
  std::set<std::string> known_;
};

const std::map<std::string, core::StealthMode> kModes{
    {"off", core::StealthMode::Off}, {"paper", core::StealthMode::Paper},
    {"exact", core::StealthMode::Exact}};
const std::map<std::string, core::ObserverRule> kObservers{
    {"best", core::ObserverRule::Best}, {"paper_literal", core::ObserverRule::PaperLiteral}};
const std::map<std::string, core::OrientationBasis> kBases{
    {"svd", core::OrientationBasis::Svd}, {"delete_column", core::OrientationBasis::DeleteColumn}};
const std::map<std::string, InputKind> kInputs{{"none", InputKind::Zero},
                                               {"zero", InputKind::Zero},
                                               {"constant", InputKind::Constant},
                                               {"circle", InputKind::Circle},
                                               {"waypoints", InputKind::Waypoints},
                                               {"replay", InputKind::Replay},
                                               {"oracle", InputKind::Oracle},
                                               {"confidence", InputKind::Confidence}};
const std::map<std::string, InputKind> kExperimentOperators{{"none", InputKind::Zero},
                                                            {"oracle", InputKind::Oracle},
                                                            {"confidence", InputKind::Confidence},
                                                            {"replay", InputKind::Replay}};

void parse_guidance(Section& guidance, const sim::SimulationConfig& sim, GuidanceSpec& spec) {
  operators::PatchOperatorParams& patrol = spec.patrol;
  patrol.start_time = guidance.number("start", patrol.start_time, kNonNegative);
  patrol.view_distance = guidance.number("view_distance", sim.coverage.sensing.distance, kPositive);
  patrol.rescore_period = guidance.number("rescore_period", patrol.rescore_period, kPositive);
  patrol.dwell_timeout = guidance.number("dwell_timeout", patrol.dwell_timeout, kPositive);
  patrol.travel_timeout = guidance.number("travel_timeout", patrol.travel_timeout, kPositive);
  patrol.improvement = guidance.number("improvement", patrol.improvement, Range{0.0, 1.0, false, true});
  patrol.min_badness = guidance.number("min_badness", patrol.min_badness, Range{0.0, 1.0, false, true});
  patrol.revisit_cooldown = guidance.number("revisit_cooldown", patrol.revisit_cooldown, kNonNegative);
  patrol.arrive_distance = guidance.number("arrive_distance", patrol.arrive_distance, kPositive);
  patrol.arrive_angle = guidance.number("arrive_angle", patrol.arrive_angle, kPositive);
  patrol.command_period = guidance.number("command_period", patrol.command_period, kPositive);
  patrol.pilot.position_gain = guidance.number("position_gain", patrol.pilot.position_gain, kPositive);
  patrol.pilot.angle_gain = guidance.number("angle_gain", patrol.pilot.angle_gain, kPositive);
  patrol.pilot.limits = sim.command_limits;
  patrol.flight = sim.controller.safety;
  const double patch_size = guidance.number("patch_size", spec.oracle.patch_size, kPositive);
  spec.oracle.patch_size = patch_size;
  spec.confidence.patch_size = patch_size;
  spec.oracle.threshold = guidance.number("threshold", spec.oracle.threshold, kPositive);
  spec.confidence.saturation_weight =
      guidance.number("saturation_weight", spec.confidence.saturation_weight, kPositive);
  guidance.finish();
}
const std::map<std::string, recon::DepthNoiseMode> kNoiseModels{
    {"none", recon::DepthNoiseMode::none}, {"nguyen2012", recon::DepthNoiseMode::nguyen2012}};
const std::map<std::string, recon::SceneMaterials> kSceneMaterials{
    {"textured", recon::SceneMaterials::textured}, {"flat_furniture", recon::SceneMaterials::flat_furniture}};
const std::map<std::string, recon::ReconstructionMode> kReconstructionModes{
    {"depth", recon::ReconstructionMode::depth}, {"rgb_stereo", recon::ReconstructionMode::rgb_stereo}};

constexpr double kDegree = std::numbers::pi / 180.0;

// reconstruction.stereo (README: configuration keys). depth_max is reconstruction.fusion.depth_max.
void parse_stereo(Section& stereo, recon::StereoConfig& sc, double depth_max) {
  sc.image.noise_sigma = stereo.number("noise_sigma", sc.image.noise_sigma, Range{0.0, 64.0});
  sc.image.blur_sigma = stereo.number("blur_sigma", sc.image.blur_sigma, Range{0.0, 10.0});
  Section keyframe = stereo.section("keyframe");
  sc.keyframes.min_translation = keyframe.number("translation", sc.keyframes.min_translation, kPositive);
  sc.keyframes.min_rotation =
      keyframe.number("rotation_deg", sc.keyframes.min_rotation / kDegree, Range{0.0, 180.0, true, false}) * kDegree;
  sc.keyframes.max_keyframes = keyframe.integer("history", sc.keyframes.max_keyframes, 2, 100000);
  keyframe.finish();
  Section pairs = stereo.section("pairs");
  sc.pairs.target_ratio = pairs.number("target_ratio", sc.pairs.target_ratio, kPositive);
  sc.pairs.min_ratio = pairs.number("min_ratio", sc.pairs.min_ratio, kNonNegative);
  sc.pairs.max_ratio = pairs.number("max_ratio", sc.pairs.max_ratio, kPositive);
  if (!(sc.pairs.min_ratio <= sc.pairs.target_ratio && sc.pairs.target_ratio <= sc.pairs.max_ratio)) {
    pairs.fail("target_ratio", "must lie in [min_ratio, max_ratio]");
  }
  sc.pairs.max_rotation =
      pairs.number("max_rotation_deg", sc.pairs.max_rotation / kDegree, Range{0.0, 180.0, true, false}) * kDegree;
  sc.pairs.min_overlap = pairs.number("min_overlap", sc.pairs.min_overlap, Range{0.0, 1.0});
  sc.pairs.max_sources = pairs.integer("sources", sc.pairs.max_sources, 1, 2);
  pairs.finish();
  sc.depth_range.min_depth = stereo.number("min_depth", sc.depth_range.min_depth, Range{0.0, depth_max, true, true});
  Section prior = stereo.section("prior");
  sc.depth_range.min_model_coverage = prior.number("model_coverage", sc.depth_range.min_model_coverage, Range{0.0, 1.0});
  sc.depth_range.model_margin = prior.number("margin", sc.depth_range.model_margin, Range{0.0, 10.0});
  prior.finish();
  Section sgbm = stereo.section("sgbm");
  recon::MatchingParams& m = sc.matching;
  m.block_size = sgbm.integer("block_size", m.block_size, 1, 11);
  if (m.block_size % 2 == 0) sgbm.fail("block_size", "must be odd");
  m.p1 = sgbm.integer("p1", m.p1, 0, 1000000);
  m.p2 = sgbm.integer("p2", m.p2, 0, 1000000);
  const int area = m.block_size * m.block_size;
  if ((m.p2 > 0 ? m.p2 : 32 * area) <= (m.p1 > 0 ? m.p1 : 8 * area)) sgbm.fail("p2", "must exceed p1");
  m.uniqueness = sgbm.integer("uniqueness", m.uniqueness, 0, 100);
  m.speckle_window = sgbm.integer("speckle_window", m.speckle_window, 0, 100000);
  m.speckle_range = sgbm.integer("speckle_range", m.speckle_range, 0, 64);
  m.left_right_tolerance = sgbm.integer("left_right_tolerance", m.left_right_tolerance, 0, 64);
  m.pre_filter_cap = sgbm.integer("pre_filter_cap", m.pre_filter_cap, 1, 63);
  m.max_disparities = sgbm.integer("max_disparities", m.max_disparities, 16, 512);
  if (m.max_disparities % 16 != 0) sgbm.fail("max_disparities", "must be a multiple of 16");
  sgbm.finish();
  m.texture_threshold = stereo.number("texture_threshold", m.texture_threshold, Range{0.0, 255.0});
  sc.consistency = stereo.number("consistency", sc.consistency, Range{0.0, 1.0, true, false});
  stereo.finish();
}

Vector3 as3(const Vector& v) { return v.head<3>(); }

void apply_override(YAML::Node& root, const Override& change) {
  YAML::Node value;
  try {
    value = YAML::Load(change.value);
  } catch (const YAML::Exception& error) {
    throw ConfigError("--set " + change.key + ": value '" + change.value +
                      "' is not valid YAML: " + error.what());
  }
  std::vector<std::string> parts;
  std::stringstream stream(change.key);
  for (std::string part; std::getline(stream, part, '.');) {
    if (part.empty()) throw ConfigError("--set: key '" + change.key + "' has an empty component");
    parts.push_back(part);
  }
  // yaml-cpp nodes are handles: walk by reassigning a handle to each child in turn.
  std::vector<YAML::Node> chain{root};
  for (std::size_t k = 0; k + 1 < parts.size(); ++k) {
    YAML::Node child = chain.back()[parts[k]];
    if (child.IsDefined() && !child.IsNull() && !child.IsMap()) {
      throw ConfigError("--set " + change.key + ": '" + parts[k] + "' is not a section");
    }
    if (!child.IsDefined() || child.IsNull()) {
      chain.back()[parts[k]] = YAML::Node(YAML::NodeType::Map);
      child = chain.back()[parts[k]];
    }
    chain.push_back(child);
  }
  chain.back()[parts.back()] = value;
}

// The name a value has in one of the tables above ("unknown" for a value no table names).
template <typename Value>
const char* name_of(const std::map<std::string, Value>& names, Value value) {
  for (const auto& [name, entry] : names) if (entry == value) return name.c_str();
  return "unknown";
}

}  // namespace

const char* to_string(core::StealthMode mode) { return name_of(kModes, mode); }
const char* to_string(core::ObserverRule rule) { return name_of(kObservers, rule); }
const char* to_string(core::OrientationBasis basis) { return name_of(kBases, basis); }
const char* to_string(recon::DepthNoiseMode mode) { return name_of(kNoiseModels, mode); }
const char* to_string(recon::SceneMaterials materials) { return name_of(kSceneMaterials, materials); }
const char* to_string(recon::ReconstructionMode mode) { return name_of(kReconstructionModes, mode); }
const char* to_string(InputKind kind) { return name_of(kInputs, kind); }

Override parse_override(const std::string& text) {
  const auto equals = text.find('=');
  if (equals == std::string::npos || equals == 0) {
    throw ConfigError("--set '" + text + "': expected key.path=value");
  }
  return {text.substr(0, equals), text.substr(equals + 1)};
}

ScenarioConfig parse_scenario(const YAML::Node& input_root, const std::string& source,
                              const std::filesystem::path& base_dir,
                              const std::vector<Override>& overrides) {
  YAML::Node root = YAML::Clone(input_root);
  if (!root.IsDefined() || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(source + ": the top level must be a mapping");
  for (const Override& change : overrides) apply_override(root, change);
  const std::string where = overrides.empty() ? source : source + " (with --set overrides)";

  ScenarioConfig config;
  sim::SimulationConfig& sim = config.simulation;
  Section top(root, "", where);

  Section scenario = top.section("scenario");
  config.name = scenario.text("name", "scenario");
  config.duration = scenario.number("duration", config.duration, kPositive);
  sim.dt = scenario.number("dt", sim.dt, Range{0.0, 1.0, true, false});

  Section grid = top.section("grid");
  core::GridSpec& g = sim.grid;
  g.lo = as3(grid.numbers("lo", g.lo, kAny));
  g.hi = as3(grid.numbers("hi", g.hi, kAny));
  g.cell_size = grid.number("cell_size", g.cell_size, kPositive);
  g.num_yaw_bins = grid.integer("yaw_bins", g.num_yaw_bins, 1, 360);
  g.num_pitch_bins = grid.integer("pitch_bins", g.num_pitch_bins, 1, 90);
  const Vector pitch_range = grid.numbers("pitch_range", Vector2(g.pitch_lo, g.pitch_hi),
                                          Range{0.0, std::numbers::pi / 2.0});
  g.pitch_lo = pitch_range[0];
  g.pitch_hi = pitch_range[1];
  if (!(g.pitch_hi > g.pitch_lo)) grid.fail("pitch_range", "must be increasing");
  for (int k = 0; k < 3; ++k) {
    const double cells = (g.hi[k] - g.lo[k]) / g.cell_size;
    if (!(g.hi[k] > g.lo[k])) grid.fail("hi", "must exceed grid.lo on every axis");
    if (std::abs(cells - std::round(cells)) > 1e-9 * std::max(1.0, cells)) {
      grid.fail("cell_size", "must divide every side of [grid.lo, grid.hi] into whole cells");
    }
  }
  const double num_cells = std::round((g.hi - g.lo).prod() / std::pow(g.cell_size, 3)) *
                           g.num_yaw_bins * g.num_pitch_bins;
  if (num_cells > 2e9) grid.fail("cell_size", "gives more than 2e9 cells");
  grid.finish();

  Section sensing = top.section("sensing");
  core::SensingParams& s = sim.coverage.sensing;
  s.distance = sensing.number("D", s.distance, kPositive);
  s.sigma_axis = sensing.number("sigma1", s.sigma_axis, kPositive);
  s.sigma_direction = sensing.number("sigma2", s.sigma_direction, kPositive);
  s.sigma_distance = sensing.number("sigma3", s.sigma_distance, kPositive);
  s.sigma_bar_axis = sensing.number("sigma_bar1", s.sigma_bar_axis, kPositive);
  s.sigma_bar_direction = sensing.number("sigma_bar2", s.sigma_bar_direction, kPositive);
  sensing.finish();

  Section importance = top.section("importance");
  core::ImportanceParams& imp = sim.coverage.importance;
  imp.delta = importance.number("delta", imp.delta, kPositive);
  imp.initial = importance.number("initial", imp.initial, Range{0.0, 1.0});
  imp.observer = importance.choice("observer", imp.observer, kObservers);
  importance.finish();

  Section evaluation = top.section("evaluation");
  core::EvaluationParams& eval = sim.coverage.evaluation;
  eval.threads = evaluation.integer("threads", eval.threads, 0, 1024);
  eval.culling = evaluation.boolean("culling", eval.culling);
  eval.cull_epsilon = evaluation.number("cull_epsilon", eval.cull_epsilon, Range{0.0, 1e-3, true, false});
  evaluation.finish();

  Section performance = top.section("performance");
  core::PerformanceParams& perf = sim.coverage.performance;
  perf.gamma = performance.number("gamma", perf.gamma, kNonNegative);
  perf.alpha_gain = performance.number("a", perf.alpha_gain, kPositive);
  sim.controller.slack_weight = performance.number("slack_weight", sim.controller.slack_weight, kPositive);
  performance.finish();

  Section safety = top.section("safety");
  core::SafetyParams& safe = sim.controller.safety;
  safe.flight_lo = as3(safety.numbers("flight_lo", safe.flight_lo));
  safe.flight_hi = as3(safety.numbers("flight_hi", safe.flight_hi));
  if (!(safe.flight_hi.array() > safe.flight_lo.array()).all()) {
    safety.fail("flight_hi", "must exceed safety.flight_lo on every axis");
  }
  safe.pitch_min = safety.number("pitch_min", safe.pitch_min, Range{0.0, std::numbers::pi / 2.0, true, false});
  safe.pitch_max = safety.number("pitch_max", safe.pitch_max, Range{0.0, std::numbers::pi / 2.0, true, false});
  if (!(safe.pitch_max > safe.pitch_min)) safety.fail("pitch_max", "must exceed safety.pitch_min");
  safe.barrier_gain = safety.number("barrier_gain", safe.barrier_gain, kPositive);
  if (safe.barrier_gain * sim.dt > 1.0) {
    safety.fail("barrier_gain", "times scenario.dt must be at most 1 (else a step can leave P)");
  }
  safe.input_limit = safety.number("input_limit", safe.input_limit, kPositive);
  safety.finish();

  Section stealth = top.section("stealth");
  core::StealthParams& st = sim.controller.stealth;
  st.mode = stealth.choice("mode", st.mode, kModes);
  st.basis = stealth.choice("basis", st.basis, kBases);
  st.deleted_column = stealth.integer("deleted_column", st.deleted_column, 0, 2);
  st.rank_tolerance = stealth.number("rank_tolerance", st.rank_tolerance, Range{0.0, 1.0, true, true});
  st.penalty_weight = stealth.number("penalty_weight", st.penalty_weight, kPositive);
  st.command_weight = stealth.number("command_weight", st.command_weight, kPositive);
  st.restoration_iterations = stealth.integer("restoration_iterations", st.restoration_iterations, 0, 20);
  stealth.finish();
  sim.mode = st.mode;

  config.variants = scenario.choices("variants", kModes);
  if (config.variants.empty()) config.variants = {st.mode};
  scenario.finish();

  Section op = top.section("operator");
  sim::CommandLimits& limits = sim.command_limits;
  limits.linear = op.number("max_linear", limits.linear, kPositive);
  limits.angular = op.number("max_angular", limits.angular, kPositive);
  limits.deadman_timeout = op.number("deadman_timeout", limits.deadman_timeout, kPositive);
  Section input = op.section("input");
  OperatorInputSpec& spec = config.input;
  spec.kind = input.choice("type", spec.kind, kInputs);
  if (spec.kind == InputKind::Constant) {
    spec.value = input.numbers("value", Vector5::Zero(), kAny);
  }
  if (spec.kind == InputKind::Circle) {
    spec.angular_frequency = input.number("omega", spec.angular_frequency, kAny);
    spec.angular_rate = input.numbers("angular_rate", spec.angular_rate, kAny);
  }
  if (spec.kind == InputKind::Waypoints) {
    const std::vector<Vector> rows = input.rows("waypoints", 6, 2);
    if (rows.empty()) input.fail("waypoints", "is required for type waypoints");
    for (std::size_t k = 0; k < rows.size(); ++k) {
      if (k > 0 && !(rows[k][0] > rows[k - 1][0])) {
        input.fail("waypoints", "times (first column) must increase strictly");
      }
      spec.waypoints.push_back({rows[k][0], rows[k].tail<5>()});
    }
  }
  if (spec.kind == InputKind::Replay) {
    const std::string file = input.text("file", "");
    if (file.empty()) input.fail("file", "is required for type replay");
    spec.file = std::filesystem::path(file).is_absolute() ? std::filesystem::path(file) : base_dir / file;
    spec.commands = read_command_csv(spec.file);  // read now: a bad file fails before any output
  }
  input.finish();
  Section guidance = op.section("guidance");
  parse_guidance(guidance, sim, spec.guidance);
  op.finish();

  Section drones = top.section("drones");
  const std::vector<Vector> poses = drones.rows("initial", 5, 1);
  if (poses.empty()) {
    drones.fail("initial", "is required: a list of [x, y, z, yaw, pitch] rows");
  }
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Vector& pose = poses[i];
    const std::string row = "initial[" + std::to_string(i) + "]";
    if (!(pose.head<3>().array() >= safe.flight_lo.array()).all() ||
        !(pose.head<3>().array() <= safe.flight_hi.array()).all()) {
      drones.fail("initial", row + " lies outside the flight field [safety.flight_lo, safety.flight_hi]");
    }
    if (pose[4] < safe.pitch_min || pose[4] > safe.pitch_max) {
      drones.fail("initial", row + " has a pitch outside [safety.pitch_min, safety.pitch_max]");
    }
    sim.initial_poses.push_back(pose);
  }
  drones.finish();

  Section output = top.section("output");
  config.record_every = output.integer("record_every", config.record_every, 1, 1000000);
  config.plots = output.boolean("plots", config.plots);
  output.finish();

  Section recon_section = top.section("reconstruction");
  recon::ReconstructionConfig& rc = config.reconstruction;
  rc.enabled = recon_section.boolean("enabled", rc.enabled);
  const std::string scene = recon_section.text("scene", "");
  if (!scene.empty()) {
    rc.scene = std::filesystem::path(scene).is_absolute() ? std::filesystem::path(scene) : base_dir / scene;
    std::error_code error;  // a name too long for the file system is no file either, not a throw
    if (!std::filesystem::is_regular_file(rc.scene, error)) recon_section.fail("scene", "names no file");
  } else if (rc.enabled) {
    recon_section.fail("scene", "is required when reconstruction.enabled is true");
  }
  rc.materials = recon_section.choice("materials", rc.materials, kSceneMaterials);
  if (rc.materials == recon::SceneMaterials::flat_furniture && rc.scene.extension() != ".yaml" &&
      rc.scene.extension() != ".yml") {
    recon_section.fail("materials", "flat_furniture needs a scene YAML of boxes (reconstruction.scene)");
  }
  rc.capture_period = recon_section.number("capture_period", rc.capture_period, kPositive);
  Section camera = recon_section.section("camera");
  rc.width = camera.integer("width", rc.width, 16, 8192);
  rc.height = camera.integer("height", rc.height, 16, 8192);
  rc.hfov_deg = camera.number("hfov_deg", rc.hfov_deg, Range{0.0, 180.0, true, true});
  camera.finish();
  Section noise = recon_section.section("noise");
  rc.noise = noise.choice("model", rc.noise, kNoiseModels);
  rc.noise_seed = static_cast<std::uint64_t>(
      noise.integer("seed", static_cast<int>(rc.noise_seed), 0, std::numeric_limits<int>::max()));
  noise.finish();
  Section fusion = recon_section.section("fusion");
  rc.fusion.voxel_length = fusion.number("voxel", rc.fusion.voxel_length, Range{0.0, 1.0, true, false});
  rc.fusion.sdf_trunc = fusion.number("truncation", rc.fusion.sdf_trunc, kPositive);
  if (!(rc.fusion.sdf_trunc > rc.fusion.voxel_length)) {
    fusion.fail("truncation", "must exceed reconstruction.fusion.voxel");
  }
  rc.fusion.depth_max = fusion.number("depth_max", rc.fusion.depth_max, kPositive);
  fusion.finish();
  rc.mode = recon_section.choice("mode", rc.mode, kReconstructionModes);
  Section stereo = recon_section.section("stereo");
  parse_stereo(stereo, rc.stereo, rc.fusion.depth_max);
  rc.metrics_period = recon_section.number("metrics_period", rc.metrics_period, kPositive);
  Section observable = recon_section.section("observable");
  rc.observable_spacing = observable.number("spacing", rc.observable_spacing, Range{0.01, kInf, false, true});
  rc.observable_max_range = observable.number("max_range", rc.observable_max_range, kPositive);
  observable.finish();
  rc.sample_density = recon_section.number("sample_density", rc.sample_density, Range{1.0, 1e6});
  recon_section.finish();
  if (looks_at_the_model(spec.kind) && !rc.enabled) {
    input.fail("type", "looks at the live model, so it needs reconstruction.enabled: true");
  }

  Section experiment = top.section("experiment");
  ExperimentConfig& ex = config.experiment;
  ex.operators = experiment.choices("operators", kExperimentOperators);
  ex.enabled = !ex.operators.empty();
  for (double seed : experiment.list("seeds", Range{0.0, double(std::numeric_limits<int>::max())}, true)) {
    ex.seeds.push_back(static_cast<int>(seed));
  }
  if (ex.enabled && ex.seeds.empty()) ex.seeds = {static_cast<int>(rc.noise_seed)};
  if (!ex.enabled && experiment.has("seeds")) experiment.fail("seeds", "needs experiment.operators");
  ex.initial_jitter = experiment.number("initial_jitter", ex.initial_jitter, kNonNegative);
  ex.snapshot_times = experiment.list("snapshots", Range{0.0, config.duration});
  for (InputKind kind : ex.operators) {
    if (looks_at_the_model(kind) && !rc.enabled) {
      experiment.fail("operators", "has an operator that looks at the live model, so it needs reconstruction.enabled: true");
    }
    if (kind == InputKind::Replay && spec.kind != InputKind::Replay) {
      experiment.fail("operators", "has replay, which replays operator.input's file: set operator.input.type: replay");
    }
  }
  if (ex.enabled && config.variants.size() != 1) {
    experiment.fail("operators", "runs one stealth mode: give scenario.variants one entry or none");
  }
  experiment.finish();

  top.finish();
  return config;
}

ScenarioConfig load_scenario(const std::filesystem::path& path,
                             const std::vector<Override>& overrides) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw ConfigError(path.string() + ": cannot open the file");
  } catch (const YAML::Exception& error) {
    throw ConfigError(path.string() + ": not valid YAML: " + error.what());
  }
  return parse_scenario(root, path.string(), path.parent_path(), overrides);
}

namespace {

// One row t,vx,vy,vz,wh,wv of a command file; the reason when it is not one.
std::variant<sim::HumanCommand, std::string> parse_command_row(const std::string& line) {
  std::stringstream fields(line);
  std::vector<double> values;
  for (std::string field; std::getline(fields, field, ',');) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(field, &used));
      if (field.find_first_not_of(" \t\r", used) != std::string::npos) throw std::invalid_argument(field);
    } catch (const std::exception&) {
      return "'" + field + "' is not a number";
    }
  }
  if (values.size() != 6) return "expected 6 columns t,vx,vy,vz,wh,wv, found " + std::to_string(values.size());
  for (double v : values) {
    if (!std::isfinite(v)) return std::string("non-finite value");
  }
  sim::HumanCommand command;
  command.time = values[0];
  for (int k = 0; k < 5; ++k) command.value[k] = values[static_cast<std::size_t>(k) + 1];
  return command;
}

}  // namespace

std::vector<sim::HumanCommand> read_command_csv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path.string() + ": cannot open the command file");
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::vector<sim::HumanCommand> commands;
  std::size_t line_start = 0;
  for (int line_number = 1; line_start < text.size(); ++line_number) {
    const std::size_t line_end = std::min(text.find('\n', line_start), text.size());
    const std::string line = text.substr(line_start, line_end - line_start);
    const bool unterminated = line_end == text.size();
    line_start = line_end + 1;
    if (line.empty() || line[0] == '#') continue;
    if (line_number == 1 && line.rfind("t,", 0) == 0) continue;  // header
    const std::string where = path.string() + ":" + std::to_string(line_number);
    std::variant<sim::HumanCommand, std::string> row = parse_command_row(line);
    if (const std::string* reason = std::get_if<std::string>(&row)) {
      // A recording killed mid-write ends in part of a row: what came before it replays.
      if (unterminated) {
        std::cerr << "stealthcov: warning: " << where << ": the last line is cut (" << *reason
                  << "), as a killed recording leaves it; ignored\n";
        break;
      }
      throw ConfigError(where + ": " + *reason);
    }
    const sim::HumanCommand& command = std::get<sim::HumanCommand>(row);
    if (!commands.empty() && command.time < commands.back().time) throw ConfigError(where + ": time goes backwards");
    commands.push_back(command);
  }
  return commands;
}

}  // namespace stealthcov::io
