// canopy bench: its ray sets are what it says they are, its validation
// catches a wrong kernel, and its report (rows, ratios, JSON, markdown, the
// plot) is consistent with what it measured. Speed itself is not asserted
// here: figures belong to the benchmark's output, not to unit tests.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "bench/accuracy_sweep.h"
#include "bench/bench.h"
#include "cli_support.h"
#include "render/renderer.h"
#include "scene/generators.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "trace/ray_order.h"

namespace canopy {
namespace {

class BenchTest : public test::VulkanTest<> {
protected:
    static BenchOptions small() {
        BenchOptions o;
        o.width = 96;
        o.height = 72;
        o.random_rays = 4000;
        o.repeats = 2;
        o.count_sample = 500;
        return o;
    }
};

TEST_F(BenchTest, RaySetsAreWhatTheyClaim) {
    const Scene scene = builtin_cornell_box();  // a light and a mirror of its own
    const BenchOptions o = small();
    const std::vector<RaySet> sets = make_ray_sets(*ctx_, scene, o);
    ASSERT_EQ(sets.size(), 4u);
    EXPECT_EQ(sets[0].kind, RayKind::Primary);
    EXPECT_EQ(sets[0].rays.size(), size_t(o.width * o.height));
    EXPECT_EQ(sets[0].query, Query::Closest);
    // Shadow rays: a render's own, any-hit, from surfaces towards the light.
    EXPECT_EQ(sets[1].query, Query::Any);
    EXPECT_GT(sets[1].rays.size(), sets[0].rays.size() / 2);
    for (const Ray& r : sets[1].rays) {
        const glm::vec3 end = origin(r) + r.tmax * direction(r);
        ASSERT_LT(glm::length(end - scene.lights[0].position), 1e-3f) << "a shadow ray that does not end at the light";
    }
    // Reflection rays: every material a mirror, so about one per pixel that
    // sees the box and more at deeper bounces, none at depth 0.
    EXPECT_GT(sets[2].rays.size(), sets[0].rays.size() / 2);
    // Random rays: unit directions, origins in the box.
    ASSERT_EQ(sets[3].rays.size(), o.random_rays);
    const Aabb box = scene.soup.bounds();
    for (const Ray& r : sets[3].rays) {
        ASSERT_NEAR(glm::length(direction(r)), 1.0f, 1e-5f);
        ASSERT_TRUE(r.origin.x >= box.lo.x && r.origin.x <= box.hi.x && r.origin.y >= box.lo.y &&
                    r.origin.y <= box.hi.y && r.origin.z >= box.lo.z && r.origin.z <= box.hi.z);
    }
    // A scene without lights gets the bench light for its shadow set only.
    Scene terrain;
    terrain.name = "terrain";
    add_terrain(terrain.soup, 40, 0);
    terrain.materials.push_back(Material{});
    BenchOptions only_shadow = o;
    only_shadow.kinds = {RayKind::Shadow};
    const std::vector<RaySet> lit = make_ray_sets(*ctx_, terrain, only_shadow);
    ASSERT_EQ(lit.size(), 1u);
    EXPECT_GT(lit[0].rays.size(), 100u);
    const Light l = bench_light(terrain.soup.bounds());
    EXPECT_LT(glm::length(origin(lit[0].rays[0]) + lit[0].rays[0].tmax * direction(lit[0].rays[0]) - l.position), 1e-3f * glm::length(l.position));
}

// The validation must be able to fail: a kernel that loses a few hits, or
// returns a t one ulp off, or agrees with its CPU twin but not with Embree.
TEST_F(BenchTest, ValidationCatchesAWrongKernel) {
    const Scene scene = builtin_cornell_box();
    BenchOptions o = small();
    o.kinds = {RayKind::Primary, RayKind::Shadow};
    const std::vector<RaySet> sets = make_ray_sets(*ctx_, scene, o);
    GpuTracer gpu(*ctx_, scene.soup, default_structure());
    EmbreeTracer embree(scene.soup);
    for (const RaySet& set : sets) {
        const std::vector<Hit> hits = gpu.trace(set.rays, set.query);
        const std::vector<Hit> cpu = CpuTracer(gpu.structure()).trace(set.rays, set.query);
        const std::vector<Hit> ref = embree.trace(set.rays, set.query);
        const Validation good = validate_hits(set, scene.soup, hits, cpu, ref);
        EXPECT_TRUE(good.valid) << good.summary;

        std::vector<Hit> lost = hits;  // 1 hit in 20 lost
        size_t n = 0;
        for (Hit& h : lost)
            if (is_hit(h) && n++ % 20 == 0) h = miss();
        ASSERT_GT(n, 100u);
        EXPECT_FALSE(validate_hits(set, scene.soup, lost, cpu, ref).valid) << ray_kind_name(set.kind);
        // ... and the same loss in the CPU twin too: Embree still catches it.
        EXPECT_FALSE(validate_hits(set, scene.soup, lost, lost, ref).valid) << ray_kind_name(set.kind);

        std::vector<Hit> ulp = hits;
        for (Hit& h : ulp)
            if (is_hit(h)) {
                h.t = std::nextafter(h.t, INFINITY);
                break;
            }
        EXPECT_FALSE(validate_hits(set, scene.soup, ulp, cpu, ref).valid) << ray_kind_name(set.kind);
    }
}

TEST_F(BenchTest, ReportAgreesWithItsMeasurements) {
    const Scene scene = builtin_cornell_box();
    BenchOptions o = small();
    o.accels = test::one_per_family();  // one structure per kernel family
    const size_t n = o.accels.size();
    ASSERT_GE(n, 2u);
    std::vector<std::string> log;
    const SceneBench sb = bench_scene(*ctx_, scene, o, [&](const std::string& l) { log.push_back(l); });
    ASSERT_EQ(sb.embree.size(), 4u);
    ASSERT_EQ(sb.rows.size(), 4 * n);
    EXPECT_EQ(log.size(), 4 + 4 * n + 3 * n);  // Embree per kind, each row, each sorted row
    for (const BenchRow& r : sb.rows) {
        const EmbreeRow* e = nullptr;
        for (const EmbreeRow& x : sb.embree)
            if (x.kind == r.kind) e = &x;
        ASSERT_NE(e, nullptr);
        EXPECT_EQ(r.rays, e->rays);
        EXPECT_TRUE(r.valid) << r.accel << " " << ray_kind_name(r.kind) << ": " << r.validation;
        EXPECT_GT(r.time.median_ms, 0.0);
        EXPECT_LE(r.time.min_ms, r.time.median_ms);
        EXPECT_LE(r.time.median_ms, r.time.max_ms);
        // The ratio is over Embree's robust single rays timed in turn with the row.
        EXPECT_GT(r.embree_time.median_ms, 0.0);
        EXPECT_LE(r.embree_time.min_ms, r.embree_time.median_ms);
        const double ratio = mrays_per_s(r.rays, r.time.median_ms) / mrays_per_s(r.rays, r.embree_time.median_ms);
        EXPECT_NEAR(r.ratio_vs_embree, ratio, 1e-9 * ratio);
        EXPECT_GT(r.nodes_per_ray, 0.0) << r.accel << " " << ray_kind_name(r.kind);
        EXPECT_EQ(r.sah_cost.has_value(), build_structure(scene.soup, r.accel).stats.sah_cost.has_value());
        EXPECT_EQ(r.sorted_time.has_value(), r.kind != RayKind::Primary);
        EXPECT_TRUE(r.sorted_valid) << r.validation;
    }
    const std::string json = bench_json("test device", {sb});
    const std::string md = bench_markdown("test device", {sb});
    size_t results = 0;
    for (size_t at = json.find("\"accel\": "); at != std::string::npos; at = json.find("\"accel\": ", at + 1)) ++results;
    EXPECT_EQ(results, 4 * n);
    for (const char* key : {"\"device\": \"test device\"", "\"results\": [", "\"embree\": [", "\"mrays_s\": ",
                            "\"mrays_s_min\": ", "\"mrays_s_max\": ", "\"embree_mrays_s\": ", "\"ratio_vs_embree\": ", "\"nodes_per_ray\": ",
                            "\"tris_per_ray\": ", "\"rays\": \"primary\"", "\"rays\": \"shadow\"",
                            "\"rays\": \"reflection\"", "\"rays\": \"random\"", "\"mrays_s_packet8\": "})
        EXPECT_NE(json.find(key), std::string::npos) << key;
    EXPECT_EQ(size_t(std::count(md.begin(), md.end(), '\n')), 4 + 4 + 4 * n) << md;  // header, Embree's rows, ours
}

// morton_order: a permutation, octants in order and, within an octant, origins
// in Morton order (checked here on a lattice where the code is known), stable.
TEST(RayOrder, MortonOrderSortsByOctantThenOrigin) {
    std::vector<Ray> rays;
    // Origins on the corners of the unit cube, two directions, each twice.
    for (int rep = 0; rep < 2; ++rep)
        for (int dz : {1, -1})
            for (int c = 7; c >= 0; --c)
                rays.push_back(make_ray(glm::vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1)),
                                        glm::vec3(0.0f, 0.0f, float(dz))));
    rays.push_back(make_ray(glm::vec3(NAN, 0.0f, 0.0f), glm::vec3(0.0f, 0.0f, 1.0f)));
    const std::vector<uint32_t> order = morton_order(rays);
    ASSERT_EQ(order.size(), rays.size());
    std::vector<uint32_t> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    for (uint32_t k = 0; k < sorted.size(); ++k) ASSERT_EQ(sorted[k], k);
    // Octant of dir z < 0 (key 0) before z > 0 (key 1); within one, corner c's
    // Morton code is c itself (x bit 0, y bit 1, z bit 2), each corner twice in
    // input order.
    std::vector<uint32_t> expect;
    for (int c = 0; c < 8; ++c) expect.insert(expect.end(), {uint32_t(8 + 7 - c), uint32_t(24 + 7 - c)});
    for (int c = 0; c < 8; ++c) {
        expect.insert(expect.end(), {uint32_t(7 - c), uint32_t(16 + 7 - c)});
        if (c == 0) expect.push_back(32);  // the NaN origin: cell 0 of the z > 0 octant, after the real corner 0s
    }
    EXPECT_EQ(order, expect);
}

