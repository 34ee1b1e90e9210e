// Linear BVH after T. Karras, "Maximizing Parallelism in the Construction of
// BVHs, Octrees, and k-d Trees", High Performance Graphics 2012.
//
// 1. Per triangle, in parallel: the centre of its bounds. The centres'
//    bounds give the quantisation grid: 2^21 cells per axis, cell
//    q = min(2^21 - 1, floor((c - lo) * (2^21 / extent))) in float; an axis of
//    zero (or non-finite) centroid extent quantises to 0 instead of dividing.
//    The three 21-bit cells interleave (x highest) into a 63-bit Morton code.
// 2. A stable MSD radix sort of (code, id) pairs (sort_part): the whole array
//    scattered once by the codes' top 11 bits (histograms and scatters per
//    chunk in parallel, chunk-major offsets keeping it stable), then each
//    bucket, a 1/2048 of the centroid box, sorted by the next bits where it
//    lies, in cache, in parallel (8-bit digits, insertion sort below 33
//    pairs; a digit equal for all skipped; a bucket still large, as a tiny
//    dense mesh in a huge box gives, takes another parallel level). Ids start
//    in order, so equal codes end up ordered by id. Keys and ids are separate
//    arrays; the sorted ids are Bvh::prim_indices.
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
//
// Optional (Config::sah_top_cluster, off by default): the levels above the
// Morton subtrees of at most that many triangles rebuilt by a triangle-weighted
// binned SAH over the subtrees' boxes, HLBVH-style (emit_with_sah_top), kept
// where that lowers the SAH cost.
//
// Speed. Fresh pages are costly (a page fault per 4 KiB, every build), so the
// builder touches little memory: 8 bytes per internal node from the radix
// tree pass (its range's other end and its split), 32 from the bottom-up pass
// (box, emitted size, height, collapse), sorted codes and ids left in
// whichever buffer the sort ended in, and the large scratch arrays ask for
// transparent huge pages (Linux, madvise mode), one fault per 2 MiB. The
// soup is read at random (in sorted order) once: the bottom-up pass gathers
// each leaf's triangle into the GPU layout as it meets it, a few ahead
// fetched, and the emission reads that copy in order. build_flat emits the
// GPU layout directly (each interior node's GPU node written where the
// canonical one would be, numbered as flatten_child_bounds numbers them), so
// build_structure needs neither the canonical tree nor a flattening pass.
#include "accel/lbvh/lbvh_builder.h"

#include "accel/large_alloc.h"
#include "accel/ray.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <stdexcept>
#include <type_traits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

