#include "stealthcov/core/grid.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {

int cells_along(double lo, double hi, double cell_size) {
  const double count = (hi - lo) / cell_size;
  const double rounded = std::round(count);
  if (!(hi > lo) || !(cell_size > 0) || rounded < 1 || std::abs(count - rounded) > 1e-9 * rounded) {
    throw std::invalid_argument("grid span [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                "] is not a whole number of cells of size " +
                                std::to_string(cell_size));
  }
  return static_cast<int>(rounded);
}

CellGrid::CellGrid(const GridSpec& spec)
    : spec_(spec),
      nx_(cells_along(spec.lo.x(), spec.hi.x(), spec.cell_size)),
      ny_(cells_along(spec.lo.y(), spec.hi.y(), spec.cell_size)),
      nz_(cells_along(spec.lo.z(), spec.hi.z(), spec.cell_size)) {
  if (spec.num_yaw_bins < 1 || spec.num_pitch_bins < 1 || !(spec.pitch_hi > spec.pitch_lo)) {
    throw std::invalid_argument("grid needs at least one direction bin and pitch_hi > pitch_lo");
  }
  directions_.reserve(static_cast<std::size_t>(num_directions()));
  for (int ih = 0; ih < spec.num_yaw_bins; ++ih) {
    for (int iv = 0; iv < spec.num_pitch_bins; ++iv) {
      directions_.push_back(target_direction(yaw_center(ih), pitch_center(iv)));
    }
  }
}

Vector3 CellGrid::position_center(int ix, int iy, int iz) const {
  return spec_.lo + spec_.cell_size * Vector3(ix + 0.5, iy + 0.5, iz + 0.5);
}

Vector3 CellGrid::position_center(std::int64_t position_index) const {
  const int iz = static_cast<int>(position_index % nz_);
  const std::int64_t rest = position_index / nz_;
  return position_center(static_cast<int>(rest / ny_), static_cast<int>(rest % ny_), iz);
}

double CellGrid::yaw_center(int ih) const {
  return -std::numbers::pi + (ih + 0.5) * 2.0 * std::numbers::pi / spec_.num_yaw_bins;
}

double CellGrid::pitch_center(int iv) const {
  return spec_.pitch_lo + (iv + 0.5) * (spec_.pitch_hi - spec_.pitch_lo) / spec_.num_pitch_bins;
}

}  // namespace stealthcov::core
