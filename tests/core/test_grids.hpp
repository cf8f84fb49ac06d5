#pragma once
// Coarse grids for the core tests: the properties they check do not depend on the resolution.
#include "stealthcov/core/grid.hpp"

namespace stealthcov::core::test_support {

// 10 × 10 × 2 positions × 7 × 3 directions = 4 200 cells.
inline GridSpec small_grid() {
  GridSpec spec;
  spec.lo = Vector3(-2.0, -2.0, 0.4);
  spec.hi = Vector3(2.0, 2.0, 1.2);
  spec.cell_size = 0.4;
  spec.num_yaw_bins = 7;
  spec.num_pitch_bins = 3;
  return spec;
}

// The paper's room at its resolution with fewer directions: 40 × 40 × 4 × 9 × 3 = 172 800 cells.
inline GridSpec medium_grid() {
  GridSpec spec;
  spec.cell_size = 0.2;
  spec.num_yaw_bins = 9;
  spec.num_pitch_bins = 3;
  return spec;
}

}  // namespace stealthcov::core::test_support
