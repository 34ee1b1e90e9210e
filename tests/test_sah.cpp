// The SAH builder's trees are well formed, and the CPU reference traversal of
// their flattened form returns exactly the brute-force closest hit.
#include <algorithm>
#include <cstring>

#include <tbb/parallel_for.h>

#include "accel/bvh/bvh_traversal.h"
#include "accel/sah/sah_builder.h"
#include "accel/bvh/bvh_stats.h"
#include <glm/gtc/matrix_transform.hpp>

#include "scene/generators.h"
#include "bvh_support.h"
#include "test_support.h"

namespace canopy {
namespace {

using test::Agreement;

// The brute-force answer and the traversal's must be the same hit: the same
// triangle test runs in both, so t must match bit for bit, and the id may
// differ only where two triangles give that very t.
Agreement check_against_brute_force(const TriangleSoup& soup, const std::vector<Ray>& rays) {
    const FlatBvh flat = flatten_child_bounds(SahBuilder::build(soup), soup);
    return test::expect_matches_brute_force(soup, rays, [&](const Ray& r) { return trace_cpu(flat, r); });
}

TEST(SahBuilder, WellFormedOnRandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 1, 0);
    for (int leaf : {1, 4, 8}) {
        SahBuilder::Config config;
        config.max_leaf_size = leaf;
        Bvh bvh = SahBuilder::build(soup, config);
        test::check_well_formed(bvh, soup, uint32_t(config.max_leaf_size));
        EXPECT_LE(flatten_child_bounds(bvh, soup).depth, int(gl::kStackSize));
    }
}

// The cost model's C_trav (--traversal-cost): dearer node visits make fewer,
// larger leaves; each tree is well formed, costs least by its own model, and
// traverses to the brute-force hits.
TEST(SahBuilder, TraversalCostTradesNodesForTriangles) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 3, 0);
    SahBuilder::Config cheap, dear;
    cheap.traversal_cost = 1.0f;
    dear.traversal_cost = 3.0f;
    const Bvh a = SahBuilder::build(soup, cheap), b = SahBuilder::build(soup, dear);
    test::check_well_formed(a, soup, uint32_t(cheap.max_leaf_size));
    test::check_well_formed(b, soup, uint32_t(dear.max_leaf_size));
    const auto leaves = [](const Bvh& bvh) {
        return std::count_if(bvh.nodes.begin(), bvh.nodes.end(), [](const BvhNode& n) { return n.is_leaf(); });
    };
    EXPECT_LT(leaves(b) * 3, leaves(a) * 2) << leaves(b) << " leaves against " << leaves(a);
    EXPECT_LT(sah_cost(a, 1.0, 1.0), sah_cost(b, 1.0, 1.0));
    EXPECT_LT(sah_cost(b, 3.0, 1.0), sah_cost(a, 3.0, 1.0));
    const FlatBvh flat = flatten_child_bounds(b, soup);
    test::expect_matches_brute_force(soup, test::mixed_rays(soup, 20000, 4),
                                     [&](const Ray& r) { return trace_cpu(flat, r); });
}

TEST(SahBuilder, SahPrefersSplitsThatSeparateClusters) {
    // Two far-apart clusters: the root's split must put each cluster on its own
    // side, which only a working cost sweep does.
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(0), glm::vec3(1)}, 500, 0.01f, 2, 0);
    add_random_soup(soup, Aabb{glm::vec3(100, 0, 0), glm::vec3(101, 1, 1)}, 100, 0.01f, 3, 0);
    Bvh bvh = SahBuilder::build(soup);
    const BvhNode& root = bvh.nodes[0];
    ASSERT_FALSE(root.is_leaf());
    const Aabb& l = bvh.nodes[root.first].box;
    const Aabb& r = bvh.nodes[root.first + 1].box;
    EXPECT_TRUE((l.hi.x < 2 && r.lo.x > 99) || (r.hi.x < 2 && l.lo.x > 99));
}

TEST(SahBuilder, FlatBoundsAndIdenticalCentroids) {
    // All triangles in the plane z = 0 (flat node boxes), plus 300 copies of one
    // triangle (identical centroids: no SAH split exists, the median must cut).
    TriangleSoup soup;
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < 2000; ++i) {
        glm::vec3 a(u(rng), u(rng), 0.0f);
        soup.add(a, a + glm::vec3(0.01f, 0.0f, 0.0f), a + glm::vec3(0.0f, 0.01f, 0.0f), 0);
    }
    for (int i = 0; i < 300; ++i) soup.add(glm::vec3(2, 2, 0), glm::vec3(3, 2, 0), glm::vec3(2, 3, 0), 0);
    SahBuilder::Config config;
    Bvh bvh = SahBuilder::build(soup, config);
    test::check_well_formed(bvh, soup, uint32_t(config.max_leaf_size));
    const FlatBvh flat = flatten_child_bounds(bvh, soup);
    EXPECT_LE(flat.depth, int(gl::kStackSize));

    // A ray down onto the stack of copies hits one of them at t = 1.
    const Hit h = trace_cpu(flat, make_ray(glm::vec3(2.2f, 2.2f, 1.0f), glm::vec3(0, 0, -1)));
    ASSERT_TRUE(is_hit(h));
    EXPECT_GE(h.triangle, 2000u);
    EXPECT_FLOAT_EQ(h.t, 1.0f);

    std::vector<Ray> rays;
    for (int i = 0; i < 20000; ++i)
        rays.push_back(make_ray(glm::vec3(3.2f * u(rng), 3.2f * u(rng), 0.5f), glm::vec3(0.1f * u(rng), 0.1f * u(rng), -1)));
    Agreement a = check_against_brute_force(soup, rays);
    EXPECT_GT(a.hits, 1000u);
}

