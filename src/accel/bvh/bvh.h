// The canonical binary BVH that every BVH builder produces. GPU layouts are
// converted from it (flatten.h); a new layout never needs a new builder.
#pragma once

#include <cstdint>
#include <vector>

#include "accel/large_alloc.h"
#include "scene/triangle_soup.h"

namespace canopy {

struct BvhNode {
    Aabb box;
    uint32_t first = 0;  // leaf: first entry in Bvh::prim_indices; interior: left child (right is first + 1)
    uint32_t count = 0;  // leaf: number of triangles (> 0); interior: 0
    bool is_leaf() const { return count > 0; }
};

struct Bvh {
    LargeArray<BvhNode> nodes;            // nodes[0] is the root
    LargeVector<uint32_t> prim_indices;   // triangle ids, grouped by leaf
};

}  // namespace canopy
