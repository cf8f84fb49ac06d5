#include "stealthcov/io/config.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <iterator>
#include <limits>
#include <map>
#include <numbers>
#include <sstream>
#include <system_error>
#include <variant>

#include <yaml-cpp/yaml.h>

#include "config_table.hpp"

namespace stealthcov::io {
namespace {

using config_table::Context;
using config_table::Key;
using config_table::SectionKeys;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kHalfPi = std::numbers::pi / 2.0;

const Names<core::StealthMode> kModes{
    {"off", core::StealthMode::Off}, {"paper", core::StealthMode::Paper}, {"exact", core::StealthMode::Exact}};
const Names<core::ObserverRule> kObservers{
    {"best", core::ObserverRule::Best}, {"paper_literal", core::ObserverRule::PaperLiteral}};
const Names<core::OrientationBasis> kBases{
    {"svd", core::OrientationBasis::Svd}, {"delete_column", core::OrientationBasis::DeleteColumn}};
const Names<InputKind> kInputs{{"none", InputKind::Zero},
                               {"zero", InputKind::Zero},
                               {"constant", InputKind::Constant},
                               {"circle", InputKind::Circle},
                               {"waypoints", InputKind::Waypoints},
                               {"replay", InputKind::Replay},
                               {"oracle", InputKind::Oracle},
                               {"confidence", InputKind::Confidence}};
const Names<InputKind> kExperimentOperators{{"none", InputKind::Zero},
                                            {"oracle", InputKind::Oracle},
                                            {"confidence", InputKind::Confidence},
                                            {"replay", InputKind::Replay}};
const Names<recon::DepthNoiseMode> kNoiseModels{
    {"none", recon::DepthNoiseMode::none}, {"nguyen2012", recon::DepthNoiseMode::nguyen2012}};
const Names<recon::SceneMaterials> kSceneMaterials{
    {"textured", recon::SceneMaterials::textured}, {"flat_furniture", recon::SceneMaterials::flat_furniture}};
const Names<Ros2Discovery> kRos2Discoveries{{"localhost", Ros2Discovery::Localhost}, {"subnet", Ros2Discovery::Subnet}};
const Names<recon::ReconstructionMode> kReconstructionModes{
    {"depth", recon::ReconstructionMode::depth}, {"rgb_stereo", recon::ReconstructionMode::rgb_stereo}};

std::filesystem::path resolve(const std::string& file, const std::filesystem::path& base_dir) {
  return std::filesystem::path(file).is_absolute() ? std::filesystem::path(file) : base_dir / file;
}

std::function<bool(const ScenarioConfig&)> input_is(InputKind kind) {
  return [kind](const ScenarioConfig& c) { return c.input.kind == kind; };
}

// Every key of a scenario file, in the README's order.
std::vector<Key> make_scenario_keys() {
  std::vector<Key> keys;
  using config_table::vector_json;

  SectionKeys scenario(keys, "scenario", [](auto& c) -> auto& { return c; });
  scenario.text("name", &ScenarioConfig::name, "name used in plots and the summary")
      .number("duration", &ScenarioConfig::duration, kPositive, "simulated seconds");
  SectionKeys(keys, "scenario", [](auto& c) -> auto& { return c.simulation; })
      .number("dt", &sim::SimulationConfig::dt, Range{0.0, 1.0, true, false}, "control step, s");
  scenario.custom(
      "variants", "list of `off`, `paper`, `exact`", "stealth modes to run one after the other (or `stealth.mode`)",
      [](ConfigSection& s, ScenarioConfig& c, const Context&) {
        std::vector<core::StealthMode> variants = s.choices("variants", kModes);
        if (!variants.empty()) c.variants = std::move(variants);
      },
      [](const ScenarioConfig& c) {
        nlohmann::json names = nlohmann::json::array();
        for (core::StealthMode mode : c.variants) names.push_back(to_string(mode));
        return names;
      });

  SectionKeys(keys, "drones", [](auto& c) -> auto& { return c.simulation; })
      .custom(
          "initial", "rows of 5 numbers", "one `[x, y, z, yaw, pitch]` per drone, inside P and the pitch limits",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            c.simulation.initial_poses.clear();
            for (const Vector& pose : s.rows("initial", 5, 1)) c.simulation.initial_poses.push_back(pose);
            if (c.simulation.initial_poses.empty()) s.fail("initial", "is required: a list of [x, y, z, yaw, pitch] rows");
          },
          [](const ScenarioConfig& c) {
            nlohmann::json rows = nlohmann::json::array();
            for (const Vector5& pose : c.simulation.initial_poses) rows.push_back(vector_json(pose));
            return rows;
          });

  SectionKeys grid(keys, "grid", [](auto& c) -> auto& { return c.simulation.grid; });
  using core::GridSpec;
  grid.numbers("lo", &GridSpec::lo, kAnyNumber, "lower corner of Q; every side a whole number of cells")
      .numbers("hi", &GridSpec::hi, kAnyNumber, "upper corner of Q")
      .number("cell_size", &GridSpec::cell_size, kPositive, "Δq")
      .integer("yaw_bins", &GridSpec::num_yaw_bins, 1, 360, "nh")
      .integer("pitch_bins", &GridSpec::num_pitch_bins, 1, 90, "nv")
      .custom(
          "pitch_range", "2 increasing numbers, each " + config_table::allowed_text(Range{0.0, kHalfPi}),
          "Φv = (lo, hi]",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            GridSpec& g = c.simulation.grid;
            const Vector range = s.numbers("pitch_range", 2, Vector2(g.pitch_lo, g.pitch_hi), Range{0.0, kHalfPi});
            if (!(range[1] > range[0])) s.fail("pitch_range", "must be increasing");
            g.pitch_lo = range[0];
            g.pitch_hi = range[1];
          },
          [](const ScenarioConfig& c) {
            return nlohmann::json{c.simulation.grid.pitch_lo, c.simulation.grid.pitch_hi};
          });

