// The kd-tree's own suite (src/accel/kdtree/): the perfect-split clipping,
// the tree's shape for both split methods, and its CPU walk against brute
// force on the scenes that make a space-splitting structure stumble:
// triangles lying in split planes, rays along them, rays from inside,
// straddling triangles referenced by many leaves, thousands of coincident
// triangles that reach the maximum depth.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <random>

#include <glm/glm.hpp>

#include "accel/brute_force.h"
#include "accel/kdtree/kd_builder.h"
#include "accel/kdtree/kdtree.h"
#include "accel/structure.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "test_support.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"

namespace canopy {
namespace {

TEST(KdClip, BoundsAreThoseOfThePartInsideTheCell) {
    Triangle t;
    t.v[0] = glm::vec3(0, 0, 0);
    t.v[1] = glm::vec3(4, 0, 0);
    t.v[2] = glm::vec3(0, 4, 2);
    // The part in [1, 2] x [1, 2] x [-1, 3]: z = y / 2 on the triangle, so z in [0.5, 1].
    const Aabb b = clipped_bounds(t, Aabb{glm::vec3(1, 1, -1), glm::vec3(2, 2, 3)});
    EXPECT_EQ(b.lo, glm::vec3(1.0f, 1.0f, 0.5f));
    EXPECT_EQ(b.hi, glm::vec3(2.0f, 2.0f, 1.0f));
    // Its bounding box overlaps [3, 4] x [3, 4], the triangle does not.
    EXPECT_TRUE(clipped_bounds(t, Aabb{glm::vec3(3, 3, -1), glm::vec3(4, 4, 3)}).empty());
    // A triangle lying in a cell's face is flat along that axis.
    Triangle flat;
    flat.v[0] = glm::vec3(0, 0, 1);
    flat.v[1] = glm::vec3(1, 0, 1);
    flat.v[2] = glm::vec3(0, 1, 1);
    const Aabb f = clipped_bounds(flat, Aabb{glm::vec3(0, 0, 0), glm::vec3(1, 1, 1)});
    EXPECT_EQ(f.lo.z, 1.0f);
    EXPECT_EQ(f.hi.z, 1.0f);
}

struct Shape {
    size_t leaves = 0, empty_leaves = 0, refs = 0;
};

// Every index in range, every leaf's triangles overlapping its cell, every
// triangle referenced, depth within the limit; returns leaf counts.
Shape check_well_formed(const KdTree& tree, const TriangleSoup& soup, int max_depth) {
    Shape shape;
    std::vector<bool> referenced(soup.size(), false);
    struct Item {
        uint32_t node;
        Aabb cell;
        int depth;
    };
    std::vector<Item> todo{{0, tree.bounds, 0}};
    size_t visited = 0;
    while (!todo.empty()) {
        const Item it = todo.back();
        todo.pop_back();
        ++visited;
        EXPECT_LT(it.node, tree.node_count());
        if (it.node >= tree.node_count()) break;
        EXPECT_LE(it.depth, max_depth);
        if (tree.is_leaf(it.node)) {
            ++shape.leaves;
            const uint32_t count = tree.ref_count(it.node), first = tree.first_ref(it.node);
            shape.empty_leaves += count == 0;
            EXPECT_LE(size_t(first) + count, tree.refs.size());
            for (uint32_t i = first; i < first + count && i < tree.refs.size(); ++i) {
                const uint32_t id = tree.refs[i];
                EXPECT_LT(id, soup.size());
                if (id >= soup.size()) continue;
                referenced[id] = true;
                ++shape.refs;
                const Aabb b = soup.triangles[id].bounds();
                for (int a = 0; a < 3; ++a)
                    EXPECT_TRUE(b.lo[a] <= it.cell.hi[a] && b.hi[a] >= it.cell.lo[a]) << "triangle " << id;
            }
            continue;
        }
        const int a = int(tree.axis(it.node));
        const float p = tree.split(it.node);
        EXPECT_TRUE(p >= it.cell.lo[a] && p <= it.cell.hi[a]) << "split outside its cell";
        EXPECT_EQ(tree.above(it.node) > it.node + 1, true);
        Aabb lo = it.cell, hi = it.cell;
        lo.hi[a] = p;
        hi.lo[a] = p;
        todo.push_back({it.node + 1, lo, it.depth + 1});
        todo.push_back({tree.above(it.node), hi, it.depth + 1});
    }
    EXPECT_EQ(visited, tree.node_count()) << "nodes unreachable from the root";
    for (size_t i = 0; i < soup.size(); ++i) EXPECT_TRUE(referenced[i]) << "triangle " << i << " in no leaf";
    return shape;
}

class KdTreeTest : public ::testing::TestWithParam<KdBuilder::Split> {
protected:
    KdBuilder::Config config() const {
        KdBuilder::Config c;
        c.split = GetParam();
        if (c.split == KdBuilder::Split::Median) c.leaf_size = 4;
        return c;
    }
    KdTree build(const TriangleSoup& soup) const { return KdBuilder::build(soup, config()); }

