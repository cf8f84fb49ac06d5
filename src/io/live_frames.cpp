#include "stealthcov/io/live_frames.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <stdexcept>

#include <Eigen/Geometry>

#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/io/glb.hpp"
#include "stealthcov/recon/metrics.hpp"

namespace stealthcov::io {
namespace {

using nlohmann::json;

json numbers(const Vector5& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

json stamp(double time) {
  const auto ns = static_cast<std::int64_t>(std::llround(std::max(time, 0.0) * 1e9));
  return {{"sec", ns / 1'000'000'000}, {"nsec", ns % 1'000'000'000}};
}

// Rounded to 1 mm (and colours to 1/1000) so that the JSON stays short.
double round_to(double value, double step) { return std::round(value / step) * step; }

json point(const Eigen::Vector3d& p) {
  return {{"x", round_to(p.x(), 1e-3)}, {"y", round_to(p.y(), 1e-3)}, {"z", round_to(p.z(), 1e-3)}};
}

json color(double r, double g, double b, double a = 1.0) {
  return {{"r", round_to(r, 1e-3)}, {"g", round_to(g, 1e-3)}, {"b", round_to(b, 1e-3)}, {"a", a}};
}

json pose(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation) {
  return {{"position", point(position)},
          {"orientation", {{"x", orientation.x()}, {"y", orientation.y()}, {"z", orientation.z()}, {"w", orientation.w()}}}};
}

// The rotation taking +x to o(yaw, pitch) = [cos θv cos θh, cos θv sin θh, −sin θv], no roll.
Eigen::Quaterniond heading(double yaw, double pitch) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Vector3::UnitZ()) * Eigen::AngleAxisd(pitch, Vector3::UnitY()));
}

json entity(double time, const std::string& id) {
  return {{"timestamp", stamp(time)}, {"frame_id", "world"}, {"id", id},
          {"lifetime", {{"sec", 0}, {"nsec", 0}}}, {"frame_locked", false},
          {"metadata", json::array()}, {"arrows", json::array()}, {"cubes", json::array()},
          {"spheres", json::array()}, {"cylinders", json::array()}, {"lines", json::array()},
          {"triangles", json::array()}, {"texts", json::array()}, {"models", json::array()}};
}

// The bytes of 4-byte numbers as the wire wants them: little-endian.
template <class Number>
std::vector<std::uint8_t> little_endian_bytes(std::span<const Number> values) {
  static_assert(sizeof(Number) == 4 && std::endian::native == std::endian::little,
                "the channels' typed arrays are little-endian 4-byte numbers, copied as they lie in memory");
  std::vector<std::uint8_t> bytes(values.size_bytes());
  // An empty model (a run stopped before its first capture) has no data to copy, and memcpy must
  // not be given its null pointer.
  if (!bytes.empty()) std::memcpy(bytes.data(), values.data(), bytes.size());
  return bytes;
}

template <class Number>
std::vector<std::uint8_t> little_endian_bytes(const std::vector<Number>& values) {
  return little_endian_bytes(std::span<const Number>(values));
}

json identity_pose() { return pose(Vector3::Zero(), Eigen::Quaterniond::Identity()); }

json drone_entity(double time, Index i, const core::Swarm& swarm, const FrustumShape& frustum) {
  const Vector3 position = swarm.position(i);
  const Eigen::Quaterniond orientation = heading(swarm.yaw(i), swarm.pitch(i));
  // Camera frame: x along the optical axis, the image's right −y, its up +z (no roll).
  const double half_width = frustum.depth * std::tan(0.5 * frustum.hfov_rad);
  const double half_height = half_width * frustum.aspect;
  json points = json::array({point(position)});
  for (const auto& [right, up] : {std::pair{1.0, 1.0}, {-1.0, 1.0}, {-1.0, -1.0}, {1.0, -1.0}}) {
    const Vector3 corner(frustum.depth, -right * half_width, up * half_height);
    points.push_back(point(position + orientation * corner));
  }
  // Apex to each corner, then the rectangle.
  const json indices = {0, 1, 0, 2, 0, 3, 0, 4, 1, 2, 2, 3, 3, 4, 4, 1};
  json e = entity(time, "drone/" + std::to_string(i));
  e["lines"].push_back({{"type", 2}, {"pose", identity_pose()}, {"thickness", 0.02},
                        {"scale_invariant", false}, {"points", points},
                        {"color", color(0.1, 0.6, 1.0)}, {"colors", json::array()}, {"indices", indices}});
  e["cubes"].push_back({{"pose", pose(position, Eigen::Quaterniond(Eigen::AngleAxisd(swarm.yaw(i), Vector3::UnitZ())))},
                        {"size", {{"x", 0.3}, {"y", 0.3}, {"z", 0.08}}},
                        {"color", color(0.2, 0.2, 0.25)}});
  return e;
}

}  // namespace

