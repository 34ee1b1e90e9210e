// The trace kernel on the Vulkan device (lavapipe in CI), under the validation
// layer, against Embree and against the CPU reference traversal, on identical
// rays: the default scene, a generated 100k-triangle mesh and real models.
#include <cstring>
#include <limits>

#include <glm/gtc/matrix_transform.hpp>

#include "accel/brute_force.h"
#include "accel/intersect.h"
#include "render/renderer.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "test_support.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "trace/ray_order.h"

namespace canopy {
namespace {

constexpr double kHitMissAgreement = 0.9999;  // of rays where GPU and Embree agree on hit or miss
// Relative t within which two different triangle ids count as a tie on a shared
// edge (see test::compare_hits for hits on the same triangle): 1e-5 for camera
// rays, as they are. Rays from random points aimed at random triangles are the
// harder set: many graze the surface they aim at, so for them the bound is
// scaled by the grazing factor 1/|cos| (test::compare_hits with the soup).
constexpr double kPrimaryTolerance = 1e-5;
constexpr double kIncoherentTolerance = 1e-5;

// Every test runs for each of our structures; Embree and the CPU reference
// traversal of the same structure are the references.
class GpuTracerTest : public test::VulkanTest<::testing::TestWithParam<const StructureType*>> {
protected:

    // GPU vs Embree by the project's rule, and GPU vs the CPU reference of the
    // same structure, which runs the same algorithm and so must agree as closely.
    void check(const TriangleSoup& soup, const std::vector<Ray>& rays, size_t min_hits, const std::string& name,
               double tolerance, bool grazing_aware = false) {
        const std::string what = GetParam()->name + ", " + name;
        GpuTracer gpu(*ctx_, soup, *GetParam());
        // Scene buffers this small fit a descriptor: by address only when forced;
        // and every BVH built with the default leaf size packs its stack.
        EXPECT_EQ(gpu.by_address(), ctx_->by_address(0)) << what;
        EXPECT_EQ(gpu.packed_stack(), GetParam()->traits.packed_stack) << what;
        EmbreeTracer embree(soup);
        CpuTracer cpu(gpu.structure());
        const std::vector<Hit> g = gpu.trace(rays), e = embree.trace(rays), c = cpu.trace(rays);
        ASSERT_EQ(g.size(), rays.size());
        test::Agreement vs_embree = test::compare_hits(rays, e, g, tolerance, &soup, grazing_aware);
        test::Agreement vs_cpu = test::compare_hits(rays, c, g, tolerance, &soup, grazing_aware);
        std::printf("[ %s ] %zu triangles; GPU vs Embree: %s\n", what.c_str(), soup.size(), vs_embree.summary().c_str());
        std::printf("[ %s ] GPU vs CPU reference: %s; %zu rays finished on the CPU\n", what.c_str(),
                    vs_cpu.summary().c_str(), gpu.finished_on_cpu());
        // Rays the driver cut short are finished by the CPU reference; they must
        // stay rare, or the GPU kernel is not what is being tested.
        EXPECT_LE(gpu.finished_on_cpu() * 1000, rays.size()) << what;
        EXPECT_GE(vs_embree.hit_miss_agreement(), kHitMissAgreement) << what << ": " << vs_embree.summary();
        EXPECT_EQ(vs_embree.id_differ_not_tie, 0u) << what << ": " << vs_embree.summary();
        EXPECT_EQ(vs_embree.t_differ, 0u) << what << ": " << vs_embree.summary();
        // The CPU reference runs the kernel's own algorithm: no ray may differ.
        EXPECT_EQ(vs_cpu.hit_miss_differ + vs_cpu.edge_ambiguous, 0u) << what << ": " << vs_cpu.summary();
        EXPECT_EQ(vs_cpu.id_differ_not_tie, 0u) << what << ": " << vs_cpu.summary();
        EXPECT_EQ(vs_cpu.t_differ, 0u) << what << ": " << vs_cpu.summary();
        EXPECT_GE(vs_embree.hits, min_hits) << what << ": too few hits for the comparison to mean much";
    }

};

// The harness itself: misuse must be reported, or "no messages" proves nothing.
TEST(ValidationLayer, ReportsMisuse) {
    gpu::Context ctx(gpu::ContextOptions{-1, true});
    ASSERT_TRUE(ctx.validation_enabled());
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = 0;  // VUID-VkBufferCreateInfo-size-00912: size must be greater than 0
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    VkBuffer buffer = VK_NULL_HANDLE;
    if (vkCreateBuffer(ctx.device(), &info, nullptr, &buffer) == VK_SUCCESS && buffer)
        vkDestroyBuffer(ctx.device(), buffer, nullptr);
    EXPECT_GE(ctx.validation_messages(), 1u);
}

TEST_P(GpuTracerTest, DefaultScenePrimaryRaysMatchEmbree) {
    const Scene scene = builtin_cornell_box();
    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), 400, 300);
    check(scene.soup, rays, rays.size() * 9 / 10, "cornell primary", kPrimaryTolerance);
}

