// The LBVH builder's trees are well formed, are the Karras radix tree over the
// Morton order before collapsing, stay within the traversal stack on
// adversarial input, and the CPU reference traversal of their flattened form
// returns exactly the brute-force closest hit.
#include <algorithm>
#include <bit>
#include <cstring>
#include <functional>
#include <iostream>
#include <numeric>

#include <tbb/parallel_for.h>

#include <glm/gtc/matrix_transform.hpp>

#include "accel/bvh/bvh_traversal.h"
#include "accel/lbvh/lbvh_builder.h"
#include "accel/sah/sah_builder.h"
#include "accel/bvh/bvh_stats.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "bvh_support.h"
#include "test_support.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "accel/structure.h"

namespace canopy {
namespace {

using test::Agreement;

// The builder's leaf-size limit: 1 without collapsing.
test::BvhShape check_well_formed(const Bvh& bvh, const TriangleSoup& soup, const LbvhBuilder::Config& config) {
    return test::check_well_formed(bvh, soup, config.collapse_leaves ? uint32_t(config.max_leaf_size) : 1u);
}

// The reference Morton code, bit by bit, with the quantisation the builder
// documents: bbox centres, 2^21 cells per axis over the centres' bounds.
std::vector<uint64_t> reference_morton(const TriangleSoup& soup) {
    Aabb cb;
    for (const Triangle& t : soup.triangles) cb.grow(t.bounds().center());
    std::vector<uint64_t> codes;
    for (const Triangle& t : soup.triangles) {
        const glm::vec3 c = t.bounds().center();
        uint32_t q[3];
        for (int a = 0; a < 3; ++a) {
            const float extent = cb.hi[a] - cb.lo[a];
            const float scale = extent > 0.0f ? 2097152.0f / extent : 0.0f;
            const float f = (c[a] - cb.lo[a]) * scale;
            q[a] = f >= 2097151.0f ? 2097151u : uint32_t(std::max(f, 0.0f));
        }
        uint64_t code = 0;
        for (int b = 20; b >= 0; --b)
            for (int a = 0; a < 3; ++a) code = code << 1 | ((q[a] >> b) & 1u);
        codes.push_back(code);
    }
    return codes;
}

// Leaves' triangles, left to right.
std::vector<uint32_t> in_order(const Bvh& bvh) {
    std::vector<uint32_t> out, stack{0};
    while (!stack.empty()) {
        const BvhNode& n = bvh.nodes[stack.back()];
        stack.pop_back();
        if (n.is_leaf()) {
            for (uint32_t i = n.first; i < n.first + n.count; ++i) out.push_back(bvh.prim_indices[i]);
        } else {
            stack.push_back(n.first + 1);
            stack.push_back(n.first);
        }
    }
    return out;
}

// The brute-force answer and the traversal's must be the same hit: the same
// triangle test runs in both, so t must match bit for bit, and the id may
// differ only where two triangles give that very t.
Agreement check_against_brute_force(const TriangleSoup& soup, const std::vector<Ray>& rays,
                                    const LbvhBuilder::Config& config = {}) {
    const Bvh bvh = LbvhBuilder::build(soup, config);
    check_well_formed(bvh, soup, config);
    const FlatBvh flat = flatten_child_bounds(bvh, soup);
    EXPECT_LE(flat.depth, int(gl::kStackSize));
    return test::expect_matches_brute_force(soup, rays, [&](const Ray& r) { return trace_cpu(flat, r); });
}

// Triangles 0, 1, 2, ... at x = 1, 1.01, 1.01^2, ...: the centroids' x spans
// 17 orders of magnitude.
TriangleSoup geometric_progression(int count, float factor) {
    TriangleSoup soup;
    float x = 1.0f;
    for (int i = 0; i < count; ++i, x *= factor) soup.add(glm::vec3(x, 0, 0), glm::vec3(x, 1, 0), glm::vec3(x, 0, 1), 0);
    return soup;
}

// One Morton code bit per level: triangles centred (bbox centre) at 2^k on
// each axis, k = 0..20, each 2^k / 4 wide across its axis, with the grid fixed
// to lo = 0 and extent 2^21 (cell size 1), so their codes are 1, 2, 4, ...,
// 2^62. The radix tree peels one of them per level above a cluster of
// `cluster` small triangles at code 0: about 63 + log2(cluster) levels.
TriangleSoup one_bit_per_level(int cluster) {
    TriangleSoup soup;
    // A triangle in the plane `axis` = c[axis], its bounds centred on c.
    auto centred = [&](glm::vec3 c, int axis, float s) {
        const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        glm::vec3 v[3] = {c, c, c};
        v[0][a1] -= s, v[0][a2] -= s;
        v[1][a1] += s, v[1][a2] -= s;
        v[2][a2] += s;
        soup.add(v[0], v[1], v[2], 0);
    };
    centred(glm::vec3(0), 2, 0.05f);                  // lo = 0 on every axis
    centred(glm::vec3(2097152.0f), 2, 262144.0f);     // hi = 2^21 on every axis
    // Not too small: the triangle test is ill-conditioned for triangles below
    // about 1e-7 of their distance from the ray origin (false hits), and the
    // brute force would be no reference.
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<float> u(0.1f, 0.9f);
    for (int i = 0; i < cluster; ++i) centred(glm::vec3(u(rng), u(rng), u(rng)), i % 3, 0.05f);
    for (int k = 0; k <= 20; ++k) {
        const float p = std::ldexp(1.0f, k);
        for (int axis = 0; axis < 3; ++axis) {
            glm::vec3 c(0.0f);
            c[axis] = p;
            centred(c, axis, p / 8);
        }
    }
    return soup;
}

TEST(LbvhBuilder, WellFormedOnRandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 1, 0);
    for (int leaf : {1, 4, 8, 16}) {
        LbvhBuilder::Config config;
        config.max_leaf_size = leaf;
        Bvh bvh = LbvhBuilder::build(soup, config);
        test::BvhShape s = check_well_formed(bvh, soup, config);
        EXPECT_EQ(s.leaves, s.interior + 1);
        EXPECT_LE(flatten_child_bounds(bvh, soup).depth, int(gl::kStackSize));
    }
    LbvhBuilder::Config raw;
    raw.collapse_leaves = false;
    test::BvhShape s = check_well_formed(LbvhBuilder::build(soup, raw), soup, raw);
    EXPECT_EQ(s.leaves, soup.size());
}

TEST(LbvhBuilder, RadixTreeHasNLeavesInMortonOrder) {
    // Before collapsing, the tree is Karras's: n leaves, n - 1 internal nodes,
    // and the leaves left to right are the triangles sorted by (code, id).
    for (size_t n : {2, 3, 5, 17, 100, 1000, 5000}) {
        TriangleSoup soup;
        add_random_soup(soup, Aabb{glm::vec3(-1, 0, 3), glm::vec3(2, 0.5f, 4)}, n, 0.1f, 7 + n, 0);
        // A few exact copies: identical codes, broken by id.
        for (size_t i = 0; i < n / 4; ++i) {
            const Triangle t = soup.triangles[(i * 7) % n];
            soup.add(t.v[0], t.v[1], t.v[2], 0);
        }
        LbvhBuilder::Config config;
        config.collapse_leaves = false;
        const Bvh bvh = LbvhBuilder::build(soup, config);
        test::BvhShape s = check_well_formed(bvh, soup, config);
        EXPECT_EQ(s.leaves, soup.size()) << n;
        EXPECT_EQ(s.interior, soup.size() - 1) << n;
        EXPECT_EQ(bvh.nodes.size(), 2 * soup.size() - 1) << n;

        const std::vector<uint64_t> codes = reference_morton(soup);
        std::vector<uint32_t> expected(soup.size());
        std::iota(expected.begin(), expected.end(), 0u);
        std::stable_sort(expected.begin(), expected.end(), [&](uint32_t a, uint32_t b) { return codes[a] < codes[b]; });
        EXPECT_EQ(in_order(bvh), expected) << n;
        EXPECT_EQ(std::vector<uint32_t>(bvh.prim_indices.begin(), bvh.prim_indices.end()), expected) << n;
    }
}

TEST(LbvhBuilder, RadixTreeIsTheBinaryRadixTreeOfTheSortedKeys) {
    // Every interior node of the uncollapsed tree covers a contiguous range of
    // sorted positions and splits it where the sorted keys (code, position)
    // first differ: at the one neighbour pair of the range with the shortest
    // common prefix. The builder finds ranges and splits by scanning prefix
    // bytes for ranges of up to 64 pairs and by Karras's searches above, so
    // the soups give both: random triangles, exact copies (equal codes) and
    // clusters of a few hundred triangles in cells far below 1/2^21 of the
    // box (long runs of equal codes under long shared prefixes).
    std::mt19937_64 rng(123);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    for (int variant = 0; variant < 3; ++variant) {
        TriangleSoup soup;
        add_random_soup(soup, Aabb{glm::vec3(-1, 0, 3), glm::vec3(2, 0.5f, 4)}, 3000, 0.05f, 17 + variant, 0);
        if (variant >= 1) {
            for (size_t i = 0; i < 1500; ++i) {
                const Triangle t = soup.triangles[(i * 13) % 3000];
                soup.add(t.v[0], t.v[1], t.v[2], 0);
            }
        }
        if (variant == 2) {
            for (int c = 0; c < 6; ++c) {
                const glm::vec3 centre(unit(rng) * 3 - 1, unit(rng) * 0.5f, 3 + unit(rng));
                for (int i = 0; i < 300; ++i) {
                    auto near = [&] { return centre + 1e-8f * glm::vec3(unit(rng), unit(rng), unit(rng)); };
                    soup.add(near(), near(), near(), 0);
                }
            }
        }
        const std::vector<uint64_t> codes = reference_morton(soup);
        std::vector<uint32_t> sorted(soup.size());
        std::iota(sorted.begin(), sorted.end(), 0u);
        std::stable_sort(sorted.begin(), sorted.end(), [&](uint32_t a, uint32_t b) { return codes[a] < codes[b]; });
        // The common prefix of sorted keys k and k + 1.
        auto prefix = [&](uint32_t k) {
            const uint64_t x = codes[sorted[k]] ^ codes[sorted[k + 1]];
            return x ? std::countl_zero(x) : 64 + std::countl_zero(k ^ (k + 1));
        };

        LbvhBuilder::Config config;
        config.collapse_leaves = false;
        config.max_depth = 100000;  // the tree as built, however deep
        const Bvh bvh = LbvhBuilder::build(soup, config);
        check_well_formed(bvh, soup, config);
        ASSERT_EQ(std::vector<uint32_t>(bvh.prim_indices.begin(), bvh.prim_indices.end()), sorted) << variant;
        size_t checked = 0, long_ranges = 0;
        // The sorted range [first, last] of node i, checking its split.
        std::function<std::pair<uint32_t, uint32_t>(uint32_t)> range = [&](uint32_t i) -> std::pair<uint32_t, uint32_t> {
            const BvhNode& node = bvh.nodes[i];
            if (node.is_leaf()) return {node.first, node.first + node.count - 1};
            const auto l = range(node.first), r = range(node.first + 1);
            EXPECT_EQ(l.second + 1, r.first) << variant << " node " << i;
            uint32_t best = l.first;
            int fewest = 1000, ties = 0;
            for (uint32_t k = l.first; k < r.second; ++k) {
                const int p = prefix(k);
                if (p < fewest) {
                    fewest = p;
                    best = k;
                    ties = 0;
                } else if (p == fewest) {
                    ++ties;
                }
            }
            EXPECT_EQ(ties, 0) << "keys are unique, so the shortest prefix is";
            EXPECT_EQ(l.second, best) << variant << " node " << i << " over [" << l.first << ", " << r.second << "]";
            ++checked;
            long_ranges += r.second - l.first > 64;
            return {l.first, r.second};
        };
        const auto all = range(0);
        EXPECT_EQ(all.first, 0u);
        EXPECT_EQ(all.second, soup.size() - 1);
        EXPECT_EQ(checked, soup.size() - 1);
        EXPECT_GT(long_ranges, 20u) << "the searches for long ranges must run too";
    }
}

TEST(LbvhBuilder, CodesSharingTheirHighBitsSortByTheirLowBits) {
    // The sort orders the high bits of the codes (10 per axis) over the whole
    // array and then each run of codes sharing them where it lies: short runs
    // by insertion, long ones by a radix sort of their own, runs straddling
    // the parallel ranges. Clusters far smaller than 1/1024 of the centroid
    // box give such runs (5 to 200 triangles, in random order; some exact
    // copies), and 40,000 triangles give the top sort several chunks.
    TriangleSoup soup;
    std::mt19937_64 rng(91);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::uniform_int_distribution<int> size(5, 200);
    struct Tri {
        glm::vec3 a, b, c;
    };
    std::vector<Tri> tris;
    while (tris.size() < 40000) {
        const glm::vec3 centre(unit(rng), unit(rng), unit(rng));
        const int count = size(rng);
        for (int i = 0; i < count; ++i) {
            auto near = [&] { return centre + 1e-5f * glm::vec3(unit(rng), unit(rng), unit(rng)); };
            const Tri t{near(), near(), near()};
            tris.push_back(t);
            if (i % 9 == 0) tris.push_back(t);
        }
    }
    std::shuffle(tris.begin(), tris.end(), rng);
    for (const Tri& t : tris) soup.add(t.a, t.b, t.c, 0);
    soup.add(glm::vec3(-1.0f), glm::vec3(-1.0f), glm::vec3(-1.0f), 0);  // the centroid box: [-1, 2]^3
    soup.add(glm::vec3(2.0f), glm::vec3(2.0f), glm::vec3(2.0f), 0);

    const std::vector<uint64_t> codes = reference_morton(soup);
    std::vector<uint32_t> expected(soup.size());
    std::iota(expected.begin(), expected.end(), 0u);
    std::stable_sort(expected.begin(), expected.end(), [&](uint32_t a, uint32_t b) { return codes[a] < codes[b]; });
    size_t shared = 0;
    for (size_t i = 1; i < expected.size(); ++i) shared += codes[expected[i]] >> 33 == codes[expected[i - 1]] >> 33;
    EXPECT_GT(shared, soup.size() / 2) << "the clusters must share their high bits";

    LbvhBuilder::Config config;
    config.collapse_leaves = false;
    const Bvh bvh = LbvhBuilder::build(soup, config);
    check_well_formed(bvh, soup, config);
    EXPECT_EQ(std::vector<uint32_t>(bvh.prim_indices.begin(), bvh.prim_indices.end()), expected);
    EXPECT_EQ(in_order(bvh), expected);
}

TEST(LbvhBuilder, RadixTreeSplitsAtTheHighestDifferingBit) {
    // Point-like triangles on the x axis at cells 0, 1, 2^20, 2^20 + 1 and 2^21 - 1
    // (the last one fixes the grid: cell size 1; x is the top bit of each
    // triple): the root separates {0, 1} from the others.
    TriangleSoup soup;
    for (float x : {0.0f, 1.0f, 1048576.0f, 1048577.0f, 2097152.0f})
        soup.add(glm::vec3(x, 0, 0), glm::vec3(x, 0, 0), glm::vec3(x, 0, 0), 0);
    LbvhBuilder::Config config;
    config.collapse_leaves = false;
    const Bvh bvh = LbvhBuilder::build(soup, config);
    check_well_formed(bvh, soup, config);
    const BvhNode& root = bvh.nodes[0];
    ASSERT_FALSE(root.is_leaf());
    EXPECT_EQ(bvh.nodes[root.first].box.hi.x, 1.0f);
    EXPECT_EQ(bvh.nodes[root.first + 1].box.lo.x, 1048576.0f);
}

TEST(LbvhBuilder, CollapsingLowersTheSahCost) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 3, 0);
    LbvhBuilder::Config raw;
    raw.collapse_leaves = false;
    LbvhBuilder::Config config;
    // By the builder's own cost model (its C_trav is not 1: lbvh_builder.h).
    const auto model_cost = [&](const Bvh& b) { return sah_cost(b, config.traversal_cost, config.triangle_cost); };
    const double raw_cost = model_cost(LbvhBuilder::build(soup, raw));
    const Bvh bvh = LbvhBuilder::build(soup, config);
    const double cost = model_cost(bvh);
    EXPECT_LT(cost, raw_cost);
    // Where an interior node holds few enough triangles for a leaf, keeping it
    // must have been cheaper than the leaf (the builder's own rule, area-weighted).
    size_t checked = 0;
    std::function<std::pair<double, uint32_t>(uint32_t)> cost_of = [&](uint32_t i) -> std::pair<double, uint32_t> {
        const BvhNode& n = bvh.nodes[i];
        const double area = n.box.area();
        if (n.is_leaf()) return {config.triangle_cost * n.count * area, n.count};
        auto [cl, nl] = cost_of(n.first);
        auto [cr, nr] = cost_of(n.first + 1);
        const double split = config.traversal_cost * area + cl + cr;
        if (nl + nr <= uint32_t(config.max_leaf_size)) {
            ++checked;
            EXPECT_LT(split, config.triangle_cost * (nl + nr) * area * (1 + 1e-5)) << "node " << i;
        }
        return {split, nl + nr};
    };
    cost_of(0);
    EXPECT_GT(checked, 10u);
    size_t multi = 0;
    for (const BvhNode& n : bvh.nodes) multi += n.is_leaf() && n.count > 1;
    EXPECT_GT(multi, 100u);
    // With expensive traversal, leaves grow; with expensive triangles, they shrink.
    LbvhBuilder::Config cheap_tri = config, dear_tri = config;
    cheap_tri.traversal_cost = 4.0f;
    dear_tri.triangle_cost = 4.0f;
    auto mean_leaf = [&](const Bvh& b) {
        size_t leaves = 0;
        for (const BvhNode& n : b.nodes) leaves += n.is_leaf();
        return double(soup.size()) / leaves;
    };
    EXPECT_GT(mean_leaf(LbvhBuilder::build(soup, cheap_tri)), mean_leaf(bvh));
    EXPECT_LT(mean_leaf(LbvhBuilder::build(soup, dear_tri)), mean_leaf(bvh));
}

