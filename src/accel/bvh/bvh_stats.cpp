#include "accel/bvh/bvh_stats.h"

#include <algorithm>
#include <stdexcept>
#include <utility>
#include <vector>

#include "accel/ray.h"

namespace canopy {

double sah_cost(const Bvh& bvh, double traversal_cost, double triangle_cost) {
    if (bvh.nodes.empty()) return 0.0;
    double sum = 0.0;
    std::vector<uint32_t> stack{0};
    while (!stack.empty()) {
        const BvhNode& n = bvh.nodes[stack.back()];
        stack.pop_back();
        if (n.is_leaf()) {
            sum += triangle_cost * n.box.area() * n.count;
        } else {
            sum += traversal_cost * n.box.area();
            stack.push_back(n.first);
            stack.push_back(n.first + 1);
        }
    }
    const double root = bvh.nodes[0].box.area();
    return root > 0.0 ? sum / root : 0.0;
}

// The GPU layout holds the tree whole: each interior node's children's boxes
// and counts (an interior child's count is 0), the root's box being the
// union of its children's; a tree that is one leaf is a root with that leaf
// on the left and no right child (flatten_child_bounds).
StructureStats bvh_stats(const std::string& name, const FlatBvh& flat, double build_ms, double traversal_cost,
                         double triangle_cost) {
    StructureStats s;
    s.name = name;
    s.build_ms = build_ms;
    s.bytes = flat.bytes();
    if (flat.nodes.empty()) return s;
    const gl::GpuBvhNode& root = flat.nodes[0];
    auto valid = [](uint32_t index, uint32_t count) { return count > 0 || index != gl::kInvalidChild; };
    auto area = [](const gl::vec3& lo, const gl::vec3& hi) {
        return Aabb{to_glm(lo), to_glm(hi)}.area();
    };
    double sum = 0.0, root_area = 0.0;
    if (root.left_count > 0 && !valid(root.right_index, root.right_count)) {
        s.nodes = s.leaves = 1;
        s.max_depth = 1;
        s.references = root.left_count;
        root_area = area(root.left_lo, root.left_hi);
        sum = triangle_cost * root_area * root.left_count;
    } else if (valid(root.left_index, root.left_count)) {
        Aabb box{to_glm(root.left_lo), to_glm(root.left_hi)};
        if (valid(root.right_index, root.right_count)) box.grow(Aabb{to_glm(root.right_lo), to_glm(root.right_hi)});
        root_area = box.area();
        sum = traversal_cost * root_area;
        s.nodes = 1;
        // One pass in node order: every layout puts children after their
        // parent (flatten_child_bounds checks it), so a node's depth is known
        // when it is reached; nodes the root does not reach keep depth 0.
        const size_t m = flat.nodes.size();
        std::vector<uint16_t> depth(m, 0);
        depth[0] = 1;
        for (size_t i = 0; i < m; ++i) {
            const int d = depth[i];
            if (d == 0) continue;
            const gl::GpuBvhNode& n = flat.nodes[i];
            const struct {
                gl::vec3 lo, hi;
                uint32_t index, count;
            } children[2] = {{n.left_lo, n.left_hi, n.left_index, n.left_count},
                             {n.right_lo, n.right_hi, n.right_index, n.right_count}};
            for (const auto& c : children) {
                if (!valid(c.index, c.count)) continue;
                ++s.nodes;
                const double a = area(c.lo, c.hi);
                if (c.count > 0) {
                    ++s.leaves;
                    s.references += c.count;
                    s.max_depth = std::max(s.max_depth, d + 1);
                    sum += triangle_cost * a * c.count;
                } else {
                    if (c.index <= i || c.index >= m) throw std::runtime_error("BVH child precedes its parent");
                    sum += traversal_cost * a;
                    depth[c.index] = static_cast<uint16_t>(d + 1);
                }
            }
        }
    }
    s.sah_cost = root_area > 0.0 ? sum / root_area : 0.0;
    s.mean_leaf_tris = s.leaves ? double(s.references) / s.leaves : 0.0;
    return s;
}

}  // namespace canopy
