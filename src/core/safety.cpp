#include "stealthcov/core/safety.hpp"

#include <algorithm>
#include <numbers>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {

PitchRange average_pitch_range(const SafetyParams& safety, Index num_drones) {
  return {safety.pitch_min, num_drones > 1 ? std::numbers::pi / 2.0 : safety.pitch_max};
}

Vector5 safe_virtual_command(const VirtualDrone& virtual_drone, const Vector5& command,
                             const SafetyParams& safety, Index num_drones) {
  const PitchRange pitch = average_pitch_range(safety, num_drones);
  Vector5 safe = command;
  const double gain = safety.barrier_gain;
  for (int k = 0; k < 3; ++k) {
    safe[k] = std::clamp(command[k], -gain * (virtual_drone.position[k] - safety.flight_lo[k]),
                         gain * (safety.flight_hi[k] - virtual_drone.position[k]));
  }
  safe[4] = std::clamp(command[4], -gain * (virtual_drone.pitch - pitch.min),
                       gain * (pitch.max - virtual_drone.pitch));
  return safe;
}

VirtualDrone advance_virtual_drone(const VirtualDrone& virtual_drone, const Vector5& command,
                                   double dt) {
  VirtualDrone next = virtual_drone;
  next.position += dt * command.head<3>();
  next.yaw = wrap_angle(virtual_drone.yaw + dt * command[3]);
  next.pitch = virtual_drone.pitch + dt * command[4];
  return next;
}

}  // namespace stealthcov::core