TEST(LbvhBuilder, EmptyAndSingleTriangle) {
    TriangleSoup empty;
    const Bvh e = LbvhBuilder::build(empty);
    ASSERT_EQ(e.nodes.size(), 1u);
    EXPECT_TRUE(e.prim_indices.empty());
    EXPECT_EQ(flatten_child_bounds(e, empty).nodes.size(), 1u);

    TriangleSoup soup;
    soup.add(glm::vec3(0, 0, 0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    const FlatBvh flat = flatten_child_bounds(LbvhBuilder::build(soup), soup);
    ASSERT_EQ(flat.nodes.size(), 1u);
    const Hit h = trace_cpu(flat, make_ray(glm::vec3(0.25f, 0.25f, 1), glm::vec3(0, 0, -1)));
    ASSERT_TRUE(is_hit(h));
    EXPECT_EQ(h.triangle, 0u);
    EXPECT_FLOAT_EQ(h.t, 1.0f);
}

TEST(LbvhBuilder, DepthStaysWithinTheStackForGeometricProgression) {
    const TriangleSoup soup = geometric_progression(4000, 1.01f);
    for (bool collapse : {true, false}) {
        LbvhBuilder::Config config;
        config.collapse_leaves = collapse;
        const Bvh bvh = LbvhBuilder::build(soup, config);
        EXPECT_LE(check_well_formed(bvh, soup, config).depth, int(gl::kStackSize));
        EXPECT_LE(flatten_child_bounds(bvh, soup).depth, int(gl::kStackSize));
        // Rays from a triangle's plane along the row, forward and back, to the
        // neighbours: along the axis anywhere, slightly slanted where the row
        // is dense. (Rays from far off would be ill-conditioned for these unit
        // triangles at up to 10^17: the triangle test itself gives false hits
        // there, and the brute force would be no reference.)
        std::mt19937_64 rng(5);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        std::uniform_int_distribution<size_t> pick(0, soup.size() - 1), near(0, 460);  // 1.01^460 < 100
        std::vector<Ray> rays;
        for (int i = 0; i < 20000; ++i) {
            const bool slanted = i % 4 == 0;
            const float x = soup.triangles[slanted ? near(rng) : pick(rng)].v[0].x;
            const glm::vec3 o(x, 0.4f * u(rng), 0.4f * u(rng));
            const glm::vec3 d(i % 2 ? 1.0f : -1.0f, slanted ? 1e-3f * u(rng) : 0.0f, slanted ? 1e-3f * u(rng) : 0.0f);
            rays.push_back(make_ray(o, d));
        }
        Agreement a = check_against_brute_force(soup, rays, config);
        EXPECT_GT(a.hits, 10000u) << a.summary();
    }
}

TEST(LbvhBuilder, GpuLayoutEmittedDirectlyIsTheFlattenedTree) {
    // build_flat emits the GPU layout without the canonical tree; it must be
    // what flattening that tree gives, byte for byte: every node (both
    // children's boxes, indices and counts), every triangle, the depth. On
    // every path of the emission: trees as built, collapsed or not, with
    // subtrees too deep rebuilt balanced, with an SAH-built top, a root that
    // is one leaf.
    std::vector<std::pair<std::string, TriangleSoup>> soups;
    {
        TriangleSoup random;
        add_random_soup(random, Aabb{glm::vec3(-1, 0, 3), glm::vec3(2, 0.5f, 4)}, 4000, 0.05f, 5, 0);
        for (size_t i = 0; i < 500; ++i) {
            const Triangle t = random.triangles[(i * 11) % 4000];
            random.add(t.v[0], t.v[1], t.v[2], 0);
        }
        soups.emplace_back("random with copies", std::move(random));
    }
    soups.emplace_back("one code bit per level", one_bit_per_level(300));
    soups.emplace_back("geometric progression", geometric_progression(400, 1.1f));
    {
        TriangleSoup few;  // three overlapping triangles: one leaf is cheapest
        for (int i = 0; i < 3; ++i) few.add(glm::vec3(0, 0, 0.01f * i), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
        soups.emplace_back("one leaf", std::move(few));
    }
    {
        TriangleSoup two;
        two.add(glm::vec3(0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
        two.add(glm::vec3(5, 0, 0), glm::vec3(6, 0, 0), glm::vec3(5, 1, 0), 0);
        soups.emplace_back("two", std::move(two));
    }
    std::vector<std::pair<std::string, LbvhBuilder::Config>> configs(6);
    configs[0].first = "default";
    configs[1].first = "no collapsing";
    configs[1].second.collapse_leaves = false;
    configs[2].first = "max depth 20";
    configs[2].second.max_depth = 20;
    configs[3].first = "SAH top 16";
    configs[3].second.sah_top_cluster = 16;
    configs[4].first = "SAH top 64, leaves of 4";
    configs[4].second.sah_top_cluster = 64;
    configs[4].second.max_leaf_size = 4;
    configs[5].first = "no collapsing, max depth 24";
    configs[5].second.collapse_leaves = false;
    configs[5].second.max_depth = 24;
    size_t leaf_roots = 0, balanced = 0;
    for (const auto& [soup_name, soup] : soups) {
        for (const auto& [config_name, config] : configs) {
            SCOPED_TRACE(soup_name + ", " + config_name);
            Bvh bvh;
            FlatBvh both;
            LbvhBuilder::build_both(soup, config, bvh, both);
            check_well_formed(bvh, soup, config);
            const FlatBvh expected = flatten_child_bounds(bvh, soup);
            const FlatBvh direct = LbvhBuilder::build_flat(soup, config);
            for (const FlatBvh* got : {static_cast<const FlatBvh*>(&both), static_cast<const FlatBvh*>(&direct)}) {
                EXPECT_EQ(got->depth, expected.depth);
                ASSERT_EQ(got->nodes.size(), expected.nodes.size());
                ASSERT_EQ(got->triangles.size(), expected.triangles.size());
                size_t bad_nodes = 0, bad_triangles = 0;
                for (size_t i = 0; i < expected.nodes.size(); ++i)
                    bad_nodes += std::memcmp(&got->nodes[i], &expected.nodes[i], sizeof(gl::GpuBvhNode)) != 0;
                for (size_t i = 0; i < expected.triangles.size(); ++i)
                    bad_triangles += std::memcmp(&got->triangles[i], &expected.triangles[i], sizeof(gl::GpuTriangle)) != 0;
                EXPECT_EQ(bad_nodes, 0u);
                EXPECT_EQ(bad_triangles, 0u);
            }
            leaf_roots += bvh.nodes[0].is_leaf();
            // A balanced part shows as a subtree deeper than the config allows unrebuilt.
            LbvhBuilder::Config unlimited = config;
            unlimited.max_depth = 100000;
            balanced += expected.depth < check_well_formed(LbvhBuilder::build(soup, unlimited), soup, unlimited).depth;
        }
    }
    EXPECT_GT(leaf_roots, 0u) << "a root that is one leaf must be among the cases";
    EXPECT_GT(balanced, 3u) << "trees with balanced rebuilds must be among the cases";
}

TEST(LbvhBuilder, DeepMortonTreesAreRebuiltWithinTheStack) {
    const TriangleSoup soup = one_bit_per_level(1000);
    for (bool collapse : {true, false}) {
        LbvhBuilder::Config config;
        config.collapse_leaves = collapse;
        // Unlimited, the radix tree is as deep as the input makes it...
        LbvhBuilder::Config unlimited = config;
        unlimited.max_depth = 1000;
        const test::BvhShape raw = check_well_formed(LbvhBuilder::build(soup, unlimited), soup, unlimited);
        EXPECT_GT(raw.depth, 70);
        // ...limited (the default), no deeper than the traversal stack.
        const Bvh bvh = LbvhBuilder::build(soup, config);
        const test::BvhShape s = check_well_formed(bvh, soup, config);
        EXPECT_LE(s.depth, int(gl::kStackSize));
        EXPECT_EQ(s.leaves, s.interior + 1);
        if (!collapse) {
            EXPECT_EQ(s.leaves, soup.size());
        }
        // A tighter limit holds too.
        LbvhBuilder::Config tight = config;
        tight.max_depth = 30;
        EXPECT_LE(check_well_formed(LbvhBuilder::build(soup, tight), soup, tight).depth, 30);

        // Rays from around the cluster, and rays at the triangles at 2^0..2^14
        // from about their own size away.
        std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(-0.5f), glm::vec3(1.5f)}, 50000, 22);
        std::mt19937_64 rng(23);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        std::uniform_int_distribution<size_t> pick(soup.size() - 63, soup.size() - 63 + 3 * 15 - 1);  // p <= 2^14
        for (int i = 0; i < 50000; ++i) {
            const Triangle& t = soup.triangles[pick(rng)];
            float a = u(rng), b = u(rng);
            if (a + b > 1.0f) a = 1.0f - a, b = 1.0f - b;
            const glm::vec3 target = t.v[0] + a * (t.v[1] - t.v[0]) + b * (t.v[2] - t.v[0]);
            const glm::vec3 o = target + test::random_unit(rng) * glm::length(t.v[1] - t.v[0]) * (0.5f + u(rng));
            rays.push_back(make_ray(o, target - o));
        }
        Agreement a = check_against_brute_force(soup, rays, config);
        EXPECT_GT(a.hits, 1000u) << a.summary();
    }
}

TEST(LbvhCpuTraversal, MatchesBruteForceFromInsideTheScene) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 2500, 0.1f, 31, 0);
    LbvhBuilder::Config config;
    config.max_leaf_size = 4;
    Agreement a = check_against_brute_force(
        soup, test::rays_from_inside(Aabb{glm::vec3(-0.9f), glm::vec3(0.9f)}, 100000, 32), config);
    EXPECT_GT(a.hits, 30000u) << a.summary();
}

TEST(LbvhCpuTraversal, MatchesBruteForceOnCoplanarTriangles) {
    // Every triangle in the plane y = 0.5: zero centroid extent on y (no
    // division by zero), every box flat.
    TriangleSoup soup;
    std::mt19937_64 rng(41);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < 2000; ++i) {
        glm::vec3 a(u(rng), 0.5f, u(rng));
        soup.add(a, a + glm::vec3(0.02f * u(rng), 0, 0), a + glm::vec3(0, 0, 0.02f * u(rng)), 0);
    }
    std::vector<Ray> rays;
    for (int i = 0; i < 100000; ++i) {
        glm::vec3 o(1.2f * u(rng) - 0.1f, i % 2 ? 1.5f : -0.5f, 1.2f * u(rng) - 0.1f);
        glm::vec3 target(u(rng), 0.5f, u(rng));
        rays.push_back(i % 5 == 0 ? make_ray(o, test::random_unit(rng)) : make_ray(o, target - o));
    }
    Agreement a = check_against_brute_force(soup, rays);
    EXPECT_GT(a.hits, 5000u) << a.summary();
}