TEST(SahBuilder, DepthStaysWithinTheStackForDegenerateInput) {
    // A geometric progression of sizes drives SAH to peel one triangle per
    // level; the depth limit must still bound the tree.
    TriangleSoup soup;
    float x = 1.0f;
    for (int i = 0; i < 4000; ++i, x *= 1.01f) soup.add(glm::vec3(x, 0, 0), glm::vec3(x, 1, 0), glm::vec3(x, 0, 1), 0);
    const FlatBvh flat = flatten_child_bounds(SahBuilder::build(soup), soup);
    EXPECT_LE(flat.depth, int(gl::kStackSize));
}

// Triangles under a subtree, counted by walking it.
uint32_t subtree_count(const Bvh& bvh, uint32_t node) {
    const BvhNode& n = bvh.nodes[node];
    return n.is_leaf() ? n.count : subtree_count(bvh, n.first) + subtree_count(bvh, n.first + 1);
}

TEST(SahBuilder, SmallNodesTakeTheBestSplitOfEveryAxisOrder) {
    // A node of at most 16 triangles is split by a full sweep: its children's
    // cost must be the least over every boundary of the triangles ordered by
    // centroid on each axis, found here by sorting and trying them all.
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<float> pos(-5.0f, 5.0f), size(0.01f, 2.0f);
    int trees = 0;
    for (int n = 2; n <= 16; ++n)
        for (int rep = 0; rep < 20; ++rep) {
            TriangleSoup soup;
            for (int i = 0; i < n; ++i) {
                const glm::vec3 a(pos(rng), pos(rng), pos(rng));
                soup.add(a, a + glm::vec3(size(rng), 0, 0), a + glm::vec3(0, size(rng), size(rng)), 0);
            }
            SahBuilder::Config config;
            config.max_leaf_size = 1;  // the root must split
            const Bvh bvh = SahBuilder::build(soup, config);
            test::check_well_formed(bvh, soup, 1);
            const BvhNode& root = bvh.nodes[0];
            ASSERT_FALSE(root.is_leaf());
            const double got = double(bvh.nodes[root.first].box.area()) * subtree_count(bvh, root.first) +
                               double(bvh.nodes[root.first + 1].box.area()) * subtree_count(bvh, root.first + 1);
            double best = 1e300;
            for (int axis = 0; axis < 3; ++axis) {
                std::vector<Aabb> boxes;
                for (const Triangle& t : soup.triangles) boxes.push_back(t.bounds());
                std::sort(boxes.begin(), boxes.end(), [axis](const Aabb& a, const Aabb& b) {
                    return a.lo[axis] + a.hi[axis] < b.lo[axis] + b.hi[axis];
                });
                for (int k = 1; k < n; ++k) {
                    Aabb l, r;
                    for (int i = 0; i < k; ++i) l.grow(boxes[i]);
                    for (int i = k; i < n; ++i) r.grow(boxes[i]);
                    best = std::min(best, double(l.area()) * k + double(r.area()) * (n - k));
                }
            }
            EXPECT_NEAR(got, best, 1e-5 * best) << n << " triangles, draw " << rep;
            ++trees;
        }
    EXPECT_EQ(trees, 15 * 20);
}

TEST(SahBuilder, SmallNodeOfIdenticalTrianglesSplits) {
    // Copies share one centroid: the sweep must still cut them (there is no
    // better split, but a node over the leaf size may not stay a leaf).
    for (int n : {2, 9, 16}) {
        TriangleSoup soup;
        for (int i = 0; i < n; ++i) soup.add(glm::vec3(-1, -2, -3), glm::vec3(1, -2, -3), glm::vec3(-1, 2, -3), 0);
        SahBuilder::Config config;
        config.max_leaf_size = 1;
        const Bvh bvh = SahBuilder::build(soup, config);
        test::check_well_formed(bvh, soup, 1);
    }
}

TEST(SahBuilder, SingleTriangleIsARootLeaf) {
    TriangleSoup soup;
    soup.add(glm::vec3(0, 0, 0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    const FlatBvh flat = flatten_child_bounds(SahBuilder::build(soup), soup);
    ASSERT_EQ(flat.nodes.size(), 1u);
    EXPECT_EQ(flat.nodes[0].right_index, gl::kInvalidChild);
    const Hit h = trace_cpu(flat, make_ray(glm::vec3(0.25f, 0.25f, 1), glm::vec3(0, 0, -1)));
    ASSERT_TRUE(is_hit(h));
    EXPECT_EQ(h.triangle, 0u);
    EXPECT_FLOAT_EQ(h.t, 1.0f);
    EXPECT_FLOAT_EQ(h.u, 0.25f);
    EXPECT_FLOAT_EQ(h.v, 0.25f);
    EXPECT_FALSE(is_hit(trace_cpu(flat, make_ray(glm::vec3(0.25f, 0.25f, 1), glm::vec3(0, 0, 1)))));
}

}  // namespace
}  // namespace canopy
