// Binned SAH BVH builder, after I. Wald, "On fast Construction of SAH-based
// Bounding Volume Hierarchies", IEEE Symposium on Interactive Ray Tracing 2007.
//
// Top-down over an array of primitive references (box + id, 32 bytes, so the
// hot loops stream through memory instead of chasing ids). At each node the
// centroids are binned along all three axes in one pass, the SAH cost of every
// bin boundary is swept in both directions, and the cheapest split is taken
// unless a leaf is cheaper (and the node fits in a leaf): the binned SAH of
// accel/bvh/binned_sah.h, which the LBVH's SAH-built top shares. Costs are
// compared multiplied by the node's area rather than divided by it, so flat
// or point-like nodes (area 0) need no special case. A child's box comes out
// of the sweep and its centroid box out of the partition, so no node ever
// re-scans its primitives for them.
//
// Parallel on all cores (TBB): large nodes bin in parallel (per-task bins,
// merged), and the two children of a node are built as parallel tasks.
//
// The hot loops use SSE2 (the x86-64 baseline) directly: a box is two
// four-wide registers, and one centroid gives its three bin indices at once.
#include "accel/sah/sah_builder.h"

#include "accel/bvh/binned_sah.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <memory>
#include <stdexcept>
#include <type_traits>

#include <immintrin.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

namespace canopy {
namespace {

constexpr int kMaxBins = 32;
constexpr uint32_t kParallelBinning = 1u << 15;  // primitives above which a node bins in parallel
constexpr uint32_t kParallelChildren = 1u << 10; // primitives above which children are separate tasks
constexpr uint32_t kTwoBinSets = 64;             // primitives from which binning alternates two bin sets
constexpr uint32_t kSweepMax = 16;               // primitives up to which a node sweeps every split instead of binning

using binned_sah::lane;

// A box in two SSE registers; lane 3 carries no meaning. Plain data, as the
// bins need it (binned_sah::Bins); Box below is the same, made empty when
// declared.
struct BoxData {
    __m128 lo, hi;
    static BoxData empty() { return BoxData{_mm_set1_ps(1e30f), _mm_set1_ps(-1e30f)}; }
    void grow(__m128 l, __m128 h) {
        lo = _mm_min_ps(lo, l);
        hi = _mm_max_ps(hi, h);
    }
    void grow(const BoxData& b) { grow(b.lo, b.hi); }
    // Half the surface area, 0 when empty: every SAH term scales alike, so the
    // factor 2 would change no decision.
    float half_area() const {
        const __m128 e = _mm_max_ps(_mm_sub_ps(hi, lo), _mm_setzero_ps());
        const __m128 p = _mm_mul_ps(e, _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 0, 2, 1)));  // xy, yz, zx
        return _mm_cvtss_f32(_mm_add_ss(_mm_add_ss(p, _mm_shuffle_ps(p, p, 1)), _mm_movehl_ps(p, p)));
    }
    float sah_area() const { return half_area(); }
    Aabb aabb() const {
        alignas(16) float l[4], h[4];
        _mm_store_ps(l, lo);
        _mm_store_ps(h, hi);
        return Aabb{glm::vec3(l[0], l[1], l[2]), glm::vec3(h[0], h[1], h[2])};
    }
};
static_assert(std::is_trivially_default_constructible_v<BoxData>);

struct Box : BoxData {
    Box() : BoxData(empty()) {}
    Box(const BoxData& b) : BoxData(b) {}
};

