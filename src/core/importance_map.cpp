#include "stealthcov/core/importance_map.hpp"

#include <stdexcept>

namespace stealthcov::core {

PlanarImportance project_importance_xy(const CellGrid& grid, const ImportanceField& importance) {
  if (importance.size() != grid.num_cells()) {
    throw std::invalid_argument("project_importance_xy: the field does not match the grid");
  }
  PlanarImportance map{.nx = grid.nx(),
                       .ny = grid.ny(),
                       .cell_size = grid.spec().cell_size,
                       .origin = grid.spec().lo.head<2>(),
                       .values = std::vector<float>(static_cast<std::size_t>(grid.nx()) * grid.ny())};
  const std::int64_t per_column = static_cast<std::int64_t>(grid.nz()) * grid.num_directions();
  for (int ix = 0; ix < grid.nx(); ++ix) {
    for (int iy = 0; iy < grid.ny(); ++iy) {
      // Positions run with z fastest and directions innermost, so a column's cells are contiguous.
      const float* column = importance.values.data() + grid.position_index(ix, iy, 0) * grid.num_directions();
      double sum = 0.0;
      for (std::int64_t k = 0; k < per_column; ++k) sum += column[k];
      map.values[static_cast<std::size_t>(iy) * grid.nx() + ix] = static_cast<float>(sum / double(per_column));
    }
  }
  return map;
}

}  // namespace stealthcov::core
