// Binned SAH BVH builder, after I. Wald, "On fast Construction of SAH-based
// Bounding Volume Hierarchies", IEEE Symposium on Interactive Ray Tracing 2007.
//
// Top-down over an array of primitive references (box + id, 32 bytes, so the
// hot loops stream through memory instead of chasing ids). At each node the
// centroids are binned along all three axes in one pass, the SAH cost of every
// bin boundary is swept in both directions, and the cheapest split is taken
// unless a leaf is cheaper (and the node fits in a leaf). Costs are compared
// multiplied by the node's area rather than divided by it, so flat or
// point-like nodes (area 0) need no special case. A child's box comes out of
// the sweep and its centroid box out of the partition, so no node ever
// re-scans its primitives for them.
//
// Parallel on all cores (TBB): large nodes bin in parallel (per-task bins,
// merged), and the two children of a node are built as parallel tasks.
#include "accel/sah_builder.h"

#include <algorithm>
#include <atomic>
#include <bit>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

namespace canopy {
namespace {

constexpr int kMaxBins = 32;
constexpr uint32_t kParallelBinning = 1u << 15;  // primitives above which a node bins in parallel
constexpr uint32_t kParallelChildren = 1u << 10; // primitives above which children are separate tasks

// A primitive reference in 32 aligned bytes: the box, with the triangle id in
// the bits of lo.w (ids < 2^28 are never NaN patterns, and w never takes part
// in a decision).
struct alignas(32) PrimRef {
    glm::vec4 lo;
    glm::vec4 hi;
    PrimRef() = default;
    PrimRef(const Aabb& b, uint32_t id) : lo(b.lo, std::bit_cast<float>(id)), hi(b.hi, 0.0f) {}
    uint32_t id() const { return std::bit_cast<uint32_t>(lo.w); }
    glm::vec3 center2() const { return glm::vec3(lo) + glm::vec3(hi); }  // twice the centroid: no halving
};

// Plain data, cleared explicitly: a node touches only the bins it uses, so
// small nodes do not pay for initialising kMaxBins of them. Four-wide bounds,
// so the compiler can keep each min/max in one SIMD register.
struct alignas(16) Bin {
    glm::vec4 lo, hi;
    uint32_t count;
    void clear() {
        lo = glm::vec4(1e30f);
        hi = glm::vec4(-1e30f);
        count = 0;
    }
    Aabb box() const { return Aabb{glm::vec3(lo), glm::vec3(hi)}; }
    void add(const glm::vec4& plo, const glm::vec4& phi) {
        lo = glm::min(lo, plo);
        hi = glm::max(hi, phi);
        ++count;
    }
    void merge(const Bin& b) {
        lo = glm::min(lo, b.lo);
        hi = glm::max(hi, b.hi);
        count += b.count;
    }
    float area() const {
        glm::vec3 e = glm::max(glm::vec3(hi - lo), glm::vec3(0.0f));
        return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
};

struct AxisBins {
    Bin b[3][kMaxBins];
    void clear(int nb) {
        for (auto& axis : b)
            for (int k = 0; k < nb; ++k) axis[k].clear();
    }
};

// Which bin a centroid falls in, per axis; the one mapping binning and
// partitioning share, so both see the same split.
struct Binner {
    glm::vec3 lo, scale;
    int bins;
    Binner(const Aabb& centroids, int nbins) : lo(centroids.lo), bins(nbins) {
        glm::vec3 e = centroids.extent();
        for (int a = 0; a < 3; ++a) scale[a] = e[a] > 0.0f ? nbins / e[a] : 0.0f;
    }
    int bin(const glm::vec3& c, int axis) const {
        return std::clamp(static_cast<int>((c[axis] - lo[axis]) * scale[axis]), 0, bins - 1);
    }
    glm::ivec3 bins3(const glm::vec3& c) const {
        return glm::clamp(glm::ivec3((c - lo) * scale), glm::ivec3(0), glm::ivec3(bins - 1));
    }
};

struct Task {
    uint32_t node, begin, end;
    Aabb box, centroids;  // of the primitives' boxes and of their doubled centroids
    int depth;
};

class Build {
public:
    Build(const TriangleSoup& soup, const SahBuilder::Config& config) : config_(config) {
        config_.bins = std::clamp(config_.bins, 2, kMaxBins);
        config_.max_leaf_size = std::max(config_.max_leaf_size, 1);
        const size_t n = soup.size();
        refs_.resize(n);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                Aabb b = soup.triangles[i].bounds();
                refs_[i] = PrimRef(b, static_cast<uint32_t>(i));
            }
        });
        nodes_.resize(n > 0 ? 2 * n - 1 : 1);
        next_node_ = 1;
    }

