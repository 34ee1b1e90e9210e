// Stack-based closest-hit traversal of the child-bounds BVH (bvh_layout.h),
// nearer child first; with kAnyHit, farther child first, ending at the first
// hit found: the BVH family's `traverse` for trace_head.glsl, whose
// bindings, specialisation constants and test_slot it uses. Mirrors trace_cpu
// in src/accel/bvh/bvh_traversal.cpp, and with
// kCountWork counts as it does: `counted` = (interior nodes visited, triangles
// tested); without, the counts are 0 and fold away.

// The stack keeps no entry distances: a popped child is visited whatever
// hits were found since its push, and its children's box tests against the
// best hit prune what it holds (a popped leaf is tested). Pruning at the pop
// needed a second per-lane array, and on lavapipe every indexed access of a
// private array is a loop over the SIMD lanes: without it, closest-hit rays
// trace 2-20% faster (primary rays most; README) for a few more nodes visited.
//
// CANOPY_SPECULATIVE (the *_speculative kernels), any-hit walks only:
// speculative traversal (Aila and Laine 2009). A lane that reaches a leaf
// postpones it and walks on until every lane of its subgroup holds a leaf
// (subgroupAll, so the host picks these kernels only where compute shaders
// have subgroup votes), and only then do they test triangles. An any-hit walk
// ends at its first hit and never narrows its interval, so it goes the same
// way whether a leaf is tested when reached or later: each ray tests the
// plain walk's leaves in its order and finds the plain walk's hit, only
// visiting the nodes between a leaf that hits and the next one besides. A
// closest-hit walk narrows its interval at each hit, and what it pushed while
// a leaf waited, the plain walk would not have pushed: it does not speculate.
// The extra nodes make a ray's work depend on its subgroup, so the counting
// kernel, whose counts are the CPU twin's, never speculates.
// The node array as 16-byte words, four per node in GpuBvhNode's field
// order: texels, or by address (scene_buffers.glsl says why).
#ifdef CANOPY_BY_ADDRESS
#define NODE_WORD(i) Words(range.nodes).w[i]
#else
layout(set = 0, binding = kTraceBindingNodes) uniform usamplerBuffer node_texels;
#define NODE_WORD(i) texelFetch(node_texels, int(i))
#endif
// A stack entry as one uint, index << kPackedCountBits | count, where the
// host found every reference fits (layout.h).
layout(constant_id = kSpecPackedStack) const bool kPackedStack = false;

#ifdef CANOPY_SPECULATIVE
const bool kSpeculative = kAnyHit && !kCountWork;
#else
const bool kSpeculative = false;
#define subgroupAll(x) false
#endif

// Pops the top pending child into cur, or, when none is left, ends the walk:
// returns true, or when speculating, clears `walking` (a postponed leaf may
// still be pending). A macro, not a function: GLSL passes arrays by copy.
#define CANOPY_POP()                                                        \
    {                                                                       \
        if (sp > 0) {                                                       \
            --sp;                                                           \
            cur_index = kPackedStack ? stack_index[sp] >> kPackedCountBits : stack_index[sp]; \
            cur_count = kPackedStack ? stack_index[sp] & ((1u << kPackedCountBits) - 1u)      \
                                     : stack_count[sp];                                        \
        } else {                                                            \
            if (!kSpeculative) return true;                                 \
            walking = false;                                                \
        }                                                                   \
    }

