// The BVH family's statistics (src/accel/bvh/bvh_stats.h): the SAH cost and
// counts on trees small enough to work out by hand, the same figures read
// from the GPU layout as counted on the canonical tree, and the builders'
// quality against Embree's binary BVH.
#include <cmath>

#include "accel/bvh/bvh_stats.h"
#include "accel/lbvh/lbvh_builder.h"
#include "accel/sah/sah_builder.h"
#include "accel/stats.h"
#include "accel/structure.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "accel/bvh/bvh_overlay.h"
#include "accel/bvh/flat_bvh.h"
#include "bvh_support.h"
#include "test_support.h"
#include "trace/embree_bvh.h"

namespace canopy {
namespace {

// Two unit cubes side by side: root [0,3]x[0,1]x[0,1] (area 14), leaves
// [0,1]^3 with 2 triangles and [2,3]x[0,1]^2 with 3 (area 6 each).
Bvh two_leaf_tree() {
    Bvh bvh;
    bvh.nodes = LargeArray<BvhNode>(3);
    bvh.nodes[0] = BvhNode{Aabb{glm::vec3(0), glm::vec3(3, 1, 1)}, 1, 0};
    bvh.nodes[1] = BvhNode{Aabb{glm::vec3(0), glm::vec3(1)}, 0, 2};
    bvh.nodes[2] = BvhNode{Aabb{glm::vec3(2, 0, 0), glm::vec3(3, 1, 1)}, 2, 3};
    bvh.prim_indices = {0, 1, 2, 3, 4};
    return bvh;
}

TEST(Stats, SahCostOfAHandBuiltTree) {
    const Bvh bvh = two_leaf_tree();
    // (C_trav * 14 + C_tri * (6 * 2 + 6 * 3)) / 14
    EXPECT_DOUBLE_EQ(sah_cost(bvh), (14.0 + 30.0) / 14.0);
    EXPECT_DOUBLE_EQ(sah_cost(bvh, 2.0, 0.5), (28.0 + 15.0) / 14.0);
}

TEST(Stats, CountsOfAHandBuiltTree) {
    const Bvh bvh = two_leaf_tree();
    TriangleSoup soup;
    for (int i = 0; i < 5; ++i) soup.add(glm::vec3(i), glm::vec3(i + 1, i, i), glm::vec3(i, i + 1, i), 0);
    const FlatBvh flat = flatten_child_bounds(bvh, soup);
    const StructureStats s = bvh_stats("x", flat, 1.5);
    EXPECT_EQ(s.nodes, 3u);
    EXPECT_EQ(s.leaves, 2u);
    EXPECT_EQ(s.max_depth, 2);
    EXPECT_EQ(s.references, 5u);
    EXPECT_DOUBLE_EQ(s.mean_leaf_tris, 2.5);
    EXPECT_EQ(s.bytes, 1 * sizeof(gl::GpuBvhNode) + 5 * sizeof(gl::GpuTriangle));
    EXPECT_DOUBLE_EQ(s.build_ms, 1.5);
    ASSERT_TRUE(s.sah_cost);
    EXPECT_DOUBLE_EQ(*s.sah_cost, 44.0 / 14.0);
}

TEST(Stats, GpuLayoutGivesTheCanonicalTreesFigures) {
    // The figures come from the GPU layout; they must be the canonical tree's,
    // counted on it directly, for both builders, with and without collapsing,
    // and for a tree that is one leaf.
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 3000, 0.05f, 9, 0);
    TriangleSoup one;
    one.add(glm::vec3(0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    LbvhBuilder::Config raw;
    raw.collapse_leaves = false;
    const std::vector<std::pair<std::string, Bvh>> trees = [&] {
        std::vector<std::pair<std::string, Bvh>> t;
        t.emplace_back("sah", SahBuilder::build(soup));
        t.emplace_back("lbvh", LbvhBuilder::build(soup));
        t.emplace_back("lbvh raw", LbvhBuilder::build(soup, raw));
        t.emplace_back("one", SahBuilder::build(one));
        return t;
    }();
    for (const auto& [name, bvh] : trees) {
        SCOPED_TRACE(name);
        const TriangleSoup& s = name == "one" ? one : soup;
        const StructureStats got = bvh_stats(name, flatten_child_bounds(bvh, s), 0.0);
        const test::BvhShape shape = test::check_well_formed(bvh, s, 1000);
        EXPECT_EQ(got.nodes, bvh.nodes.size());
        EXPECT_EQ(got.leaves, shape.leaves);
        EXPECT_EQ(got.max_depth, shape.depth);
        EXPECT_EQ(got.references, s.size());
        ASSERT_TRUE(got.sah_cost);
        EXPECT_NEAR(*got.sah_cost, sah_cost(bvh), 1e-12 * sah_cost(bvh));
        EXPECT_NEAR(*bvh_stats(name, flatten_child_bounds(bvh, s), 0.0, 2.0, 0.5).sah_cost, sah_cost(bvh, 2.0, 0.5),
                    1e-12 * sah_cost(bvh, 2.0, 0.5));
    }
}

// Quality, not speed: our SAH BVH within 2% of the SAH cost of Embree's own
// binary BVH, on a generated and on real geometry.
TEST(Stats, SahBuilderQualityMatchesEmbreeBvh2) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.05f, 5, 0);
    add_uv_sphere(soup, glm::vec3(0.5f), 0.3f, 64, 32, 0);
    std::vector<std::pair<std::string, TriangleSoup>> scenes{{"generated", soup}};
    const auto dir = test::shared_scenes();
    if (std::filesystem::exists(dir / "stanford_bunny.glb"))
        scenes.push_back({"bunny", load_gltf(dir / "stanford_bunny.glb").soup});
    else
        std::printf("[ note ] %s absent: only the generated scene is checked\n", dir.string().c_str());
    for (const auto& [name, s] : scenes) {
        const Structure ours = build_structure(s, "sah");
        const StructureStats embree = embree_bvh2_stats(s, RTC_BUILD_QUALITY_MEDIUM, 8);
        ASSERT_TRUE(ours.stats.sah_cost && embree.sah_cost);
        std::printf("[ %s ] SAH cost: ours %.3f, Embree BVH2 %.3f, ratio %.4f\n", name.c_str(), *ours.stats.sah_cost,
                    *embree.sah_cost, *ours.stats.sah_cost / *embree.sah_cost);
        EXPECT_LE(*ours.stats.sah_cost, 1.02 * *embree.sah_cost) << name;
        EXPECT_EQ(embree.references, s.size()) << name;
        // The LBVH is a Morton tree: worse, but not by more than half.
        const Structure lbvh = build_structure(s, "lbvh");
        EXPECT_LE(*lbvh.stats.sah_cost, 1.5 * *embree.sah_cost) << name;
    }
}

// --- The viewer's boxes: the BVH's nodes by depth (bvh_overlay.h). ---

// The canonical tree's node boxes by depth (root 0), and the count of its
// interior nodes by depth, by a walk of its own.
void canonical_levels(const Bvh& bvh, uint32_t node, int depth, std::vector<std::vector<Aabb>>& boxes,
                      std::vector<size_t>& interior) {
    if (size_t(depth) >= boxes.size()) {
        boxes.resize(depth + 1);
        interior.resize(depth + 1, 0);
    }
    const BvhNode& n = bvh.nodes[node];
    boxes[depth].push_back(n.box);
    if (n.is_leaf()) return;
    ++interior[depth];
    canonical_levels(bvh, n.first, depth + 1, boxes, interior);
    canonical_levels(bvh, n.first + 1, depth + 1, boxes, interior);
}

void check_levels(const Bvh& bvh, const TriangleSoup& soup, const char* what) {
    SCOPED_TRACE(what);
    const FlatBvh flat = flatten_child_bounds(bvh, soup);
    std::vector<std::vector<Aabb>> want;
    std::vector<size_t> interior;
    canonical_levels(bvh, 0, 0, want, interior);
    const int levels = int(want.size());
    EXPECT_EQ(bvh_depth(flat), levels);
    EXPECT_EQ(bvh_depth(flat), flat.depth);
    ASSERT_GT(levels, 3);  // a real tree, not a trivial one
    bool some_leaf_above = false;
    std::vector<Aabb> previous;
    for (int d = 0; d < levels; ++d) {
        std::vector<Aabb> got = bvh_boxes_at_depth(flat, d);
        ASSERT_EQ(got.size(), want[d].size()) << "depth " << d;
        if (d > 0) {
            ASSERT_EQ(got.size(), 2 * interior[d - 1]) << "depth " << d;
            some_leaf_above |= interior[d - 1] < want[d - 1].size();
            // Every box lies inside a box of the level above.
            for (const Aabb& b : got) {
                ASSERT_TRUE(std::any_of(previous.begin(), previous.end(), [&](const Aabb& p) { return test::inside(b, p); }))
                    << "depth " << d;
            }
        } else {
            ASSERT_EQ(got.size(), 1u);
            EXPECT_TRUE(test::same_box(got[0], bvh.nodes[0].box));
            EXPECT_TRUE(test::same_box(got[0], soup.bounds()));
        }
        previous = got;
        std::vector<Aabb> w = want[d];
        std::sort(got.begin(), got.end(), test::box_less);
        std::sort(w.begin(), w.end(), test::box_less);
        for (size_t i = 0; i < w.size(); ++i) ASSERT_TRUE(test::same_box(got[i], w[i])) << "depth " << d << " box " << i;
    }
    EXPECT_TRUE(some_leaf_above);  // the leaves-above-depth rule was exercised
    EXPECT_TRUE(bvh_boxes_at_depth(flat, levels).empty());
    EXPECT_TRUE(bvh_boxes_at_depth(flat, levels + 5).empty());
    EXPECT_TRUE(bvh_boxes_at_depth(flat, -1).empty());
}

TEST(BvhBoxes, AreTheCanonicalNodesAtEachDepth) {
    const TriangleSoup soup = test::clustered_soup();
    check_levels(SahBuilder::build(soup), soup, "SAH");
    check_levels(LbvhBuilder::build(soup), soup, "LBVH");
    LbvhBuilder::Config raw;
    raw.collapse_leaves = false;
    check_levels(LbvhBuilder::build(soup, raw), soup, "LBVH, one triangle per leaf");
}

TEST(BvhBoxes, SingleLeafAndEmptyTrees) {
    TriangleSoup soup;
    soup.add({0, 0, 0}, {1, 0, 2}, {0, 3, 1}, 0);
    const FlatBvh one = flatten_child_bounds(SahBuilder::build(soup), soup);
    ASSERT_EQ(one.nodes.size(), 1u);  // the single-leaf encoding: a root with one leaf child
    ASSERT_EQ(one.nodes[0].right_index, gl::kInvalidChild);
    EXPECT_EQ(one.depth, 1);
    EXPECT_EQ(bvh_depth(one), 1);
    const std::vector<Aabb> root = bvh_boxes_at_depth(one, 0);
    ASSERT_EQ(root.size(), 1u);
    EXPECT_TRUE(test::same_box(root[0], soup.bounds()));
    EXPECT_TRUE(bvh_boxes_at_depth(one, 1).empty());
    const TriangleSoup none;
    const FlatBvh empty = flatten_child_bounds(SahBuilder::build(none), none);
    EXPECT_EQ(bvh_depth(empty), 0);
    EXPECT_TRUE(bvh_boxes_at_depth(empty, 0).empty());
}

}  // namespace
}  // namespace canopy
