#include "accel/bvh/bvh_traversal.h"

#include "accel/intersect.h"

namespace canopy {
namespace {

struct Entry {
    uint32_t index, count;
    float t;
};

}  // namespace

Hit trace_cpu(const FlatBvh& bvh, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy) {
    const RayPrep r(ray, accuracy);
    Hit hit = miss();
    float best = r.tmax;
    Entry stack[gl::kStackSize];
    int sp = 0;
    Entry cur{0, 0, 0.0f};  // the root is always an interior node
    for (;;) {
        if (cur.count > 0) {
            for (uint32_t i = cur.index; i < cur.index + cur.count; ++i) {
                if (counts) ++counts->triangles;
                if (test_triangle(r, bvh.triangles[i], best, hit) && query == Query::Any) return hit;
            }
        } else {
            if (counts) ++counts->nodes;
            const gl::GpuBvhNode& n = bvh.nodes[cur.index];
            Entry a{n.left_index, n.left_count, gl::kMissT}, b{n.right_index, n.right_count, gl::kMissT};
            if (a.index != gl::kInvalidChild) a.t = intersect_box(r, to_glm(n.left_lo), to_glm(n.left_hi), best);
            if (b.index != gl::kInvalidChild) b.t = intersect_box(r, to_glm(n.right_lo), to_glm(n.right_hi), best);
            // Closest hit: nearer child first. Any hit: farther child first, away
            // from the surface a shadow ray starts on, where no occluder can be
            // (see shaders/traverse_bvh.glsl).
            const bool swap = query == Query::Any ? b.t < gl::kMissT && (a.t < b.t || a.t >= gl::kMissT) : b.t < a.t;
            if (swap) std::swap(a, b);
            if (a.t < gl::kMissT) {
                if (b.t < gl::kMissT) stack[sp++] = b;
                cur = a;
                continue;
            }
        }
        // The top pending child, whatever was hit since its push: a node's
        // box tests against the best hit prune what it holds, a leaf is
        // tested (as the kernels do: shaders/traverse_bvh.glsl).
        if (sp == 0) return hit;
        cur = stack[--sp];
    }
}

}  // namespace canopy