// A primitive reference in 32 aligned bytes: the box, with the triangle id in
// the bits of lane 3 of lo. Lane 3 never takes part in a decision, but it does
// go through every add, subtract, multiply, min and max of the boxes, so its
// bits must be an ordinary float: the id alone would be a denormal (below
// 2^23), which costs a microcode assist in each of those operations (the
// binning ran at twice its time, measured). With bit 30 set, an id < 2^28
// reads as a positive normal float (exponent 128-159), never NaN or infinity.
struct alignas(32) PrimRef {
    static constexpr uint32_t kIdTag = 1u << 30, kIdMask = (1u << 28) - 1;
    __m128 lo, hi;
    PrimRef() = default;
    PrimRef(const Aabb& b, uint32_t id)
        : lo(_mm_setr_ps(b.lo.x, b.lo.y, b.lo.z, std::bit_cast<float>(id | kIdTag))), hi(_mm_setr_ps(b.hi.x, b.hi.y, b.hi.z, 0.0f)) {}
    uint32_t id() const {
        return static_cast<uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(_mm_castps_si128(lo), 3))) & kIdMask;
    }
    __m128 center2() const { return _mm_add_ps(lo, hi); }  // twice the centroid: no halving
};

// The bins of a node, per axis (binned_sah.h): plain data, cleared
// explicitly, so that a node touches only the bins it uses and small nodes
// do not pay for initialising kMaxBins of them on every axis.
using AxisBins = binned_sah::Bins<BoxData, kMaxBins>;
static_assert(std::is_trivially_default_constructible_v<AxisBins>);

struct Task {
    uint32_t node, begin, end;
    Box box, centroids;  // of the primitives' boxes and of their doubled centroids
    int depth;
    int buf;             // which of the two reference arrays holds [begin, end)
};

// How a node is split: children [begin, mid) and [mid, end) with their bounds,
// in reference array buf.
struct Children {
    uint32_t mid;
    Box lbox, lcen, rbox, rcen;
    int buf;
};

class Build {
public:
    Build(const TriangleSoup& soup, const SahBuilder::Config& config) : soup_(soup), config_(config) {
        config_.bins = std::clamp(config_.bins, 2, kMaxBins);
        config_.max_leaf_size = std::max(config_.max_leaf_size, 1);
        const size_t n = soup.size();
        if (n > size_t{PrimRef::kIdMask} + 1) throw std::length_error("SAH builder: more than 2^28 triangles");
        // Uninitialised: every reference is written by run() or a partition
        // before it is read, and of the 2n - 1 node slots a tree may need only
        // those handed out are ever written.
        refs_[0] = allocate_uninitialised<PrimRef>(std::max<size_t>(n, 1));
        refs_[1] = allocate_uninitialised<PrimRef>(std::max<size_t>(n, 1));
        nodes_ = LargeArray<BvhNode>(n > 0 ? 2 * n - 1 : 1);
        nodes_[0] = BvhNode{};
    }

    Bvh run() {
        Bvh bvh;
        const size_t n = soup_.size();
        bvh.prim_indices.resize(n);  // written by the leaves
        prim_indices_ = bvh.prim_indices.data();
        if (n > 0) {
            // The references and the root's bounds in one pass.
            struct Bounds { Box box, centroids; };
            const Bounds all = tbb::parallel_reduce(
                tbb::blocked_range<size_t>(0, n, 4096), Bounds{},
                [&](const tbb::blocked_range<size_t>& r, Bounds b) {
                    for (size_t i = r.begin(); i != r.end(); ++i) {
                        const PrimRef p(soup_.triangles[i].bounds(), static_cast<uint32_t>(i));
                        refs_[0][i] = p;
                        b.box.grow(p.lo, p.hi);
                        b.centroids.grow(p.center2(), p.center2());
                    }
                    return b;
                },
                [](Bounds a, const Bounds& b) {
                    a.box.grow(b.box);
                    a.centroids.grow(b.centroids);
                    return a;
                });
            build(Task{0, 0, static_cast<uint32_t>(n), all.box, all.centroids, 0, 0});
        }
        nodes_.shrink(next_node_);
        bvh.nodes = std::move(nodes_);
        return bvh;
    }

private:
    struct Split {
        int axis = -1;
        int bin = 0;             // left side holds bins [0, bin]...
        int bins = 0;            // ...of this many
        float cost = 0.0f;       // area-weighted: C_trav*A + C_tri*(A_L*N_L + A_R*N_R)
        Box left, right;
    };