namespace canopy {
namespace {

constexpr uint32_t kLeafBit = 0x80000000u;  // child reference to a sorted triangle, not an internal node
constexpr size_t kGrain = 4096;              // parallel_for grain for per-element passes
constexpr size_t kParallelSort = size_t(1) << 15;
constexpr size_t kPrefetch = 16;            // leaves ahead whose triangle bottom_up prefetches
constexpr uint32_t kParallelEmit = 4096;    // subtrees with more triangles emit their children in parallel

// Trivially constructible box: written before read.
struct Box {
    glm::vec3 lo, hi;
    float area() const {
        const glm::vec3 e = hi - lo;
        return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
};

Box join(const Box& a, const Box& b) { return Box{glm::min(a.lo, b.lo), glm::max(a.hi, b.hi)}; }
Aabb to_aabb(const Box& b) { return Aabb{b.lo, b.hi}; }

[[gnu::always_inline]] inline Box bounds(const Triangle& t) {
    return Box{glm::min(glm::min(t.v[0], t.v[1]), t.v[2]), glm::max(glm::max(t.v[0], t.v[1]), t.v[2])};
}

[[gnu::always_inline]] inline Box bounds(const gl::GpuTriangle& t) {
    const glm::vec3 a(t.v0.x, t.v0.y, t.v0.z), b(t.v1.x, t.v1.y, t.v1.z), c(t.v2.x, t.v2.y, t.v2.z);
    return Box{glm::min(glm::min(a, b), c), glm::max(glm::max(a, b), c)};
}

// Large scratch arrays: accel/large_alloc.h (huge pages where allowed, never zeroed).
template <class T>
using Buffer = LargeBuffer<T>;

template <class T>
Buffer<T> uninitialised(size_t n) {
    return allocate_uninitialised<T>(n);
}

// 21 low bits of x spread to every third bit.
uint64_t spread_bits(uint64_t x) {
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
}

// Stable MSD radix sort of (63-bit key, id) pairs by the key. sort_part
// orders `len` pairs in (ka, va) by key bits [0, hi_bit), the bits above
// being equal across them, with (kb, vb) as scratch of the same size: it
// distributes them into kb, vb by their next digit (11 bits for a part of
// more than kParallelSort pairs, counted and scattered in parallel chunks
// whose chunk-major offsets keep it stable; 8 bits, in cache, below), sorts
// each bucket the same way (in parallel for a large part) and copies the
// result back. A digit equal for every pair is skipped without a scatter;
// at most kInsertionRun pairs take an insertion sort (stable: an element
// moves only past greater keys). So the whole array is scattered once by the
// top 11 bits, and each bucket (a 1/2048 of the centroid box) is sorted
// where it lies, in cache; a part still large (a tiny dense mesh inside a
// huge box) gets another parallel level.
constexpr size_t kInsertionRun = 32;

// With copy_back false the result may instead be left in (kb, vb): the
// return value says where it is (true: in b).
bool sort_part(uint64_t* ka, uint32_t* va, uint64_t* kb, uint32_t* vb, size_t len, int hi_bit, bool copy_back = true) {
    if (len <= kInsertionRun) {
        for (size_t a = 1; a < len; ++a) {
            const uint64_t key = ka[a];
            const uint32_t id = va[a];
            size_t b = a;
            for (; b > 0 && ka[b - 1] > key; --b) {
                ka[b] = ka[b - 1];
                va[b] = va[b - 1];
            }
            ka[b] = key;
            va[b] = id;
        }
        return false;
    }
    const bool parallel = len > kParallelSort;
    for (;;) {
        if (hi_bit <= 0) return false;  // equal keys: already in id order
        const int bits = std::min(parallel ? 11 : 8, hi_bit);
        const int shift = hi_bit - bits;
        const size_t buckets = size_t(1) << bits;
        const uint64_t mask = buckets - 1;
        const int threads = std::max(1, tbb::this_task_arena::max_concurrency());
        const size_t chunks = parallel ? std::min<size_t>(size_t(2) * threads, len / 8192) : 1;
        auto chunk_begin = [&](size_t c) { return len * c / chunks; };
        auto per_chunk = [&](auto&& f) {
            if (chunks == 1) {
                f(size_t(0));
            } else {
                tbb::parallel_for(size_t(0), chunks, [&](size_t c) { f(c); }, tbb::simple_partitioner());
            }
        };
        // Chunk c's count of digit value d: count[c * buckets + d], then its offset.
        std::vector<uint32_t> count(chunks * buckets, 0);
        per_chunk([&](size_t c) {
            uint32_t* h = count.data() + c * buckets;
            for (size_t i = chunk_begin(c), e = chunk_begin(c + 1); i < e; ++i) ++h[(ka[i] >> shift) & mask];
        });
        std::vector<uint32_t> start(buckets + 1);
        uint32_t sum = 0;
        bool one_bucket = false;
        for (size_t d = 0; d < buckets; ++d) {
            start[d] = sum;
            for (size_t c = 0; c < chunks; ++c) {
                const uint32_t k = count[c * buckets + d];
                count[c * buckets + d] = sum;
                sum += k;
            }
            one_bucket = one_bucket || sum - start[d] == len;
        }
        start[buckets] = sum;
        if (one_bucket) {
            hi_bit = shift;  // this digit orders nothing
            continue;
        }
        per_chunk([&](size_t c) {
            uint32_t* off = count.data() + c * buckets;
            for (size_t i = chunk_begin(c), e = chunk_begin(c + 1); i < e; ++i) {
                const uint32_t at = off[(ka[i] >> shift) & mask]++;
                kb[at] = ka[i];
                vb[at] = va[i];
            }
        });
        auto bucket = [&](size_t d) {
            const size_t first = start[d], size = start[d + 1] - first;
            if (size > 1) sort_part(kb + first, vb + first, ka + first, va + first, size, shift);
        };
        if (parallel) {
            tbb::parallel_for(size_t(0), buckets, bucket);
            if (!copy_back) return true;
            tbb::parallel_for(tbb::blocked_range<size_t>(0, len, 1 << 15), [&](const tbb::blocked_range<size_t>& r) {
                std::memcpy(ka + r.begin(), kb + r.begin(), r.size() * sizeof(uint64_t));
                std::memcpy(va + r.begin(), vb + r.begin(), r.size() * sizeof(uint32_t));
            });
        } else {
            for (size_t d = 0; d < buckets; ++d) bucket(d);
            if (!copy_back) return true;
            std::memcpy(ka, kb, len * sizeof(uint64_t));
            std::memcpy(va, vb, len * sizeof(uint32_t));
        }
        return false;
    }
}

// Internal node i of the binary radix tree (node 0 is the root) as the radix
// tree pass writes it: node i is one end of the sorted range it covers.
struct Topo {
    uint32_t other;  // the range's other end
    uint32_t split;  // the left child's last position: left [first, split], right [split + 1, last]
};

// A node's range and children, from its Topo.
struct Range {
    uint32_t first, last, split;
    uint32_t count() const { return last - first + 1; }
    // Internal node index, or sorted position | kLeafBit.
    uint32_t child(int k) const {
        return k == 0 ? (first == split ? split | kLeafBit : split) : (last == split + 1 ? (split + 1) | kLeafBit : split + 1);
    }
};

// What the bottom-up pass gives an internal node: half a cache line.
struct alignas(32) Info {
    Box box;
    uint32_t nodes;     // canonical nodes its subtree emits as built (1 if collapsed)
    uint16_t height;    // longest path to a leaf, in nodes, after collapsing (1 if collapsed)
    uint8_t collapsed;  // emitted as one leaf over its range
};

class Build {
public:
    Build(const TriangleSoup& soup, const LbvhBuilder::Config& config)
        : soup_(soup), n_(checked_size(soup)), config_(config) {
        leaf_size_ = config.collapse_leaves ? static_cast<uint32_t>(std::max(1, config.max_leaf_size)) : 1u;
        max_depth_ = std::max(config.max_depth, balanced_height(n_));
    }

