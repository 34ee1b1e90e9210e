#include "accel/bvh/bvh_overlay.h"

#include "accel/ray.h"

namespace canopy {
namespace {

// The root's box and whether the flattened root stands for a single leaf
// (flatten_child_bounds: its left child is that leaf, its right one invalid).
enum class RootKind { Empty, Leaf, Interior };

RootKind root_kind(const FlatBvh& bvh) {
    if (bvh.nodes.empty()) return RootKind::Empty;
    const gl::GpuBvhNode& r = bvh.nodes[0];
    if (r.left_index == gl::kInvalidChild) return RootKind::Empty;
    if (r.right_index == gl::kInvalidChild) return RootKind::Leaf;
    return RootKind::Interior;
}

Aabb box_of(const gl::vec3& lo, const gl::vec3& hi) { return Aabb{to_glm(lo), to_glm(hi)}; }

// A child reference of an interior node that is another interior node we can
// follow (in range, not a leaf, not invalid).
bool interior_child(const FlatBvh& bvh, uint32_t index, uint32_t count) {
    return count == 0 && index != gl::kInvalidChild && index < bvh.nodes.size();
}

}  // namespace

int bvh_depth(const FlatBvh& bvh) {
    switch (root_kind(bvh)) {
        case RootKind::Empty: return 0;
        case RootKind::Leaf: return 1;
        case RootKind::Interior: break;
    }
    // Level by level over the interior nodes (an interior node has two valid
    // children): each level of them puts one more level below it.
    std::vector<uint32_t> level{0}, next;
    int depth = 1;
    // A well-formed tree has fewer levels than nodes; the bound guards a cycle.
    while (!level.empty() && size_t(depth) <= bvh.nodes.size()) {
        next.clear();
        for (uint32_t i : level) {
            const gl::GpuBvhNode& n = bvh.nodes[i];
            if (interior_child(bvh, n.left_index, n.left_count)) next.push_back(n.left_index);
            if (interior_child(bvh, n.right_index, n.right_count)) next.push_back(n.right_index);
        }
        ++depth;
        level.swap(next);
    }
    return depth;
}

std::vector<Aabb> bvh_boxes_at_depth(const FlatBvh& bvh, int depth) {
    std::vector<Aabb> out;
    if (depth < 0) return out;
    const RootKind kind = root_kind(bvh);
    if (kind == RootKind::Empty) return out;
    const gl::GpuBvhNode& root = bvh.nodes[0];
    if (kind == RootKind::Leaf) {
        if (depth == 0) out.push_back(box_of(root.left_lo, root.left_hi));
        return out;
    }
    if (depth == 0) {
        Aabb b = box_of(root.left_lo, root.left_hi);
        b.grow(box_of(root.right_lo, root.right_hi));
        out.push_back(b);
        return out;
    }
    // Interior nodes at depth d - 1 give their child boxes, the boxes at depth d.
    std::vector<uint32_t> level{0}, next;
    for (int d = 1; d < depth && !level.empty(); ++d) {
        next.clear();
        for (uint32_t i : level) {
            const gl::GpuBvhNode& n = bvh.nodes[i];
            if (interior_child(bvh, n.left_index, n.left_count)) next.push_back(n.left_index);
            if (interior_child(bvh, n.right_index, n.right_count)) next.push_back(n.right_index);
        }
        level.swap(next);
        if (size_t(d) > bvh.nodes.size()) return out;  // a cycle, not a tree
    }
    for (uint32_t i : level) {
        const gl::GpuBvhNode& n = bvh.nodes[i];
        if (n.left_index != gl::kInvalidChild) out.push_back(box_of(n.left_lo, n.left_hi));
        if (n.right_index != gl::kInvalidChild) out.push_back(box_of(n.right_lo, n.right_hi));
    }
    return out;
}

}  // namespace canopy
