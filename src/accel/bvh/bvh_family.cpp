#include "accel/bvh/bvh_family.h"

#include <algorithm>

#include "accel/bvh/bvh_overlay.h"
#include "accel/bvh/bvh_stats.h"
#include "accel/bvh/bvh_traversal.h"

namespace canopy {

StructureType bvh_structure_type(BvhStructure own) {
    StructureType t;
    t.name = std::move(own.name);
    t.summary = std::move(own.summary);
    t.colour = std::move(own.colour);
    t.knobs = std::move(own.knobs);
    t.build = [build = std::move(own.build)](const TriangleSoup& soup, const Params& p) {
        return bvh_structure(build(soup, p));
    };
    t.gpu_bytes = [](const TriangleSoup& soup, const Params& p) {
        // Leaves of at most --leaf-size triangles: at least n / size of them,
        // one node (two child boxes) fewer.
        const uint64_t size = uint64_t(std::max(p.integer("--leaf-size"), 1));
        const uint64_t leaves = (uint64_t(soup.size()) + size - 1) / size;
        return (std::max<uint64_t>(leaves, 2) - 1) * sizeof(gl::GpuBvhNode);
    };
    t.family = "bvh";
    t.work_unit = "nodes";
    t.traits.packed_stack = true;
    t.traits.still_ray_code = true;
    t.traits.speculative_any_hit = true;
    t.traits.depth_slider = true;
    t.stats = [](const Structure& s, const Params&) {
        // The SAH cost as `canopy stats` reports it: both costs 1, whatever the build used.
        return bvh_stats(s.name(), *s.get<FlatBvh>(), 0.0);
    };
    t.trace_cpu = [](const Structure& s, const Ray& ray, Query query, TraversalCounts* counts,
                     const Accuracy& accuracy) { return trace_cpu(*s.get<FlatBvh>(), ray, query, counts, accuracy); };
    t.overlay_levels = [](const Structure& s) { return bvh_depth(*s.get<FlatBvh>()); };
    t.overlay_boxes = [](const Structure& s, int level, size_t, size_t* left_out) {
        if (left_out) *left_out = 0;
        return bvh_boxes_at_depth(*s.get<FlatBvh>(), level);
    };
    return t;
}

Knob leaf_size_knob() {
    return Knob{"--leaf-size", "Most triangles in a BVH leaf (sah, lbvh)", 8, 1, 32, true};
}

Knob traversal_cost_knob() {
    return Knob{"--traversal-cost",
                "C_trav of the BVH builders' SAH, relative to one triangle test: their split and leaf-collapse "
                "decisions (sah, lbvh); the reported SAH cost still counts both as 1",
                1.5, 0.1, 10.0, false};
}

Structure bvh_structure(FlatBvh flat) {
    Structure s;
    const FlatBvh& f = s.hold(std::move(flat));
    s.gpu.data = std::as_bytes(std::span(f.nodes.data(), f.nodes.size()));
    s.gpu.texels = true;
    s.gpu.triangles = std::span(f.triangles.data(), f.triangles.size());
    // Packed wherever it fits: measured on lavapipe (dragon, fastest of 8
    // alternating runs) -7% primary, -8% random, -6% LBVH primary; any-hit
    // shadow rays +3-4% while storage-buffer loads were the cost, -3% (4
    // alternating runs, medians) since the scene is read as texels.
    const size_t index_limit = size_t(1) << (32 - gl::kPackedCountBits);
    uint32_t max_count = 0;
    for (const gl::GpuBvhNode& n : f.nodes) max_count = std::max({max_count, n.left_count, n.right_count});
    const bool packed = f.nodes.size() < index_limit && f.triangles.size() < index_limit &&
                        max_count < (1u << gl::kPackedCountBits);
    s.gpu.spec.push_back({gl::kSpecPackedStack, packed ? 1u : 0u});
    return s;
}

}  // namespace canopy
