#include "accel/flatten.h"

#include <stdexcept>
#include <string>

namespace canopy {
namespace {

gl::vec3 to_gl(const glm::vec3& v) { return {v.x, v.y, v.z}; }

struct ChildRef {
    gl::vec3 lo, hi;
    uint32_t index, count;
};

class Flattener {
public:
    Flattener(const Bvh& bvh, FlatBvh& out) : bvh_(bvh), out_(out) {}

    // Emits the GPU node for canonical interior node `n`; returns its index.
    uint32_t interior(uint32_t n, int depth) {
        const uint32_t at = static_cast<uint32_t>(out_.nodes.size());
        out_.nodes.emplace_back();
        const uint32_t left = bvh_.nodes[n].first;
        ChildRef l = child(left, depth + 1);
        ChildRef r = child(left + 1, depth + 1);
        out_.nodes[at] = gl::GpuBvhNode{l.lo, l.index, l.hi, l.count, r.lo, r.index, r.hi, r.count};
        return at;
    }

    ChildRef child(uint32_t n, int depth) {
        const BvhNode& node = bvh_.nodes[n];
        ChildRef ref{to_gl(node.box.lo), to_gl(node.box.hi), 0, 0};
        if (node.is_leaf()) {
            out_.depth = std::max(out_.depth, depth);
            ref.index = node.first;
            ref.count = node.count;
        } else {
            ref.index = interior(n, depth);
        }
        return ref;
    }

private:
    const Bvh& bvh_;
    FlatBvh& out_;
};

}  // namespace

FlatBvh flatten_child_bounds(const Bvh& bvh, const TriangleSoup& soup) {
    FlatBvh out;
    out.triangles.reserve(bvh.prim_indices.size());
    for (uint32_t id : bvh.prim_indices) {
        const Triangle& t = soup.triangles[id];
        out.triangles.push_back(gl::GpuTriangle{to_gl(t.v[0]), id, to_gl(t.v[1]), 0, to_gl(t.v[2]), 0});
    }
    const gl::GpuBvhNode nothing{{0, 0, 0}, gl::kInvalidChild, {0, 0, 0}, 0,
                                 {0, 0, 0}, gl::kInvalidChild, {0, 0, 0}, 0};
    if (bvh.prim_indices.empty()) {
        out.nodes.push_back(nothing);  // an empty scene: the root has no children
        return out;
    }
    Flattener f(bvh, out);
    if (bvh.nodes[0].is_leaf()) {
        // The kernels start at an interior node; a single-leaf tree becomes a
        // root whose left child is that leaf and whose right child is invalid.
        out.nodes.push_back(nothing);
        ChildRef leaf = f.child(0, 1);
        out.nodes[0].left_lo = leaf.lo;
        out.nodes[0].left_hi = leaf.hi;
        out.nodes[0].left_index = leaf.index;
        out.nodes[0].left_count = leaf.count;
    } else {
        f.interior(0, 1);
    }
    // Near-first traversal pushes at most one entry per level below the root.
    if (out.depth > static_cast<int>(gl::kStackSize)) {
        throw std::runtime_error("BVH depth " + std::to_string(out.depth) + " exceeds the traversal stack (" +
                                 std::to_string(gl::kStackSize) + ")");
    }
    return out;
}

}  // namespace canopy