StateFrame state_frame(const sim::StepRecord& record, const sim::Simulation& simulation) {
  return {.time = simulation.time(),
          .cost = record.cost,
          .mode = simulation.config().mode,
          .outcome = record.decision.outcome,
          .deadman = record.deadman,
          .command = record.human_command,
          .applied_command = record.u_h_applied,
          .human_clipped = record.decision.human_clipped,
          .axis_reseat = record.axis_reseat,
          .virtual_drone = simulation.virtual_drone()};
}

json state_json(const StateFrame& f) {
  const Vector3& p = f.virtual_drone.position;
  return {{"t", f.time},
          {"J", f.cost},
          {"f_score_5cm", f.f_score_5cm ? json(*f.f_score_5cm) : json(nullptr)},
          {"stealth_mode", to_string(f.mode)},
          {"outcome", core::to_string(f.outcome)},
          {"deadman", f.deadman},
          {"command", numbers(f.command)},
          {"applied_command", numbers(f.applied_command)},
          {"human_clipped", f.human_clipped},
          {"axis_reseat", f.axis_reseat},
          {"virtual", {{"position", {p.x(), p.y(), p.z()}}, {"yaw", f.virtual_drone.yaw}, {"pitch", f.virtual_drone.pitch}}},
          {"holder", f.live.holder ? json(*f.live.holder) : json(nullptr)},
          {"last_seq", f.live.last_seq},
          {"speed", f.live.speed},
          {"finished", f.finished}};
}

json scene_json(double time, const core::Swarm& swarm, const core::VirtualDrone& virtual_drone,
                const FrustumShape& frustum) {
  json entities = json::array();
  for (Index i = 0; i < swarm.size(); ++i) entities.push_back(drone_entity(time, i, swarm, frustum));
  json v = entity(time, "virtual");
  v["arrows"].push_back({{"pose", pose(virtual_drone.position, heading(virtual_drone.yaw, virtual_drone.pitch))},
                         {"shaft_length", 0.5}, {"shaft_diameter", 0.04},
                         {"head_length", 0.15}, {"head_diameter", 0.1},
                         {"color", color(1.0, 0.5, 0.0)}});
  entities.push_back(std::move(v));
  return {{"deletions", json::array()}, {"entities", std::move(entities)}};
}

FrustumShape frustum_shape(const ScenarioConfig& config) {
  FrustumShape frustum{.depth = config.simulation.coverage.sensing.distance};
  if (config.reconstruction.enabled) {
    frustum.hfov_rad = config.reconstruction.hfov_deg * std::numbers::pi / 180.0;
    frustum.aspect = static_cast<double>(config.reconstruction.height) / config.reconstruction.width;
  }
  return frustum;
}

json scene_json(const sim::Simulation& simulation, const FrustumShape& frustum) {
  return scene_json(simulation.time(), simulation.swarm(), simulation.virtual_drone(), frustum);
}

