// The binary radix tree of T. Karras, "Maximizing Parallelism in the
// Construction of BVHs, Octrees, and k-d Trees", High Performance Graphics
// 2012 (steps 3 to 5 of the LBVH; lbvh_builder.cpp lists them all).
//
// 3. The binary radix tree over the sorted keys, every internal node i in
//    [0, n-2] independently (tbb::parallel_for): direction from delta(i, i+1)
//    vs delta(i, i-1), range end, split. delta is the common-prefix length of
//    the codes, or of the sorted positions (64 + clz(i ^ j)) where the codes
//    are equal, so keys are unique and identical codes still give a
//    well-formed tree. Karras finds the range end by exponential then binary
//    search and the split by binary search; here the neighbours' deltas come
//    first, one byte per pair, and as delta(i, j) is the least of them between
//    i and j, ranges of up to 64 pairs (nearly all nodes) find their end and
//    split by scanning those bytes 16 at a time (SSE2: a compare and a mask,
//    no branch on the data), the rest by Karras's searches.
// 4. Bottom-up: a post-order walk from the root (large subtrees' halves in
//    parallel), giving each node its bounds and the area-weighted SAH cost of
//    its subtree,
//      cost(node) = min(C_tri * n * A       if n <= max_leaf_size,
//                       C_trav * A + cost(left) + cost(right)),
//    a single triangle costing C_tri * A. Where the leaf term wins (ties
//    included) the subtree is collapsed into one leaf: Karras subtrees are
//    contiguous ranges of the sorted order, so the leaf is that range and
//    Bvh::prim_indices is simply the sorted order.
// 5. Emission top-down (large subtrees in parallel), of the canonical Bvh
//    (build), the GPU layout (build_flat) or both, each node's place computed
//    from the subtree node counts of step 4, so children pairs are contiguous
//    and the root is node 0; in the GPU layout, which holds interior nodes
//    only, each one at its rank among them in that order.
//
// Depth. A Morton tree can be up to 63 + log2(n) levels deep (one code bit per
// level, e.g. positions in geometric progression), beyond the 64-entry
// traversal stack. During emission a subtree whose deepest leaf would lie below
// Config::max_depth is kept as long as a balanced tree could still replace each
// of its children within the limit; where that is no longer so, the subtree is
// replaced by a balanced tree over its contiguous Morton range (median splits
// of the range, leaves of up to max_leaf_size, or 1 without collapse). The
// balanced part is thus a Morton-order split, spatially coherent; only the
// subtrees that were too deep change, and trees that fit are emitted as built.
#include "accel/lbvh/karras_tree.h"

#include <algorithm>
#include <bit>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