TEST(LbvhCpuTraversal, MatchesBruteForceOnDuplicateTriangles) {
    // 2000 copies of one triangle (one Morton code, split by id only), next to
    // 800 random ones and 200 copies of a point-like triangle.
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(0), glm::vec3(1)}, 800, 0.05f, 51, 0);
    for (int i = 0; i < 2000; ++i) soup.add(glm::vec3(2, 2, 0), glm::vec3(3, 2, 0), glm::vec3(2, 3, 0), 0);
    for (int i = 0; i < 200; ++i) soup.add(glm::vec3(0.5f), glm::vec3(0.5f), glm::vec3(0.5f), 0);  // points
    const Bvh bvh = LbvhBuilder::build(soup);
    EXPECT_LE(check_well_formed(bvh, soup, LbvhBuilder::Config{}).depth, 30);  // ties split in half
    const Hit h =
        trace_cpu(flatten_child_bounds(bvh, soup), make_ray(glm::vec3(2.2f, 2.2f, 1.0f), glm::vec3(0, 0, -1)));
    ASSERT_TRUE(is_hit(h));
    EXPECT_GE(h.triangle, 800u);
    EXPECT_LT(h.triangle, 2800u);
    EXPECT_FLOAT_EQ(h.t, 1.0f);

    std::mt19937_64 rng(52);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<Ray> rays = test::mixed_rays(soup, 50000, 53);
    for (int i = 0; i < 50000; ++i)
        rays.push_back(make_ray(glm::vec3(3.2f * u(rng), 3.2f * u(rng), 0.5f), glm::vec3(0.1f * u(rng), 0.1f * u(rng), -1)));
    Agreement a = check_against_brute_force(soup, rays);
    EXPECT_GT(a.hits, 20000u) << a.summary();
}