// Primary rays taken by the lanes in bands of rows (RangeParams::image_width):
// every ray traced once, its hit where it belongs, bit for bit the hits of
// the same rays in order. 43 rows: ten full 4-row bands and a 3-row tail,
// 101 columns: bands that are not a multiple of a workgroup; and the same rays
// from the middle of a row.
TEST_P(GpuTracerTest, PrimaryRaysInBandsOfRowsGiveTheSameHits) {
    const Scene scene = builtin_cornell_box();
    const int width = 101, height = 43;
    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), width, height);
    GpuTracer gpu(*ctx_, scene.soup, *GetParam());
    std::vector<Hit> in_order, in_bands;
    gpu.time_trace(rays, Query::Closest, 1, in_order);
    gpu.time_trace(rays, Query::Closest, 1, in_bands, nullptr, uint32_t(width));
    ASSERT_EQ(in_bands.size(), rays.size());
    size_t differ = 0, hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        differ += std::memcmp(&in_order[i], &in_bands[i], sizeof(Hit)) != 0;
        hits += in_bands[i].triangle != gl::kNoHit;
    }
    EXPECT_EQ(differ, 0u);
    EXPECT_GT(hits, rays.size() / 2);  // the box fills most of this wide view
    const std::vector<Hit> cpu = CpuTracer(gpu.structure()).trace(rays);
    const test::Agreement a = test::compare_hits(rays, cpu, in_bands, kPrimaryTolerance, &scene.soup, false);
    EXPECT_EQ(a.hit_miss_differ + a.id_differ_not_tie + a.t_differ, 0u) << a.summary();
    // Rays that start mid-row (as a tile of a large image may): the same.
    const size_t skip = 37;
    std::vector<Hit> from_mid_row;
    gpu.time_trace(std::span<const Ray>(rays).subspan(skip), Query::Closest, 1, from_mid_row, nullptr, uint32_t(width));
    ASSERT_EQ(from_mid_row.size(), rays.size() - skip);
    size_t differ_mid = 0;
    for (size_t i = 0; i < from_mid_row.size(); ++i)
        differ_mid += std::memcmp(&in_order[skip + i], &from_mid_row[i], sizeof(Hit)) != 0;
    EXPECT_EQ(differ_mid, 0u);
}

// Above add_terrain's unit square, looking down at 45 degrees.
Camera terrain_camera() {
    Camera cam;
    cam.eye = glm::vec3(0.5f, 0.7f, 1.2f);
    cam.forward = glm::normalize(glm::vec3(0.0f, -0.7f, -0.7f));
    cam.up = glm::normalize(glm::vec3(0.0f, 0.7f, -0.7f));
    cam.yfov = 0.9f;
    return cam;
}

TEST_P(GpuTracerTest, LargeGeneratedMeshMatchesEmbree) {
    TriangleSoup soup;
    add_terrain(soup, 224, 0);  // 100,352 triangles
    ASSERT_GE(soup.size(), 100000u);
    const std::vector<Ray> rays = camera_rays(*ctx_, terrain_camera(), 400, 300);
    check(soup, rays, rays.size() / 2, "terrain 100k primary", kPrimaryTolerance);
    check(soup, test::mixed_rays(soup, 100000, 21), 40000, "terrain 100k incoherent", kIncoherentTolerance, true);
}

// Any-hit (shadow-ray) queries: the same hit-or-miss answer as Embree's
// rtcOccluded1 and as the CPU reference of the same structure, and every hit
// reported is a real hit of that ray: a triangle it crosses within [tmin, tmax).
void check_any_hit(gpu::Context& ctx, const TriangleSoup& soup, const std::vector<Ray>& rays, const StructureType& accel,
                   const std::string& name) {
    const std::string what = accel.name + ", " + name;
    GpuTracer gpu(ctx, soup, accel);
    EmbreeTracer embree(soup);
    CpuTracer cpu(gpu.structure());
    const std::vector<Hit> g = gpu.trace(rays, Query::Any), e = embree.trace(rays, Query::Any),
                           c = cpu.trace(rays, Query::Any);
    size_t occluded = 0, vs_embree = 0, vs_cpu = 0, not_real = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        occluded += is_hit(g[i]);
        vs_embree += is_hit(g[i]) != is_hit(e[i]);
        vs_cpu += is_hit(g[i]) != is_hit(c[i]) || (is_hit(g[i]) && g[i].triangle != c[i].triangle);
        if (!is_hit(g[i])) continue;
        const Triangle& t = soup.triangles[g[i].triangle];
        float tt, u, v;
        const RayPrep r(rays[i]);
        not_real += !(intersect_triangle(r, t.v[0], t.v[1], t.v[2], rays[i].tmax, tt, u, v) && tt == g[i].t);
    }
    std::printf("[ %s ] any-hit: %zu rays, %zu occluded; differ from Embree on %zu, from the CPU reference on %zu\n",
                what.c_str(), rays.size(), occluded, vs_embree, vs_cpu);
    EXPECT_GE(double(rays.size() - vs_embree), kHitMissAgreement * double(rays.size())) << what;
    EXPECT_EQ(vs_cpu, 0u) << what;
    EXPECT_EQ(not_real, 0u) << what;
    EXPECT_GT(occluded, rays.size() / 10) << what << ": too few occluded rays for the test to mean much";
    EXPECT_LT(occluded, rays.size() - rays.size() / 10) << what << ": too few unoccluded rays";
}

