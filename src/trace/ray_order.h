// Ray reordering for incoherent rays: neighbours in the order trace nearby
// boxes in the same direction, so a SIMD packet of lanes (8 on lavapipe with
// AVX2) walks similar paths and reads the same nodes.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "accel/ray.h"

namespace canopy {

// The order that sorts `rays` by a 33-bit key: the direction's octant (3 bits,
// most significant), then the 30-bit Morton code of the origin quantised
// within the origins' bounds. Stable (ties keep their order); NaN origins go
// to cell 0. order[k] is the index of the ray that goes k-th.
std::vector<uint32_t> morton_order(std::span<const Ray> rays);

}  // namespace canopy
