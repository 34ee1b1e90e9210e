// Binned SAH BVH builder, after I. Wald, "On fast Construction of SAH-based
// Bounding Volume Hierarchies", IEEE Symposium on Interactive Ray Tracing 2007.
#pragma once

#include "accel/bvh/bvh.h"

namespace canopy {

class SahBuilder {
public:
    struct Config {
        int bins = 16;               // centroid bins per axis; splits are tried on all three axes
        int max_leaf_size = 8;       // a node with more triangles is always split
        // C_trav of the SAH, relative to C_tri, one ray-triangle test. 1.5: on
        // lavapipe a node visit (two box tests, four texel fetches) costs more
        // than a triangle test, and 1.5 made every ray kind 0-4% faster on the
        // five shared models measured, at an SAH cost (counted at 1 and 1)
        // still within 1.2% of Embree's binary BVH on those over 100k
        // triangles (README, tuning table).
        float traversal_cost = 1.5f;
        float triangle_cost = 1.0f;
        // Below this depth a node that SAH will not split is split at the object
        // median, so depth stays <= max_depth + log2(N) <= kStackSize for N < 2^24.
        int max_depth = 40;
    };

    static Bvh build(const TriangleSoup& soup, const Config& config);
    static Bvh build(const TriangleSoup& soup) { return build(soup, Config{}); }
};

}  // namespace canopy