// Segments between two random points of the scene's box (t in [0, 1)).
std::vector<Ray> random_segments(const TriangleSoup& soup, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    const Aabb box = soup.bounds();
    std::vector<Ray> rays;
    for (size_t i = 0; i < count; ++i) {
        const glm::vec3 a = test::random_in(rng, box), b = test::random_in(rng, box);
        rays.push_back(make_ray(a, b - a, 0.0f, 1.0f));
    }
    return rays;
}

TEST_P(GpuTracerTest, AnyHitAgreesWithEmbreeOnHitOrMiss) {
    TriangleSoup terrain;
    add_terrain(terrain, 224, 0);
    check_any_hit(*ctx_, terrain, random_segments(terrain, 100000, 71), *GetParam(), "terrain segments");
    // The shadow rays of a real render, from surfaces to the light.
    const Scene scene = builtin_cornell_box();
    RenderOptions o;
    o.width = 320;
    o.height = 240;
    o.capture = true;
    RenderStats st;
    render(*ctx_, scene, o, &st);
    std::vector<Ray> shadow;
    for (const CapturedWave& w : st.captured)
        if (w.kind == CapturedWave::Kind::Shadow) shadow.insert(shadow.end(), w.rays.begin(), w.rays.end());
    ASSERT_GT(shadow.size(), 10000u);
    check_any_hit(*ctx_, scene.soup, random_segments(scene.soup, 50000, 72), *GetParam(), "cornell segments");
    // Few of the render's shadow rays are occluded: only agreement is checked for them.
    GpuTracer gpu(*ctx_, scene.soup, *GetParam());
    EmbreeTracer embree(scene.soup);
    const std::vector<Hit> g = gpu.trace(shadow, Query::Any), e = embree.trace(shadow, Query::Any);
    size_t differ = 0, occluded = 0;
    for (size_t i = 0; i < shadow.size(); ++i) {
        differ += is_hit(g[i]) != is_hit(e[i]);
        occluded += is_hit(g[i]);
    }
    std::printf("[ %s ] cornell shadow rays: %zu, %zu occluded, %zu differ from Embree\n", GetParam()->name.c_str(),
                shadow.size(), occluded, differ);
    EXPECT_GT(occluded, 0u);
    EXPECT_GE(double(shadow.size() - differ), kHitMissAgreement * double(shadow.size()));
}

// The by-address kernels (chosen for scene buffers beyond
// maxStorageBufferRange) on the same checks, forced on a scene that would fit
// a descriptor; test_limits traces a scene that really needs them.
TEST_P(GpuTracerTest, ByAddressKernelsMatchEmbree) {
    ctx_ = std::make_unique<gpu::Context>(gpu::ContextOptions{-1, true, true});
    TriangleSoup soup;
    add_terrain(soup, 224, 0);
    const std::vector<Ray> rays = camera_rays(*ctx_, terrain_camera(), 320, 240);
    check(soup, rays, rays.size() / 2, "by address: terrain primary", kPrimaryTolerance);
    check(soup, test::mixed_rays(soup, 50000, 22), 20000, "by address: terrain incoherent", kIncoherentTolerance, true);
    check_any_hit(*ctx_, soup, random_segments(soup, 50000, 73), *GetParam(), "by address: terrain segments");
    GpuTracer gpu(*ctx_, soup, *GetParam());
    EXPECT_TRUE(gpu.by_address());
    EXPECT_NE(gpu.kernel_name().find("_by_address"), std::string::npos) << gpu.kernel_name();
}

TEST_P(GpuTracerTest, RandomSoupAndSingleLeafTree) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.1f, 31, 0);
    check(soup, test::mixed_rays(soup, 50000, 32), 20000, "random soup", kIncoherentTolerance, true);
    TriangleSoup tiny;  // fits in one leaf: the root's right child is invalid
    tiny.add(glm::vec3(0, 0, 0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    tiny.add(glm::vec3(0, 0, 1), glm::vec3(1, 0, 1), glm::vec3(0, 1, 1), 0);
    check(tiny, test::mixed_rays(tiny, 2000, 33), 500, "single leaf", kIncoherentTolerance, true);
}

TEST_P(GpuTracerTest, RaysFromInsideAClosedSphereAllHit) {
    TriangleSoup soup;
    add_uv_sphere(soup, glm::vec3(10, -3, 7), 2.0f, 96, 48, 0);
    std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(9, -4, 6), glm::vec3(11, -2, 8)}, 50000, 41);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    const std::vector<Hit> hits = gpu.trace(rays);
    size_t missed = 0;
    for (const Hit& h : hits) missed += !is_hit(h);
    EXPECT_EQ(missed, 0u) << "the watertight test must not leak between triangles";
    check(soup, rays, rays.size(), "inside sphere", kPrimaryTolerance);
}