namespace canopy::lbvh {
namespace {

constexpr size_t kGrain = 4096;  // parallel_for grain for per-element passes

}  // namespace

KarrasTree::KarrasTree(const TriangleSoup& soup, const LbvhBuilder::Config& config, uint32_t n)
    : soup_(soup), n_(n), config_(config) {
    leaf_size_ = config.collapse_leaves ? static_cast<uint32_t>(std::max(1, config.max_leaf_size)) : 1u;
    max_depth_ = std::max(config.max_depth, balanced_height(n_));
}

void KarrasTree::build(const uint64_t* codes, Buffer<Topo> topo, const uint32_t* order, gl::GpuTriangle* sorted_triangles) {
    codes_ = codes;
    topo_ = std::move(topo);
    order_ = order;
    sorted_triangles_ = sorted_triangles;
    radix_tree();
    codes_ = nullptr;
    info_ = uninitialised<Info>(n_ - 1);
    bottom_up(0);
}

int KarrasTree::emit_tree(Bvh* bvh, FlatBvh* flat) {
    const uint32_t total = node_count(0, 1);
    if (bvh) {
        bvh->nodes = LargeArray<BvhNode>(total);  // emit() writes every one
        out_ = bvh->nodes.data();
    }
    if (flat) {
        if (plan(0, 1) == Plan::Leaf) {
            // One leaf: the kernels start at an interior node, so a root
            // whose left child is that leaf (flatten_child_bounds does the same).
            const Range range = range_of(0);
            flat->nodes.push_back(gl::GpuBvhNode{to_gl(info_[0].box.lo), range.first, to_gl(info_[0].box.hi),
                                                 range.count(), {0, 0, 0}, gl::kInvalidChild, {0, 0, 0}, 0});
        } else {
            flat->nodes.resize((total - 1) / 2);  // emit() writes every one
            gout_ = flat->nodes.data();
        }
    }
    const int depth = deepest(0, 1);
    emit(0, Place{0, 1, 0, 1}, 1);
    return depth;
}

// Step 3: Karras's construction, every internal node on its own. The
// common-prefix lengths of neighbouring sorted keys come first, one byte
// each (1..63 for codes, which are 63-bit; 64..95 for equal codes told
// apart by position), with 0 beyond either end: Karras's delta(i, j) is
// the least of them between i and j, so node i's direction, the end of
// its range (the first neighbour pair beyond i, in that direction, whose
// prefix is no longer than delta(i, i - d)) and its split (the one pair in
// its range whose prefix is the node's own, the range's least) are found
// by scanning those bytes 16 at a time, with no branch on their values.
// Ranges longer than kScan pairs, near the root, take Karras's
// exponential and binary searches instead; both give the same node.
constexpr int64_t kScan = 64;
constexpr int64_t kPad = kScan + 16;

// The delta of sorted keys i and j, both in range, i != j.
int KarrasTree::key_delta(int64_t i, int64_t j) const {
    const uint64_t x = codes_[i] ^ codes_[j];
    return x ? std::countl_zero(x) : 64 + std::countl_zero(static_cast<uint32_t>(i ^ j));
}

// Neighbour pairs p (keys p, p + 1) from `from` on, or down from `from`
// with d < 0, whose prefix exceeds `dmin`, counted up to kScan; kScan
// means at least that many. prefix_[p + 1] is pair p's byte.
int64_t KarrasTree::longer_pairs(int64_t from, int64_t d, int dmin) const {
    const uint8_t* a = prefix_ + kPad + 1 + from;
#if defined(__SSE2__)
    const __m128i limit = _mm_set1_epi8(static_cast<char>(dmin));
    for (int64_t off = 0; off < kScan; off += 16) {
        if (d > 0) {
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + off));
            const unsigned stop = ~unsigned(_mm_movemask_epi8(_mm_cmpgt_epi8(v, limit))) & 0xffffu;
            if (stop) return off + std::countr_zero(stop);
        } else {
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a - off - 15));
            const unsigned stop = ~unsigned(_mm_movemask_epi8(_mm_cmpgt_epi8(v, limit))) & 0xffffu;
            if (stop) return off + 15 - (31 - std::countl_zero(stop));
        }
    }
    return kScan;
#else
    for (int64_t k = 0; k < kScan; ++k)
        if (int(a[d > 0 ? k : -k]) <= dmin) return k;
    return kScan;
#endif
}

// The pair in [first, first + count) whose prefix is `dnode` (count <= kScan).
int64_t KarrasTree::pair_with(int64_t first, [[maybe_unused]] int64_t count, int dnode) const {
    const uint8_t* a = prefix_ + kPad + 1 + first;
#if defined(__SSE2__)
    const __m128i want = _mm_set1_epi8(static_cast<char>(dnode));
    for (int64_t off = 0;; off += 16) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + off));
        const unsigned hit = unsigned(_mm_movemask_epi8(_mm_cmpeq_epi8(v, want)));
        if (hit) return first + off + std::countr_zero(hit);
    }
#else
    for (int64_t k = 0; k < count; ++k)
        if (int(a[k]) == dnode) return first + k;
    return first + count - 1;
#endif
}