    // Neighbouring triangles mostly share bins: from kTwoBinSets references
    // on, binning alternates two sets of bins (binned_sah::fill).
    static void bin_range(AxisBins& bins, const binned_sah::Mapping& binner, const PrimRef* refs, uint32_t begin,
                          uint32_t end, int nb) {
        binned_sah::fill(bins, binner, begin, end, nb, kTwoBinSets, [refs](uint32_t i) {
            return binned_sah::Item<BoxData>{refs[i].center2(), BoxData{refs[i].lo, refs[i].hi}, 1};
        });
    }

    // Bins per axis: the configured count, fewer for small nodes, where a
    // bin per two primitives already resolves every distinct split.
    int bins_for(uint32_t n) const { return std::clamp(static_cast<int>(n / 2), 2, config_.bins); }

    Split best_split(const Task& t) const {
        const int nb = bins_for(t.end - t.begin);
        const binned_sah::Mapping binner(t.centroids.lo, t.centroids.hi, nb);
        const PrimRef* refs = refs_[t.buf].get();
        AxisBins bins;
        bins.clear(nb);
        if (t.end - t.begin >= kParallelBinning) {
            bins = tbb::parallel_reduce(
                tbb::blocked_range<uint32_t>(t.begin, t.end, 8192), bins,
                [&](const tbb::blocked_range<uint32_t>& r, AxisBins b) {
                    bin_range(b, binner, refs, r.begin(), r.end(), nb);
                    return b;
                },
                [nb](AxisBins a, const AxisBins& b) {
                    a.merge(b, nb);
                    return a;
                });
        } else {
            bin_range(bins, binner, refs, t.begin, t.end, nb);
        }
        // The SAH cost as this builder forms it: C_trav * A + C_tri * (A_L N_L
        // + A_R N_R), the first candidate taken whatever its value, then each
        // strictly cheaper one, every bin swept without a branch on its
        // count; the chosen split's two boxes are merged from its bins
        // afterwards.
        const binned_sah::Sweep form{.node_term = true,
                                     .traversal = config_.traversal_cost,
                                     .triangle = config_.triangle_cost,
                                     .take_first = true,
                                     .skip_empty = false};
        const binned_sah::Split s = binned_sah::best_split(bins, nb, binner, t.box.half_area(), form);
        Split best;
        if (s.axis >= 0) {
            best.axis = s.axis;
            best.bin = s.bin;
            best.cost = s.cost;
            best.bins = nb;
            const binned_sah::Sides<BoxData> sides = binned_sah::sides(bins, nb, s, form);
            best.left = sides.left;
            best.right = sides.right;
        }
        return best;
    }

    // Splits at the middle after ordering by centroid on the longest centroid
    // axis (ties by id, so identical centroids still split): the fallback where
    // SAH cannot or must not decide.
    void median_split(const Task& t, Children& c) {
        const __m128 e = _mm_sub_ps(t.centroids.hi, t.centroids.lo);
        const float ex = lane(e, 0), ey = lane(e, 1), ez = lane(e, 2);
        const int axis = (ex >= ey && ex >= ez) ? 0 : (ey >= ez ? 1 : 2);
        c.mid = t.begin + (t.end - t.begin) / 2;
        c.buf = t.buf;
        PrimRef* refs = refs_[t.buf].get();
        std::nth_element(refs + t.begin, refs + c.mid, refs + t.end,
                         [axis](const PrimRef& a, const PrimRef& b) {
                             const float ca = lane(a.center2(), axis), cb = lane(b.center2(), axis);
                             return ca < cb || (ca == cb && a.id() < b.id());
                         });
        for (uint32_t i = t.begin; i < t.end; ++i) {
            Box& box = i < c.mid ? c.lbox : c.rbox;
            Box& centroids = i < c.mid ? c.lcen : c.rcen;
            box.grow(refs[i].lo, refs[i].hi);
            centroids.grow(refs[i].center2(), refs[i].center2());
        }
    }