TEST_P(GpuTracerTest, SharedModelsMatchEmbree) {
    const std::filesystem::path dir = test::shared_scenes();
    if (!std::filesystem::is_directory(dir)) GTEST_SKIP() << "shared scenes folder " << dir << " is absent";
    size_t checked = 0;
    for (const char* name : {"stanford_bunny.glb", "dabrovic_sponza.glb", "nasa_dsn34_antenna.glb", "toy_car.glb"}) {
        const std::filesystem::path file = dir / name;
        if (!std::filesystem::exists(file)) {
            ADD_FAILURE() << file << " is missing from the shared scenes";
            continue;
        }
        const Scene scene = load_gltf(file);
        const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), 320, 240);
        // Grazing-aware: a real model has rays that graze a small triangle, whose t float input
        // fixes no better than 1 / |cos| times its rounding (toy_car: cos 0.0025, where the plane's
        // t and Embree's differ by 3e-5, both within that).
        check(scene.soup, rays, rays.size() / 10, std::string(name) + " primary", kPrimaryTolerance, true);
        check(scene.soup, test::mixed_rays(scene.soup, 40000, 51), 10000, std::string(name) + " incoherent",
              kIncoherentTolerance, true);
        ++checked;
    }
    EXPECT_EQ(checked, 4u);
}

// Coplanar rectangles overlapping in the plane y = 0, 560 units across (the
// shared Cornell box's floor and its blocks' bottom faces are such), above
// them small triangles at random; and rays from just above the plane in
// random directions. A ray meets several of the rectangles at one point,
// where their triangle tests' t differ by more than the box test's padding
// (t rounds relative to the vertices' magnitude, the box's entry relative to
// t), so a walk's order decides which of them it reports.
TriangleSoup coplanar_layers(uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    TriangleSoup soup;
    for (int k = 0; k < 40; ++k) {
        float x0 = 560.0f * u(rng), x1 = 560.0f * u(rng), z0 = 560.0f * u(rng), z1 = 560.0f * u(rng);
        if (x0 > x1) std::swap(x0, x1);
        if (z0 > z1) std::swap(z0, z1);
        soup.add({x0, 0.0f, z0}, {x1, 0.0f, z0}, {x1, 0.0f, z1}, 0);
        soup.add({x0, 0.0f, z0}, {x1, 0.0f, z1}, {x0, 0.0f, z1}, 0);
    }
    for (int k = 0; k < 300; ++k) {
        const glm::vec3 c(560.0f * u(rng), 1.0f + 100.0f * u(rng), 560.0f * u(rng));
        soup.add(c, c + glm::vec3(8.0f * u(rng), 8.0f * u(rng), 0.0f), c + glm::vec3(0.0f, 8.0f * u(rng), 8.0f * u(rng)), 0);
    }
    return soup;
}

std::vector<Ray> rays_near_the_plane(size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<Ray> rays;
    for (size_t i = 0; i < count; ++i)
        rays.push_back(make_ray(glm::vec3(560.0f * u(rng), 0.01f + 20.0f * u(rng) * u(rng), 560.0f * u(rng)),
                                test::random_unit(rng)));
    return rays;
}

// Segments from above the layers (the small triangles' height) to below the plane.
std::vector<Ray> segments_through_the_plane(size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<Ray> rays;
    for (size_t i = 0; i < count; ++i) {
        const glm::vec3 a(560.0f * u(rng), 110.0f * u(rng), 560.0f * u(rng)), b(560.0f * u(rng), -1.0f, 560.0f * u(rng));
        rays.push_back(make_ray(a, b - a, 0.0f, 1.0f));
    }
    return rays;
}