// The program end to end: the files it writes, and its exit code.
class BenchCli : public cli_test::Cli {};

TEST_F(BenchCli, WritesJsonMarkdownAndPlot) {
    const cli_test::Result r =
        run({"bench", "builtin", "--quick", "--accel", "sah", "--rays", "primary,shadow", "--width", "64", "--height",
             "48", "--json", path("b.json"), "--markdown", path("b.md")},
            300);
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_NE(r.out.find("sah primary: "), std::string::npos) << r;
    EXPECT_NE(r.out.find("sah shadow: "), std::string::npos) << r;
    const std::string json = cli_test::slurp(path("b.json"));
    EXPECT_NE(json.find("\"accel\": \"sah\""), std::string::npos) << json;
    if (std::system("python3 -c '' 2>/dev/null") == 0) {  // the JSON parses, with one row per measurement
        const std::string check = "python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); "
                                  "sys.exit(0 if len(r[\"results\"]) == 2 and len(r[\"embree\"]) == 2 else 1)' '" +
                                  path("b.json") + "'";
        EXPECT_EQ(std::system(check.c_str()), 0) << json;
    }
    EXPECT_NE(cli_test::slurp(path("b.md")).find("| sah |"), std::string::npos);

    if (std::system("python3 -c 'import matplotlib' 2>/dev/null") != 0)
        GTEST_SKIP() << "python3-matplotlib is not installed: the --plot half of this test is skipped";
    const cli_test::Result p = run({"bench", "builtin", "--quick", "--accel", "grid", "--rays", "random", "--plot",
                                    path("b.png")},
                                   300);
    ASSERT_EQ(p.code, 0) << p;
    const Image im = read_png(path("b.png"));
    EXPECT_GT(im.width, 100);
    EXPECT_GT(im.height, 100);
}