TEST(LbvhCpuTraversal, MatchesBruteForceOnGridPlanes) {
    // Unit quads on the planes x, y, z = 0..6 of [0, 6]^3: triangles and boxes
    // exactly on integer grid planes, many centroids on shared coordinates, and
    // closed unit cells (every ray from inside hits).
    TriangleSoup soup;
    for (int axis = 0; axis < 3; ++axis) {
        const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        for (int p = 0; p <= 6; ++p)
            for (int i = 0; i < 6; ++i)
                for (int j = 0; j < 6; ++j) {
                    glm::vec3 c[4];
                    for (int k = 0; k < 4; ++k) {
                        c[k][axis] = float(p);
                        c[k][a1] = float(i + (k == 1 || k == 2));
                        c[k][a2] = float(j + (k >= 2));
                    }
                    add_quad(soup, c[0], c[1], c[2], c[3], 0);
                }
    }
    std::mt19937_64 rng(61);
    std::uniform_int_distribution<int> cell(0, 5);
    std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(0.001f), glm::vec3(5.999f)}, 50000, 62);
    // Axis-parallel rays from cell centres: zero direction components, hits
    // exactly on the grid planes.
    for (int i = 0; i < 25000; ++i) {
        glm::vec3 o(cell(rng) + 0.5f, cell(rng) + 0.5f, cell(rng) + 0.5f), d(0.0f);
        d[i % 3] = (i / 3) % 2 ? 1.0f : -1.0f;
        rays.push_back(make_ray(o, d));
    }
    const size_t closed = rays.size();
    const std::vector<Ray> mixed = test::mixed_rays(soup, 25000, 63);
    rays.insert(rays.end(), mixed.begin(), mixed.end());
    Agreement a = check_against_brute_force(soup, rays);
    EXPECT_GE(a.hits, closed) << a.summary();
}