// The speculative walk (the BVH's any-hit kernels' default where the device
// votes in compute shaders) against the plain one (the CPU twin's): the very
// triangle of every any-hit the same, on segment rays; and the closest-hit
// kernels, which never speculate, picked as such. Every field of every
// closest hit is also the CPU twin's on coplanar overlapping triangles, where
// the walk's order decides between hits that differ by rounding (the
// speculative closest-hit walk once reported other hits than the plain one
// on 1% of these rays; since the stack keeps no entry distances the CPU twin
// tests every popped leaf, as the kernels do). The dragon's rays too when the
// shared scenes are present. The CPU comparisons of the other tests hold for
// either walk.
TEST(GpuTracerSpeculative, HitsAreThePlainWalks) {
    gpu::Context ctx(gpu::ContextOptions{-1, true});
    ASSERT_TRUE(ctx.compute_votes()) << "lavapipe and every GPU we know of vote in compute shaders";
    std::vector<std::pair<std::string, Scene>> scenes;
    {
        Scene terrain;
        add_terrain(terrain.soup, 160, 0);
        terrain.camera = terrain_camera();
        scenes.emplace_back("terrain", std::move(terrain));
    }
    {
        Scene layers;
        layers.soup = coplanar_layers(5);
        scenes.emplace_back("coplanar layers", std::move(layers));
    }
    const std::filesystem::path dragon = test::shared_scenes() / "stanford_dragon_res2.glb";
    if (std::filesystem::exists(dragon)) scenes.emplace_back("dragon", load_gltf(dragon));
    else std::printf("[ speculative ] %s is absent: the generated scenes only\n", dragon.string().c_str());
    for (const auto& [name, scene] : scenes) {
        const std::vector<Ray> primary = camera_rays(ctx, render_camera(scene), 320, 240);
        const std::vector<Ray> mixed = test::mixed_rays(scene.soup, 40000, 81);
        const bool layers = name == "coplanar layers";
        const std::vector<Ray> segments = layers ? segments_through_the_plane(40000, 82) : random_segments(scene.soup, 40000, 82);
        std::vector<const std::vector<Ray>*> closest{&primary, &mixed};
        // The layers' own rays, in their order and sorted (the bench's
        // Morton order groups rays that meet the plane alike).
        std::vector<Ray> near_plane, near_plane_sorted;
        if (layers) {
            near_plane = rays_near_the_plane(100000, 83);
            for (uint32_t i : morton_order(near_plane)) near_plane_sorted.push_back(near_plane[i]);
            closest.push_back(&near_plane);
            closest.push_back(&near_plane_sorted);
        }
        const size_t sets = closest.size() + 1;
        for (const StructureType* a : test::structures_with(&StructureTraits::speculative_any_hit)) {
            const std::string what = name + " " + a->name;
            GpuTracer gpu(ctx, scene.soup, *a);
            ASSERT_TRUE(gpu.speculative()) << what;
            std::vector<std::vector<Hit>> spec;
            for (const auto* rays : closest) spec.push_back(gpu.trace(*rays));
            spec.push_back(gpu.trace(segments, Query::Any));
            // Only the any-hit walk speculates (shaders/traverse_bvh.glsl).
            const std::string base = gpu.kernel_name() + " ";
            std::vector<std::string> kernels = gpu.pipelines(true);
            EXPECT_EQ(kernels, (std::vector<std::string>{base + "closest-hit",
                                                         gpu.kernel_name() + "_speculative any-hit"}))
                << what;
            gpu.set_speculative(false);
            EXPECT_FALSE(gpu.speculative());
            std::vector<std::vector<Hit>> plain;
            for (const auto* rays : closest) plain.push_back(gpu.trace(*rays));
            plain.push_back(gpu.trace(segments, Query::Any));
            kernels = gpu.pipelines(true);
            EXPECT_EQ(kernels, (std::vector<std::string>{base + "closest-hit", base + "any-hit"})) << what;
            if (layers) {
                CpuTracer cpu(gpu.structure());
                for (size_t set = 2; set < closest.size(); ++set) {
                    const std::vector<Hit> c = cpu.trace(*closest[set]);
                    size_t differ = 0;
                    for (size_t i = 0; i < c.size(); ++i) differ += std::memcmp(&c[i], &plain[set][i], sizeof(Hit)) != 0;
                    EXPECT_EQ(differ, 0u) << what << ": the CPU twin, ray set " << set;
                }
            }
            size_t hits = 0, occluded = 0, closest_rays = 0;
            for (size_t set = 0; set < sets; ++set) {
                const bool any = set + 1 == sets;
                size_t differ = 0;
                for (size_t i = 0; i < spec[set].size(); ++i) {
                    const Hit &s = spec[set][i], &p = plain[set][i];
                    differ += !any ? std::memcmp(&s, &p, sizeof(Hit)) != 0
                                   : is_hit(s) != is_hit(p) || s.triangle != p.triangle;
                    (!any ? hits : occluded) += is_hit(s);
                }
                if (!any) closest_rays += spec[set].size();
                EXPECT_EQ(differ, 0u) << what << ", ray set " << set;
            }
            std::printf("[ speculative %s ] %zu closest hits and %zu occluded segments, all the plain walk's\n",
                        what.c_str(), hits, occluded);
            EXPECT_GT(hits, closest_rays / 4) << what;
            EXPECT_GT(occluded, segments.size() / 10) << what;
        }
    }
    EXPECT_EQ(ctx.validation_messages(), 0u) << (ctx.messages().empty() ? "" : ctx.messages()[0]);
}

}  // namespace
}  // namespace canopy

