// Front-to-back walk of the kd-tree, ending at the first hit found when
// kAnyHit: the kd-tree's `traverse` for trace_head.glsl, whose bindings,
// specialisation constants and test_slot it uses; the header is the push
// constants' structure block. Mirrors trace_cpu(const KdTree&, ...) in
// src/accel/kdtree/kd_builder.cpp operation by operation, and with kCountWork
// counts as it does (`counted` = interior nodes visited, triangles tested).
//
// The ray is clipped to the tree's box; a stack holds (node, tmin, tmax) of
// the far sides still to visit. At a split, the plane's distance tp decides:
// beyond the interval or behind the origin (its sign is exact), the near
// side only (at the origin, the far side too, for t = 0 alone); before it,
// the far side only; else both, each interval padded by the robust box
// test's relative padding, so a cell the ray crosses within rounding is
// visited. A ray lying in a split plane (not moving along its axis, its
// origin on it) visits both sides with its whole interval, so the pushed
// cells are not in order: a cell that starts beyond the best hit is skipped,
// and the walk ends only when the stack is empty. A hit beyond its leaf is
// kept (the triangle is referenced again farther on) and prunes what follows.
//
// llvmpipe ends a shader's loops silently after 65,535 iterations per SIMD
// packet: the walk reports whether it ended by itself.

#ifdef CANOPY_BY_ADDRESS
#define KD_WORD(i) Uints(range.nodes).u[i]
#else
layout(std430, set = 0, binding = kTraceBindingNodes) readonly buffer KdData { uint kd_data[]; };
#define KD_WORD(i) kd_data[i]
#endif

bool traverse(RayPrep r, inout TraceHit hit, inout uvec2 counted) {
    float best = r.tmax;
    // GpuKdHeader's words (kd_layout.h).
    vec3 lo = uintBitsToFloat(header.w[0].xyz), hi = uintBitsToFloat(header.w[1].xyz);
    uint ref_base = header.w[1].w;
    float leave;
    float enter = intersect_box(r, lo, hi, best, leave);
    if (!(enter < kMissT) || header.w[0].w == 0u) return true;
    uint stack_node[kStackSize];
    float stack_tmin[kStackSize], stack_tmax[kStackSize];
    int sp = 0;
    uint node = 0u;
    float tmin = enter, tmax = leave;
    bool done = false;
    for (;;) {
        if (padded(best) < tmin) {
            if (sp == 0) { done = true; break; }
            --sp;
            node = stack_node[sp]; tmin = stack_tmin[sp]; tmax = stack_tmax[sp];
            continue;
        }
        uint w0 = KD_WORD(2u * node), w1 = KD_WORD(2u * node + 1u);
        if ((w1 & 3u) != 3u) {
            if (kCountWork) ++counted.x;
            uint axis = w1 & 3u;
            float p = uintBitsToFloat(w0);
            float o = r.org[axis];
            bool below_first = o < p || (o == p && r.dir[axis] <= 0.0);
            uint first = below_first ? node + 1u : w1 >> 2, second = below_first ? w1 >> 2 : node + 1u;
            if (r.still[axis]) {
                if (o == p) {
                    stack_node[sp] = second; stack_tmin[sp] = tmin; stack_tmax[sp] = tmax;
                    ++sp;
                }
                node = first;
                continue;
            }
            precise float tp = (p - o) * r.inv_dir[axis];
            precise float pad = kBoxTest == kBoxRobust ? abs(tp) * kBoxPadding : 0.0;
            precise float tp_lo = tp - pad, tp_hi = tp + pad;
            if (tp == 0.0) {
                if (tmin <= 0.0) {
                    stack_node[sp] = second; stack_tmin[sp] = tmin; stack_tmax[sp] = tmin;
                    ++sp;
                }
                node = first;
            } else if (tp < 0.0 || tp_lo > padded(tmax)) {
                node = first;
            } else if (tp_hi < tmin) {
                node = second;
            } else {
                stack_node[sp] = second; stack_tmin[sp] = tp_lo < tmin ? tmin : tp_lo; stack_tmax[sp] = tmax;
                ++sp;
                node = first;
                tmax = tmax < tp_hi ? tmax : tp_hi;
            }
            continue;
        }
        uint begin = w0, end = w0 + (w1 >> 2);
        uint k = begin;
        for (; k < end; ++k) {
            if (kCountWork) ++counted.y;
            if (test_slot(r, KD_WORD(ref_base + k), best, hit) && kAnyHit) return true;
        }
        if (k < end) return false;  // the leaf's loop was cut short
        if (sp == 0) { done = true; break; }
        --sp;
        node = stack_node[sp]; tmin = stack_tmin[sp]; tmax = stack_tmax[sp];
    }
    return done;
}
