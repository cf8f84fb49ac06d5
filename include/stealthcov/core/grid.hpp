#pragma once
// The cell grid H = Q × Φh × Φv of SPEC section 2.
#include <cstdint>
#include <vector>

#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

struct GridSpec {
  Vector3 lo{-4.0, -4.0, 0.4};
  Vector3 hi{4.0, 4.0, 1.2};
  double cell_size = 0.2;  // Δq
  int num_yaw_bins = 21;   // nh
  int num_pitch_bins = 5;  // nv
  double pitch_lo = 0.0;   // Φv = (pitch_lo, pitch_hi]
  double pitch_hi = 1.5707963267948966;
};

// Immutable geometry of the grid: position cells in x-major order and direction bins in yaw-major
// order, so cell j = position_index · num_directions + direction_index (SPEC section 2).
class CellGrid {
 public:
  explicit CellGrid(const GridSpec& spec);

  const GridSpec& spec() const { return spec_; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  std::int64_t num_positions() const { return static_cast<std::int64_t>(nx_) * ny_ * nz_; }
  int num_directions() const { return spec_.num_yaw_bins * spec_.num_pitch_bins; }
  std::int64_t num_cells() const { return num_positions() * num_directions(); }

  std::int64_t position_index(int ix, int iy, int iz) const {
    return (static_cast<std::int64_t>(ix) * ny_ + iy) * nz_ + iz;
  }
  Vector3 position_center(int ix, int iy, int iz) const;
  Vector3 position_center(std::int64_t position_index) const;
  double yaw_center(int ih) const;
  double pitch_center(int iv) const;
  // Unit target direction d of direction bin b = ih · nv + iv.
  const Vector3& direction(int b) const { return directions_[static_cast<std::size_t>(b)]; }

 private:
  GridSpec spec_;
  int nx_, ny_, nz_;
  std::vector<Vector3> directions_;
};

// Number of cells of edge `cell_size` that tile [lo, hi]; throws std::invalid_argument if the span
// is not a whole number of cells (to 1e−9 relative).
int cells_along(double lo, double hi, double cell_size);

}  // namespace stealthcov::core
