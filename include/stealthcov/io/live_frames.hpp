#pragma once
// The payloads of the live channels (io/live_channels.hpp, docs/live_protocol.md), built from a
// mission's state: what the live server sends and what every run's recording.mcap holds.
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/core/swarm.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/recon/types.hpp"
#include "stealthcov/sim/simulation.hpp"

namespace stealthcov::io {

// What only a live mission knows of a step: who holds control, and the pace it achieved.
struct LiveStatus {
  std::optional<std::string> holder;  // the client id the control holder chose
  long long last_seq = 0;             // of the current lease; 0 before its first command
  double speed = 0.0;                 // mission seconds per wall second
};

struct StateFrame {
  double time = 0.0;
  double cost = 0.0;
  std::optional<double> f_score_5cm;
  core::StealthMode mode = core::StealthMode::Exact;
  core::ControlOutcome outcome = core::ControlOutcome::Optimal;
  bool deadman = true;
  Vector5 command = Vector5::Zero();          // u_h: after deadman, saturation and the virtual drone's clip
  Vector5 applied_command = Vector5::Zero();  // u_h': what the average followed (SPEC 7)
  bool human_clipped = false;                 // u_h' ≠ u_h (`off`: a drone's share of u_h was clipped)
  double axis_reseat = 0.0;                   // rad: the virtual axis was moved onto the swarm's (sim::StepRecord)
  core::VirtualDrone virtual_drone;
  LiveStatus live;
  bool finished = false;
};

// The frame of the step `record` that `simulation` has just made: the time and the virtual drone
// after it, its command, outcome and J (at its start); the F-score and the live status left empty.
StateFrame state_frame(const sim::StepRecord& record, const sim::Simulation& simulation);

nlohmann::json state_json(const StateFrame& frame);

// The drawn camera frustum of every drone: pyramid from the camera to a rectangle at `depth`.
struct FrustumShape {
  double hfov_rad = 1.5184;  // 87°
  double aspect = 0.75;      // height / width
  double depth = 1.4;
};

// The frustum a scenario's drones are drawn with: the reconstruction camera's angles when it has
// one, at the ideal viewing distance.
FrustumShape frustum_shape(const ScenarioConfig& config);

// /scene: entities drone/<i> (frustum lines and a body cube) and `virtual` (arrow along ō_v).
nlohmann::json scene_json(double time, const core::Swarm& swarm, const core::VirtualDrone& virtual_drone,
                          const FrustumShape& frustum);
// The same of the simulation's swarm and virtual drone at its time.
nlohmann::json scene_json(const sim::Simulation& simulation, const FrustumShape& frustum);

// /model: the mesh as stealthcov.Mesh, typed arrays in base64: `positions` float32 x y z per vertex,
// `colors` uint8 r g b per vertex (sRGB, empty when the mesh has none), `indices` uint32 three per
// triangle, all little-endian. Throws std::invalid_argument when a triangle names a missing vertex.
nlohmann::json model_json(double time, const recon::LabelledMesh& mesh);

// /model/scene: the same mesh as a foxglove.SceneUpdate whose entity `model` holds it as a
// ModelPrimitive of media type model/gltf-binary (io/glb.hpp), which the 3D panels of Foxglove and
// Lichtblick draw (they show stealthcov.Mesh only as a raw message). Throws as model_json.
nlohmann::json model_scene_json(double time, const recon::LabelledMesh& mesh);

// recon::heat_color as its control points [[fraction, r, g, b], …] (sRGB in [0, 1], fractions from 0
// to 1 increasing), between which it is linear: serverInfo's `colormap`, so that the page colours φ
// with the figures' map.
nlohmann::json heat_colormap_stops();

// /importance: φ on x–y as a foxglove.Grid with the float32 field `phi`, at height z.
nlohmann::json importance_json(double time, const core::PlanarImportance& importance, double z);
// The simulation's φ at its time, projected, at the height of the grid's floor.
nlohmann::json importance_json(const sim::Simulation& simulation);

// /operator/command as the page sends it ({"seq", "client", "v", "w"}).
nlohmann::json operator_command_json(const std::string& client, long long seq, const Vector5& command);

std::string base64_encode(std::span<const std::uint8_t> bytes);

}  // namespace stealthcov::io