namespace canopy {
namespace {

// An image larger than one tile of the wave (lavapipe: 65535 * 64 pixels) is
// rendered in several; the tiles must join seamlessly and agree with Embree.
TEST_P(GpuTracerTest, RenderLargerThanOneTile) {
    const Scene scene = builtin_cornell_box();
    RenderOptions options;
    options.backend = Backend{GetParam()};
    options.width = 2100;
    options.height = 2100;  // 4.41M pixels: two tiles on every device we know of
    RenderStats ours_stats, embree_stats;
    const Image ours = render(*ctx_, scene, options, &ours_stats);
    options.backend = Backend::embree();
    const Image embree = render(*ctx_, scene, options, &embree_stats);
    ASSERT_EQ(ours.pixels.size(), size_t(2100) * 2100);
    size_t differ = 0;
    for (size_t i = 0; i < ours.pixels.size(); ++i) differ += ours.pixels[i] != embree.pixels[i];
    EXPECT_LT(differ, ours.pixels.size() / 1000);
    // Every pixel was shaded (alpha 255; the host image starts zeroed), and the
    // floor fills the bottom row, so the last tile really was traced.
    size_t unshaded = 0;
    for (uint32_t p : ours.pixels) unshaded += (p >> 24) != 255u;
    EXPECT_EQ(unshaded, 0u);
    const uint32_t background = ours.pixels[0];
    size_t bottom_background = 0;
    for (int x = 0; x < options.width; ++x) bottom_background += ours.pixels[ours.pixels.size() - 1 - x] == background;
    EXPECT_LT(bottom_background, size_t(options.width) / 2);
    EXPECT_EQ(ours_stats.primary_rays, ours.pixels.size());
}


// The camera kernel's rays, in the tiles of an image larger than one (the
// second starting in the middle of a row), against the pinhole model in
// double precision for every pixel: a ray one pixel off is 20 times the
// tolerance away (camera.glsl finds each pixel's column and row from the
// tile's first).
class CameraKernelTest : public test::VulkanTest<> {};

TEST_F(CameraKernelTest, RaysOfEveryPixelOfSeveralTilesFollowThePinholeModel) {
    Camera cam;
    cam.eye = glm::vec3(0.3f, 1.2f, 4.0f);
    cam.forward = glm::vec3(-0.1f, -0.2f, -1.0f);
    cam.up = glm::vec3(0.05f, 1.0f, 0.0f);
    cam.yfov = 0.9f;
    const int width = 2100, height = 2100;  // 4.41M pixels: two tiles on every device we know of
    const std::vector<Ray> rays = camera_rays(*ctx_, cam, width, height);
    ASSERT_EQ(rays.size(), size_t(width) * height);
    const glm::vec3 f = glm::normalize(cam.forward);
    const glm::vec3 r = glm::normalize(glm::cross(f, cam.up));
    const glm::vec3 u = glm::cross(r, f);
    const double t = std::tan(0.5 * double(cam.yfov)), aspect = double(width) / double(height);
    size_t off = 0, bad_ends = 0;
    double worst = 0.0;
    for (int y = 0; y < height; ++y) {
        const double sy = (1.0 - 2.0 * (y + 0.5) / height) * t;
        for (int x = 0; x < width; ++x) {
            const double sx = (2.0 * (x + 0.5) / width - 1.0) * aspect * t;
            const glm::dvec3 d = glm::normalize(glm::dvec3(f) + sx * glm::dvec3(r) + sy * glm::dvec3(u));
            const Ray& ray = rays[size_t(y) * width + x];
            const double e = glm::length(glm::dvec3(to_glm(ray.dir)) - d);
            worst = std::max(worst, e);
            off += e > 2e-5;
            bad_ends += to_glm(ray.origin) != cam.eye || ray.tmin != 0.0f || !std::isinf(ray.tmax);
        }
    }
    EXPECT_EQ(off, 0u) << "largest direction error " << worst;
    EXPECT_EQ(bad_ends, 0u);
}

// The hard cases every structure is held to, 100,000 rays each: triangles lying
// exactly on the planes where grid cells (and Morton cells) meet, all
// triangles in one axis plane (flat bounds), thousands of duplicates
// (identical Morton codes), a tiny dense mesh in a huge sparse box; the mixed
// rays start both inside the scene and outside its box.
TEST_P(GpuTracerTest, TrianglesOnCellPlanes) {
    const TriangleSoup soup = test::lattice_faces(3000, 61);
    check(soup, test::mixed_rays(soup, 100000, 62), 40000, "lattice faces", kIncoherentTolerance, true);
}

TEST_P(GpuTracerTest, AllTrianglesInOneAxisPlane) {
    const TriangleSoup soup = test::one_axis_plane(5000, 63);
    check(soup, test::mixed_rays(soup, 100000, 64), 20000, "flat y = 0.25", kIncoherentTolerance, true);
}

TEST_P(GpuTracerTest, ThousandsOfDuplicateTriangles) {
    const TriangleSoup soup = test::with_duplicates(2000, 4000, 65);
    check(soup, test::mixed_rays(soup, 100000, 66), 30000, "duplicates", kIncoherentTolerance, true);
}

// Leaves of 64 or more triangles do not fit the packed stack entry: the
// kernel's unpacked variant traces them, with the same answers.
TEST(GpuTracerPackedStack, LeavesTooLargeForIt) {
    gpu::Context ctx(gpu::ContextOptions{-1, true});
    const TriangleSoup soup = test::with_duplicates(2000, 4000, 67);
    const std::vector<Ray> rays = test::mixed_rays(soup, 50000, 68);
    const std::vector<Hit> e = EmbreeTracer(soup).trace(rays);
    Params big;
    big.set("--leaf-size", 200, false);  // beyond what the command line takes
    for (const StructureType* a : test::structures_with(&StructureTraits::packed_stack)) {
        GpuTracer gpu(ctx, soup, *a, big);
        ASSERT_FALSE(gpu.packed_stack()) << a->name;
        const std::vector<Hit> g = gpu.trace(rays), c = CpuTracer(gpu.structure()).trace(rays);
        const test::Agreement vs_cpu = test::compare_hits(rays, c, g, 0.0);
        EXPECT_EQ(vs_cpu.hit_miss_differ + vs_cpu.id_differ_not_tie + vs_cpu.t_differ, 0u) << vs_cpu.summary();
        const test::Agreement vs_embree = test::compare_hits(rays, e, g, kIncoherentTolerance, &soup, true);
        EXPECT_GE(vs_embree.hit_miss_agreement(), kHitMissAgreement) << vs_embree.summary();
        EXPECT_GT(vs_embree.hits, 10000u);
    }
    EXPECT_EQ(ctx.validation_messages(), 0u) << (ctx.messages().empty() ? "" : ctx.messages()[0]);
}

TEST_P(GpuTracerTest, TeapotInAStadium) {
    TriangleSoup soup;
    add_box(soup, glm::scale(glm::translate(glm::mat4(1.0f), glm::vec3(-5000)), glm::vec3(10000)), 0);
    add_uv_sphere(soup, glm::vec3(0), 1.0f, 128, 64, 1);
    std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(-3), glm::vec3(3)}, 100000, 67);
    check(soup, rays, rays.size(), "teapot in a stadium", kPrimaryTolerance);
}