    // A small node's exact SAH: the references ordered by centroid on each
    // axis (ties by position), every one of the n - 1 boundaries of each order
    // evaluated (the full sweep of MacDonald and Booth 1990, which binning
    // approximates). For a few primitives this costs less than binning, which
    // pays for its bins, two Binners and a partition per node, and it never
    // finds a worse split. Identical centroids can be split too, so there is
    // always a candidate. Returns false for a leaf.
    //
    // The order comes without a branch on the data (a comparison sort's
    // branches mispredict about once per element): each reference's rank is
    // the number of references before it, counted four at a time on the
    // centroids' bits read as integers that order like the floats (a total
    // order, so the ranks are a permutation whatever the input).
    bool sweep_split(const Task& t, Children& c) {
        const uint32_t n = t.end - t.begin;
        PrimRef* r = refs_[t.buf].get() + t.begin;
        alignas(16) int32_t key[3][kSweepMax];
        for (uint32_t i = n; i < (n + 3) / 4 * 4; ++i) key[0][i] = key[1][i] = key[2][i] = 0;  // read, never counted
        for (uint32_t i = 0; i < n; ++i) {
            alignas(16) int32_t k[4];
            const __m128i b = _mm_castps_si128(r[i].center2());
            // Negative floats order backwards as integers: flip their magnitude bits.
            _mm_store_si128(reinterpret_cast<__m128i*>(k), _mm_xor_si128(b, _mm_srli_epi32(_mm_srai_epi32(b, 31), 1)));
            key[0][i] = k[0];
            key[1][i] = k[1];
            key[2][i] = k[2];
        }
        const __m128i count = _mm_set1_epi32(static_cast<int>(n));
        uint8_t order[3][kSweepMax];
        for (int axis = 0; axis < 3; ++axis)
            for (uint32_t i = 0; i < n; ++i) {
                const __m128i ki = _mm_set1_epi32(key[axis][i]), ii = _mm_set1_epi32(static_cast<int>(i));
                __m128i j = _mm_setr_epi32(0, 1, 2, 3), before = _mm_setzero_si128();
                for (uint32_t v = 0; v < n; v += 4) {
                    const __m128i kj = _mm_load_si128(reinterpret_cast<const __m128i*>(key[axis] + v));
                    const __m128i m = _mm_or_si128(_mm_cmplt_epi32(kj, ki),
                                                   _mm_and_si128(_mm_cmpeq_epi32(kj, ki), _mm_cmplt_epi32(j, ii)));
                    before = _mm_sub_epi32(before, _mm_and_si128(m, _mm_cmplt_epi32(j, count)));  // true is -1
                    j = _mm_add_epi32(j, _mm_set1_epi32(4));
                }
                before = _mm_add_epi32(before, _mm_shuffle_epi32(before, _MM_SHUFFLE(1, 0, 3, 2)));
                before = _mm_add_epi32(before, _mm_shuffle_epi32(before, _MM_SHUFFLE(2, 3, 0, 1)));
                order[axis][_mm_cvtsi128_si32(before)] = static_cast<uint8_t>(i);
            }
        float right_area[kSweepMax];
        float best_cost = 0.0f;
        int best_axis = -1;
        uint32_t best_k = 0;  // the left child takes the first best_k of the axis's order
        const float area = t.box.half_area();
        for (int axis = 0; axis < 3; ++axis) {
            const uint8_t* o = order[axis];
            Box acc;
            for (uint32_t k = n - 1; k > 0; --k) {
                acc.grow(r[o[k]].lo, r[o[k]].hi);
                right_area[k] = acc.half_area() * static_cast<float>(n - k);
            }
            acc = Box{};
            for (uint32_t k = 1; k < n; ++k) {
                acc.grow(r[o[k - 1]].lo, r[o[k - 1]].hi);
                const float cost = config_.traversal_cost * area +
                                   config_.triangle_cost * (acc.half_area() * static_cast<float>(k) + right_area[k]);
                if (best_axis < 0 || cost < best_cost) {
                    best_axis = axis;
                    best_k = k;
                    best_cost = cost;
                }
            }
        }
        const bool fits = n <= static_cast<uint32_t>(config_.max_leaf_size);
        if (fits && best_cost >= config_.triangle_cost * static_cast<float>(n) * area) return false;
        PrimRef sorted[kSweepMax];
        for (uint32_t i = 0; i < n; ++i) sorted[i] = r[order[best_axis][i]];
        for (uint32_t i = 0; i < n; ++i) {
            r[i] = sorted[i];
            const __m128 c2 = sorted[i].center2();
            if (i < best_k) {
                c.lbox.grow(sorted[i].lo, sorted[i].hi);
                c.lcen.grow(c2, c2);
            } else {
                c.rbox.grow(sorted[i].lo, sorted[i].hi);
                c.rcen.grow(c2, c2);
            }
        }
        c.mid = t.begin + best_k;
        c.buf = t.buf;
        return true;
    }