// Returns false when the walk did not end by itself: llvmpipe ends every loop
// of a shader once one SIMD packet's loops have iterated 65,535 times in all
// (LP_MAX_TGSI_LOOP_ITERATIONS), and the caller must finish such a ray
// elsewhere (`counted` is then partial).
bool traverse(RayPrep r, inout TraceHit hit, inout uvec2 counted) {
    float best = r.tmax;
    uint stack_index[kStackSize];
    uint stack_count[kStackSize];
    int sp = 0;
    uint cur_index = 0u, cur_count = 0u;  // the root is always an interior node
    // Speculative: the postponed leaf (count 0: none), and whether cur is
    // still a node or leaf to visit (the walk has not run out of them).
    uint leaf_index = 0u, leaf_count = 0u;
    bool walking = true;
    // While-while (Aila and Laine 2009): each lane descends through interior
    // nodes until it reaches a leaf, and only then tests triangles, so the
    // lanes of a SIMD packet (lavapipe runs 8 rays as one) tend to test their
    // leaves together. Each ray still visits its nodes in the same order.
    // Speculative (kSpeculative, any hit), a lane that reaches its first leaf
    // postpones it and keeps descending, where it would otherwise wait for the
    // other lanes, until every lane holds a leaf or has reached a second one.
    for (;;) {
        while ((!kSpeculative || walking) && cur_count == 0u) {
            if (kCountWork) ++counted.x;
            // The node as four 16-byte words (GpuBvhNode's in order: left_lo,
            // left_index; left_hi, left_count; the same for the right child):
            // llvmpipe fetched storage buffers lane by lane, once per load
            // instruction, so four word loads cost far less than the eight
            // field loads (dragon, lavapipe: primary rays +20%, shadow +29%,
            // reflection +28%); texel fetches of the words, less again
            // (scene_buffers.glsl).
            uvec4 q0 = NODE_WORD(4u * cur_index), q1 = NODE_WORD(4u * cur_index + 1u);
            uvec4 q2 = NODE_WORD(4u * cur_index + 2u), q3 = NODE_WORD(4u * cur_index + 3u);
            uint ai = q0.w, ac = q1.w;
            uint bi = q2.w, bc = q3.w;
            float at = ai != kInvalidChild ? intersect_box(r, uintBitsToFloat(q0.xyz), uintBitsToFloat(q1.xyz), best) : kMissT;
            float bt = bi != kInvalidChild ? intersect_box(r, uintBitsToFloat(q2.xyz), uintBitsToFloat(q3.xyz), best) : kMissT;
            // Closest hit: the nearer child first. Any hit: the farther child
            // first (one the ray misses last): a shadow ray starts on a surface
            // facing its light, where no occluder can be, and the boxes about
            // its origin are where a nearest-first walk spends its time.
            bool swap = kAnyHit ? bt < kMissT && (at < bt || at >= kMissT) : bt < at;
            if (swap) {
                uint si = ai, sc = ac; float st = at;
                ai = bi; ac = bc; at = bt;
                bi = si; bc = sc; bt = st;
            }
            if (at < kMissT) {
                if (bt < kMissT) {
                    // Packed (layout.h): one scattered store per push, not two
                    // (the host packs any walk where the tree fits; see GpuTracer).
                    if (kPackedStack) {
                        stack_index[sp] = (bi << kPackedCountBits) | bc;
                    } else {
                        stack_index[sp] = bi; stack_count[sp] = bc;
                    }
                    ++sp;
                }
                cur_index = ai; cur_count = ac;
                if (!kSpeculative) continue;
            }
            // Speculative: the first leaf reached is postponed, and the walk
            // goes on from the stack (one pop for both cases: each is a loop).
            bool postpone = kSpeculative && at < kMissT && ac != 0u && leaf_count == 0u;
            if (postpone) {
                leaf_index = ai; leaf_count = ac;
                cur_count = 0u;  // not a leaf any more, should the stack be empty
            }
            if (at >= kMissT || postpone) CANOPY_POP();
            if (kSpeculative && subgroupAll(leaf_count != 0u)) break;
        }
        // The leaves: the postponed one, then cur where it is a leaf (one loop
        // over both, so the lanes' triangle counts add up before they diverge).
        bool cur_leaf = (!kSpeculative || walking) && cur_count != 0u;
        uint first = kSpeculative ? leaf_count : 0u;
        uint total = first + (cur_leaf ? cur_count : 0u);
        uint k = 0u;
        for (; k < total; ++k) {
            if (kCountWork) ++counted.y;
            uint i = kSpeculative && k < first ? leaf_index + k : cur_index + (k - first);
            if (test_slot(r, i, best, hit) && kAnyHit) return true;
        }
        // Leaves cut short by llvmpipe's loop limit: the walk is unfinished,
        // even where nothing is left on the stack.
        if (k < total) return false;
        leaf_count = 0u;
        // Next: after a leaf, the stack's top.
        if (cur_leaf) CANOPY_POP();
        if (kSpeculative && !walking) return true;
    }
    return false;
}