void KarrasTree::radix_tree() {
    const size_t m = n_ - 1;
    prefix_buf_ = uninitialised<uint8_t>(n_ + 1 + 2 * kPad);
    prefix_ = prefix_buf_.get();
    std::memset(prefix_, 0, kPad + 1);
    std::memset(prefix_ + kPad + n_, 0, kPad + 1);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, m, kGrain), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t p = r.begin(); p != r.end(); ++p)
            prefix_[kPad + 1 + p] = static_cast<uint8_t>(key_delta(int64_t(p), int64_t(p) + 1));
    });
    const int64_t last = n_;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, m, kGrain), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t ui = r.begin(); ui != r.end(); ++ui) {
            const int64_t i = static_cast<int64_t>(ui);
            // delta(i, i - 1) and delta(i, i + 1); never equal for unique keys.
            const int below = prefix_[kPad + i], above = prefix_[kPad + 1 + i];
            const int64_t d = above > below ? 1 : -1;
            const int dmin = std::min(below, above);
            int64_t l = longer_pairs(d > 0 ? i : i - 1, d, dmin);
            int64_t j, g;
            if (l < kScan) {
                j = i + l * d;
                const int64_t first = std::min(i, j);
                g = pair_with(first, l, key_delta(i, j));
            } else {
                // Karras's searches; delta is -1 outside the array.
                auto delta = [&](int64_t k) { return k < 0 || k >= last ? -1 : key_delta(i, k); };
                int64_t lmax = 2 * kScan;
                while (delta(i + lmax * d) > dmin) lmax *= 2;
                l = 0;
                for (int64_t t = lmax / 2; t >= 1; t /= 2)
                    if (delta(i + (l + t) * d) > dmin) l += t;
                j = i + l * d;
                const int dnode = delta(j);
                int64_t s = 0;
                for (int64_t t = l;;) {
                    t = (t + 1) / 2;
                    if (delta(i + (s + t) * d) > dnode) s += t;
                    if (t == 1) break;
                }
                g = i + s * d + std::min<int64_t>(d, 0);
            }
            topo_[i] = Topo{static_cast<uint32_t>(j), static_cast<uint32_t>(g)};
        }
    });
    prefix_buf_.reset();
}

// The triangle at sorted position i, gathered into the GPU layout with
// its id and material (bottom_up meets each leaf once, in nearly sorted
// order); returns its box. The soup is read at random here, once: the
// triangle a few positions ahead is fetched so that the misses overlap,
// and everything after reads the gathered copy, in order.
inline Box KarrasTree::gather(uint32_t i) {
    if (i + kPrefetch < n_) {
        const uint32_t id = order_[i + kPrefetch];
        const char* ahead = reinterpret_cast<const char*>(&soup_.triangles[id]);
        __builtin_prefetch(ahead);
        __builtin_prefetch(ahead + sizeof(Triangle) - 1);
        if (id < soup_.material.size()) __builtin_prefetch(&soup_.material[id]);
    }
    const uint32_t id = order_[i];
    sorted_triangles_[i] = gpu_triangle(soup_, id);
    return bounds(soup_.triangles[id]);
}

// Step 4: bounds, SAH costs, collapse decisions and emitted sizes, from
// the leaves up: a post-order walk from the root, large subtrees' halves
// in parallel. Karras's nodes sit near their split in memory, so the walk
// reads them almost in order, and each leaf's triangle is read in sorted
// order (fetched a few leaves ahead: they lie at random in the soup).
// Node `ref` after its internal children: its Info, and its subtree's
// cost returned (a float in a register: returning the whole record would
// cost a stall on its copy).
float KarrasTree::bottom_up(uint32_t ref) {
    // The walk meets nodes in nearly ascending order: fetch a line ahead.
    __builtin_prefetch(&topo_[std::min(ref + 16, n_ - 2)]);
    const Range range = range_of(ref);
    const uint32_t count = range.count();
    const uint32_t child[2] = {range.child(0), range.child(1)};
    // The grandchildren's ranges, a level ahead (the children's were
    // fetched so by the parent).
    for (uint32_t c : child) {
        if (c & kLeafBit) continue;
        const Range rc = range_of(c);
        for (int k = 0; k < 2; ++k)
            if (!(rc.child(k) & kLeafBit)) __builtin_prefetch(&topo_[rc.child(k)]);
    }
    float cost[2] = {0.0f, 0.0f};
    if (count > kParallelEmit && !(child[0] & kLeafBit) && !(child[1] & kLeafBit)) {
        tbb::parallel_invoke([&] { cost[0] = bottom_up(child[0]); }, [&] { cost[1] = bottom_up(child[1]); });
    } else {
        for (int k = 0; k < 2; ++k)
            if (!(child[k] & kLeafBit)) cost[k] = bottom_up(child[k]);
    }
    const float c_tri = config_.triangle_cost;
    Box box[2];
    uint32_t nodes[2];
    int height[2];
    for (int k = 0; k < 2; ++k) {
        const uint32_t c = child[k];
        if (c & kLeafBit) {
            box[k] = gather(c & ~kLeafBit);
            cost[k] = c_tri * box[k].area();
            nodes[k] = 1;
            height[k] = 1;
        } else {
            const Info& info = info_[c];
            box[k] = info.box;
            nodes[k] = info.nodes;
            height[k] = info.height;
        }
    }
    Info& info = info_[ref];
    info.box = join(box[0], box[1]);
    const float area = info.box.area();
    const float split = config_.traversal_cost * area + cost[0] + cost[1];
    const float leaf_cost = c_tri * count * area;
    if (config_.collapse_leaves && count <= leaf_size_ && leaf_cost <= split) {
        info.nodes = 1;
        info.height = 1;
        info.collapsed = 1;
        return leaf_cost;
    }
    info.nodes = 1 + nodes[0] + nodes[1];
    info.height = static_cast<uint16_t>(1 + std::max(height[0], height[1]));
    info.collapsed = 0;
    return split;
}