    // Closest hits bit for bit those of brute force, and any-hit finds a hit
    // exactly where brute force does, a real one.
    test::Agreement check(const TriangleSoup& soup, const std::vector<Ray>& rays, const char* what) {
        const KdTree tree = build(soup);
        const int max_depth = int(std::lround(8.0 + 1.3 * std::log2(double(soup.size()))));
        const Shape shape = check_well_formed(tree, soup, max_depth);
        std::printf("[ kd %s, %s ] %zu triangles: %zu nodes, %zu leaves (%zu empty), depth %d, %.2f references "
                    "per triangle\n",
                    GetParam() == KdBuilder::Split::Sah ? "sah" : "median", what, soup.size(), tree.node_count(),
                    shape.leaves, shape.empty_leaves, tree.depth, double(shape.refs) / double(soup.size()));
        size_t any_wrong = 0;
        for (size_t i = 0; i < rays.size(); i += 7) {
            const Hit b = trace_closest_brute_force(soup, rays[i]);
            const Hit a = trace_cpu(tree, rays[i], Query::Any, nullptr, Accuracy{});
            any_wrong += is_hit(a) != is_hit(b);
        }
        EXPECT_EQ(any_wrong, 0u) << "any-hit and brute force disagree on hit or miss";
        return test::expect_matches_brute_force(
            soup, rays, [&](const Ray& r) { return trace_cpu(tree, r, Query::Closest, nullptr, Accuracy{}); });
    }
};

TEST_P(KdTreeTest, MatchesBruteForceOnRandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 3000, 0.1f, 31, 0);
    const test::Agreement a = check(soup, test::mixed_rays(soup, 30000, 32), "random soup");
    EXPECT_GT(a.hits, 10000u) << a.summary();
}

TEST_P(KdTreeTest, RaysFromInsideAClosedSphereAllHit) {
    TriangleSoup soup;
    add_uv_sphere(soup, glm::vec3(0.3f, -0.2f, 0.1f), 1.0f, 48, 24, 0);
    const std::vector<Ray> inside =
        test::rays_from_inside(Aabb{glm::vec3(0.0f, -0.5f, -0.2f), glm::vec3(0.6f, 0.1f, 0.4f)}, 30000, 33);
    const test::Agreement a = check(soup, inside, "inside a sphere");
    EXPECT_EQ(a.hits, inside.size()) << a.summary();
}

// Unit-lattice faces: every triangle lies in a candidate plane, and rays run
// along the lattice lines, in the split planes.
TEST_P(KdTreeTest, MatchesBruteForceOnTrianglesAndRaysInSplitPlanes) {
    const TriangleSoup soup = test::lattice_faces(800, 34);
    std::vector<Ray> rays = test::mixed_rays(soup, 20000, 35);
    test::add_lattice_line_rays(rays, 10000, 36, true);
    const test::Agreement a = check(soup, rays, "lattice");
    EXPECT_GT(a.hits, 10000u) << a.summary();
}

// 3,000 copies of one triangle among 1,000 others: no plane separates the
// copies, so the build stops at the maximum depth (or where no split pays).
TEST_P(KdTreeTest, CoincidentTrianglesEndInOneLeaf) {
    const TriangleSoup soup = test::with_duplicates(1000, 3000, 37);
    const KdTree tree = build(soup);
    uint32_t largest = 0;
    for (uint32_t n = 0; n < tree.node_count(); ++n)
        if (tree.is_leaf(n)) largest = std::max(largest, tree.ref_count(n));
    EXPECT_GE(largest, 3000u) << "the copies should share a leaf";
    const test::Agreement a = check(soup, test::mixed_rays(soup, 20000, 38), "duplicates");
    EXPECT_GT(a.hits, 5000u) << a.summary();
}

// A large triangle across the whole scene among small ones is referenced by
// many leaves, and still hit at its one right t.
TEST_P(KdTreeTest, StraddlingTriangleReferencedByManyLeaves) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 2000, 0.05f, 39, 0);
    soup.add(glm::vec3(-1.2f, -1.2f, -0.3f), glm::vec3(1.3f, -1.1f, 0.2f), glm::vec3(0.1f, 1.4f, 0.05f), 0);
    const uint32_t big = uint32_t(soup.size() - 1);
    const KdTree tree = build(soup);
    size_t leaves = 0;
    for (uint32_t i = 0; i < tree.refs.size(); ++i) leaves += tree.refs[i] == big;
    EXPECT_GT(leaves, 10u) << "the straddling triangle should be referenced by many leaves";
    const test::Agreement a = check(soup, test::mixed_rays(soup, 20000, 40), "straddling");
    EXPECT_GT(a.hits, 5000u) << a.summary();
}