// --accuracy-sweep: every mode of ours on the same rays, Embree's two modes,
// and the verify counts beside them: the robust mode makes no error, the
// fast mode some (so the columns can tell the modes apart).
TEST_F(BenchCli, AccuracySweepTimesEveryModeAndCountsItsErrors) {
    const cli_test::Result r =
        run({"bench", "builtin", "--accuracy-sweep", "--quick", "--accel", "sah", "--rays", "primary,shadow", "--width",
             "64", "--height", "48", "--json", path("s.json"), "--markdown", path("s.md"), "--validate"},
            300);
    ASSERT_EQ(r.code, 0) << r;
    for (const SweepMode& m : sweep_modes()) EXPECT_NE(r.out.find("sah primary " + m.name + ":"), std::string::npos) << r;
    EXPECT_NE(r.out.find("embree shadow robust:"), std::string::npos) << r;
    const std::string md = cli_test::slurp(path("s.md"));
    EXPECT_NE(md.find("| sah | robust |"), std::string::npos) << md;
    EXPECT_NE(md.find("| embree | none |"), std::string::npos) << md;
    if (std::system("python3 -c '' 2>/dev/null") != 0) GTEST_SKIP() << "no python3 to read the JSON";
    const std::string modes = std::to_string(sweep_modes().size());
    const std::string check =
        "python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); s=r[\"scenes\"][0]; "
        "e={(x[\"accel\"],x[\"mode\"]): x for x in s[\"errors\"]}; "
        "rob=e[(\"sah\",\"robust\")]; fast=e[(\"sah\",\"fast\")]; "
        "ok = len(r[\"modes\"]) == " + modes + " and len(s[\"speed\"]) == 2 * (" + modes + " + 2) and "
        "rob[\"watertight_misses\"] + rob[\"self_hits\"] + rob[\"leaks\"] == 0 and rob[\"watertight_rays\"] > 0 and "
        "fast[\"watertight_misses\"] + fast[\"self_hits\"] + fast[\"leaks\"] > 0 and "
        "all(x[\"mrays_s\"] > 0 for x in s[\"speed\"]); sys.exit(0 if ok else 1)' '" +
        path("s.json") + "'";
    EXPECT_EQ(std::system(check.c_str()), 0) << cli_test::slurp(path("s.json"));
}