// --- The SAH-built top (Config::sah_top_cluster). ---

TEST(LbvhSahTop, WellFormedAndExactOnEveryKindOfSoup) {
    // The top rebuilt by SAH over the Morton subtrees: every triangle in one
    // leaf, boxes exact (check_well_formed), the closest hit of the brute
    // force on random, clustered, duplicate and coplanar soups; an SAH cost
    // never above the plain Morton tree's, and below it on the random soup.
    struct Case {
        const char* name;
        TriangleSoup soup;
        bool lower_cost;
    };
    std::vector<Case> cases;
    {
        Case c{"random", {}, true};
        add_random_soup(c.soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 4000, 0.1f, 81, 0);
        cases.push_back(std::move(c));
    }
    {
        Case c{"clusters in a big box", {}, false};
        add_random_soup(c.soup, Aabb{glm::vec3(-0.01f), glm::vec3(0.01f)}, 1500, 0.002f, 82, 0);
        add_random_soup(c.soup, Aabb{glm::vec3(-10), glm::vec3(10)}, 1500, 0.5f, 83, 0);
        cases.push_back(std::move(c));
    }
    {
        Case c{"duplicates", {}, false};
        add_random_soup(c.soup, Aabb{glm::vec3(0), glm::vec3(1)}, 800, 0.05f, 84, 0);
        for (int i = 0; i < 2000; ++i) c.soup.add(glm::vec3(2, 2, 0), glm::vec3(3, 2, 0), glm::vec3(2, 3, 0), 0);
        cases.push_back(std::move(c));
    }
    {
        Case c{"coplanar", {}, false};
        std::mt19937_64 rng(85);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        for (int i = 0; i < 2000; ++i) {
            const glm::vec3 a(u(rng), 0.5f, u(rng));
            c.soup.add(a, a + glm::vec3(0.02f * u(rng), 0, 0), a + glm::vec3(0, 0, 0.02f * u(rng)), 0);
        }
        cases.push_back(std::move(c));
    }
    for (int cluster : {4, 64}) {
        for (const Case& c : cases) {
            SCOPED_TRACE(std::string(c.name) + ", clusters of " + std::to_string(cluster));
            LbvhBuilder::Config config;
            config.sah_top_cluster = cluster;
            const Bvh top = LbvhBuilder::build(c.soup, config);
            check_well_formed(top, c.soup, config);
            // Never higher (the top is kept only where it is lower); lower
            // on the random soup, whose Morton top splits at arbitrary planes.
            const double plain = sah_cost(LbvhBuilder::build(c.soup));
            EXPECT_LE(sah_cost(top), plain);
            if (c.lower_cost) {
                EXPECT_LT(sah_cost(top), plain);
            }
            std::vector<Ray> rays = test::mixed_rays(c.soup, 20000, 86);
            const std::vector<Ray> inside = test::rays_from_inside(c.soup.bounds(), 20000, 87);
            rays.insert(rays.end(), inside.begin(), inside.end());
            Agreement a = check_against_brute_force(c.soup, rays, config);
            EXPECT_GT(a.hits, 4000u) << a.summary();
        }
    }
}

