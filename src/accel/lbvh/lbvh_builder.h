// Linear BVH after T. Karras, "Maximizing Parallelism in the Construction of
// BVHs, Octrees, and k-d Trees", High Performance Graphics 2012: Morton codes of
// the triangle centroids, a radix sort, the binary radix tree emitted from the
// sorted codes in parallel, bounds bottom-up, and leaves collapsed by the SAH.
#pragma once

#include "accel/bvh/bvh.h"
#include "accel/bvh/flat_bvh.h"

namespace canopy {

class LbvhBuilder {
public:
    struct Config {
        int max_leaf_size = 8;        // a collapsed subtree holds at most this many triangles
        float traversal_cost = 1.5f;  // SAH C_trav, relative to... (1.5: as SahBuilder's, which says why)
        float triangle_cost = 1.0f;   // ...C_tri, for the leaf-collapse decision
        bool collapse_leaves = true;  // false: one triangle per leaf, the raw radix tree
        // Longest root-to-leaf path, in nodes (root = 1), as flatten_child_bounds
        // counts it. Subtrees of the radix tree that would reach deeper are rebuilt
        // as balanced trees over their (contiguous, Morton-ordered) triangle range.
        // Raised internally to what a balanced tree over all triangles needs.
        int max_depth = 64;           // gl::kStackSize
        // Above the Morton tree's subtrees of at most this many triangles (its
        // clusters), the top levels rebuilt by binned SAH over the clusters'
        // boxes, each weighing its triangles, as HLBVH does (Pantaleoni and
        // Luebke 2010; Garanzha et al. 2011): the Morton splits are poorest at
        // the top. Kept where it lowers the SAH cost. 0: off, the tree as
        // Karras's method builds it.
        int sah_top_cluster = 0;
    };

    static Bvh build(const TriangleSoup& soup, const Config& config);
    static Bvh build(const TriangleSoup& soup) { return build(soup, Config{}); }
    // The same tree emitted straight in the GPU layout, as
    // flatten_child_bounds(build(soup, config), soup) would give it, without
    // the canonical tree in between (nor its memory and its pass). Throws
    // std::runtime_error, as flattening does, where it is deeper than the
    // kernels' stack.
    static FlatBvh build_flat(const TriangleSoup& soup, const Config& config);
    // Both from one build (the test that they agree).
    static void build_both(const TriangleSoup& soup, const Config& config, Bvh& bvh, FlatBvh& flat);
};

}  // namespace canopy
