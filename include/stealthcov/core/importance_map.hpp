#pragma once
// φ projected on the x–y plane (the paper's colormaps and the live interface's floor map).
#include <vector>

#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance.hpp"

namespace stealthcov::core {

// values[iy * nx + ix] is the mean of φ over the heights and directions of column (ix, iy), whose
// cell spans origin + [ix, ix + 1) · cell_size in x and likewise in y.
struct PlanarImportance {
  int nx = 0, ny = 0;
  double cell_size = 0.0;
  Vector2 origin = Vector2::Zero();
  std::vector<float> values;
};

PlanarImportance project_importance_xy(const CellGrid& grid, const ImportanceField& importance);

}  // namespace stealthcov::core
