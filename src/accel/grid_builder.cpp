// PLACEHOLDER: being written (uniform grid).
#include "accel/grid_builder.h"

#include <stdexcept>

namespace canopy {
Grid GridBuilder::build(const TriangleSoup&, const Config&) { throw std::runtime_error("grid: not built yet"); }
bool triangle_overlaps_box(const Triangle&, const Aabb&) { throw std::runtime_error("grid: not built yet"); }
Aabb Grid::cell_bounds(int, int, int) const { throw std::runtime_error("grid: not built yet"); }
FlatGrid flatten_grid(const Grid&, const TriangleSoup&) { throw std::runtime_error("grid: not built yet"); }
}  // namespace canopy
