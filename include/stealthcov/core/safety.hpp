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

// The operator's command limited by the same barriers as the drones, so that the virtual drone
// stays inside P and its pitch inside the gimbal limits: the operator is never shown a pose the
// drones cannot have.
Vector5 safe_virtual_command(const VirtualDrone& virtual_drone, const Vector5& command,
                             const SafetyParams& safety);

// The virtual drone after dt under a command (yaw wrapped).
VirtualDrone advance_virtual_drone(const VirtualDrone& virtual_drone, const Vector5& command,
                                   double dt);

}  // namespace stealthcov::core