json model_json(double time, const recon::LabelledMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  std::vector<float> positions;
  positions.reserve(3 * n);
  for (const Eigen::Vector3f& v : mesh.vertices) positions.insert(positions.end(), {v.x(), v.y(), v.z()});
  std::vector<std::uint8_t> colors;
  if (mesh.vertex_colors.size() == n) {
    colors.reserve(3 * n);
    for (const Eigen::Vector3f& c : mesh.vertex_colors) {
      for (int k = 0; k < 3; ++k) {
        const float channel = std::isnan(c[k]) ? 0.0f : std::clamp(c[k], 0.0f, 1.0f);
        colors.push_back(static_cast<std::uint8_t>(std::lround(255.0f * channel)));
      }
    }
  }
  std::vector<std::uint32_t> indices;
  indices.reserve(3 * mesh.triangles.size());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || static_cast<std::size_t>(t[k]) >= n) {
        throw std::invalid_argument("model_json: triangle index " + std::to_string(t[k]) + " outside the " +
                                    std::to_string(n) + " vertices");
      }
      indices.push_back(static_cast<std::uint32_t>(t[k]));
    }
  }
  return {{"timestamp", stamp(time)},
          {"frame_id", "world"},
          {"id", "model"},
          {"vertex_count", n},
          {"triangle_count", mesh.triangles.size()},
          {"positions", base64_encode(little_endian_bytes(positions))},
          {"colors", base64_encode(colors)},
          {"indices", base64_encode(little_endian_bytes(indices))}};
}

json model_scene_json(double time, const recon::LabelledMesh& mesh) {
  json e = entity(time, "model");
  e["models"].push_back({{"pose", identity_pose()},
                         {"scale", {{"x", 1.0}, {"y", 1.0}, {"z", 1.0}}},
                         {"color", color(1.0, 1.0, 1.0)},
                         {"override_color", false},
                         {"url", ""},
                         {"media_type", "model/gltf-binary"},
                         {"data", base64_encode(glb_from_mesh(mesh))}});
  return {{"deletions", json::array()}, {"entities", json::array({std::move(e)})}};
}

json heat_colormap_stops() {
  // Each channel of heat_color is clamp(1.5 − |4 f − c|, 0, 1) with c = 1, 2, 3: it bends only at
  // multiples of 1/8.
  constexpr int kStops = 8;
  json stops = json::array();
  for (int k = 0; k <= kStops; ++k) {
    const double fraction = static_cast<double>(k) / kStops;
    const Eigen::Vector3f c = recon::heat_color(fraction);
    stops.push_back({fraction, c.x(), c.y(), c.z()});
  }
  return stops;
}

json importance_json(double time, const core::PlanarImportance& importance, double z) {
  constexpr int kFloat32 = 7;
  return {{"timestamp", stamp(time)},
          {"frame_id", "world"},
          {"pose", pose(Vector3(importance.origin.x(), importance.origin.y(), z), Eigen::Quaterniond::Identity())},
          {"column_count", importance.nx},
          {"cell_size", {{"x", importance.cell_size}, {"y", importance.cell_size}}},
          {"row_stride", importance.nx * static_cast<int>(sizeof(float))},
          {"cell_stride", static_cast<int>(sizeof(float))},
          {"fields", json::array({{{"name", "phi"}, {"offset", 0}, {"type", kFloat32}}})},
          {"data", base64_encode(little_endian_bytes(importance.values))}};
}

json operator_command_json(const std::string& client, long long seq, const Vector5& command) {
  return {{"seq", seq},
          {"client", client},
          {"v", {command[0], command[1], command[2]}},
          {"w", {command[3], command[4]}}};
}

json importance_json(const sim::Simulation& simulation) {
  return importance_json(simulation.time(), core::project_importance_xy(simulation.grid(), simulation.importance()),
                         simulation.config().grid.lo.z());
}

std::string base64_encode(std::span<const std::uint8_t> bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t k = 0;
  for (; k + 3 <= bytes.size(); k += 3) {
    const std::uint32_t triple = (bytes[k] << 16) | (bytes[k + 1] << 8) | bytes[k + 2];
    for (int shift : {18, 12, 6, 0}) out.push_back(kAlphabet[(triple >> shift) & 0x3F]);
  }
  const std::size_t rest = bytes.size() - k;
  if (rest > 0) {
    const std::uint32_t triple = (bytes[k] << 16) | (rest == 2 ? bytes[k + 1] << 8 : 0);
    out.push_back(kAlphabet[(triple >> 18) & 0x3F]);
    out.push_back(kAlphabet[(triple >> 12) & 0x3F]);
    out.push_back(rest == 2 ? kAlphabet[(triple >> 6) & 0x3F] : '=');
    out.push_back('=');
  }
  return out;
}

}  // namespace stealthcov::io
