#pragma once
// A short mission in the paper room with noise-free depth reconstruction: three drones around the
// room's centre, a capture every second and a scoring every 2 s. `scene` is the scene file as the
// YAML names it (relative to the directory the config is read against, or absolute).
#include <string>

namespace stealthcov::test_support {

inline std::string short_room_scenario(const std::string& scene, int duration_s = 5) {
  return "scenario: {name: recon_short, duration: " + std::to_string(duration_s) + R"(}
grid: {cell_size: 0.4, yaw_bins: 7, pitch_bins: 3}
drones:
  initial:
    - [2.5, 0.0, 2.2, 0.0, 1.2]
    - [-1.25, 2.17, 2.2, 2.09, 1.2]
    - [-1.25, -2.17, 2.2, -2.09, 1.2]
output: {plots: false}
reconstruction:
  enabled: true
  scene: )" + scene + R"(
  capture_period: 1
  noise: {model: none}
  metrics_period: 2
)";
}

}  // namespace stealthcov::test_support