// Height and node count of the balanced tree emit_balanced builds over
// `count` triangles.
int KarrasTree::balanced_height(uint32_t count) const {
    int h = 1;
    for (; count > leaf_size_; count = count - count / 2) ++h;
    return h;
}
uint32_t KarrasTree::balanced_nodes(uint32_t count) const {
    if (count <= leaf_size_) return 1;
    return 1 + balanced_nodes(count - count / 2) + balanced_nodes(count / 2);
}

// How the subtree `ref` at `depth` is emitted. Invariant: a balanced tree
// over its triangles fits below `depth`.
KarrasTree::Plan KarrasTree::plan(uint32_t ref, int depth) const {
    if (ref & kLeafBit) return Plan::Leaf;
    const Info& info = info_[ref];
    if (info.collapsed) return Plan::Leaf;
    if (depth + info.height - 1 <= max_depth_) return Plan::AsBuilt;
    const Range range = range_of(ref);
    for (int k = 0; k < 2; ++k)
        if (depth + 1 + balanced_height(triangles(range.child(k))) - 1 > max_depth_) return Plan::Balanced;
    return Plan::Descend;
}

uint32_t KarrasTree::node_count(uint32_t ref, int depth) const {
    switch (plan(ref, depth)) {
        case Plan::Leaf: return 1;
        case Plan::AsBuilt: return info_[ref].nodes;
        case Plan::Balanced: return balanced_nodes(triangles(ref));
        case Plan::Descend: break;
    }
    const Range range = range_of(ref);
    return 1 + node_count(range.child(0), depth + 1) + node_count(range.child(1), depth + 1);
}

// The deepest leaf of subtree `ref` at `depth` as emit() lays it out.
int KarrasTree::deepest(uint32_t ref, int depth) const {
    switch (plan(ref, depth)) {
        case Plan::Leaf: return depth;
        case Plan::AsBuilt: return depth + info_[ref].height - 1;
        case Plan::Balanced: return depth + balanced_height(triangles(ref)) - 1;
        case Plan::Descend: break;
    }
    const Range range = range_of(ref);
    return std::max(deepest(range.child(0), depth + 1), deepest(range.child(1), depth + 1));
}

// Step 5: emission, into the canonical Bvh (out_), the GPU layout (gout_)
// or both (Place and Child, karras_tree.h, say where a subtree goes and how
// its parent holds it).