  using core::SensingParams;
  SectionKeys(keys, "sensing", [](auto& c) -> auto& { return c.simulation.coverage.sensing; })
      .number("D", &SensingParams::distance, kPositive, "ideal viewing distance")
      .number("sigma1", &SensingParams::sigma_axis, kPositive, "width of f1 across the optical axis")
      .number("sigma2", &SensingParams::sigma_direction, kPositive, "width of f1 in direction")
      .number("sigma3", &SensingParams::sigma_distance, kPositive, "width of f1 in distance")
      .number("sigma_bar1", &SensingParams::sigma_bar_axis, kPositive, "width of f2 across the optical axis")
      .number("sigma_bar2", &SensingParams::sigma_bar_direction, kPositive, "width of f2 in direction");

  using core::ImportanceParams;
  SectionKeys(keys, "importance", [](auto& c) -> auto& { return c.simulation.coverage.importance; })
      .number("delta", &ImportanceParams::delta, kPositive, "δ")
      .number("initial", &ImportanceParams::initial, Range{0.0, 1.0}, "φ0")
      .choice("observer", &ImportanceParams::observer, kObservers, "the observer of φ; `paper_literal` is the paper's (errata E1)");

  SectionKeys(keys, "performance", [](auto& c) -> auto& { return c.simulation.coverage.performance; })
      .number("gamma", &core::PerformanceParams::gamma, kNonNegative, "γ, required decay rate of J")
      .number("a", &core::PerformanceParams::alpha_gain, kPositive, "α(b) = a·b");
  SectionKeys(keys, "performance", [](auto& c) -> auto& { return c.simulation.controller; })
      .number("slack_weight", &core::ControllerParams::slack_weight, kPositive, "w_s");

  using core::SafetyParams;
  SectionKeys(keys, "safety", [](auto& c) -> auto& { return c.simulation.controller.safety; })
      .numbers("flight_lo", &SafetyParams::flight_lo, kAnyNumber, "lower corner of P")
      .numbers("flight_hi", &SafetyParams::flight_hi, kAnyNumber, "upper corner of P")
      .number("pitch_min", &SafetyParams::pitch_min, Range{0.0, kHalfPi, true, false}, "gimbal limit on θv, below")
      .number("pitch_max", &SafetyParams::pitch_max, Range{0.0, kHalfPi, true, false}, "gimbal limit on θv, above")
      .number("barrier_gain", &SafetyParams::barrier_gain, kPositive, "a_f; a_f·dt ≤ 1 so that no step leaves P")
      .number("input_limit", &SafetyParams::input_limit, kPositive, "u_max per component of u_a");

  SectionKeys(keys, "stealth", [](auto& c) -> auto& { return c; })
      .custom(
          "mode", "`exact`, `off`, `paper`",
          "the one stealth mode to run (SPEC 7), short for `scenario.variants: [mode]`; give one of the two",
          [](ConfigSection& s, ScenarioConfig& c, const Context& context) {
            if (!s.has("mode")) return;
            const core::StealthMode mode = s.choice<core::StealthMode>("mode", kRequired, kModes);
            if (context.given("scenario.variants")) {
              s.fail("mode", "and scenario.variants both choose the modes run: give one of the two");
            }
            c.variants = {mode};
          },
          nullptr)
      .default_is("`exact`");
  using core::StealthParams;
  SectionKeys(keys, "stealth", [](auto& c) -> auto& { return c.simulation.controller.stealth; })
      .choice("basis", &StealthParams::basis, kBases,
              "basis of the orientation nullspace; `delete_column` is the paper's construction (errata E2)")
      .integer("deleted_column", &StealthParams::deleted_column, 0, 2, "column deleted by `delete_column`")
      .number("rank_tolerance", &StealthParams::rank_tolerance, Range{0.0, 1.0, true, true},
              "relative singular-value cut of the basis and pseudo-inverses")
      .number("penalty_weight", &StealthParams::penalty_weight, kPositive, "w_t when stealth is relaxed")
      .integer("restoration_iterations", &StealthParams::restoration_iterations, 0, 20,
               "Gauss–Newton restoration steps (`exact`)")
      .number("command_weight", &StealthParams::command_weight, kPositive,
              "w_h, the weight of ‖u_h′ − u_h‖² when the swarm cannot follow the command (SPEC 7; the command is "
              "applied exactly whenever it can be)");

  using sim::CommandLimits;
  SectionKeys(keys, "operator", [](auto& c) -> auto& { return c.simulation.command_limits; })
      .number("max_linear", &CommandLimits::linear, kPositive, "command limit per linear component")
      .number("max_angular", &CommandLimits::angular, kPositive, "command limit per angular component")
      .number("deadman_timeout", &CommandLimits::deadman_timeout, kPositive, "s without a fresh command → u_h = 0");

