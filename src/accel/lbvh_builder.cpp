// PLACEHOLDER: being written (Karras 2012 LBVH).
#include "accel/lbvh_builder.h"

#include <stdexcept>

namespace canopy {
Bvh LbvhBuilder::build(const TriangleSoup&, const Config&) { throw std::runtime_error("LBVH: not built yet"); }
}  // namespace canopy
