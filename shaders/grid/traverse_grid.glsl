// 3D-DDA closest-hit traversal of the uniform grid (J. Amanatides and A. Woo,
// "A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987),
// ending at the first hit found when kAnyHit: the grid's `traverse` for
// trace_head.glsl, whose bindings, specialisation constants and test_slot it
// uses; the grid's header is the push constants' structure block. Mirrors
// trace_cpu(const FlatGrid&, const Ray&, Query, TraversalCounts*) in
// src/accel/grid/grid_traversal.cpp operation by operation, and with kCountWork
// counts as it does: `counted` = (cells visited, triangles tested, mailbox
// repeats not included); without, the counts are 0 and fold away.
//
// The ray is clipped to the grid box, its entry point's cell found, and the
// cells it crosses visited in order: t_next[a] is the distance at which the ray
// crosses the next cell plane of axis a, so the current cell spans
// [t_enter, t_exit = min(t_next)]. t_next is recomputed from the plane itself
// (lo + i * cell_size, hi for the last plane: the builder's cell bounds) at each
// step rather than accumulated by adding t_delta = cell_size / |dir|, so its
// rounding stays a few ulps however many cells the ray crosses: the builder's
// cell epsilon covers that, and a triangle is never missed in the cell where
// the ray meets it.
//
// Hits and the mailbox: every hit found is kept as the best so far, even one
// beyond the current cell's t_exit (a triangle that reaches into later cells);
// later tests run with tmax = best, so a closer hit in a later cell still
// replaces it, and the walk stops after the first cell whose t_exit >= best
// (no later cell can hold a closer hit). Hence retesting a triangle can never
// change the answer (a hit then had t < best, so now best <= t; a miss stays a
// miss as best only shrinks), and every tested triangle goes into the mailbox,
// a ring of the last kGridMailbox ids, to skip repeats in adjacent cells.
//
// An axis along which the ray does not move (|dir| at most 1e-20 of the
// largest component) never steps (t_next = inf). The walk takes at most
// res_x + res_y + res_z + 3 steps, so it ends even for NaN rays.
//
// Loop iterations are scarce on lavapipe: llvmpipe ends every loop of a shader
// once the loops of one SIMD packet (8 rays) have iterated 65,535 times in
// all (LP_MAX_TGSI_LOOP_ITERATIONS, "shared between every loop"), silently.
// So the mailbox is tested without a loop (two uvec4 compares; the ids shift
// by one per entry, holding the same last 8 ids as the CPU's ring, and only
// membership counts), and the walk reports whether it ended by itself: false
// means the driver cut it short, and the caller finishes the ray elsewhere.

// The grid's uints (cell offsets, then refs): a storage buffer, or by address
// (scene_buffers.glsl says why).
#ifdef CANOPY_BY_ADDRESS
#define GRID_WORD(i) Uints(range.nodes).u[i]
#else
layout(std430, set = 0, binding = kTraceBindingNodes) readonly buffer GridData { uint grid_data[]; };
#define GRID_WORD(i) grid_data[i]
#endif

// The distance along the ray to each axis' cell plane `plane` (the builder's
// cell bounds: lo + i * cell_size, hi for the last plane).
vec3 grid_plane_t(RayPrep r, ivec3 plane, ivec3 res, vec3 lo, vec3 hi, vec3 cs, vec3 inv) {
    precise vec3 pos = lo + vec3(plane) * cs;
    pos = mix(pos, hi, equal(plane, res));
    precise vec3 t = (pos - r.org) * inv;
    return t;
}

// After a cell: forwards, no later cell can hold a closer hit; backwards,
// this cell holds the segment's start; else the next cell, or the walk's end
// at the grid's face. A macro, as it updates the walk's state in place.
#define CANOPY_GRID_ADVANCE()                                                                           \
    {                                                                                                   \
        if (kAnyHit ? -t_exit <= t_enter : best <= t_exit) {                                            \
            walking = false;                                                                            \
        } else {                                                                                        \
            int a = t_next.x <= t_next.y && t_next.x <= t_next.z ? 0 : (t_next.y <= t_next.z ? 1 : 2); \
            bvec3 pick = bvec3(a == 0, a == 1, a == 2);                                                 \
            cell += ivec3(pick) * step_dir;                                                             \
            if (any(lessThan(cell, ivec3(0))) || any(greaterThanEqual(cell, res))) {                    \
                walking = false;                                                                        \
            } else {                                                                                    \
                t_next = mix(t_next,                                                                    \
                             key_sign * grid_plane_t(r, cell + ivec3(greaterThan(step_dir, ivec3(0))), res, lo, hi, cs, inv), \
                             pick);                                                                     \
            }                                                                                           \
        }                                                                                               \
    }