  SectionKeys input(keys, "operator.input", [](auto& c) -> auto& { return c.input; });
  input
      .choice("type", &OperatorInputSpec::kind, kInputs,
              "the operator model; `zero` is `none`; `oracle` and `confidence` need `reconstruction.enabled`")
      .numbers("value", &OperatorInputSpec::value, kAnyNumber, "`constant`: `[vx, vy, vz, wh, wv]`")
      .when(input_is(InputKind::Constant))
      .number("omega", &OperatorInputSpec::angular_frequency, kAnyNumber, "`circle`: ω of E-circle")
      .when(input_is(InputKind::Circle))
      .numbers("angular_rate", &OperatorInputSpec::angular_rate, kAnyNumber, "`circle`: a constant `[wh, wv]` added")
      .when(input_is(InputKind::Circle))
      .custom(
          "waypoints", "rows of 6 numbers, times increasing",
          "`waypoints`: rows `[t, x, y, z, yaw, pitch]`; the command is the slope of the current segment",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            const std::vector<Vector> rows = s.rows("waypoints", 6, 2);
            if (rows.empty()) s.fail("waypoints", "is required for type waypoints");
            c.input.waypoints.clear();
            for (std::size_t k = 0; k < rows.size(); ++k) {
              if (k > 0 && !(rows[k][0] > rows[k - 1][0])) s.fail("waypoints", "times (first column) must increase strictly");
              c.input.waypoints.push_back({rows[k][0], rows[k].tail<5>()});
            }
          },
          [](const ScenarioConfig& c) {
            nlohmann::json rows = nlohmann::json::array();
            for (const sim::Waypoint& w : c.input.waypoints) {
              nlohmann::json row = vector_json(w.pose);
              row.insert(row.begin(), w.time);
              rows.push_back(row);
            }
            return rows;
          })
      .when(input_is(InputKind::Waypoints))
      .custom(
          "file", "file name",
          "`replay`: CSV `t,vx,vy,vz,wh,wv` (relative to the config), held until the deadman",
          [](ConfigSection& s, ScenarioConfig& c, const Context& context) {
            const std::string file = s.text("file", "");
            if (file.empty()) s.fail("file", "is required for type replay");
            c.input.file = resolve(file, context.base_dir);
            c.input.commands = read_command_csv(c.input.file);  // read now: a bad file fails before any output
          },
          [](const ScenarioConfig& c) { return nlohmann::json(c.input.file.string()); })
      .when(input_is(InputKind::Replay));

  using operators::PatchOperatorParams;
  SectionKeys guidance(keys, "operator.guidance", [](auto& c) -> auto& { return c.input.guidance.patrol; });
  guidance
      .number("start", &PatchOperatorParams::start_time, kNonNegative,
              "`oracle`/`confidence`: s before which the operator sends zero (hands off)")
      .custom(
          "patch_size", config_table::allowed_text(kPositive), "m, edge of the patch lattice",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            GuidanceSpec& g = c.input.guidance;
            g.oracle.patch_size = g.confidence.patch_size = s.number("patch_size", g.oracle.patch_size, kPositive);
          },
          [](const ScenarioConfig& c) { return nlohmann::json(c.input.guidance.oracle.patch_size); });
  SectionKeys(keys, "operator.guidance", [](auto& c) -> auto& { return c.input.guidance.oracle; })
      .number("threshold", &operators::OracleScoring::threshold, kPositive,
              "m, `oracle`: local precision and recall at this distance");
  SectionKeys(keys, "operator.guidance", [](auto& c) -> auto& { return c.input.guidance.confidence; })
      .number("saturation_weight", &operators::ConfidenceScoring::saturation_weight, kPositive,
              "frames, `confidence`: its support cue is max(0, 1 − w̄/this)");
  guidance
      .number("view_distance", &PatchOperatorParams::view_distance, kPositive,
              "m from the patch to the viewing pose, along the patch normal")
      .default_is("`sensing.D`")
      .number("rescore_period", &PatchOperatorParams::rescore_period, kPositive, "s between looks at the model")
      .number("dwell_timeout", &PatchOperatorParams::dwell_timeout, kPositive, "s at a patch before moving on")
      .number("travel_timeout", &PatchOperatorParams::travel_timeout, kPositive,
              "s to reach a patch's pose before giving it up")
      .number("improvement", &PatchOperatorParams::improvement, Range{0.0, 1.0, false, true},
              "a patch is done when its badness falls to this fraction of its badness when chosen")
      .number("min_badness", &PatchOperatorParams::min_badness, Range{0.0, 1.0, false, true},
              "patches better than this are never chosen")
      .number("revisit_cooldown", &PatchOperatorParams::revisit_cooldown, kNonNegative,
              "s before a finished patch may be chosen again")
      .number("arrive_distance", &PatchOperatorParams::arrive_distance, kPositive,
              "m from the pose that counts as arrived")
      .number("arrive_angle", &PatchOperatorParams::arrive_angle, kPositive, "rad from the pose that counts as arrived")
      .number("command_period", &PatchOperatorParams::command_period, kPositive,
              "s between commands (held in between, so the deadman gate sees them age)");
  SectionKeys(keys, "operator.guidance", [](auto& c) -> auto& { return c.input.guidance.patrol.pilot; })
      .number("position_gain", &operators::PilotParams::position_gain, kPositive,
              "1/s, the pilot's proportional gain on position before saturation")
      .number("angle_gain", &operators::PilotParams::angle_gain, kPositive,
              "1/s, the pilot's proportional gain on angle before saturation");

  SectionKeys experiment(keys, "experiment", [](auto& c) -> auto& { return c.experiment; });
  experiment
      .custom(
          "operators", "list of `none`, `oracle`, `confidence`, `replay`",
          "run the experiment: one run per operator model (`replay`: `operator.input`'s file) and seed",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            c.experiment.operators = s.choices("operators", kExperimentOperators);
            c.experiment.enabled = !c.experiment.operators.empty();
          },
          [](const ScenarioConfig& c) {
            nlohmann::json names;  // null (left out) without an experiment
            for (InputKind kind : c.experiment.operators) names.push_back(to_string(kind));
            return names;
          })
      .custom(
          "conditions", "list of `depth`, `rgb_stereo`, each at most once, or `[]`",
          "reconstruction modes compared: every operator and seed runs once per condition, with "
          "`reconstruction.mode` set to it, into `DIR/<condition>/`; none or `[]`: the one condition "
          "`reconstruction.mode`, into `DIR`",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            const ConfigValue given = s.get("conditions");
            if (given.is_sequence() && given.size() == 0) return;  // `--set experiment.conditions=[]` turns them off
            c.experiment.conditions = s.choices("conditions", kReconstructionModes);
            const auto& conditions = c.experiment.conditions;
            for (std::size_t k = 0; k < conditions.size(); ++k) {
              if (std::find(conditions.begin(), conditions.begin() + k, conditions[k]) != conditions.begin() + k) {
                s.fail_at(s.key_path("conditions") + "[" + std::to_string(k) + "]", "names a condition twice",
                          s.get("conditions")[k]);
              }
            }
          },
          [](const ScenarioConfig& c) {
            nlohmann::json names;  // null (left out) without conditions, as before the key
            for (recon::ReconstructionMode mode : c.experiment.conditions) names.push_back(to_string(mode));
            return names;
          })
      .custom(
          "seeds", "list of integers in [0, 2147483647]",
          "each sets the depth-noise seed and the start jitter",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            c.experiment.seeds.clear();
            for (double seed : s.list("seeds", Range{0.0, double(std::numeric_limits<int>::max())}, true)) {
              c.experiment.seeds.push_back(static_cast<int>(seed));
            }
          },
          [](const ScenarioConfig& c) { return c.experiment.seeds.empty() ? nlohmann::json() : nlohmann::json(c.experiment.seeds); })
      .default_is("`[reconstruction.noise.seed]`")
      .number("initial_jitter", &ExperimentConfig::initial_jitter, kNonNegative,
              "m; each drone starts uniformly within ± this in x and y (clamped into P)")
      .custom(
          "snapshots", "list of numbers in [0, `scenario.duration`]", "s, times of the φ maps in the report",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            c.experiment.snapshot_times = s.list("snapshots", Range{0.0, c.duration});
          },
          [](const ScenarioConfig& c) {
            return c.experiment.snapshot_times.empty() ? nlohmann::json() : nlohmann::json(c.experiment.snapshot_times);
          });

  using core::EvaluationParams;
  SectionKeys(keys, "evaluation", [](auto& c) -> auto& { return c.simulation.coverage.evaluation; })
      .integer("threads", &EvaluationParams::threads, 0, 1024, "worker threads of the coverage pass; 0 = every core")
      .flag("culling", &EvaluationParams::culling, "skip cells with f1, f2 < ε (bounded error, below)")
      .number("cull_epsilon", &EvaluationParams::cull_epsilon, Range{0.0, 1e-3, true, false}, "ε")
      .flag("float_lanes", &EvaluationParams::float_lanes,
            "the pass's per-direction terms in float32, its sums in double: faster, b, c, β within ~1e-6 relative");

  SectionKeys(keys, "output", [](auto& c) -> auto& { return c; })
      .integer("record_every", &ScenarioConfig::record_every, 1, 1000000, "write every k-th step to the time series")
      .flag("plots", &ScenarioConfig::plots, "write the SVG plots");

  // A recording changes no figure: the key enters `parameters` only when it turns the recording
  // off, so that a finished experiment cell from before the key still has the parameters of a
  // run with it.
  SectionKeys(keys, "recording", [](auto& c) -> auto& { return c; })
      .custom(
          "mcap", "`true`, `false`",
          "write each run's `recording.mcap` (the live channels, for Foxglove and Lichtblick; docs/live_protocol.md)",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) { c.mcap_recording = s.boolean("mcap", c.mcap_recording); },
          [](const ScenarioConfig& c) { return c.mcap_recording ? nlohmann::json() : nlohmann::json(false); })
      .default_is("true");

  // The same for the bridge: the key enters `parameters` only when it turns the bridge on.
  SectionKeys(keys, "ros2", [](auto& c) -> auto& { return c; })
      .custom(
          "enabled", "`true`, `false`",
          "publish each step to ROS 2 (`/tf`, `/stealthcov/drones`, `/stealthcov/average_pose`, "
          "`/stealthcov/virtual_pose`, `/clock`), φ on x–y (`/stealthcov/importance`) and, with "
          "`reconstruction.enabled`, each drone's camera (`/drone<i>/camera/image_raw`, `camera_info`) and the "
          "model (`/stealthcov/model`); domain `ROS_DOMAIN_ID`; `serve` also takes "
          "`/cmd_vel` as a control source (README \"Use with ROS 2\"); needs a build with `STEALTHCOV_WITH_ROS2`",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) { c.ros2_bridge = s.boolean("enabled", c.ros2_bridge); },
          [](const ScenarioConfig& c) { return c.ros2_bridge ? nlohmann::json(true) : nlohmann::json(); })
      .default_is("false")
      // The key enters `parameters` only when it opens discovery up.
      .custom(
          "discovery", "`localhost`, `subnet`",
          "how far the bridge looks for ROS 2 peers: this machine only, or the subnet by multicast; "
          "`ROS_AUTOMATIC_DISCOVERY_RANGE` (`LOCALHOST`, `SUBNET`) overrides it, `ROS_STATIC_PEERS` adds unicast peers",
          [](ConfigSection& s, ScenarioConfig& c, const Context&) {
            c.ros2_discovery = s.choice<Ros2Discovery>("discovery", c.ros2_discovery, kRos2Discoveries);
          },
          [](const ScenarioConfig& c) {
            if (c.ros2_discovery == Ros2Discovery::Localhost) return nlohmann::json();
            return nlohmann::json(name_of(kRos2Discoveries, c.ros2_discovery));
          })
      .default_is("localhost");

  using recon::ReconstructionConfig;
  SectionKeys reconstruction(keys, "reconstruction", [](auto& c) -> auto& { return c.reconstruction; });
  reconstruction.flag("enabled", &ReconstructionConfig::enabled, "render, fuse and score the drones' images during the run")
      .choice("mode", &ReconstructionConfig::mode, kReconstructionModes,
              "`depth`: rendered depth with `reconstruction.noise`; `rgb_stereo`: depth from stereo matching of the "
              "rendered images only (image noise seeded by `reconstruction.noise.seed`; resolution from "
              "`reconstruction.camera`). The paper configs use `rgb_stereo`")
      .custom(
          "scene", "file name",
          "scene file (YAML of boxes like `configs/scenes/paper_room.yaml`, or a PLY/OBJ/glTF mesh), relative to the "
          "config; required when `enabled`",
          [](ConfigSection& s, ScenarioConfig& c, const Context& context) {
            const std::string scene = s.text("scene", "");
            if (scene.empty()) return;
            c.reconstruction.scene = resolve(scene, context.base_dir);
            std::error_code error;  // a name too long for the file system is no file either, not a throw
            if (!std::filesystem::is_regular_file(c.reconstruction.scene, error)) s.fail("scene", "names no file");
          },
          [](const ScenarioConfig& c) {
            return c.reconstruction.scene.empty() ? nlohmann::json() : nlohmann::json(c.reconstruction.scene.string());
          })
      .choice("materials", &ReconstructionConfig::materials, kSceneMaterials,
              "`flat_furniture`: every furniture box gets a flat copy of its material (its main colour; "
              "floor and walls keep their texture; geometry unchanged), the ablation that must degrade stereo and not "
              "depth; needs a scene YAML")
      .number("capture_period", &ReconstructionConfig::capture_period, kPositive,
              "s between captures; every drone captures one RGB-D frame");
  SectionKeys(keys, "reconstruction.camera", reconstruction.project())
      .integer("width", &ReconstructionConfig::width, 16, 8192, "pixels of the pinhole camera on each drone")
      .integer("height", &ReconstructionConfig::height, 16, 8192, "pixels (optical axis o(θ), no roll)")
      .number("hfov_deg", &ReconstructionConfig::hfov_deg, Range{0.0, 180.0, true, true}, "horizontal field of view");
  SectionKeys(keys, "reconstruction.noise", reconstruction.project())
      .choice("model", &ReconstructionConfig::noise, kNoiseModels,
              "depth noise: Nguyen, Izadi and Lovell (2012) (axial, lateral, grazing dropouts), or `none`")
      .integer("seed", &ReconstructionConfig::noise_seed, 0, std::numeric_limits<int>::max(),
               "seeds the depth noise (`depth`) or the image noise (`rgb_stereo`)");
  using recon::FusionConfig;
  SectionKeys(keys, "reconstruction.fusion", [](auto& c) -> auto& { return c.reconstruction.fusion; })
      .number("voxel", &FusionConfig::voxel_length, Range{0.0, 1.0, true, false}, "m, TSDF voxel edge")
      .number("truncation", &FusionConfig::sdf_trunc, kPositive, "m, TSDF truncation; above `voxel`")
      .number("depth_max", &FusionConfig::depth_max, kPositive, "m, depth beyond this is ignored")
      .flag("carve_free_space", &FusionConfig::carve_free_space,
            "a frame also updates the fused blocks its rays pass through, so views erase what they see through")
      .flag("reject_occluded", &FusionConfig::reject_occluded,
            "`rgb_stereo` only: drop the depth samples that lie behind a surface the model already holds with "
            "confidence (the camera cannot see through it), before they are fused")
      .number("occlusion_min_weight", &FusionConfig::occlusion_min_weight, Range{1.0, kInf, false, true},
              "frames: a surface blocks the view when the voxels on both sides of its crossing have this weight")
      .number("occlusion_search", &FusionConfig::occlusion_search, kPositive,
              "m along a sample's ray, before its truncation band, searched for a blocking surface")
      .number("mesh_min_weight", &FusionConfig::mesh_min_weight, Range{1.0, kInf, false, true},
              "`rgb_stereo` only: frames; the model's mesh leaves out the voxels fewer frames updated (1 keeps "
              "every observed voxel)");
  reconstruction
      .number("metrics_period", &ReconstructionConfig::metrics_period, kPositive,
              "s between scorings of the live model (and once at the end)")
      .number("sample_density", &ReconstructionConfig::sample_density, Range{1.0, 1e6},
              "surface samples per m² for the metrics");
  SectionKeys(keys, "reconstruction.observable", reconstruction.project())
      .number("spacing", &ReconstructionConfig::observable_spacing, Range{0.01, kInf, false, true},
              "m, viewpoint lattice over P for the observable ground truth")
      .number("max_range", &ReconstructionConfig::observable_max_range, kPositive,
              "m, range of a viewpoint for the observable ground truth");

  SectionKeys(keys, "reconstruction.stereo", [](auto& c) -> auto& { return c.reconstruction.stereo.image; })
      .number("noise_sigma", &recon::ImageFormationParams::noise_sigma, Range{0.0, 64.0},
              "grey levels of Gaussian sensor noise")
      .number("blur_sigma", &recon::ImageFormationParams::blur_sigma, Range{0.0, 10.0},
              "pixels of Gaussian blur before the noise");
  using recon::KeyframeParams;
  SectionKeys(keys, "reconstruction.stereo.keyframe", [](auto& c) -> auto& { return c.reconstruction.stereo.keyframes; })
      .number("translation", &KeyframeParams::min_translation, kPositive,
              "m: a drone's new keyframe after this much motion since its last")
      .degrees("rotation_deg", &KeyframeParams::min_rotation, Range{0.0, 180.0, true, false},
               "degrees: ... or this much rotation")
      .integer("history", &KeyframeParams::max_keyframes, 2, 100000, "keyframes kept over all drones");
  using recon::PairSelectionParams;
  SectionKeys(keys, "reconstruction.stereo.pairs", [](auto& c) -> auto& { return c.reconstruction.stereo.pairs; })
      .number("target_ratio", &PairSelectionParams::target_ratio, kPositive,
              "baseline / expected depth of the preferred source; in [`min_ratio`, `max_ratio`]")
      .number("min_ratio", &PairSelectionParams::min_ratio, kNonNegative, "least baseline / expected depth of a source")
      .number("max_ratio", &PairSelectionParams::max_ratio, kPositive, "most baseline / expected depth of a source")
      .degrees("max_rotation_deg", &PairSelectionParams::max_rotation, Range{0.0, 180.0, true, false},
               "degrees between a source's orientation and the reference's")
      .number("min_overlap", &PairSelectionParams::min_overlap, Range{0.0, 1.0},
              "fraction of the reference's expected points a source must see; sources are also rejected when the "
              "epipole is inside either image (forward motion)")
      .integer("sources", &PairSelectionParams::max_sources, 1, 2, "sources per reference");
  using recon::DepthRangeParams;
  SectionKeys(keys, "reconstruction.stereo", [](auto& c) -> auto& { return c.reconstruction.stereo.depth_range; })
      .number("min_depth", &DepthRangeParams::min_depth, kPositive,
              "m, nearest depth searched, below `reconstruction.fusion.depth_max` (the farthest)");
  SectionKeys(keys, "reconstruction.stereo.prior", [](auto& c) -> auto& { return c.reconstruction.stereo.depth_range; })
      .number("model_coverage", &DepthRangeParams::min_model_coverage, Range{0.0, 1.0},
              "the disparity range comes from rays marched through the live TSDF once they hit it on this fraction "
              "of the view; otherwise from the floor plane z = 0 (never from ground truth)")
      .number("margin", &DepthRangeParams::model_margin, Range{0.0, 10.0},
              "the model's depths widened by ± this fraction");
  using recon::MatchingParams;
  SectionKeys(keys, "reconstruction.stereo.sgbm", [](auto& c) -> auto& { return c.reconstruction.stereo.matching; })
      .integer("block_size", &MatchingParams::block_size, 1, 11, "odd; OpenCV StereoSGBM (3-way mode) window")
      .integer("p1", &MatchingParams::p1, 0, 1000000, "smoothness penalty; 0: 8·b² (b = `block_size`)")
      .integer("p2", &MatchingParams::p2, 0, 1000000, "smoothness penalty, above `p1`; 0: 32·b²")
      .integer("uniqueness", &MatchingParams::uniqueness, 0, 100, "percent margin of the best cost over the second")
      .integer("speckle_window", &MatchingParams::speckle_window, 0, 100000,
               "pixels; smaller regions of similar disparity are removed")
      .integer("speckle_range", &MatchingParams::speckle_range, 0, 64, "disparity variation within a speckle region")
      .integer("left_right_tolerance", &MatchingParams::left_right_tolerance, 0, 64, "pixels, SGBM's disp12MaxDiff")
      .integer("pre_filter_cap", &MatchingParams::pre_filter_cap, 1, 63, "SGBM's preFilterCap")
      .integer("max_disparities", &MatchingParams::max_disparities, 16, 512, "a multiple of 16, cap on the searched range");
  SectionKeys(keys, "reconstruction.stereo", [](auto& c) -> auto& { return c.reconstruction.stereo.matching; })
      .number("texture_threshold", &MatchingParams::texture_threshold, Range{0.0, 255.0},
              "grey levels of noise-free local contrast a pixel needs to be matched")
      .number("max_depth_error", &MatchingParams::max_depth_error, kNonNegative,
              "m: depths whose error for a quarter pixel of disparity exceeds this are dropped (0: none)");
  SectionKeys(keys, "reconstruction.stereo", [](auto& c) -> auto& { return c.reconstruction.stereo; })
      .number("consistency", &recon::StereoConfig::consistency, Range{0.0, 1.0, true, false},
              "two sources' depths must agree within this fraction, else a hole");
  SectionKeys(keys, "reconstruction.stereo.surface", [](auto& c) -> auto& { return c.reconstruction.stereo; })
      .degrees("max_incidence_deg", &recon::StereoConfig::max_incidence, Range{0.0, 90.0, true, false},
               "degrees: a depth whose surface (a plane fitted to the depths around it) meets its ray at more is "
               "dropped (90: none is)")
      .flag("drop_unsupported", &recon::StereoConfig::drop_unsupported,
            "also drop a depth with too few depths around it to fit that plane");
  SectionKeys(keys, "reconstruction.stereo.surface", [](auto& c) -> auto& { return c.reconstruction.stereo.surface; })
      .integer("window", &recon::IncidenceParams::window, 3, 31, "pixels, odd: the side of the square the plane is fitted over")
      .number("min_fill", &recon::IncidenceParams::min_fill, Range{0.0, 1.0, true, false},
              "fraction of the window's pixels with a depth that fixes a plane");
  return keys;
}

