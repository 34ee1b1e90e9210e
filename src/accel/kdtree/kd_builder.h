// kd-tree: space cut by axis-aligned planes, each leaf listing every triangle
// that overlaps its cell (a triangle across a plane is referenced on both
// sides). Built top-down by the surface area heuristic over "perfect splits":
// each triangle is clipped to the node's cell, so the candidate planes and
// the left / right / both classification are those of the part of the
// triangle inside the cell (Wald and Havran, "On building fast kd-trees for
// ray tracing, and on doing that in O(N log N)", RT 2006; cost model and
// defaults of pbrt-v3's KdTreeAccel). The events are sorted once, at the
// root, and each child inherits its parent's order (their O(N log N) form).
// The lecture's median split ("next to the median object along the longest
// direction") is the other split method.
#pragma once

#include <cstdint>
#include <vector>

#include "accel/accuracy.h"
#include "accel/ray.h"
#include "layout.h"
#include "scene/triangle_soup.h"

namespace canopy {

// The tree as its walk reads it: two words per node, in depth-first order
// (a node's below child is the next node). Interior node: word 0 the split
// plane's position (float bits), word 1 (above child index << 2) | axis.
// Leaf: word 0 the index of its first reference, word 1 (count << 2) | 3.
struct KdTree {
    static constexpr uint32_t kLeaf = 3;
    Aabb bounds;                              // the scene's box, the root's cell
    std::vector<uint32_t> nodes;              // 2 words per node
    std::vector<uint32_t> refs;               // triangle ids, leaf by leaf
    std::vector<gl::GpuTriangle> triangles;   // id order
    int depth = 0;                            // of the deepest leaf (the root: 0)

    size_t node_count() const { return nodes.size() / 2; }
    bool is_leaf(uint32_t n) const { return (nodes[2 * n + 1] & 3u) == kLeaf; }
    uint32_t axis(uint32_t n) const { return nodes[2 * n + 1] & 3u; }
    float split(uint32_t n) const;
    uint32_t above(uint32_t n) const { return nodes[2 * n + 1] >> 2; }
    uint32_t first_ref(uint32_t n) const { return nodes[2 * n]; }
    uint32_t ref_count(uint32_t n) const { return nodes[2 * n + 1] >> 2; }
};

class KdBuilder {
public:
    enum class Split { Sah, Median };
    struct Config {
        Split split = Split::Sah;
        // Deepest leaf; 0: pbrt-v3's 8 + 1.3 log2 N.
        int max_depth = 0;
        // A node of at most this many triangles is a leaf.
        int leaf_size = 1;
        // The SAH's costs (pbrt-v3's defaults): a traversal step, a triangle
        // test, and the discount on a split that leaves one side empty.
        float traversal_cost = 1.0f;
        float intersect_cost = 80.0f;
        float empty_bonus = 0.5f;
    };
    // Throws std::invalid_argument for a config out of range.
    static KdTree build(const TriangleSoup& soup, const Config& config);
    static KdTree build(const TriangleSoup& soup) { return build(soup, Config{}); }
};

// The part of `t` inside `cell`, bounded: the triangle clipped to the box in
// double precision, its bounds rounded outwards to float and held within the
// cell. Empty (Aabb{}) when the triangle misses the cell.
Aabb clipped_bounds(const Triangle& t, const Aabb& cell);

// The CPU walk: front to back with a stack of (node, tmin, tmax); a hit in a
// leaf beyond the leaf's far distance does not end the walk (the triangle is
// referenced again farther on), so the walk stops only when the best hit lies
// before the next cell's entry. Intervals are padded by the robust box test's
// relative padding, so a cell the ray crosses within rounding is visited.
Hit trace_cpu(const KdTree& tree, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy);

}  // namespace canopy