// --one-wave: scenes without lights or mirrors rendered both ways against
// their primary rays alone; a scene with lights or mirrors is skipped and
// says why. The shading trace kernel's pixels equal the shade pass's.
TEST_F(BenchCli, OneWaveComparesRendersWithTheirPrimaryRaysAlone) {
    const std::string scenes = std::string(CANOPY_SOURCE_DIR) + "/scenes/";
    const cli_test::Result r =
        run({"bench", scenes + "no_lights.gltf", scenes + "one_mirror.gltf", "--one-wave", "--repeat", "3", "--accel",
             "sah,grid", "--width", "96", "--height", "64", "--json", path("w.json"), "--markdown", path("w.md"),
             "--validate"},
            300);
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_NE(r.out.find("skipped: it calls for more than one wave"), std::string::npos) << r;
    const std::string md = cli_test::slurp(path("w.md"));
    EXPECT_NE(md.find("| no_lights.gltf | 14 | 6144 | sah |"), std::string::npos) << md;
    EXPECT_NE(md.find("| no_lights.gltf | 14 | 6144 | grid |"), std::string::npos) << md;
    EXPECT_EQ(md.find("one_mirror"), std::string::npos) << md;
    if (std::system("python3 -c '' 2>/dev/null") != 0) GTEST_SKIP() << "no python3 to read the JSON";
    const std::string modes = std::to_string(sweep_modes().size());
    const std::string check =
        "python3 -c 'import json,sys; r=json.load(open(sys.argv[1]))[\"one_wave\"]; "
        "ok = len(r) == 2 and all(x[\"same_pixels\"] and x[\"primary_alone_ms\"] > 0 and x[\"render_ms\"] > 0 and "
        "x[\"wavefront_ms\"] > x[\"primary_alone_ms\"] and x[\"render_ratio\"] > 0 for x in r); "
        "sys.exit(0 if ok else 1)' '" +
        path("w.json") + "'";
    EXPECT_EQ(std::system(check.c_str()), 0) << cli_test::slurp(path("w.json"));
}

TEST_F(BenchCli, BadListsAreUsageErrors) {
    cli_test::Result r = run({"bench", "builtin", "--rays", "primary,sideways"});
    expect_input_error(r, "--rays sideways", {"expected primary, shadow, reflection or random"});
    r = run({"bench", "builtin", "--accel", "sah,embree"});
    expect_input_error(r, "--accel embree", {"Embree is measured in every run"});
}

}  // namespace
}  // namespace canopy
