// The BVH's boxes for the viewer's overlay, read from its GPU layout.
#pragma once

#include <vector>

#include "accel/bvh/flat_bvh.h"

namespace canopy {

// The number of levels of the tree (FlatBvh::depth: the longest root-to-leaf
// path in nodes; 1 for a single leaf, 0 for an empty scene). Boxes exist at
// depths 0 .. bvh_depth - 1. Computed from the nodes.
int bvh_depth(const FlatBvh& bvh);

// The boxes of the tree's nodes at `depth` (the root at 0: the union of the
// root's two child boxes, or the single leaf's box), interior nodes and leaves
// alike, in breadth-first order of the flattened nodes (left before right).
// A leaf that ends above `depth` is not repeated at deeper levels: the boxes
// at depth d are exactly the children of the interior nodes at depth d - 1,
// so they need not cover the whole scene. Empty outside 0 .. bvh_depth - 1.
std::vector<Aabb> bvh_boxes_at_depth(const FlatBvh& bvh, int depth);
}  // namespace canopy
