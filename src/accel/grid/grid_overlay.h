// The grid's cells for the viewer's overlay, read from its GPU layout.
#pragma once

#include <cstddef>
#include <vector>

#include "accel/grid/grid_builder.h"

namespace canopy {

// The boxes of the grid's cells whose triangle list is not empty, in cell
// order (x fastest, then y, then z), the builder's cell bounds exactly
// (Grid::cell_bounds): at most `limit` of them, the first in that order;
// `left_out`, when given, receives how many non-empty cells were not returned.
std::vector<Aabb> grid_cells(const FlatGrid& grid, size_t limit, size_t* left_out = nullptr);
}  // namespace canopy
