// Binned SAH BVH builder, after I. Wald, "On fast Construction of SAH-based
// Bounding Volume Hierarchies", IEEE Symposium on Interactive Ray Tracing 2007.
//
// Top-down: at each node the centroids are binned along every axis with a
// non-zero centroid extent, the SAH cost of every bin boundary is swept in both
// directions, and the cheapest split is taken unless a leaf is cheaper (and the
// node fits in a leaf). Costs are compared multiplied by the node's area rather
// than divided by it, so flat or point-like nodes (area 0) need no special case.
#include "accel/sah_builder.h"

#include <algorithm>
#include <numeric>

namespace canopy {
namespace {

struct Bin {
    Aabb box;
    uint32_t count = 0;
};

class Build {
public:
    Build(const TriangleSoup& soup, const SahBuilder::Config& config) : config_(config) {
        const size_t n = soup.size();
        boxes_.resize(n);
        centers_.resize(n);
        for (size_t i = 0; i < n; ++i) {
            boxes_[i] = soup.triangles[i].bounds();
            centers_[i] = boxes_[i].center();
        }
        bvh_.prim_indices.resize(n);
        std::iota(bvh_.prim_indices.begin(), bvh_.prim_indices.end(), 0u);
        bvh_.nodes.reserve(n > 0 ? 2 * n : 1);
        bvh_.nodes.emplace_back();
    }

    Bvh run() {
        node(0, 0, static_cast<uint32_t>(bvh_.prim_indices.size()), 0);
        return std::move(bvh_);
    }

private:
    struct Split {
        int axis = -1;
        int bin = 0;            // left side holds bins [0, bin]
        float cost = 0.0f;      // area-weighted: C_trav*A + C_tri*(A_L*N_L + A_R*N_R)
    };

    int bin_of(float c, float lo, float scale) const {
        int b = static_cast<int>((c - lo) * scale);
        return std::clamp(b, 0, config_.bins - 1);
    }

    Split best_split(uint32_t begin, uint32_t end, const Aabb& centroids, float area) const {
        Split best;
        const int nb = config_.bins;
        std::vector<Bin> bins(nb);
        std::vector<float> right_cost(nb);
        for (int axis = 0; axis < 3; ++axis) {
            const float lo = centroids.lo[axis], extent = centroids.hi[axis] - lo;
            if (!(extent > 0.0f)) continue;  // all centroids on one plane: no split on this axis
            const float scale = nb / extent;
            std::fill(bins.begin(), bins.end(), Bin{});
            for (uint32_t i = begin; i < end; ++i) {
                uint32_t p = bvh_.prim_indices[i];
                Bin& b = bins[bin_of(centers_[p][axis], lo, scale)];
                b.box.grow(boxes_[p]);
                ++b.count;
            }
            // Right-to-left sweep: cost share of everything right of boundary k.
            Aabb acc;
            uint32_t count = 0;
            for (int k = nb - 1; k > 0; --k) {
                acc.grow(bins[k].box);
                count += bins[k].count;
                right_cost[k] = count ? acc.area() * count : -1.0f;
            }
            acc = Aabb{};
            count = 0;
            for (int k = 0; k < nb - 1; ++k) {
                acc.grow(bins[k].box);
                count += bins[k].count;
                if (count == 0 || right_cost[k + 1] < 0.0f) continue;  // one side empty
                float cost = config_.traversal_cost * area +
                             config_.triangle_cost * (acc.area() * count + right_cost[k + 1]);
                if (best.axis < 0 || cost < best.cost) best = Split{axis, k, cost};
            }
        }
        return best;
    }

    void make_leaf(uint32_t index, uint32_t begin, uint32_t end) {
        bvh_.nodes[index].first = begin;
        bvh_.nodes[index].count = end - begin;
    }

    // Splits [begin, end) at its middle after ordering by centroid on the
    // longest centroid axis; the fallback when SAH cannot or must not decide.
    uint32_t median_split(uint32_t begin, uint32_t end, const Aabb& centroids) {
        const int axis = centroids.longest_axis();
        const uint32_t mid = begin + (end - begin) / 2;
        auto* p = bvh_.prim_indices.data();
        std::nth_element(p + begin, p + mid, p + end, [&](uint32_t a, uint32_t b) {
            float ca = centers_[a][axis], cb = centers_[b][axis];
            return ca < cb || (ca == cb && a < b);  // ties broken by id: identical centroids still split
        });
        return mid;
    }

    void node(uint32_t index, uint32_t begin, uint32_t end, int depth) {
        Aabb box, centroids;
        for (uint32_t i = begin; i < end; ++i) {
            box.grow(boxes_[bvh_.prim_indices[i]]);
            centroids.grow(centers_[bvh_.prim_indices[i]]);
        }
        bvh_.nodes[index].box = box;
        const uint32_t n = end - begin;
        const bool fits = n <= static_cast<uint32_t>(config_.max_leaf_size);
        if (n <= 1) return make_leaf(index, begin, end);

        uint32_t mid;
        if (depth >= config_.max_depth) {
            if (fits) return make_leaf(index, begin, end);
            mid = median_split(begin, end, centroids);
        } else {
            const float area = box.area();
            Split split = best_split(begin, end, centroids, area);
            const float leaf_cost = config_.triangle_cost * n * area;
            if (fits && (split.axis < 0 || split.cost >= leaf_cost)) return make_leaf(index, begin, end);
            if (split.axis < 0) {
                mid = median_split(begin, end, centroids);  // identical centroids, too many for one leaf
            } else {
                const float lo = centroids.lo[split.axis];
                const float scale = config_.bins / (centroids.hi[split.axis] - lo);
                auto* p = bvh_.prim_indices.data();
                mid = static_cast<uint32_t>(
                    std::partition(p + begin, p + end,
                                   [&](uint32_t t) { return bin_of(centers_[t][split.axis], lo, scale) <= split.bin; }) -
                    p);
            }
        }
        const uint32_t left = static_cast<uint32_t>(bvh_.nodes.size());
        bvh_.nodes.emplace_back();
        bvh_.nodes.emplace_back();
        bvh_.nodes[index].first = left;
        bvh_.nodes[index].count = 0;
        node(left, begin, mid, depth + 1);
        node(left + 1, mid, end, depth + 1);
    }

    const SahBuilder::Config& config_;
    std::vector<Aabb> boxes_;
    std::vector<glm::vec3> centers_;
    Bvh bvh_;
};

}  // namespace

Bvh SahBuilder::build(const TriangleSoup& soup, const Config& config) {
    return Build(soup, config).run();
}

}  // namespace canopy