TEST_P(KdTreeTest, RaysFromInsideAndOutsideTheScene) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 2000, 0.1f, 41, 0);
    std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(-0.9f), glm::vec3(0.9f)}, 10000, 42);
    std::mt19937_64 rng(43);
    for (int i = 0; i < 10000; ++i) {
        const glm::vec3 o = 20.0f * test::random_unit(rng);
        rays.push_back(make_ray(o, test::random_in(rng, Aabb{glm::vec3(-1), glm::vec3(1)}) - o));
    }
    const test::Agreement a = check(soup, rays, "inside and outside");
    EXPECT_GT(a.hits, 5000u) << a.summary();
}

// A real model against Embree, the rule of the GPU tracers' tests.
TEST_P(KdTreeTest, SharedModelMatchesEmbree) {
    const std::filesystem::path file = test::shared_scenes() / "stanford_bunny.glb";
    if (!std::filesystem::exists(file)) GTEST_SKIP() << "shared scene " << file << " is absent";
    const Scene scene = load_gltf(file);
    const auto start = std::chrono::steady_clock::now();
    const KdTree tree = build(scene.soup);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const std::vector<Ray> rays = test::mixed_rays(scene.soup, 40000, 45);
    EmbreeTracer embree(scene.soup);
    const std::vector<Hit> reference = embree.trace(rays);
    std::vector<Hit> got(rays.size());
    TraversalCounts counts;
    for (size_t i = 0; i < rays.size(); ++i) got[i] = trace_cpu(tree, rays[i], Query::Closest, &counts, Accuracy{});
    const test::Agreement a = test::compare_hits(rays, reference, got, 1e-5, &scene.soup, true);
    std::printf("[ kd %s, bunny ] %zu triangles built in %.0f ms, %zu nodes, depth %d; %.1f nodes and %.1f triangles "
                "per ray; vs Embree: %s\n",
                GetParam() == KdBuilder::Split::Sah ? "sah" : "median", scene.soup.size(), ms, tree.node_count(),
                tree.depth, double(counts.nodes) / double(rays.size()), double(counts.triangles) / double(rays.size()),
                a.summary().c_str());
    EXPECT_GE(a.hit_miss_agreement(), 0.9999) << a.summary();
    EXPECT_EQ(a.id_differ_not_tie, 0u) << a.summary();
    EXPECT_EQ(a.t_differ, 0u) << a.summary();
    EXPECT_GT(a.hits, 10000u) << a.summary();
}