    // Decides a node: false for a leaf, else partitions its references and
    // fills the children's ranges and bounds.
    bool split(const Task& t, Children& c) {
        const uint32_t n = t.end - t.begin;
        const bool fits = n <= static_cast<uint32_t>(config_.max_leaf_size);
        if (n <= 1) return false;
        if (t.depth >= config_.max_depth) {
            if (fits) return false;
            median_split(t, c);
            return true;
        }
        if (n <= kSweepMax) return sweep_split(t, c);
        const Split s = best_split(t);
        const float leaf_cost = config_.triangle_cost * n * t.box.half_area();
        if (fits && (s.axis < 0 || s.cost >= leaf_cost)) return false;
        if (s.axis < 0) {
            median_split(t, c);  // identical centroids, too many for one leaf
            return true;
        }
        // Out of place, into the other reference array, without a branch on
        // the data (the side a reference goes to is as good as random to the
        // branch predictor; an in-place Hoare partition mispredicted about
        // once per reference): each reference is written at both the left
        // cursor and the right one (which runs down from the end), and only
        // the cursor of its side advances. The children's centroid bounds are
        // gathered on the way, each reference's centroid masked to the empty
        // value for the side it is not on; their boxes came from the bins.
        const binned_sah::Mapping binner(t.centroids.lo, t.centroids.hi, s.bins);  // as best_split binned
        const __m128 limit = _mm_set1_ps(static_cast<float>(s.bin + 1));
        const __m128 empty_lo = Box{}.lo, empty_hi = Box{}.hi;
        alignas(16) static const uint32_t select[2][4] = {{0, 0, 0, 0}, {~0u, ~0u, ~0u, ~0u}};
        const PrimRef* in = refs_[t.buf].get();
        PrimRef* out = refs_[1 - t.buf].get();
        uint32_t l = t.begin, r = t.end;
        for (uint32_t k = t.begin; k < t.end; ++k) {
            const __m128 lo = in[k].lo, hi = in[k].hi, c2 = _mm_add_ps(lo, hi);
            const int left = (_mm_movemask_ps(_mm_cmplt_ps(binner.position(c2), limit)) >> s.axis) & 1;
            const __m128 m = _mm_load_ps(reinterpret_cast<const float*>(select[left]));
            out[l].lo = lo;
            out[l].hi = hi;
            out[r - 1].lo = lo;
            out[r - 1].hi = hi;
            l += left;
            r -= 1 - left;
            c.lcen.lo = _mm_min_ps(c.lcen.lo, _mm_or_ps(_mm_and_ps(m, c2), _mm_andnot_ps(m, empty_lo)));
            c.lcen.hi = _mm_max_ps(c.lcen.hi, _mm_or_ps(_mm_and_ps(m, c2), _mm_andnot_ps(m, empty_hi)));
            c.rcen.lo = _mm_min_ps(c.rcen.lo, _mm_or_ps(_mm_andnot_ps(m, c2), _mm_and_ps(m, empty_lo)));
            c.rcen.hi = _mm_max_ps(c.rcen.hi, _mm_or_ps(_mm_andnot_ps(m, c2), _mm_and_ps(m, empty_hi)));
        }
        c.mid = l;
        c.buf = 1 - t.buf;
        c.lbox = s.left;
        c.rbox = s.right;
        return true;
    }