bool traverse(RayPrep r, inout TraceHit hit, inout uvec2 counted) {
    float best = r.tmax;
    // GpuGridHeader's four words (grid_layout.h).
    vec3 lo = uintBitsToFloat(header.w[0].xyz), hi = uintBitsToFloat(header.w[1].xyz);
    vec3 cs = uintBitsToFloat(header.w[2].xyz), inv_cell = uintBitsToFloat(header.w[3].xyz);
    ivec3 res = ivec3(header.w[0].w, header.w[1].w, header.w[2].w);
    uint ref_base = header.w[3].w + 1u;

    // Clip to the grid box. An axis the ray does not move along (|dir| at most
    // 1e-20 of its largest component) bounds nothing if the origin lies in its
    // slab. The others use 1 / dir itself.
    float dmax = max(abs(r.dir.x), max(abs(r.dir.y), abs(r.dir.z)));
    bvec3 frozen = lessThanEqual(abs(r.dir), vec3(1e-20 * dmax));
    vec3 inv = mix(1.0 / mix(r.dir, vec3(1.0), frozen), vec3(0.0), frozen);
    // Robust: (b - o) / dir, far side padded (as intersect_box); plain: FMA
    // form, unpadded.
    bool robust = kBoxTest == kBoxRobust;
    precise vec3 t0_robust = (lo - r.org) * inv;
    precise vec3 t1_robust = (hi - r.org) * inv;
    vec3 oi = r.org * inv;
    vec3 t0 = robust ? t0_robust : fma(lo, inv, -oi);
    vec3 t1 = robust ? t1_robust : fma(hi, inv, -oi);
    vec3 enter3 = mix(min(t0, t1), vec3(-kMissT), frozen);
    vec3 leave3 = mix(max(t0, t1) * (robust ? kBoxFarScale : 1.0), vec3(kMissT), frozen);
    float t_enter = max(max(max(r.tmin, enter3.x), enter3.y), enter3.z);
    float t_leave = min(min(min(r.tmax, leave3.x), leave3.y), leave3.z);
    bvec3 outside = bvec3(frozen.x && (r.org.x < lo.x || r.org.x > hi.x), frozen.y && (r.org.y < lo.y || r.org.y > hi.y),
                          frozen.z && (r.org.z < lo.z || r.org.z > hi.z));
    bool walking = !any(outside) && t_enter <= t_leave;

    // Closest hit: forwards from the entry point. Any hit: backwards from the
    // segment's far end (a shadow ray's light end first; the cells about its
    // origin, holding the surface it leaves, come last). t_next holds each
    // axis' key: forwards the distance to the next plane crossing, backwards
    // minus the distance to the plane the ray entered the cell through; the
    // least key is the next plane either way.
    float key_sign = kAnyHit ? -1.0 : 1.0;
    float t_start = kAnyHit ? t_leave : t_enter;

    // Starting cell from the start point, clamped at the faces (NaN to 0); the
    // next plane per axis.
    precise vec3 p = r.org + t_start * r.dir;
    precise vec3 f = floor((p - lo) * inv_cell);
    f = mix(vec3(0.0), f, greaterThanEqual(f, vec3(0.0)));
    f = min(f, vec3(res - ivec3(1)));
    ivec3 cell = ivec3(f);
    ivec3 step_dir = ivec3(mix(mix(vec3(-1.0), vec3(1.0), greaterThan(r.dir, vec3(0.0))), vec3(0.0), frozen));
    if (kAnyHit) step_dir = -step_dir;
    vec3 t_next = mix(key_sign * grid_plane_t(r, cell + ivec3(greaterThan(step_dir, ivec3(0))), res, lo, hi, cs, inv),
                      vec3(kMissT), frozen);

    uvec4 mail_a = uvec4(kNoHit), mail_b = uvec4(kNoHit);
    int max_steps = res.x + res.y + res.z + 3;
    int s = 0;
    float t_exit = kMissT;
    for (;;) {
        // While-while (as the BVH walk): a lane steps through empty cells
        // without entering the triangle loop, so that the lanes of a SIMD
        // packet test their cells' triangles together (on lavapipe an `if`
        // does not branch: the triangle loop ran for every lane at every
        // step where any lane's cell held triangles). Each ray visits the same
        // cells and tests the same triangles in the same order as before, and
        // as the CPU twin's single loop.
        uint begin = 0u, end = 0u;
        for (; s < max_steps && walking; ++s) {
            t_exit = min(t_next.x, min(t_next.y, t_next.z));
            uint c = uint(cell.x) + uint(res.x) * (uint(cell.y) + uint(res.y) * uint(cell.z));
            begin = GRID_WORD(c); end = GRID_WORD(c + 1u);
            if (kCountWork) ++counted.x;
            if (begin < end) break;
            CANOPY_GRID_ADVANCE();
        }
        if (!(s < max_steps && walking)) break;
        // Stopped neither by the walk's end nor at a cell with triangles: the
        // driver cut the loop short.
        if (!(begin < end)) return false;
        uint k = begin;
        for (; k < end; ++k) {
            uint id = GRID_WORD(ref_base + k);
            if (!any(equal(mail_a, uvec4(id))) && !any(equal(mail_b, uvec4(id)))) {
                mail_b = uvec4(mail_a.w, mail_b.xyz);
                mail_a = uvec4(id, mail_a.xyz);
                if (kCountWork) ++counted.y;
                if (test_slot(r, id, best, hit) && kAnyHit) return true;
            }
        }
        // A cell cut short by llvmpipe's loop limit: the walk is unfinished,
        // whatever the tests below would say.
        if (k < end) return false;
        CANOPY_GRID_ADVANCE();
        ++s;
    }
    // The loop ends by itself only with walking false or all steps taken.
    return !walking || s >= max_steps;
}