    // Builds into `bvh` (the canonical tree) or `flat` (the GPU layout), or both.
    void run(Bvh* bvh, FlatBvh* flat) {
        if (n_ < 2) {
            // No triangles: an empty root, as SahBuilder gives; one: a leaf.
            Bvh small;
            small.nodes = LargeArray<BvhNode>(1);
            small.nodes[0] = BvhNode{};
            if (n_ == 1) {
                small.prim_indices = {0};
                small.nodes[0] = BvhNode{to_aabb(bounds(soup_.triangles[0])), 0, 1};
            }
            if (flat) *flat = flatten_child_bounds(small, soup_);
            if (bvh) *bvh = std::move(small);
            return;
        }
        LargeVector<uint32_t> own_ids;
        LargeVector<uint32_t>& ids = bvh ? bvh->prim_indices : own_ids;
        LargeVector<gl::GpuTriangle> sorted_triangles;  // the GPU layout's triangles
        sort(ids);
        order_ = ids.data();
        sorted_triangles.resize(n_);  // bottom_up gathers every one
        sorted_triangles_ = sorted_triangles.data();
        radix_tree();
        info_ = uninitialised<Info>(n_ - 1);
        bottom_up(0);
        int depth = 0;
        if (!(config_.sah_top_cluster > 0 && emit_with_sah_top(ids, sorted_triangles, bvh, flat, depth))) {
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
            depth = deepest(0, 1);
            emit(0, Place{0, 1, 0, 1}, 1);
        }
        if (flat) {
            flat->triangles = std::move(sorted_triangles);
            flat->depth = depth;
            if (depth > static_cast<int>(gl::kStackSize))
                throw std::runtime_error("BVH depth " + std::to_string(depth) + " exceeds the traversal stack (" +
                                         std::to_string(gl::kStackSize) + ")");
        }
    }

private:
    // Sorted positions are 31-bit (kLeafBit marks a leaf reference).
    static uint32_t checked_size(const TriangleSoup& soup) {
        if (soup.size() >= kLeafBit) throw std::length_error("LBVH: more than 2^31 - 1 triangles");
        return static_cast<uint32_t>(soup.size());
    }

    // The triangle at a sorted position, from the gathered copy: read in
    // sorted order, so in order in memory.
    [[gnu::always_inline]] Box leaf_box(uint32_t sorted) const { return bounds(sorted_triangles_[sorted]); }

    // The triangle at sorted position i, gathered into the GPU layout with
    // its id and material (bottom_up meets each leaf once, in nearly sorted
    // order); returns its box. The soup is read at random here, once: the
    // triangle a few positions ahead is fetched so that the misses overlap,
    // and everything after reads the gathered copy, in order.
    Box gather(uint32_t i) {
        if (i + kPrefetch < n_) {
            const uint32_t id = order_[i + kPrefetch];
            const char* ahead = reinterpret_cast<const char*>(&soup_.triangles[id]);
            __builtin_prefetch(ahead);
            __builtin_prefetch(ahead + sizeof(Triangle) - 1);
            if (id < soup_.material.size()) __builtin_prefetch(&soup_.material[id]);
        }
        const uint32_t id = order_[i];
        const Triangle& t = soup_.triangles[id];
        sorted_triangles_[i] = gl::GpuTriangle{to_gl(t.v[0]), id, to_gl(t.v[1]), soup_.material_of(id), to_gl(t.v[2]), 0};
        return bounds(t);
    }

