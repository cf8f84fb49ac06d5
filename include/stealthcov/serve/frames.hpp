#pragma once
// The payloads of the server's channels, built from the mission's state (docs/live_protocol.md).
#include <optional>

#include <nlohmann/json.hpp>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/core/swarm.hpp"
#include "stealthcov/recon/types.hpp"
#include "stealthcov/serve/operator_link.hpp"

namespace stealthcov::serve {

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
  LeaseState lease;
  double speed = 0.0;
  bool finished = false;
};

nlohmann::json state_json(const StateFrame& frame);

// The drawn camera frustum of every drone: pyramid from the camera to a rectangle at `depth`.
struct FrustumShape {
  double hfov_rad = 1.5184;  // 87°
  double aspect = 0.75;      // height / width
  double depth = 1.4;
};

// /scene: entities drone/<i> (frustum lines and a body cube) and `virtual` (arrow along ō_v).
nlohmann::json scene_json(double time, const core::Swarm& swarm, const core::VirtualDrone& virtual_drone,
                          const FrustumShape& frustum);

// /model: the mesh as stealthcov.Mesh, typed arrays in base64: `positions` float32 x y z per vertex,
// `colors` uint8 r g b per vertex (sRGB, empty when the mesh has none), `indices` uint32 three per
// triangle, all little-endian. Throws std::invalid_argument when a triangle names a missing vertex.
nlohmann::json model_json(double time, const recon::LabelledMesh& mesh);

// recon::heat_color as its control points [[fraction, r, g, b], …] (sRGB in [0, 1], fractions from 0
// to 1 increasing), between which it is linear: serverInfo's `colormap`, so that the page colours φ
// with the figures' map.
nlohmann::json heat_colormap_stops();

// /importance: φ on x–y as a foxglove.Grid with the float32 field `phi`, at height z.
nlohmann::json importance_json(double time, const core::PlanarImportance& importance, double z);

}  // namespace stealthcov::serve