const std::vector<Key>& scenario_keys() {
  static const std::vector<Key> keys = make_scenario_keys();
  return keys;
}

// The sections of one document being read, each created once, so that every section knows its
// subsections and reports any other key as unknown.
class Sections {
 public:
  Sections(const ConfigValue& root, const std::string& source) {
    sections_.emplace("", ConfigSection(root, "", source));
  }
  ConfigSection& at(const std::string& path) {
    if (const auto found = sections_.find(path); found != sections_.end()) return found->second;
    const std::size_t dot = path.rfind('.');
    ConfigSection& parent = at(dot == std::string::npos ? "" : path.substr(0, dot));
    return sections_.emplace(path, parent.section(dot == std::string::npos ? path : path.substr(dot + 1)))
        .first->second;
  }
  // Fails naming the key at a dotted path and its value.
  [[noreturn]] void fail(const std::string& key_path, const std::string& problem) {
    const std::size_t dot = key_path.rfind('.');
    if (dot == std::string::npos) at("").fail(key_path, problem);
    at(key_path.substr(0, dot)).fail(key_path.substr(dot + 1), problem);
  }
  void finish() const {
    for (const auto& [path, section] : sections_) section.finish();
  }

 private:
  std::map<std::string, ConfigSection> sections_;
};

// The rules that tie keys together, and the defaults taken from other keys.
void check_and_complete(ScenarioConfig& config, Sections& sections, const Context& context) {
  sim::SimulationConfig& sim = config.simulation;
  const core::GridSpec& g = sim.grid;
  for (int k = 0; k < 3; ++k) {
    const double cells = (g.hi[k] - g.lo[k]) / g.cell_size;
    if (!(g.hi[k] > g.lo[k])) sections.fail("grid.hi", "must exceed grid.lo on every axis");
    if (std::abs(cells - std::round(cells)) > 1e-9 * std::max(1.0, cells)) {
      sections.fail("grid.cell_size", "must divide every side of [grid.lo, grid.hi] into whole cells");
    }
  }
  const double num_cells = std::round((g.hi - g.lo).prod() / std::pow(g.cell_size, 3)) * g.num_yaw_bins * g.num_pitch_bins;
  if (num_cells > 2e9) sections.fail("grid.cell_size", "gives more than 2e9 cells");

  const core::SafetyParams& safe = sim.controller.safety;
  if (!(safe.flight_hi.array() > safe.flight_lo.array()).all()) {
    sections.fail("safety.flight_hi", "must exceed safety.flight_lo on every axis");
  }
  if (!(safe.pitch_max > safe.pitch_min)) sections.fail("safety.pitch_max", "must exceed safety.pitch_min");
  if (safe.barrier_gain * sim.dt > 1.0) {
    sections.fail("safety.barrier_gain", "times scenario.dt must be at most 1 (else a step can leave P)");
  }
  for (std::size_t i = 0; i < sim.initial_poses.size(); ++i) {
    const Vector5& pose = sim.initial_poses[i];
    const std::string row = "initial[" + std::to_string(i) + "]";
    if (!(pose.head<3>().array() >= safe.flight_lo.array()).all() ||
        !(pose.head<3>().array() <= safe.flight_hi.array()).all()) {
      sections.fail("drones.initial", row + " lies outside the flight field [safety.flight_lo, safety.flight_hi]");
    }
    if (pose[4] < safe.pitch_min || pose[4] > safe.pitch_max) {
      sections.fail("drones.initial", row + " has a pitch outside [safety.pitch_min, safety.pitch_max]");
    }
  }

  operators::PatchOperatorParams& patrol = config.input.guidance.patrol;
  if (!context.given("operator.guidance.view_distance")) patrol.view_distance = sim.coverage.sensing.distance;
  patrol.pilot.limits = sim.command_limits;
  patrol.flight = safe;

  recon::ReconstructionConfig& rc = config.reconstruction;
  if (rc.enabled && rc.scene.empty()) {
    sections.fail("reconstruction.scene", "is required when reconstruction.enabled is true");
  }
  if (rc.materials == recon::SceneMaterials::flat_furniture && rc.scene.extension() != ".yaml" &&
      rc.scene.extension() != ".yml") {
    sections.fail("reconstruction.materials", "flat_furniture needs a scene YAML of boxes (reconstruction.scene)");
  }
  if (!(rc.fusion.sdf_trunc > rc.fusion.voxel_length)) {
    sections.fail("reconstruction.fusion.truncation", "must exceed reconstruction.fusion.voxel");
  }
  const recon::StereoConfig& sc = rc.stereo;
  if (!(sc.pairs.min_ratio <= sc.pairs.target_ratio && sc.pairs.target_ratio <= sc.pairs.max_ratio)) {
    sections.fail("reconstruction.stereo.pairs.target_ratio", "must lie in [min_ratio, max_ratio]");
  }
  if (!(sc.depth_range.min_depth < rc.fusion.depth_max)) {
    sections.fail("reconstruction.stereo.min_depth", "must be below reconstruction.fusion.depth_max");
  }
  const recon::MatchingParams& m = sc.matching;
  if (m.block_size % 2 == 0) sections.fail("reconstruction.stereo.sgbm.block_size", "must be odd");
  const int area = m.block_size * m.block_size;
  if ((m.p2 > 0 ? m.p2 : 32 * area) <= (m.p1 > 0 ? m.p1 : 8 * area)) {
    sections.fail("reconstruction.stereo.sgbm.p2", "must exceed p1");
  }
  if (sc.surface.window % 2 == 0) sections.fail("reconstruction.stereo.surface.window", "must be odd");
  if (m.max_disparities % 16 != 0) sections.fail("reconstruction.stereo.sgbm.max_disparities", "must be a multiple of 16");
  if (looks_at_the_model(config.input.kind) && !rc.enabled) {
    sections.fail("operator.input.type", "looks at the live model, so it needs reconstruction.enabled: true");
  }

  ExperimentConfig& ex = config.experiment;
  if (ex.enabled && ex.seeds.empty()) ex.seeds = {static_cast<int>(rc.noise_seed)};
  if (!ex.enabled && context.given("experiment.seeds")) sections.fail("experiment.seeds", "needs experiment.operators");
  if (!ex.enabled && !ex.conditions.empty()) sections.fail("experiment.conditions", "needs experiment.operators");
  if (!ex.conditions.empty() && !rc.enabled) {
    sections.fail("experiment.conditions", "compares reconstructions, so it needs reconstruction.enabled: true");
  }
  for (InputKind kind : ex.operators) {
    if (looks_at_the_model(kind) && !rc.enabled) {
      sections.fail("experiment.operators",
                    "has an operator that looks at the live model, so it needs reconstruction.enabled: true");
    }
    if (kind == InputKind::Replay && config.input.kind != InputKind::Replay) {
      sections.fail("experiment.operators",
                    "has replay, which replays operator.input's file: set operator.input.type: replay");
    }
  }
  if (ex.enabled && config.variants.size() != 1) {
    sections.fail("experiment.operators", "runs one stealth mode: give scenario.variants one entry or none");
  }
}

