// PLACEHOLDER: being written (3D-DDA).
#include <stdexcept>

#include "accel/grid_builder.h"

namespace canopy {
Hit trace_closest_cpu(const FlatGrid&, const Ray&) { throw std::runtime_error("grid: not built yet"); }
}  // namespace canopy
