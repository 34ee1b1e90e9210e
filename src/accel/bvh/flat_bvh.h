// Canonical BVH -> GPU layouts (shaders/layout.h).
#pragma once

#include <vector>

#include "accel/bvh/bvh.h"
#include "layout.h"

namespace canopy {

// The child-bounds BVH as the trace kernels read it: interior nodes in the
// builder's order (root first), triangles copied in leaf order.
struct FlatBvh {
    LargeVector<gl::GpuBvhNode> nodes;
    LargeVector<gl::GpuTriangle> triangles;
    int depth = 0;  // longest root-to-leaf path, in nodes (a single-leaf tree has depth 1)

    size_t bytes() const { return nodes.size() * sizeof(nodes[0]) + triangles.size() * sizeof(triangles[0]); }
};

// Throws std::runtime_error if the tree is deeper than the kernels' stack.
FlatBvh flatten_child_bounds(const Bvh& bvh, const TriangleSoup& soup);

}  // namespace canopy
