// 3D-DDA closest hit over the flattened uniform grid (J. Amanatides and A. Woo,
// "A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987).
// Mirrors trace_grid in shaders/traverse_grid.glsl operation by
// operation; see there for the algorithm's comments.
#include <cmath>

#include "accel/grid/grid_builder.h"
#include "accel/intersect.h"

namespace canopy {
namespace {

constexpr int kMailboxSize = 8;  // power of two

// Plane i of an axis: lo + i * cell_size, and hi itself for i == res (the
// formula of CellPlanes in grid_builder.cpp).
float cell_plane(float lo, float hi, float cell_size, int res, int i) {
    return i == res ? hi : lo + float(i) * cell_size;
}

}  // namespace

Hit trace_cpu(const FlatGrid& grid, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy) {
    const RayPrep r(ray, accuracy);
    Hit hit = miss();
    float best = r.tmax;
    const gl::GpuGridHeader& h = grid.header;
    const glm::vec3 lo = to_glm(h.lo), hi = to_glm(h.hi), cs = to_glm(h.cell_size), inv_cell = to_glm(h.inv_cell);
    const int res[3] = {int(h.res_x), int(h.res_y), int(h.res_z)};
    const uint32_t ref_base = h.cell_count + 1u;

    // Clip to the grid box. An axis the ray does not move along (|dir| at most
    // 1e-20 of its largest component) bounds nothing if the origin lies in its
    // slab. The others use 1 / dir itself: robust (b - o) / dir with the far
    // side padded as in intersect_box, plain in FMA form unpadded.
    float t_enter = r.tmin, t_leave = r.tmax;
    const float dmax = std::max(std::fabs(r.dir[0]), std::max(std::fabs(r.dir[1]), std::fabs(r.dir[2])));
    bool frozen[3];
    float inv[3];
    for (int a = 0; a < 3; ++a) {
        frozen[a] = std::fabs(r.dir[a]) <= 1e-20f * dmax;
        inv[a] = frozen[a] ? 0.0f : 1.0f / r.dir[a];
        if (frozen[a]) {
            if (r.org[a] < lo[a] || r.org[a] > hi[a]) return hit;
        } else {
            const float oi = r.org[a] * inv[a];
            const float t0 = r.robust_box ? (lo[a] - r.org[a]) * inv[a] : std::fma(lo[a], inv[a], -oi);
            const float t1 = r.robust_box ? (hi[a] - r.org[a]) * inv[a] : std::fma(hi[a], inv[a], -oi);
            t_enter = std::max(t_enter, std::min(t0, t1));
            t_leave = std::min(t_leave, std::max(t0, t1) * (r.robust_box ? gl::kBoxFarScale : 1.0f));
        }
    }
    if (!(t_enter <= t_leave)) return hit;

    // Closest hit: the walk goes from the entry point forwards. Any hit: from
    // the far end of the segment backwards (a shadow ray's light end first:
    // the cells about its origin, which hold the surface it leaves, come last).
    // key[a] orders the planes: forwards the distance to the next plane's
    // crossing on axis a, backwards minus the distance to the plane through
    // which the ray entered the cell; the least key is the next plane either way.
    const bool reverse = query == Query::Any;
    const float key_sign = reverse ? -1.0f : 1.0f;
    const float t_start = reverse ? t_leave : t_enter;

    // Starting cell from the start point, clamped at the faces (NaN to 0); the
    // next plane per axis.
    int cell[3], step[3];
    float key[3];
    for (int a = 0; a < 3; ++a) {
        const float p = r.org[a] + t_start * r.dir[a];
        float f = std::floor((p - lo[a]) * inv_cell[a]);
        if (!(f >= 0.0f)) f = 0.0f;
        if (f > float(res[a] - 1)) f = float(res[a] - 1);
        cell[a] = int(f);
        if (frozen[a]) {
            step[a] = 0;
            key[a] = gl::kMissT;
        } else {
            step[a] = (r.dir[a] > 0.0f) != reverse ? 1 : -1;
            const int plane = step[a] > 0 ? cell[a] + 1 : cell[a];
            key[a] = key_sign * ((cell_plane(lo[a], hi[a], cs[a], res[a], plane) - r.org[a]) * inv[a]);
        }
    }

    uint32_t mailbox[kMailboxSize];
    for (int m = 0; m < kMailboxSize; ++m) mailbox[m] = gl::kNoHit;
    uint32_t mail_head = 0;
    const int max_steps = res[0] + res[1] + res[2] + 3;
    for (int s = 0; s < max_steps; ++s) {
        const float key_min = std::min(key[0], std::min(key[1], key[2]));
        const uint32_t c = uint32_t(cell[0]) + uint32_t(res[0]) * (uint32_t(cell[1]) + uint32_t(res[1]) * uint32_t(cell[2]));
        const uint32_t begin = grid.data[c], end = grid.data[c + 1u];
        if (counts) ++counts->nodes;
        for (uint32_t k = begin; k < end; ++k) {
            const uint32_t id = grid.data[ref_base + k];
            bool seen = false;
            for (int m = 0; m < kMailboxSize; ++m) seen = seen || mailbox[m] == id;
            if (seen) continue;
            mailbox[mail_head & uint32_t(kMailboxSize - 1)] = id;
            ++mail_head;
            if (counts) ++counts->triangles;
            if (test_triangle(r, grid.triangles[id], best, hit) && query == Query::Any) return hit;
        }
        // Forwards: no later cell can hold a closer hit. Backwards: this cell
        // holds the segment's start.
        if (reverse ? -key_min <= t_enter : best <= key_min) break;
        const int a = key[0] <= key[1] && key[0] <= key[2] ? 0 : (key[1] <= key[2] ? 1 : 2);
        cell[a] += step[a];
        if (cell[a] < 0 || cell[a] >= res[a]) break;
        const int plane = step[a] > 0 ? cell[a] + 1 : cell[a];
        key[a] = key_sign * ((cell_plane(lo[a], hi[a], cs[a], res[a], plane) - r.org[a]) * inv[a]);
    }
    return hit;
}

}  // namespace canopy