INSTANTIATE_TEST_SUITE_P(Splits, KdTreeTest, ::testing::Values(KdBuilder::Split::Sah, KdBuilder::Split::Median),
                         [](const ::testing::TestParamInfo<KdBuilder::Split>& info) {
                             return std::string(info.param == KdBuilder::Split::Sah ? "sah" : "median");
                         });

// The SAH tree beats the median split on its own cost model's terms: fewer
// triangle tests per ray on a clustered scene.
TEST(KdTreeSplits, SahTestsFewerTrianglesThanTheMedianSplit) {
    const TriangleSoup soup = test::clustered_soup();
    const std::vector<Ray> rays = test::mixed_rays(soup, 20000, 44);
    KdBuilder::Config sah, median;
    median.split = KdBuilder::Split::Median;
    median.leaf_size = 4;
    const KdTree a = KdBuilder::build(soup, sah), b = KdBuilder::build(soup, median);
    TraversalCounts ca, cb;
    for (const Ray& r : rays) {
        trace_cpu(a, r, Query::Closest, &ca, Accuracy{});
        trace_cpu(b, r, Query::Closest, &cb, Accuracy{});
    }
    std::printf("[ kd splits ] triangle tests per ray: sah %.1f, median %.1f; nodes per ray: sah %.1f, median %.1f\n",
                double(ca.triangles) / double(rays.size()), double(cb.triangles) / double(rays.size()),
                double(ca.nodes) / double(rays.size()), double(cb.nodes) / double(rays.size()));
    EXPECT_LT(ca.triangles, cb.triangles);
}

// The kd kernels (shaders/kd/traverse_kd.glsl) run the CPU walk's algorithm:
// on lavapipe their hits are the CPU twin's bit for bit in the robust mode
// (closest and any hit), on rays along split planes too. (The shared suites
// hold them to Embree on real models and to every verify case.)
class KdGpu : public test::VulkanTest<> {};

TEST_F(KdGpu, KernelsMatchTheCpuWalkBitForBit) {
    struct Case {
        const char* name;
        TriangleSoup soup;
        std::vector<Ray> rays;
    };
    std::vector<Case> cases;
    {
        Case c{"random soup", {}, {}};
        add_random_soup(c.soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 3000, 0.1f, 51, 0);
        c.rays = test::mixed_rays(c.soup, 30000, 52);
        cases.push_back(std::move(c));
    }
    {
        Case c{"lattice", test::lattice_faces(800, 53), {}};
        c.rays = test::mixed_rays(c.soup, 20000, 54);
        test::add_lattice_line_rays(c.rays, 10000, 55);
        cases.push_back(std::move(c));
    }
    for (const Case& c : cases) {
        GpuTracer gpu(*ctx_, c.soup, kdtree_structure(), Params{}, Accuracy{});
        CpuTracer cpu(gpu.structure());
        for (Query q : {Query::Closest, Query::Any}) {
            const std::vector<Hit> g = gpu.trace(c.rays, q), h = cpu.trace(c.rays, q);
            size_t differ = 0, hits = 0;
            for (size_t i = 0; i < c.rays.size(); ++i) {
                hits += is_hit(h[i]);
                differ += q == Query::Closest ? std::memcmp(&g[i], &h[i], sizeof(Hit)) != 0
                                              : is_hit(g[i]) != is_hit(h[i]) || g[i].triangle != h[i].triangle;
            }
            std::printf("[ kd gpu, %s, %s ] %zu rays, %zu hits, %zu differ from the CPU walk\n", c.name,
                        q == Query::Any ? "any hit" : "closest hit", c.rays.size(), hits, differ);
            EXPECT_EQ(differ, 0u) << c.name;
            EXPECT_GT(hits, c.rays.size() / 4) << c.name;
        }
    }
}

TEST(KdTreeConfig, RejectsValuesOutOfRange) {
    TriangleSoup soup;
    soup.add(glm::vec3(0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    KdBuilder::Config c;
    c.leaf_size = 0;
    EXPECT_THROW(KdBuilder::build(soup, c), std::invalid_argument);
    c = KdBuilder::Config{};
    c.empty_bonus = 1.0f;
    EXPECT_THROW(KdBuilder::build(soup, c), std::invalid_argument);
}

}  // namespace
}  // namespace canopy
