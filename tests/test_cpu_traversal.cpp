// The CPU reference traversal of every structure returns exactly the
// brute-force closest hit (same triangle test, so bit for bit, ids differing
// only on exact ties), 100,000 rays per scene: a uniform random soup, a closed
// mesh, a teapot in a stadium, triangles on cell planes, a flat scene,
// thousands of duplicates, rays from inside and from outside the scene. The
// structure-specific cases live beside each builder's own tests.
#include <glm/gtc/matrix_transform.hpp>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <cstdio>

#include "accel/brute_force.h"
#include "accel/intersect.h"
#include "accel/structure.h"
#include "scene/generators.h"
#include "test_support.h"

namespace canopy {
namespace {

class CpuTraversal : public ::testing::TestWithParam<const StructureType*> {
protected:
    // Brute force runs once per ray (its closest hits serve both checks).
    test::Agreement check(const TriangleSoup& soup, const std::vector<Ray>& rays) {
        const Structure s = build_structure(soup, *GetParam());
        std::vector<Hit> brute(rays.size()), got(rays.size());
        tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) {
            brute[i] = trace_closest_brute_force(soup, rays[i]);
            got[i] = trace_cpu(s, rays[i]);
        });
        check_any_hit(s, soup, rays, brute);
        return test::expect_exact(rays, brute, got);
    }

    // The any-hit walk (the grid's runs backwards from the segment's end, the
    // BVH's takes the farther child first) on the same rays and on segments
    // cut at the brute-force closest hit: it finds a hit exactly when brute
    // force does; a segment ending at the closest hit (tmax = t, exclusive)
    // holds no hit, one ending just past it (1e-5 relative) holds one; a
    // reported hit is real.
    void check_any_hit(const Structure& s, const TriangleSoup& soup, const std::vector<Ray>& rays,
                       const std::vector<Hit>& brute) {
        std::atomic<size_t> wrong{0}, short_hit{0}, long_miss{0}, not_real{0}, segments{0};
        tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) {
            const Hit& b = brute[i];
            const Hit a = trace_cpu(s, rays[i], Query::Any);
            wrong += is_hit(a) != is_hit(b);
            if (is_hit(a)) {
                const Triangle& t = soup.triangles[a.triangle];
                float tt, u, v;
                not_real += !(intersect_triangle(RayPrep(rays[i]), t.v[0], t.v[1], t.v[2], rays[i].tmax, tt, u, v) &&
                              tt == a.t);
            }
            if (!is_hit(b) || !(b.t > rays[i].tmin)) return;
            ++segments;
            Ray cut = rays[i];
            cut.tmax = b.t;
            // Brute force finds nothing there: b is the closest hit, and tmax excludes it.
            short_hit += is_hit(trace_cpu(s, cut, Query::Any));
            // Just past it: 1e-5 relative, more than the few ulps by which the
            // box, cell and triangle arithmetic may place the same surface.
            cut.tmax = b.t + 1e-5f * std::fabs(b.t) + 1e-30f;
            long_miss += !is_hit(trace_cpu(s, cut, Query::Any));
        });
        EXPECT_EQ(wrong.load(), 0u) << "any-hit and brute force disagree on hit or miss";
        EXPECT_EQ(not_real.load(), 0u);
        EXPECT_EQ(short_hit.load(), 0u) << "a hit beyond the segment's end, of " << segments.load();
        EXPECT_EQ(long_miss.load(), 0u) << "the segment's last triangle missed, of " << segments.load();
    }
};

TEST_P(CpuTraversal, MatchesBruteForceOnRandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 5000, 0.1f, 11, 0);
    test::Agreement a = check(soup, test::mixed_rays(soup, 100000, 12));
    EXPECT_GT(a.hits, 40000u) << a.summary();
}

TEST_P(CpuTraversal, MatchesBruteForceOnClosedSphere) {
    TriangleSoup soup;
    add_uv_sphere(soup, glm::vec3(0.3f, -0.2f, 0.1f), 1.0f, 64, 32, 0);
    test::Agreement a = check(soup, test::mixed_rays(soup, 100000, 13));
    EXPECT_GT(a.hits, 50000u) << a.summary();
    // Watertight: every ray from inside the closed sphere hits it.
    const std::vector<Ray> inside =
        test::rays_from_inside(Aabb{glm::vec3(0.0f, -0.5f, -0.2f), glm::vec3(0.6f, 0.1f, 0.4f)}, 100000, 14);
    test::Agreement b = check(soup, inside);
    EXPECT_EQ(b.hits, inside.size()) << b.summary();
}

