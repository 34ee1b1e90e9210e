// What the BVHs' own suites (test_sah, test_lbvh, test_bvh) check of a
// canonical tree.
#pragma once

#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

#include "accel/bvh/bvh.h"
#include "scene/triangle_soup.h"

namespace canopy::test {

struct BvhShape {
    size_t leaves = 0, interior = 0;
    int depth = 0;  // in nodes, the root at 1: as FlatBvh::depth counts it
};

// Every node reachable exactly once, every triangle in exactly one leaf, every
// interior box the union of its children's, every leaf box tight around its
// triangles, leaves of at most `leaf_limit` triangles. Returns the tree's shape.
inline BvhShape check_well_formed(const Bvh& bvh, const TriangleSoup& soup, uint32_t leaf_limit) {
    BvhShape shape;
    EXPECT_FALSE(bvh.nodes.empty());
    if (bvh.nodes.empty()) return shape;
    auto contains = [](const Aabb& outer, const Aabb& inner) {
        return glm::all(glm::lessThanEqual(outer.lo, inner.lo)) && glm::all(glm::greaterThanEqual(outer.hi, inner.hi));
    };
    std::vector<int> seen(soup.size(), 0);
    std::vector<std::pair<uint32_t, int>> stack{{0, 1}};
    std::vector<char> visited(bvh.nodes.size(), 0);
    while (!stack.empty()) {
        const auto [index, depth] = stack.back();
        stack.pop_back();
        EXPECT_FALSE(visited[index]) << "node " << index << " reached twice";
        visited[index] = 1;
        const BvhNode& n = bvh.nodes[index];
        if (n.is_leaf()) {
            ++shape.leaves;
            shape.depth = std::max(shape.depth, depth);
            EXPECT_LE(n.first + n.count, bvh.prim_indices.size());
            if (n.first + n.count > bvh.prim_indices.size()) continue;
            Aabb box;
            for (uint32_t i = n.first; i < n.first + n.count; ++i) {
                ++seen[bvh.prim_indices[i]];
                box.grow(soup.triangles[bvh.prim_indices[i]].bounds());
            }
            EXPECT_EQ(box.lo, n.box.lo);
            EXPECT_EQ(box.hi, n.box.hi);
            EXPECT_LE(n.count, leaf_limit);
        } else {
            ++shape.interior;
            EXPECT_LT(n.first + 1, bvh.nodes.size());
            if (n.first + 1 >= bvh.nodes.size()) continue;
            const Aabb& l = bvh.nodes[n.first].box;
            const Aabb& r = bvh.nodes[n.first + 1].box;
            EXPECT_TRUE(contains(n.box, l) && contains(n.box, r));
            Aabb u = l;
            u.grow(r);
            EXPECT_EQ(u.lo, n.box.lo);
            EXPECT_EQ(u.hi, n.box.hi);
            stack.push_back({n.first, depth + 1});
            stack.push_back({n.first + 1, depth + 1});
        }
    }
    EXPECT_EQ(std::count(visited.begin(), visited.end(), 1), std::ptrdiff_t(bvh.nodes.size())) << "unreachable nodes";
    for (size_t i = 0; i < soup.size(); ++i) EXPECT_EQ(seen[i], 1) << "triangle " << i;
    return shape;
}

}  // namespace canopy::test