    // Steps 1 and 2: Morton codes, sorted into codes_; `order` receives the
    // sorted ids.
    void sort(LargeVector<uint32_t>& order) {
        const size_t n = n_;
        struct Bounds {
            glm::vec3 lo{INFINITY}, hi{-INFINITY};
        };
        const Bounds cb = tbb::parallel_reduce(
            tbb::blocked_range<size_t>(0, n, kGrain), Bounds{},
            [&](const tbb::blocked_range<size_t>& r, Bounds acc) {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    const Box b = bounds(soup_.triangles[i]);
                    const glm::vec3 c = 0.5f * (b.lo + b.hi);  // Aabb::center()
                    acc.lo = glm::min(acc.lo, c);
                    acc.hi = glm::max(acc.hi, c);
                }
                return acc;
            },
            [](Bounds a, const Bounds& b) {
                a.lo = glm::min(a.lo, b.lo);
                a.hi = glm::max(a.hi, b.hi);
                return a;
            });
        glm::vec3 scale;
        for (int a = 0; a < 3; ++a) {
            const float extent = cb.hi[a] - cb.lo[a];
            const float s = 2097152.0f / extent;  // 2^21 cells
            scale[a] = (extent > 0.0f && std::isfinite(s)) ? s : 0.0f;
        }
        key_buf_[0] = uninitialised<uint64_t>(n);
        key_buf_[1] = uninitialised<uint64_t>(n);
        LargeVector<uint32_t> scratch_ids;
        scratch_ids.resize(n);  // written before read
        order.resize(n);
        uint64_t* keys[2] = {key_buf_[0].get(), key_buf_[1].get()};
        uint32_t* ids[2] = {order.data(), scratch_ids.data()};
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, kGrain), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const Box b = bounds(soup_.triangles[i]);
                const glm::vec3 c = 0.5f * (b.lo + b.hi);
                uint64_t q[3];
                for (int a = 0; a < 3; ++a) {
                    const float f = (c[a] - cb.lo[a]) * scale[a];
                    q[a] = f >= 2097151.0f ? 2097151u : static_cast<uint64_t>(std::max(f, 0.0f));
                }
                keys[0][i] = spread_bits(q[0]) << 2 | spread_bits(q[1]) << 1 | spread_bits(q[2]);
                ids[0][i] = static_cast<uint32_t>(i);
            }
        });
        // The result stays where the last scatter left it (no copy back): in
        // the scratch buffers, the ids' then swapped into `order`.
        const int result = sort_part(keys[0], ids[0], keys[1], ids[1], n, 63, false) ? 1 : 0;
        if (result == 1) std::swap(order, scratch_ids);
        codes_ = keys[result];
        // The other key buffer, n * 8 bytes already faulted in, becomes the
        // radix tree's n - 1 Topo records (8 bytes each).
        static_assert(sizeof(Topo) == sizeof(uint64_t) && alignof(Topo) <= alignof(uint64_t));
        topo_ = Buffer<Topo>(reinterpret_cast<Topo*>(key_buf_[1 - result].release()));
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
    static constexpr int64_t kScan = 64;
    static constexpr int64_t kPad = kScan + 16;

    // The delta of sorted keys i and j, both in range, i != j.
    int key_delta(int64_t i, int64_t j) const {
        const uint64_t x = codes_[i] ^ codes_[j];
        return x ? std::countl_zero(x) : 64 + std::countl_zero(static_cast<uint32_t>(i ^ j));
    }

    // Neighbour pairs p (keys p, p + 1) from `from` on, or down from `from`
    // with d < 0, whose prefix exceeds `dmin`, counted up to kScan; kScan
    // means at least that many. prefix_[p + 1] is pair p's byte.
    int64_t longer_pairs(int64_t from, int64_t d, int dmin) const {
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
    int64_t pair_with(int64_t first, [[maybe_unused]] int64_t count, int dnode) const {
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

    void radix_tree() {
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

    // Step 4: bounds, SAH costs, collapse decisions and emitted sizes, from
    // the leaves up: a post-order walk from the root, large subtrees' halves
    // in parallel. Karras's nodes sit near their split in memory, so the walk
    // reads them almost in order, and each leaf's triangle is read in sorted
    // order (fetched a few leaves ahead: they lie at random in the soup).
    // Node `ref` after its internal children: its Info, and its subtree's
    // cost returned (a float in a register: returning the whole record would
    // cost a stall on its copy).
    float bottom_up(uint32_t ref) {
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
    int balanced_height(uint32_t count) const {
        int h = 1;
        for (; count > leaf_size_; count = count - count / 2) ++h;
        return h;
    }
    uint32_t balanced_nodes(uint32_t count) const {
        if (count <= leaf_size_) return 1;
        return 1 + balanced_nodes(count - count / 2) + balanced_nodes(count / 2);
    }

    Range range_of(uint32_t i) const {
        const Topo t = topo_[i];
        return Range{std::min(i, t.other), std::max(i, t.other), t.split};
    }
    uint32_t triangles(uint32_t ref) const { return (ref & kLeafBit) ? 1u : range_of(ref).count(); }
    // The nodes the subtree `ref` takes emitted as built (bottom_up's count).
    uint32_t emitted_as_built(uint32_t ref) const { return (ref & kLeafBit) ? 1u : info_[ref].nodes; }

    enum class Plan { Leaf, AsBuilt, Descend, Balanced };

    // How the subtree `ref` at `depth` is emitted. Invariant: a balanced tree
    // over its triangles fits below `depth`.
    Plan plan(uint32_t ref, int depth) const {
        if (ref & kLeafBit) return Plan::Leaf;
        const Info& info = info_[ref];
        if (info.collapsed) return Plan::Leaf;
        if (depth + info.height - 1 <= max_depth_) return Plan::AsBuilt;
        const Range range = range_of(ref);
        for (int k = 0; k < 2; ++k)
            if (depth + 1 + balanced_height(triangles(range.child(k))) - 1 > max_depth_) return Plan::Balanced;
        return Plan::Descend;
    }

    uint32_t node_count(uint32_t ref, int depth) const {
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
    int deepest(uint32_t ref, int depth) const {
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
    // or both. Where a subtree goes: canonical node `at`, its descendants from
    // `next` on (children pair first, then the left subtree's, then the
    // right's); in the GPU layout, which holds the interior nodes only, in the
    // canonical order (as flatten_child_bounds numbers them), its node `g` if
    // interior, its descendants' interior nodes from `gnext` on. Each interior
    // node writes its own GPU node, both children's boxes in it.
    struct Place {
        uint32_t at, next, g, gnext;
    };

    // The places of an interior node's children, from the canonical size of
    // the left subtree and which children are interior.
    static void children_places(const Place& p, uint32_t left_nodes, bool left_interior, bool right_interior,
                                Place& left, Place& right) {
        const uint32_t il = left_interior, ir = right_interior;
        const uint32_t below = p.gnext + il + ir;  // the children's descendants
        left = Place{p.next, p.next + 2, p.gnext, below};
        right = Place{p.next + 1, p.next + 1 + left_nodes, p.gnext + il, below + (left_nodes - 1) / 2 - il};
    }

    // A child as its parent's GPU node holds it: count 0 for an interior
    // node, index then its GPU node; else its first triangle and count.
    struct Child {
        Box box;
        uint32_t index, count;
    };

    void put_interior(const Place& p, const Box& box, const Child& l, const Child& r) {
        if (out_) out_[p.at] = BvhNode{to_aabb(box), p.next, 0};
        if (gout_)
            gout_[p.g] = gl::GpuBvhNode{to_gl(l.box.lo), l.index, to_gl(l.box.hi), l.count,
                                        to_gl(r.box.lo), r.index, to_gl(r.box.hi), r.count};
    }
    void put_leaf(const Place& p, const Box& box, uint32_t first, uint32_t count) {
        if (out_) out_[p.at] = BvhNode{to_aabb(box), first, count};
    }

    // Subtree `ref` emitted as built: interior, or one leaf.
    bool interior_as_built(uint32_t ref) const { return !(ref & kLeafBit) && !info_[ref].collapsed; }
    Child as_built_child(uint32_t ref, const Place& p, uint32_t shift) const {
        if (ref & kLeafBit) {
            const uint32_t i = ref & ~kLeafBit;
            __builtin_prefetch(&sorted_triangles_[std::min<size_t>(i + kPrefetch, n_ - 1)]);
            return Child{leaf_box(i), i + shift, 1};
        }
        const Info& info = info_[ref];
        if (info.collapsed) return Child{info.box, range_of(ref).first + shift, range_of(ref).count()};
        return Child{info.box, p.g, 0};
    }

    // Subtree `ref` at `depth`, as planned.
    bool interior_planned(uint32_t ref, int depth) const {
        const Plan how = plan(ref, depth);
        return !(how == Plan::Leaf || (how == Plan::Balanced && triangles(ref) <= leaf_size_));
    }
    Child planned_child(uint32_t ref, int depth, const Place& p) const {
        if (interior_planned(ref, depth)) return Child{info_[ref].box, p.g, 0};
        if (plan(ref, depth) == Plan::Leaf) return as_built_child(ref, p, 0);
        return Child{info_[ref].box, range_of(ref).first, range_of(ref).count()};  // a balanced leaf
    }

    void emit(uint32_t ref, const Place& p, int depth) {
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
    void emit_as_built(uint32_t ref, const Place& p, uint32_t shift = 0) {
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

    // Config::sah_top_cluster: the maximal subtrees of at most that many
    // triangles (or collapsed into a leaf) are the clusters, in sorted order.
    // Above them a binary tree is built top down by binned SAH (Wald 2007's
    // binning, 16 bins on each axis of the centroids' box), each cluster
    // weighing its triangles: cost = area(left) * tris(left) + area(right) *
    // tris(right). It replaces the Morton tree's top only where its interior
    // area is smaller (the clusters below are the same, so this is the SAH
    // cost's difference); then the output is that tree with each of its
    // leaves replaced by its cluster's subtree as built, the clusters keeping
    // their triangles contiguous, in the new leaf order. Returns false,
    // having written nothing, where the Morton top stays or the result would
    // be deeper than max_depth (the plain emission then handles the depth).
    struct TopNode {
        Box box;
        uint32_t first;  // interior: left child (right is first + 1); leaf: the cluster
        uint32_t tris;
        bool leaf;
    };

    bool emit_with_sah_top(LargeVector<uint32_t>& ids, LargeVector<gl::GpuTriangle>& sorted_triangles, Bvh* bvh, FlatBvh* flat,
                           int& depth) {
        const uint32_t limit = static_cast<uint32_t>(config_.sah_top_cluster);
        std::vector<uint32_t> clusters;
        double morton_top_area = 0.0;
        std::vector<uint32_t> stack{0};
        while (!stack.empty()) {
            const uint32_t ref = stack.back();
            stack.pop_back();
            if ((ref & kLeafBit) || info_[ref].collapsed || range_of(ref).count() <= limit) {
                clusters.push_back(ref);
            } else {
                morton_top_area += info_[ref].box.area();
                stack.push_back(range_of(ref).child(1));
                stack.push_back(range_of(ref).child(0));
            }
        }
        if (clusters.size() < 3) return false;  // the same tree either way
        auto first_of = [&](uint32_t ref) { return (ref & kLeafBit) ? ref & ~kLeafBit : range_of(ref).first; };
        auto height_of = [&](uint32_t ref) { return (ref & kLeafBit) ? 1 : int(info_[ref].height); };
        const size_t count = clusters.size();
        // Each cluster's box, centre and triangles in compact arrays: the
        // SAH passes below read them many times, the 64-byte nodes once.
        std::vector<Box> box(count);
        std::vector<glm::vec3> centre(count);
        std::vector<uint32_t> weight(count);
        std::vector<int> height(count);
        for (size_t c = 0; c < count; ++c) {
            const uint32_t ref = clusters[c];
            box[c] = (ref & kLeafBit) ? leaf_box(ref & ~kLeafBit) : info_[ref].box;
            centre[c] = 0.5f * (box[c].lo + box[c].hi);
            weight[c] = triangles(ref);
            height[c] = height_of(ref);
        }

        // The top tree: 2 * count - 1 nodes, children pairs contiguous after
        // their parent, depth first (a subtree over k clusters takes 2k - 1
        // places), so large subtrees are built in parallel; a split that
        // would reach below max_depth ends the attempt.
        std::vector<TopNode> top(2 * count - 1);
        std::vector<uint32_t> items(count);
        for (uint32_t c = 0; c < count; ++c) items[c] = c;
        constexpr int kBins = 16;
        // A part of the items: their boxes' union, their centres' box, their triangles.
        struct Part {
            Box box, centres;
            uint32_t tris;
        };
        auto part_of = [&](uint32_t begin, uint32_t end) {
            Part p{box[items[begin]], {centre[items[begin]], centre[items[begin]]}, 0};
            for (uint32_t k = begin; k < end; ++k) {
                const uint32_t c = items[k];
                p.box = join(p.box, box[c]);
                p.centres = join(p.centres, Box{centre[c], centre[c]});
                p.tris += weight[c];
            }
            return p;
        };
        // Partitions items [begin, end) (described by `whole`) at the best of
        // the 3 x 15 bin boundaries, in one pass over the items for all three
        // axes; returns the first of the right part, and both parts'
        // descriptions, taken from the bins.
        auto split = [&](uint32_t begin, uint32_t end, const Part& whole, Part& left, Part& right) -> uint32_t {
            const Box& cb = whole.centres;
            Part bins[3][kBins];
            bool used[3][kBins] = {};
            float scale[3];
            for (int a = 0; a < 3; ++a) {
                const float extent = cb.hi[a] - cb.lo[a];
                scale[a] = extent > 0.0f ? kBins / extent : 0.0f;
            }
            for (uint32_t k = begin; k < end; ++k) {
                const uint32_t c = items[k];
                const Box centre_box{centre[c], centre[c]};
                for (int a = 0; a < 3; ++a) {
                    const int bin = std::min(kBins - 1, static_cast<int>((centre[c][a] - cb.lo[a]) * scale[a]));
                    Part& b = bins[a][bin];
                    if (used[a][bin]) {
                        b.box = join(b.box, box[c]);
                        b.centres = join(b.centres, centre_box);
                        b.tris += weight[c];
                    } else {
                        b = Part{box[c], centre_box, weight[c]};
                        used[a][bin] = true;
                    }
                }
            }
            float best = INFINITY;
            int best_axis = -1, best_bin = 0;
            for (int a = 0; a < 3; ++a) {
                if (!(scale[a] > 0.0f)) continue;
                float right_cost[kBins] = {};
                Part acc{};
                bool any = false;
                for (int k = kBins - 1; k > 0; --k) {
                    if (used[a][k]) {
                        acc = any ? Part{join(acc.box, bins[a][k].box), {}, acc.tris + bins[a][k].tris} : bins[a][k];
                        any = true;
                    }
                    right_cost[k] = any ? acc.box.area() * static_cast<float>(acc.tris) : 0.0f;
                }
                any = false;
                for (int k = 0; k + 1 < kBins; ++k) {
                    if (used[a][k]) {
                        acc = any ? Part{join(acc.box, bins[a][k].box), {}, acc.tris + bins[a][k].tris} : bins[a][k];
                        any = true;
                    }
                    if (!any || acc.tris == whole.tris) continue;  // one side empty
                    const float cost = acc.box.area() * static_cast<float>(acc.tris) + right_cost[k + 1];
                    if (cost < best) {
                        best = cost;
                        best_axis = a;
                        best_bin = k;
                    }
                }
            }
            if (best_axis < 0) {
                // All centres equal: halves.
                const uint32_t mid = begin + (end - begin) / 2;
                left = part_of(begin, mid);
                right = part_of(mid, end);
                return mid;
            }
            const int a = best_axis;
            bool have[2] = {false, false};
            for (int k = 0; k < kBins; ++k) {
                if (!used[a][k]) continue;
                const int side = k <= best_bin ? 0 : 1;
                Part& p = side == 0 ? left : right;
                const Part& b = bins[a][k];
                p = have[side] ? Part{join(p.box, b.box), join(p.centres, b.centres), p.tris + b.tris} : b;
                have[side] = true;
            }
            const float lo = cb.lo[a], sa = scale[a];
            return static_cast<uint32_t>(
                std::partition(items.begin() + begin, items.begin() + end,
                               [&](uint32_t c) {
                                   return std::min(kBins - 1, static_cast<int>((centre[c][a] - lo) * sa)) <= best_bin;
                               }) -
                items.begin());
        };
        struct Result {
            double area;
            int deepest;
        };
        std::function<Result(uint32_t, uint32_t, uint32_t, uint32_t, int, const Part&)> build_top =
            [&](uint32_t at, uint32_t next, uint32_t begin, uint32_t end, int depth, const Part& whole) -> Result {
            if (end - begin == 1) {
                top[at] = TopNode{whole.box, items[begin], whole.tris, true};
                return {0.0, depth + height[items[begin]] - 1};
            }
            if (depth >= max_depth_) return {0.0, max_depth_ + 1};
            top[at] = TopNode{whole.box, next, whole.tris, false};
            Part left, right;
            const uint32_t mid = split(begin, end, whole, left, right);
            const uint32_t n_left = mid - begin;
            Result l{}, r{};
            auto do_left = [&] { l = build_top(next, next + 2, begin, mid, depth + 1, left); };
            auto do_right = [&] { r = build_top(next + 1, next + 2 * n_left, mid, end, depth + 1, right); };
            if (end - begin > 256) {
                tbb::parallel_invoke(do_left, do_right);
            } else {
                do_left();
                do_right();
            }
            return {double(whole.box.area()) + l.area + r.area, std::max(l.deepest, r.deepest)};
        };
        const Result built = build_top(0, 1, 0, static_cast<uint32_t>(count), 1, part_of(0, static_cast<uint32_t>(count)));
        const double top_area = built.area;
        const int deepest = built.deepest;
        if (!(top_area < morton_top_area) || deepest > max_depth_) return false;

        // Emitted sizes (children follow their parent: a backward pass) and
        // the clusters' new places (leaves in depth-first order).
        const size_t m = top.size();
        std::vector<uint32_t> emitted(m);
        for (size_t i = m; i-- > 0;)
            emitted[i] = top[i].leaf ? emitted_as_built(clusters[top[i].first]) : 1 + emitted[top[i].first] + emitted[top[i].first + 1];
        std::vector<uint32_t> start(count);
        uint32_t at = 0;
        for (std::vector<uint32_t> walk{0}; !walk.empty();) {
            const TopNode& node = top[walk.back()];
            walk.pop_back();
            if (node.leaf) {
                start[node.first] = at;
                at += node.tris;
            } else {
                walk.push_back(node.first + 1);
                walk.push_back(node.first);
            }
        }
        // Each cluster's run of an array in sorted order, moved to its new place.
        auto move_runs = [&](const auto& from, auto& to) {
            tbb::parallel_for(size_t(0), count, [&](size_t c) {
                const uint32_t first = first_of(clusters[c]);
                std::copy(from.begin() + first, from.begin() + first + weight[c], to.begin() + start[c]);
            });
        };
        const LargeVector<uint32_t> order(ids.begin(), ids.end());
        move_runs(order, ids);
        order_ = order.data();  // leaf_box and emit_as_built read sorted positions

        if (bvh) {
            bvh->nodes = LargeArray<BvhNode>(emitted[0]);
            out_ = bvh->nodes.data();
        }
        if (flat) {
            flat->nodes.resize((emitted[0] - 1) / 2);  // emit_top writes every one (the top has 3+ leaves)
            gout_ = flat->nodes.data();
        }
        auto shift_of = [&](uint32_t t) { return start[top[t].first] - first_of(clusters[top[t].first]); };
        auto interior = [&](uint32_t t) { return !top[t].leaf || interior_as_built(clusters[top[t].first]); };
        auto child = [&](uint32_t t, const Place& p) {
            return top[t].leaf ? as_built_child(clusters[top[t].first], p, shift_of(t)) : Child{top[t].box, p.g, 0};
        };
        std::function<void(uint32_t, const Place&)> emit_top = [&](uint32_t i, const Place& p) {
            const TopNode& node = top[i];
            if (node.leaf) {
                emit_as_built(clusters[node.first], p, shift_of(i));
                return;
            }
            const uint32_t l = node.first, r = node.first + 1;
            Place pl, pr;
            children_places(p, emitted[l], interior(l), interior(r), pl, pr);
            put_interior(p, node.box, child(l, pl), child(r, pr));
            if (node.tris > kParallelEmit) {
                tbb::parallel_invoke([&] { emit_top(l, pl); }, [&] { emit_top(r, pr); });
            } else {
                emit_top(l, pl);
                emit_top(r, pr);
            }
        };
        emit_top(0, Place{0, 1, 0, 1});
        depth = deepest;
        order_ = ids.data();
        // The gathered triangles, moved as the ids were (emit_top read them
        // by sorted position).
        LargeVector<gl::GpuTriangle> moved;
        moved.resize(n_);  // every element written below
        move_runs(sorted_triangles, moved);
        sorted_triangles = std::move(moved);
        sorted_triangles_ = sorted_triangles.data();
        return true;
    }

    // A balanced tree over sorted triangles [first, first + count): median
    // splits of the Morton order. Returns its bounds.
    Box emit_balanced(uint32_t first, uint32_t count, const Place& p) {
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

    const TriangleSoup& soup_;
    const uint32_t n_;
    const LbvhBuilder::Config& config_;
    uint32_t leaf_size_ = 1;
    int max_depth_ = 64;
    Buffer<uint64_t> key_buf_[2];
    const uint64_t* codes_ = nullptr;        // sorted Morton codes
    const uint32_t* order_ = nullptr;        // sorted triangle ids (Bvh::prim_indices)
    gl::GpuTriangle* sorted_triangles_ = nullptr;  // the triangles at their sorted positions (gather)
    Buffer<Topo> topo_;                      // n - 1 internal nodes: ranges and splits
    Buffer<Info> info_;                      // and what the bottom-up pass gives them
    Buffer<uint8_t> prefix_buf_;             // neighbour pairs' prefix bytes (radix_tree)
    uint8_t* prefix_ = nullptr;
    BvhNode* out_ = nullptr;          // the canonical tree being emitted, or null
    gl::GpuBvhNode* gout_ = nullptr;  // the GPU layout being emitted, or null
};

}  // namespace

Bvh LbvhBuilder::build(const TriangleSoup& soup, const Config& config) {
    Bvh bvh;
    Build(soup, config).run(&bvh, nullptr);
    return bvh;
}

FlatBvh LbvhBuilder::build_flat(const TriangleSoup& soup, const Config& config) {
    FlatBvh flat;
    Build(soup, config).run(nullptr, &flat);
    return flat;
}

void LbvhBuilder::build_both(const TriangleSoup& soup, const Config& config, Bvh& bvh, FlatBvh& flat) {
    Build(soup, config).run(&bvh, &flat);
}

}  // namespace canopy