TEST_P(GpuTracerTest, RandomSoupMixedRays) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 30000, 0.05f, 68, 0);
    check(soup, test::mixed_rays(soup, 100000, 69), 40000, "uniform random soup", kIncoherentTolerance, true);
}

// The host side of the loop-budget fallback, independent of whether this
// driver ever cuts a loop short: every hit marked kIncomplete is replaced by
// the CPU reference's answer, and no other hit is touched.
TEST_P(GpuTracerTest, UnfinishedRaysAreFinishedByTheCpuReference) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 5000, 0.1f, 71, 0);
    const std::vector<Ray> rays = test::mixed_rays(soup, 20000, 72);
    GpuTracer gpu(*ctx_, soup, *GetParam());
    const std::vector<Hit> full = gpu.trace(rays);
    std::vector<Hit> hits = full;
    size_t marked = 0;
    for (size_t i = 0; i < hits.size(); i += 7, ++marked) hits[i] = Hit{0.0f, gl::kIncomplete, 0.0f, 0.0f};
    EXPECT_EQ(gpu.finish_on_cpu(rays.data(), hits.data(), hits.size()), marked);
    CpuTracer cpu(gpu.structure());
    const std::vector<Hit> reference = cpu.trace(rays);
    for (size_t i = 0; i < hits.size(); ++i) {
        const Hit& expected = i % 7 == 0 ? reference[i] : full[i];
        ASSERT_EQ(std::memcmp(&hits[i], &expected, sizeof(Hit)), 0) << "ray " << i;
    }
}

// Rays beyond llvmpipe's loop limit (test::add_loop_limit_obstacles) end
// unfinished, never with a partial answer, however the limit cuts them (in a
// leaf or cell whose walk has nothing left after it, too), and the CPU
// finishes them: every hit is the CPU twin's, closest and any.
TEST_P(GpuTracerTest, RaysBeyondTheLoopLimitAreNeverAnsweredEarly) {
    TriangleSoup soup;
    add_quad(soup, glm::vec3(-3, 0, -3), glm::vec3(-3, 0, 3), glm::vec3(3, 0, 3), glm::vec3(3, 0, -3), 0);
    test::add_loop_limit_obstacles(soup, 0);
    std::vector<Ray> rays;
    for (int y = 0; y < 40; ++y)
        for (int x = 0; x < 80; ++x) {
            const glm::vec3 o(-0.7f + 2.9f * float(x) / 80.0f, 0.2f + 1.4f * float(y) / 40.0f, 4.0f);
            rays.push_back(make_ray(o, glm::vec3(0.01f, -0.2f, -1.0f), 0.0f, 1e30f));
        }
    GpuTracer gpu(*ctx_, soup, *GetParam());
    CpuTracer cpu(gpu.structure());
    for (Query q : {Query::Closest, Query::Any}) {
        const size_t before = gpu.finished_on_cpu();
        const std::vector<Hit> g = gpu.trace(rays, q), c = cpu.trace(rays, q);
        size_t differ = 0;
        for (size_t i = 0; i < rays.size(); ++i)
            differ += q == Query::Closest ? std::memcmp(&g[i], &c[i], sizeof(Hit)) != 0
                                          : is_hit(g[i]) != is_hit(c[i]) || g[i].triangle != c[i].triangle;
        const size_t finished = gpu.finished_on_cpu() - before;
        std::printf("[ %s ] %s: %zu of %zu rays finished on the CPU, %zu differ from the CPU twin\n",
                    GetParam()->name.c_str(), q == Query::Any ? "any hit" : "closest hit", finished, rays.size(), differ);
        EXPECT_EQ(differ, 0u);
        if (q == Query::Closest) {
            EXPECT_GT(finished, 0u) << "the obstacles should exceed the loop limit";
        }
    }
}