ScenarioConfig read_scenario(const ConfigValue& root, const std::string& source, const std::filesystem::path& base_dir) {
  if (!root.missing_or_null() && !root.is_map()) throw ConfigError(source + ": the top level must be a mapping");
  const Context context{.base_dir = base_dir, .root = root};
  Sections sections(root, source);
  ScenarioConfig config;
  for (const Key& key : scenario_keys()) {
    ConfigSection& section = sections.at(key.section);
    if (key.applies_to(config)) key.read(section, config, context);
  }
  check_and_complete(config, sections, context);
  sections.finish();
  return config;
}

// A number as the README shows it: shortest round trip, π/2 by name.
std::string markdown_number(double value) {
  if (value == kHalfPi) return "π/2";
  char text[64];
  const auto [end, error] = std::to_chars(text, text + sizeof text, value);
  std::string result(text, end);
  if (const std::size_t e = result.find('e'); e != std::string::npos) {  // 1e+06 → 1e6
    std::string exponent = result.substr(e + 1);
    const bool negative = exponent[0] == '-';
    exponent.erase(0, exponent.find_first_not_of("+-0"));
    result = result.substr(0, e + 1) + (negative ? "-" : "") + exponent;
  }
  return result;
}

// A value as written in a file: numbers as markdown_number, strings bare.
std::string value_text(const nlohmann::json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number_float()) return markdown_number(value.get<double>());
  if (value.is_array()) {
    std::string items;
    for (const nlohmann::json& item : value) items += (items.empty() ? "" : ", ") + value_text(item);
    return "[" + items + "]";
  }
  return value.dump();
}