TEST(LbvhSahTop, DeepMortonTreesStayWithinTheStack) {
    // 63 + log2(1000) Morton levels: with the SAH top or without it (where
    // the top would leave a cluster too deep), within the traversal stack.
    const TriangleSoup soup = one_bit_per_level(1000);
    for (int cluster : {4, 64, 4096}) {
        LbvhBuilder::Config config;
        config.sah_top_cluster = cluster;
        const Bvh bvh = LbvhBuilder::build(soup, config);
        EXPECT_LE(check_well_formed(bvh, soup, config).depth, int(gl::kStackSize)) << cluster;
        EXPECT_LE(flatten_child_bounds(bvh, soup).depth, int(gl::kStackSize)) << cluster;
    }
}

TEST(LbvhBuilder, SharedModelMatchesTheSahBvh) {
    const std::filesystem::path file = test::shared_scenes() / "stanford_bunny.glb";
    if (!std::filesystem::exists(file)) GTEST_SKIP() << "shared scenes not found: " << file << " is absent";
    const Scene scene = load_gltf(file);
    const TriangleSoup& soup = scene.soup;
    LbvhBuilder::Config config;
    const Bvh lbvh = LbvhBuilder::build(soup, config);
    const test::BvhShape s = check_well_formed(lbvh, soup, config);
    EXPECT_LE(s.depth, int(gl::kStackSize));
    const Bvh sah = SahBuilder::build(soup);
    const double lbvh_cost = sah_cost(lbvh), sah_cost_ = sah_cost(sah);
    std::cout << soup.size() << " triangles: SAH cost LBVH " << lbvh_cost << ", SahBuilder " << sah_cost_
              << ", depth " << s.depth << "\n";
    EXPECT_LT(lbvh_cost, 1.6 * sah_cost_);  // a Morton tree is worse than binned SAH, but not by much
    // The SAH-built top brings it closer.
    LbvhBuilder::Config top_config;
    top_config.sah_top_cluster = 32;
    const Bvh top = LbvhBuilder::build(soup, top_config);
    check_well_formed(top, soup, top_config);
    const double top_cost = sah_cost(top);
    std::cout << "with the SAH top over clusters of 32: " << top_cost << "\n";
    EXPECT_LT(top_cost, lbvh_cost);
    EXPECT_GE(top_cost, 0.9 * sah_cost_);

    const FlatBvh flat_l = flatten_child_bounds(lbvh, soup), flat_s = flatten_child_bounds(sah, soup);
    const std::vector<Ray> rays = test::mixed_rays(soup, 100000, 71);
    Agreement a = test::expect_traversals_agree(
        rays, [&](const Ray& r) { return trace_cpu(flat_s, r); },
        [&](const Ray& r) { return trace_cpu(flat_l, r); });
    EXPECT_GT(a.hits, 40000u) << a.summary();
    const FlatBvh flat_t = flatten_child_bounds(top, soup);
    Agreement at = test::expect_traversals_agree(
        rays, [&](const Ray& r) { return trace_cpu(flat_s, r); },
        [&](const Ray& r) { return trace_cpu(flat_t, r); });
    EXPECT_GT(at.hits, 40000u) << at.summary();
}