// Subtree `ref` at `depth`, as planned.
bool KarrasTree::interior_planned(uint32_t ref, int depth) const {
    const Plan how = plan(ref, depth);
    return !(how == Plan::Leaf || (how == Plan::Balanced && triangles(ref) <= leaf_size_));
}
Child KarrasTree::planned_child(uint32_t ref, int depth, const Place& p) const {
    if (interior_planned(ref, depth)) return Child{info_[ref].box, p.g, 0};
    if (plan(ref, depth) == Plan::Leaf) return as_built_child(ref, p, 0);
    return Child{info_[ref].box, range_of(ref).first, range_of(ref).count()};  // a balanced leaf
}

void KarrasTree::emit(uint32_t ref, const Place& p, int depth) {
    switch (plan(ref, depth)) {
        case Plan::Leaf:
        case Plan::AsBuilt: return emit_as_built(ref, p);
        case Plan::Balanced: emit_balanced(range_of(ref).first, range_of(ref).count(), p); return;
        case Plan::Descend: break;
    }
    const Range range = range_of(ref);
    const uint32_t l = range.child(0), r = range.child(1);
    Place pl, pr;
    children_places(p, node_count(l, depth + 1), interior_planned(l, depth + 1), interior_planned(r, depth + 1), pl, pr);
    put_interior(p, info_[ref].box, planned_child(l, depth + 1, pl), planned_child(r, depth + 1, pr));
    emit(l, pl, depth + 1);
    emit(r, pr, depth + 1);
}

// The subtree as the radix tree and the collapse decisions have it; its
// triangles sit `shift` places after their sorted positions in
// Bvh::prim_indices (unsigned wrap-around: shift may move them forward).
void KarrasTree::emit_as_built(uint32_t ref, const Place& p, uint32_t shift) {
    if (!interior_as_built(ref)) {
        // A leaf: only the canonical tree has a node of its own for it
        // (the GPU layout holds it in its parent's).
        if (out_) {
            const Child leaf = as_built_child(ref, p, shift);
            put_leaf(p, leaf.box, leaf.index, leaf.count);
        }
        return;
    }
    const Range range = range_of(ref);
    const Info& info = info_[ref];
    const uint32_t l = range.child(0), r = range.child(1);
    // The children's ranges are read next, their records now: overlap the misses.
    if (!(l & kLeafBit)) __builtin_prefetch(&topo_[l]);
    if (!(r & kLeafBit)) __builtin_prefetch(&topo_[r]);
    Place pl, pr;
    children_places(p, emitted_as_built(l), interior_as_built(l), interior_as_built(r), pl, pr);
    put_interior(p, info.box, as_built_child(l, pl, shift), as_built_child(r, pr, shift));
    // One level ahead: the grandchildren's records, which the children
    // read first thing (their ranges, fetched above, are in by now).
    for (const uint32_t c : {l, r}) {
        if (!interior_as_built(c)) continue;
        const Range rc = range_of(c);
        for (int k = 0; k < 2; ++k)
            if (!(rc.child(k) & kLeafBit)) __builtin_prefetch(&info_[rc.child(k)]);
    }
    if (range.count() > kParallelEmit) {
        tbb::parallel_invoke([&] { emit_as_built(l, pl, shift); }, [&] { emit_as_built(r, pr, shift); });
    } else {
        emit_as_built(l, pl, shift);
        emit_as_built(r, pr, shift);
    }
}


// A balanced tree over sorted triangles [first, first + count): median
// splits of the Morton order. Returns its bounds.
Box KarrasTree::emit_balanced(uint32_t first, uint32_t count, const Place& p) {
    if (count <= leaf_size_) {
        Box box = leaf_box(first);
        for (uint32_t i = first + 1; i < first + count; ++i) box = join(box, leaf_box(i));
        put_leaf(p, box, first, count);
        return box;
    }
    const uint32_t left = count - count / 2, right = count / 2;
    const bool il = left > leaf_size_, ir = right > leaf_size_;
    Place pl, pr;
    children_places(p, balanced_nodes(left), il, ir, pl, pr);
    const Box bl = emit_balanced(first, left, pl);
    const Box br = emit_balanced(first + left, right, pr);
    const Box box = join(bl, br);
    put_interior(p, box, Child{bl, il ? pl.g : first, il ? 0u : left},
                 Child{br, ir ? pr.g : first + left, ir ? 0u : right});
    return box;
}

}  // namespace canopy::lbvh