// The BVH kernels without the robust box test's code for rays that do not
// move along an axis (kSpecStillRays) trace every ray set that has none; one
// such ray among them brings the kernels with that code. Hits are the CPU
// twin's either way; the grid has one kernel for both.
TEST_P(GpuTracerTest, KernelsForRaysThatDoNotMoveAlongAnAxisOnlyWhereThereAreSome) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 20000, 0.1f, 91, 0);
    std::vector<Ray> rays = test::mixed_rays(soup, 20000, 92);
    for (const Ray& r : rays) ASSERT_FALSE(gl::still_axis(r.dir));
    GpuTracer gpu(*ctx_, soup, *GetParam());
    CpuTracer cpu(gpu.structure());
    const auto expect_cpu_hits = [&](Query q, const char* what) {
        const std::vector<Hit> g = gpu.trace(rays, q), c = cpu.trace(rays, q);
        size_t differ = 0;
        for (size_t i = 0; i < rays.size(); ++i)
            differ += q == Query::Closest ? std::memcmp(&g[i], &c[i], sizeof(Hit)) != 0
                                          : is_hit(g[i]) != is_hit(c[i]) || g[i].triangle != c[i].triangle;
        EXPECT_EQ(differ, 0u) << what;
    };
    const auto built = [&] {
        std::string all;
        for (const std::string& p : gpu.pipelines()) all += p + "; ";
        return all;
    };
    expect_cpu_hits(Query::Closest, "no ray still");
    expect_cpu_hits(Query::Any, "no ray still, any hit");
    const bool bvh = GetParam()->traits.still_ray_code;
    EXPECT_EQ(built(), bvh ? "closest-hit; any-hit; " : "closest-hit still-rays; any-hit still-rays; ");
    // Axis-parallel rays through the soup, some from inside, some along slab planes.
    for (size_t i = 0; i < rays.size(); i += 5) {
        const int axis = int(i / 5) % 3;
        glm::vec3 d(0.0f);
        d[axis] = (i / 15) % 2 ? 1.0f : -1.0f;
        rays[i].dir = to_gl(d);
    }
    expect_cpu_hits(Query::Closest, "every fifth ray still");
    expect_cpu_hits(Query::Any, "every fifth ray still, any hit");
    EXPECT_EQ(built(), bvh ? "closest-hit; closest-hit still-rays; any-hit; any-hit still-rays; "
                           : "closest-hit still-rays; any-hit still-rays; ");
}

// Degenerate rays terminate and miss on every tracer: NaN in the origin or the
// direction, a zero direction, tmin > tmax, an empty interval; infinite
// origins too. (The README documents this.)
TEST_P(GpuTracerTest, DegenerateRaysMissWithoutHanging) {
    TriangleSoup soup;
    add_uv_sphere(soup, glm::vec3(0), 1.0f, 32, 16, 0);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    const std::vector<Ray> rays{
        make_ray(glm::vec3(nan, 0, 3), glm::vec3(0, 0, -1)),          // NaN origin
        make_ray(glm::vec3(0, 0, 3), glm::vec3(0, nan, -1)),          // NaN direction
        make_ray(glm::vec3(0, 0, 3), glm::vec3(0, 0, 0)),             // zero direction
        make_ray(glm::vec3(0, 0, 3), glm::vec3(0, 0, -1), 5.0f, 1.0f),  // tmin > tmax
        make_ray(glm::vec3(0, 0, 3), glm::vec3(0, 0, -1), 2.5f, 2.5f),  // empty interval beyond the sphere's near side
        make_ray(glm::vec3(0, 0, 3), glm::vec3(0, 0, -1), 0.0f, nan),   // NaN tmax
        make_ray(glm::vec3(inf, 0, 3), glm::vec3(-1, 0, 0)),          // infinite origin
    };
    GpuTracer gpu(*ctx_, soup, *GetParam());
    EmbreeTracer embree(soup);
    CpuTracer cpu(gpu.structure());
    for (const auto& [name, hits] : {std::pair{"gpu", gpu.trace(rays)}, std::pair{"cpu", cpu.trace(rays)},
                                     std::pair{"embree", embree.trace(rays)}}) {
        ASSERT_EQ(hits.size(), rays.size());
        for (size_t i = 0; i < rays.size(); ++i) {
            EXPECT_EQ(hits[i].triangle, gl::kNoHit) << name << ", ray " << i;
            EXPECT_EQ(hits[i].t, inf) << name << ", ray " << i;
        }
    }
    // A sane ray in the same batch still hits.
    const std::vector<Ray> one{make_ray(glm::vec3(0, 0, 3), glm::vec3(0, 0, -1))};
    EXPECT_NEAR(gpu.trace(one)[0].t, 2.0f, 1e-3f);
}

INSTANTIATE_TEST_SUITE_P(Structures, GpuTracerTest, ::testing::ValuesIn(structures()), test::structure_name);

}  // namespace
}  // namespace canopy