    Bvh run() {
        Bvh bvh;
        if (!refs_.empty()) {
            struct Bounds { Aabb box, centroids; };
            Bounds all = tbb::parallel_reduce(
                tbb::blocked_range<size_t>(0, refs_.size(), 8192), Bounds{},
                [&](const tbb::blocked_range<size_t>& r, Bounds b) {
                    for (size_t i = r.begin(); i != r.end(); ++i) {
                        b.box.lo = glm::min(b.box.lo, glm::vec3(refs_[i].lo));
                        b.box.hi = glm::max(b.box.hi, glm::vec3(refs_[i].hi));
                        b.centroids.grow(refs_[i].center2());
                    }
                    return b;
                },
                [](Bounds a, const Bounds& b) {
                    a.box.grow(b.box);
                    a.centroids.grow(b.centroids);
                    return a;
                });
            node(Task{0, 0, static_cast<uint32_t>(refs_.size()), all.box, all.centroids, 0});
        }
        nodes_.resize(next_node_);
        bvh.nodes = std::move(nodes_);
        bvh.prim_indices.resize(refs_.size());
        for (size_t i = 0; i < refs_.size(); ++i) bvh.prim_indices[i] = refs_[i].id();
        return bvh;
    }

private:
    struct Split {
        int axis = -1;
        int bin = 0;             // left side holds bins [0, bin]...
        int bins = 0;            // ...of this many
        float cost = 0.0f;       // area-weighted: C_trav*A + C_tri*(A_L*N_L + A_R*N_R)
        Bin left, right;
    };

    void bin_range(AxisBins& bins, const Binner& binner, uint32_t begin, uint32_t end) const {
        for (uint32_t i = begin; i < end; ++i) {
            const PrimRef& p = refs_[i];
            const glm::vec3 c = p.center2();
            const glm::ivec3 k = binner.bins3(c);
            for (int a = 0; a < 3; ++a) bins.b[a][k[a]].add(p.lo, p.hi);
        }
    }

    // Bins per axis: the configured count, fewer for small nodes, where a
    // bin per two primitives already resolves every distinct split.
    int bins_for(uint32_t n) const { return std::clamp(static_cast<int>(n / 2), 2, config_.bins); }

    Split best_split(const Task& t) const {
        const int nb = bins_for(t.end - t.begin);
        const Binner binner(t.centroids, nb);
        AxisBins bins;
        bins.clear(nb);
        if (t.end - t.begin >= kParallelBinning) {
            AxisBins empty;
            empty.clear(nb);
            bins = tbb::parallel_reduce(
                tbb::blocked_range<uint32_t>(t.begin, t.end, 4096), empty,
                [&](const tbb::blocked_range<uint32_t>& r, AxisBins b) {
                    bin_range(b, binner, r.begin(), r.end());
                    return b;
                },
                [nb](AxisBins a, const AxisBins& b) {
                    for (int axis = 0; axis < 3; ++axis)
                        for (int k = 0; k < nb; ++k) a.b[axis][k].merge(b.b[axis][k]);
                    return a;
                });
        } else {
            bin_range(bins, binner, t.begin, t.end);
        }
        // Sweep each axis from the right storing only the cost share, then from
        // the left evaluating every boundary; the chosen split's two boxes are
        // merged from its bins afterwards.
        Split best;
        const float area = t.box.area();
        float right_cost[kMaxBins];
        uint32_t right_count[kMaxBins];
        for (int axis = 0; axis < 3; ++axis) {
            if (binner.scale[axis] == 0.0f) continue;  // all centroids on one plane: no split on this axis
            const Bin* b = bins.b[axis];
            Bin acc;
            acc.clear();
            for (int k = nb - 1; k > 0; --k) {
                acc.merge(b[k]);
                right_cost[k] = acc.area() * acc.count;
                right_count[k] = acc.count;
            }
            acc.clear();
            for (int k = 0; k < nb - 1; ++k) {
                acc.merge(b[k]);
                if (acc.count == 0 || right_count[k + 1] == 0) continue;
                const float cost = config_.traversal_cost * area +
                                   config_.triangle_cost * (acc.area() * acc.count + right_cost[k + 1]);
                if (best.axis < 0 || cost < best.cost) {
                    best.axis = axis;
                    best.bin = k;
                    best.cost = cost;
                }
            }
        }
        if (best.axis >= 0) {
            best.bins = nb;
            best.left.clear();
            best.right.clear();
            for (int k = 0; k < nb; ++k) (k <= best.bin ? best.left : best.right).merge(bins.b[best.axis][k]);
        }
        return best;
    }