// The LBVH with its SAH-built top (--lbvh-sah-top): on lavapipe the hits of
// its CPU reference on every ray and Embree's by the usual rule, on a
// generated teapot in a stadium and, where present, the toy car.
TEST(LbvhSahTopOnTheGpu, MatchesItsCpuReferenceAndEmbree) {
    gpu::Context ctx(gpu::ContextOptions{-1, true});
    struct Case {
        std::string name;
        TriangleSoup soup;
        std::vector<Ray> rays;
    };
    std::vector<Case> cases(1);
    cases[0].name = "teapot in a stadium";
    add_box(cases[0].soup, glm::scale(glm::translate(glm::mat4(1.0f), glm::vec3(-5000)), glm::vec3(10000)), 0);
    add_uv_sphere(cases[0].soup, glm::vec3(0), 1.0f, 128, 64, 1);
    cases[0].rays = test::rays_from_inside(Aabb{glm::vec3(-3), glm::vec3(3)}, 60000, 69);
    const std::filesystem::path car = test::shared_scenes() / "toy_car.glb";
    if (std::filesystem::exists(car)) {
        TriangleSoup soup = load_gltf(car).soup;
        std::vector<Ray> rays = test::mixed_rays(soup, 60000, 70);
        cases.push_back({"toy car", std::move(soup), std::move(rays)});
    } else {
        std::printf("[ lbvh sah top ] %s is absent: the generated soup only\n", car.string().c_str());
    }
    Params options;
    options.set("--lbvh-sah-top", 32);
    for (const auto& [name, soup, rays] : cases) {
        GpuTracer gpu(ctx, soup, structure_type("lbvh"), options);
        // The top was rebuilt (it is kept only where it lowers the SAH cost).
        ASSERT_TRUE(gpu.structure().stats.sah_cost.has_value());
        EXPECT_LT(*gpu.structure().stats.sah_cost, *build_structure(soup, "lbvh").stats.sah_cost) << name;
        const std::vector<Hit> g = gpu.trace(rays), c = CpuTracer(gpu.structure()).trace(rays);
        const std::vector<Hit> e = EmbreeTracer(soup).trace(rays);
        const test::Agreement vs_cpu = test::compare_hits(rays, c, g, 0.0);
        EXPECT_EQ(vs_cpu.hit_miss_differ + vs_cpu.id_differ_not_tie + vs_cpu.t_differ, 0u) << name << ": " << vs_cpu.summary();
        const test::Agreement vs_embree = test::compare_hits(rays, e, g, 1e-5, &soup, true);
        EXPECT_GE(vs_embree.hit_miss_agreement(), 0.9999) << name << ": " << vs_embree.summary();
        // The bench's rule: the two triangle tests round differently on a
        // few slivers and grazing rays (the car's mixed rays: 2 in 60,000,
        // the same with the plain LBVH); the walk itself is checked exactly
        // against the CPU reference above.
        EXPECT_LE(vs_embree.id_differ_not_tie + vs_embree.t_differ, rays.size() / 1000) << name << ": " << vs_embree.summary();
        EXPECT_GT(vs_embree.hits, 10000u) << name;
    }
    EXPECT_EQ(ctx.validation_messages(), 0u) << (ctx.messages().empty() ? "" : ctx.messages()[0]);
}

}  // namespace
}  // namespace canopy
