// Canonical BVH -> GPU layouts (shaders/layout.h).
#pragma once

#include <vector>

#include "accel/bvh.h"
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
// The triangles are copied from bvh.leaf_triangles where the builder gathered
// them, else gathered from the soup.
FlatBvh flatten_child_bounds(const Bvh& bvh, const TriangleSoup& soup);
// The same, taking the builder's gathered triangles (std::move(bvh.leaf_triangles))
// as they are; empty, it gathers them.
FlatBvh flatten_child_bounds(const Bvh& bvh, LargeVector<gl::GpuTriangle>&& leaf_triangles, const TriangleSoup& soup);

}  // namespace canopy