    static void set(BvhNode& node, const Box& box, uint32_t first, uint32_t count) {
        node.box = box.aabb();
        node.first = first;
        node.count = count;
    }

    // A leaf over [begin, end): its triangle ids go straight to prim_indices.
    void leaf(BvhNode& node, const Task& t) {
        set(node, t.box, t.begin, t.end - t.begin);
        const PrimRef* refs = refs_[t.buf].get();
        for (uint32_t i = t.begin; i < t.end; ++i) prim_indices_[i] = refs[i].id();
    }

    // A node with many primitives: its children go to the shared array and are
    // built as parallel tasks.
    void build(const Task& t) {
        if (t.end - t.begin < kParallelChildren) return build_subtree(t);
        Children c;
        if (!split(t, c)) return leaf(nodes_[t.node], t);
        const uint32_t left = next_node_.fetch_add(2);
        set(nodes_[t.node], t.box, left, 0);
        const Task a{left, t.begin, c.mid, c.lbox, c.lcen, t.depth + 1, c.buf};
        const Task b{left + 1, c.mid, t.end, c.rbox, c.rcen, t.depth + 1, c.buf};
        tbb::parallel_invoke([&] { build(a); }, [&] { build(b); });
    }

    // A small subtree is built serially into a private buffer and then takes
    // its range of the shared array with one atomic add, so the cores do not
    // contend for the node counter once per node.
    void build_subtree(const Task& t) {
        std::vector<BvhNode> local;
        local.reserve(2 * static_cast<size_t>(t.end - t.begin) - 1);
        local.emplace_back();
        build_local(Task{0, t.begin, t.end, t.box, t.centroids, t.depth, t.buf}, local);
        const uint32_t base = local.size() > 1 ? next_node_.fetch_add(static_cast<uint32_t>(local.size() - 1)) : 0;
        // Local index k >= 1 lands at base + k - 1; leaves point at references, which stay.
        auto place = [&](BvhNode node) {
            if (!node.is_leaf()) node.first += base - 1;
            return node;
        };
        nodes_[t.node] = place(local[0]);
        for (size_t k = 1; k < local.size(); ++k) nodes_[base + k - 1] = place(local[k]);
    }

    void build_local(const Task& t, std::vector<BvhNode>& local) {
        Children c;
        if (!split(t, c)) return leaf(local[t.node], t);
        const uint32_t left = static_cast<uint32_t>(local.size());
        local.emplace_back();
        local.emplace_back();
        set(local[t.node], t.box, left, 0);
        build_local(Task{left, t.begin, c.mid, c.lbox, c.lcen, t.depth + 1, c.buf}, local);
        build_local(Task{left + 1, c.mid, t.end, c.rbox, c.rcen, t.depth + 1, c.buf}, local);
    }

    const TriangleSoup& soup_;
    SahBuilder::Config config_;
    LargeBuffer<PrimRef> refs_[2];  // a partition moves a node's references from one to the other
    uint32_t* prim_indices_ = nullptr;
    LargeArray<BvhNode> nodes_;
    std::atomic<uint32_t> next_node_{1};
};

}  // namespace

Bvh SahBuilder::build(const TriangleSoup& soup, const Config& config) {
    return Build(soup, config).run();
}

}  // namespace canopy
