#pragma once
// The flight field, gimbal limits and input limits (SPEC section 6, priority 1).
#include <numbers>

#include "stealthcov/core/stealth.hpp"
#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

struct SafetyParams {
  Vector3 flight_lo{-4.0, -4.0, 2.0};  // P
  Vector3 flight_hi{4.0, 4.0, 2.4};
  double pitch_min = 0.1;
  double pitch_max = std::numbers::pi / 2.0;
  double barrier_gain = 1.0;  // a_f
  double input_limit = 0.05;  // u_max, per component of u_a
};

// The pitch range of the swarm's average axis ō, the virtual drone's own gimbal limits. ō never
// looks flatter than pitch_min (each camera has sin θv ≥ tan(pitch_min) cos θv, and the horizontal
// parts of the cameras can only cancel), but with two or more drones it can look straight down
// however low pitch_max is (two cameras at pitch_max facing each other): the range is
// [pitch_min, π/2], and [pitch_min, pitch_max] for one drone.
struct PitchRange {
  double min, max;
};
PitchRange average_pitch_range(const SafetyParams& safety, Index num_drones);

// The operator's command limited by the same barriers as the drones, so that the virtual drone of
// a swarm of num_drones stays inside P and its pitch inside average_pitch_range: the operator is
// never shown a pose the drones cannot have, and an average the drones start with is never driven
// back without a command.
Vector5 safe_virtual_command(const VirtualDrone& virtual_drone, const Vector5& command,
                             const SafetyParams& safety, Index num_drones);

// The virtual drone after dt under a command (yaw wrapped).
VirtualDrone advance_virtual_drone(const VirtualDrone& virtual_drone, const Vector5& command,
                                   double dt);

}  // namespace stealthcov::core