    void make_leaf(const Task& t) {
        BvhNode& n = nodes_[t.node];
        n.box = t.box;
        n.first = t.begin;
        n.count = t.end - t.begin;
    }

    // Splits at the middle after ordering by centroid on the longest centroid
    // axis (ties by id, so identical centroids still split): the fallback where
    // SAH cannot or must not decide. Returns the children's tasks' bounds.
    uint32_t median_split(const Task& t, Aabb& lbox, Aabb& lcen, Aabb& rbox, Aabb& rcen) {
        const int axis = t.centroids.longest_axis();
        const uint32_t mid = t.begin + (t.end - t.begin) / 2;
        std::nth_element(refs_.begin() + t.begin, refs_.begin() + mid, refs_.begin() + t.end,
                         [axis](const PrimRef& a, const PrimRef& b) {
                             float ca = a.center2()[axis], cb = b.center2()[axis];
                             return ca < cb || (ca == cb && a.id() < b.id());
                         });
        bounds(t.begin, mid, lbox, lcen);
        bounds(mid, t.end, rbox, rcen);
        return mid;
    }

    void bounds(uint32_t begin, uint32_t end, Aabb& box, Aabb& centroids) const {
        for (uint32_t i = begin; i < end; ++i) {
            box.lo = glm::min(box.lo, glm::vec3(refs_[i].lo));
            box.hi = glm::max(box.hi, glm::vec3(refs_[i].hi));
            centroids.grow(refs_[i].center2());
        }
    }

    void node(const Task& t) {
        const uint32_t n = t.end - t.begin;
        const bool fits = n <= static_cast<uint32_t>(config_.max_leaf_size);
        if (n <= 1) return make_leaf(t);

        uint32_t mid;
        Aabb lbox, lcen, rbox, rcen;
        if (t.depth >= config_.max_depth) {
            if (fits) return make_leaf(t);
            mid = median_split(t, lbox, lcen, rbox, rcen);
        } else {
            const Split split = best_split(t);
            const float leaf_cost = config_.triangle_cost * n * t.box.area();
            if (fits && (split.axis < 0 || split.cost >= leaf_cost)) return make_leaf(t);
            if (split.axis < 0) {
                mid = median_split(t, lbox, lcen, rbox, rcen);  // identical centroids, too many for one leaf
            } else {
                const Binner binner(t.centroids, split.bins);
                const int axis = split.axis, last = split.bin;
                // Hoare partition; the children's centroid bounds are gathered on
                // the way (their boxes came from the bins).
                uint32_t i = t.begin, j = t.end;
                for (;;) {
                    while (i < j && binner.bin(refs_[i].center2(), axis) <= last) lcen.grow(refs_[i++].center2());
                    while (i < j && binner.bin(refs_[j - 1].center2(), axis) > last) rcen.grow(refs_[--j].center2());
                    if (i >= j) break;
                    std::swap(refs_[i], refs_[j - 1]);
                }
                mid = i;
                lbox = split.left.box();
                rbox = split.right.box();
            }
        }
        const uint32_t left = next_node_.fetch_add(2);
        BvhNode& self = nodes_[t.node];
        self.box = t.box;
        self.first = left;
        self.count = 0;
        const Task a{left, t.begin, mid, lbox, lcen, t.depth + 1};
        const Task b{left + 1, mid, t.end, rbox, rcen, t.depth + 1};
        if (n >= kParallelChildren) {
            tbb::parallel_invoke([&] { node(a); }, [&] { node(b); });
        } else {
            node(a);
            node(b);
        }
    }

    SahBuilder::Config config_;
    LargeVector<PrimRef> refs_;
    LargeVector<BvhNode> nodes_;
    std::atomic<uint32_t> next_node_{1};
};

}  // namespace

Bvh SahBuilder::build(const TriangleSoup& soup, const Config& config) {
    return Build(soup, config).run();
}

}  // namespace canopy
