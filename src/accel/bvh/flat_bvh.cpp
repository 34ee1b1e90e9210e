#include "accel/bvh/flat_bvh.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "accel/ray.h"

namespace canopy {

// Every canonical interior node becomes one GPU node, numbered in the
// canonical order (so the root stays 0 and the builder's memory order, depth
// first within each build task, is kept); a prefix count over the interior
// nodes gives each its GPU index, and then every node is filled independently,
// in parallel.
FlatBvh flatten_child_bounds(const Bvh& bvh, const TriangleSoup& soup) {
    FlatBvh out;
    const size_t n_prims = bvh.prim_indices.size();
    out.triangles.resize(n_prims);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n_prims, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            // Leaf order reads the soup at random: fetch a few ahead so the misses overlap.
            constexpr size_t kAhead = 16;
            if (i + kAhead < r.end()) {
                const char* t = reinterpret_cast<const char*>(&soup.triangles[bvh.prim_indices[i + kAhead]]);
                __builtin_prefetch(t);
                __builtin_prefetch(t + sizeof(Triangle) - 1);
            }
            out.triangles[i] = gpu_triangle(soup, bvh.prim_indices[i]);
        }
    });
    const gl::GpuBvhNode nothing{{0, 0, 0}, gl::kInvalidChild, {0, 0, 0}, 0,
                                 {0, 0, 0}, gl::kInvalidChild, {0, 0, 0}, 0};
    if (n_prims == 0 || bvh.nodes.empty()) {
        out.nodes.push_back(nothing);  // an empty scene: the root has no children
        return out;
    }
    const BvhNode& root = bvh.nodes[0];
    if (root.is_leaf()) {
        // The kernels start at an interior node; a single-leaf tree becomes a
        // root whose left child is that leaf and whose right child is invalid.
        gl::GpuBvhNode r = nothing;
        r.left_lo = to_gl(root.box.lo);
        r.left_hi = to_gl(root.box.hi);
        r.left_index = root.first;
        r.left_count = root.count;
        out.nodes.push_back(r);
        out.depth = 1;
        return out;
    }

    const size_t n = bvh.nodes.size();
    // Large, fresh and short-lived: huge pages (accel/large_alloc.h), rounded
    // up to one where a quarter of one or more, as 4 KiB faults cost more.
    constexpr size_t kHugePage = size_t(2) << 20;
    LargeVector<uint32_t> gpu_index;
    LargeVector<int> depth;
    if (n * sizeof(uint32_t) >= kHugePage / 4) {
        gpu_index.reserve(std::max(n, kHugePage / sizeof(uint32_t)));
        depth.reserve(std::max(n, kHugePage / sizeof(int)));
    }
    gpu_index.assign(n, gl::kInvalidChild);
    depth.assign(n, 0);
    uint32_t interior = 0;
    depth[0] = 1;
    for (size_t i = 0; i < n; ++i) {
        const BvhNode& node = bvh.nodes[i];
        if (node.is_leaf()) {
            out.depth = std::max(out.depth, depth[i]);
            continue;
        }
        gpu_index[i] = interior++;
        // Builders allocate children after their parent, so one forward pass
        // sees every parent's depth before its children's.
        if (node.first <= i || node.first + 1 >= n) throw std::runtime_error("BVH children precede their parent");
        depth[node.first] = depth[node.first + 1] = depth[i] + 1;
    }
    out.nodes.resize(interior);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 2048), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const BvhNode& node = bvh.nodes[i];
            if (node.is_leaf()) continue;
            const BvhNode& l = bvh.nodes[node.first];
            const BvhNode& rt = bvh.nodes[node.first + 1];
            out.nodes[gpu_index[i]] = gl::GpuBvhNode{
                to_gl(l.box.lo),  l.is_leaf() ? l.first : gpu_index[node.first],       to_gl(l.box.hi),  l.count,
                to_gl(rt.box.lo), rt.is_leaf() ? rt.first : gpu_index[node.first + 1], to_gl(rt.box.hi), rt.count};
        }
    });
    // Near-first traversal pushes at most one entry per level below the root.
    if (out.depth > static_cast<int>(gl::kStackSize)) {
        throw std::runtime_error("BVH depth " + std::to_string(out.depth) + " exceeds the traversal stack (" +
                                 std::to_string(gl::kStackSize) + ")");
    }
    return out;
}

}  // namespace canopy