TEST_P(CpuTraversal, MatchesBruteForceOnDenseMeshInHugeSparseBox) {
    // The "teapot in a stadium": a fine sphere of radius 1 in a box 10^4 wide.
    TriangleSoup soup;
    add_box(soup, glm::scale(glm::translate(glm::mat4(1.0f), glm::vec3(-5000)), glm::vec3(10000)), 0);
    add_uv_sphere(soup, glm::vec3(0), 1.0f, 64, 32, 1);
    // Rays from around the sphere: every one hits the sphere or the walls.
    const std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(-3), glm::vec3(3)}, 100000, 15);
    test::Agreement a = check(soup, rays);
    EXPECT_EQ(a.hits, rays.size()) << a.summary();
    const Structure s = build_structure(soup, *GetParam());
    size_t sphere_hits = 0;
    for (size_t i = 0; i < rays.size(); i += 10) sphere_hits += trace_cpu(s, rays[i]).triangle >= 12;
    EXPECT_GT(sphere_hits, 500u);
}

TEST_P(CpuTraversal, MatchesBruteForceOnCellPlanes) {
    const TriangleSoup soup = test::lattice_faces(1000, 16);
    std::vector<Ray> rays = test::mixed_rays(soup, 80000, 17);
    test::add_lattice_line_rays(rays, 20000, 18);
    test::Agreement a = check(soup, rays);
    EXPECT_GT(a.hits, 40000u) << a.summary();
}

TEST_P(CpuTraversal, MatchesBruteForceOnOneAxisPlane) {
    const TriangleSoup soup = test::one_axis_plane(2000, 19);
    test::Agreement a = check(soup, test::mixed_rays(soup, 100000, 20));
    EXPECT_GT(a.hits, 20000u) << a.summary();
}

TEST_P(CpuTraversal, MatchesBruteForceOnThousandsOfDuplicates) {
    const TriangleSoup soup = test::with_duplicates(1000, 3000, 21);
    test::Agreement a = check(soup, test::mixed_rays(soup, 100000, 22));
    EXPECT_GT(a.hits, 30000u) << a.summary();
}

TEST_P(CpuTraversal, MatchesBruteForceFromInsideAndOutsideTheScene) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 3000, 0.1f, 23, 0);
    // Half the rays start inside the scene's box, half far outside it.
    std::vector<Ray> rays = test::rays_from_inside(Aabb{glm::vec3(-0.9f), glm::vec3(0.9f)}, 50000, 24);
    std::mt19937_64 rng(25);
    for (int i = 0; i < 50000; ++i) {
        const glm::vec3 o = 20.0f * test::random_unit(rng);
        rays.push_back(make_ray(o, test::random_in(rng, Aabb{glm::vec3(-1), glm::vec3(1)}) - o));
    }
    test::Agreement a = check(soup, rays);
    EXPECT_GT(a.hits, 40000u) << a.summary();
}

INSTANTIATE_TEST_SUITE_P(Structures, CpuTraversal, ::testing::ValuesIn(structures()), test::structure_name);

}  // namespace
}  // namespace canopy

namespace canopy {
namespace {

// The watertight test's t comes from the triangle's plane: inside a slab
// 3e11 wide and 1e5 tall, rays that travel mostly sideways hit its top with
// t within a few float roundings of the exact (double) t, where the sheared
// t of Woop et al. (--triangle woop) cancels terms near 1e11 and is off by
// far more (or misses).
TEST(TriangleTest, WatertightTakesTFromThePlaneFarFromTheOrigin) {
    const float h = 1.5e11f, top = 1e5f;
    const glm::vec3 v0(-h, -h, top), v1(h, -h, top), v2(h, h, top);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Accuracy woop;
    woop.triangle = TriangleTest::Woop;
    int checked = 0, woop_off = 0;
    for (int i = 0; i < 2000; ++i) {
        const glm::vec3 o(float(0.9 * h * u(rng)), float(-0.9 * h * std::fabs(u(rng))), float(5e4 * (1.0 + 0.9 * u(rng))));
        glm::vec3 d(float(u(rng)), float(u(rng)), float(0.05 + 0.05 * std::fabs(u(rng))));
        const Ray ray = make_ray(o, d);
        const double exact = (double(top) - double(o.z)) / double(d.z);
        float t = 0, bu = 0, bv = 0;
        if (!intersect_triangle_watertight(RayPrep(ray), v0, v1, v2, ray.tmax, t, bu, bv)) continue;  // past the diagonal
        ++checked;
        EXPECT_NEAR(double(t), exact, 4.0 * 0x1p-24 * exact) << "ray " << i;
        float tw = 0;
        const bool hit = intersect_triangle_watertight(RayPrep(ray, woop), v0, v1, v2, ray.tmax, tw, bu, bv);
        woop_off += !hit || std::fabs(double(tw) - exact) > 1e-3 * exact;
    }
    EXPECT_GT(checked, 500);
    EXPECT_GT(woop_off, checked / 10) << "the sheared t was accurate on these rays: the case no longer shows its loss";
    std::printf("[ plane t ] %d rays, the sheared t off by more than 1e-3 (or a miss) on %d\n", checked, woop_off);
}

}  // namespace
}  // namespace canopy