// A default in the README's table: numbers and booleans bare, anything else as code; none is "—".
std::string markdown_value(const nlohmann::json& value) {
  const bool empty = (value.is_string() && value.get<std::string>().empty()) || (value.is_array() && value.empty());
  if (value.is_null() || empty) return "—";
  if (value.is_number() || value.is_boolean()) return value_text(value);
  return "`" + value_text(value) + "`";
}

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


}  // namespace

namespace config_table {

bool Context::given(const std::string& dotted_path) const {
  ConfigValue value = root;
  std::stringstream parts(dotted_path);
  for (std::string part; std::getline(parts, part, '.');) value = value.at(part);
  return !value.missing_or_null();
}

std::string allowed_text(Range range) {
  const bool any_lo = range.lo == -kInf, any_hi = range.hi == kInf;
  if (any_lo && any_hi) return "any number";
  if (any_hi) return (range.lo_open ? "> " : "≥ ") + markdown_number(range.lo);
  if (any_lo) return (range.hi_open ? "< " : "≤ ") + markdown_number(range.hi);
  return (range.lo_open ? "(" : "[") + markdown_number(range.lo) + ", " + markdown_number(range.hi) +
         (range.hi_open ? ")" : "]");
}

std::string allowed_integers(int lo, int hi) {
  return "integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

nlohmann::json vector_json(const Vector& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

}  // namespace config_table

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
                              const std::filesystem::path& base_dir, const std::vector<Override>& overrides) {
  YAML::Node root = YAML::Clone(input_root);
  if (!root.IsDefined() || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(source + ": the top level must be a mapping");
  for (const Override& change : overrides) apply_override(root, change);
  return read_scenario(ConfigValue(root), overrides.empty() ? source : source + " (with --set overrides)", base_dir);
}

ScenarioConfig parse_scenario_json(const nlohmann::json& root, const std::string& source,
                              const std::filesystem::path& base_dir) {
  return read_scenario(ConfigValue(root), source, base_dir);
}

ScenarioConfig load_scenario(const std::filesystem::path& path, const std::vector<Override>& overrides) {
  return parse_scenario(read_yaml_file(path.string()), path.string(), path.parent_path(), overrides);
}

nlohmann::json to_json(const ScenarioConfig& config) {
  nlohmann::json parameters = nlohmann::json::object();
  for (const Key& key : scenario_keys()) {
    if (!key.write || !key.applies_to(config)) continue;
    nlohmann::json value = key.write(config);
    if (value.is_null()) continue;  // a key without a value, such as no scene
    std::string pointer = "/" + key.path();
    for (char& c : pointer) c = c == '.' ? '/' : c;
    parameters[nlohmann::json::json_pointer(pointer)] = std::move(value);
  }
  return parameters;
}

std::string configuration_keys_markdown() {
  const ScenarioConfig defaults;
  std::string table = "| key | default | allowed | meaning |\n|---|---|---|---|\n";
  for (const Key& key : scenario_keys()) {
    const std::string default_text =
        !key.default_text.empty() ? key.default_text : markdown_value(key.write(defaults));
    table += "| `" + key.path() + "` | " + default_text + " | " + key.allowed + " | " + key.doc + " |\n";
  }
  return table;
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
