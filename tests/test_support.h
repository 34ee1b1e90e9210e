// Shared by the tests: ray sets, scene generators' shortcuts, and the one rule
// by which two tracers' hits are compared.
#pragma once

#define GLM_ENABLE_EXPERIMENTAL

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include <glm/glm.hpp>
#include <glm/gtx/component_wise.hpp>

#include <tbb/parallel_for.h>

#include "accel/brute_force.h"
#include "accel/ray.h"
#include "accel/registry.h"
#include "trace/backend.h"
#include "gpu/context.h"
#include "render/image_io.h"
#include "trace/compare.h"
#include "scene/generators.h"
#include "scene/triangle_soup.h"

namespace canopy {
// A suite's parameter printed as the structure's name (not its address).
inline void PrintTo(const StructureType* t, std::ostream* os) { *os << (t ? t->name : "none"); }
}  // namespace canopy

namespace canopy::test {

// The suites run over every registered structure (ValuesIn(structures())),
// named after it.
inline std::string structure_name(const ::testing::TestParamInfo<const StructureType*>& info) {
    return info.param->name;
}
// The registered structures that have a trait.
inline std::vector<const StructureType*> structures_with(bool StructureTraits::*trait) {
    std::vector<const StructureType*> out;
    for (const StructureType* t : structures())
        if (t->traits.*trait) out.push_back(t);
    return out;
}
// The first registered structure of each kernel family: where a check is about
// the kernels and one structure per kernel is enough.
inline std::vector<const StructureType*> one_per_family() {
    std::vector<const StructureType*> out;
    for (const StructureType* t : structures())
        if (std::none_of(out.begin(), out.end(), [&](const StructureType* o) { return o->family == t->family; }))
            out.push_back(t);
    return out;
}
// Three clusters of different sizes and densities, and a sphere apart.
inline TriangleSoup clustered_soup() {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(0.0f), glm::vec3(1.0f)}, 1500, 0.05f, 7, 0);
    add_random_soup(soup, Aabb{glm::vec3(5.0f, 0.0f, 0.0f), glm::vec3(5.5f, 3.0f, 0.5f)}, 700, 0.1f, 8, 0);
    add_uv_sphere(soup, glm::vec3(2.0f, 4.0f, 1.0f), 0.7f, 24, 12, 0);
    return soup;
}
inline double uniform(std::mt19937_64& rng, double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// Boxes compared exactly, ordered (to compare sets of them), nested.
inline bool same_box(const Aabb& a, const Aabb& b) { return a.lo == b.lo && a.hi == b.hi; }
inline bool box_less(const Aabb& a, const Aabb& b) {
    return std::tie(a.lo.x, a.lo.y, a.lo.z, a.hi.x, a.hi.y, a.hi.z) <
           std::tie(b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z);
}
inline bool inside(const Aabb& inner, const Aabb& outer) {
    return glm::all(glm::greaterThanEqual(inner.lo, outer.lo)) && glm::all(glm::lessThanEqual(inner.hi, outer.hi));
}

inline std::vector<Backend> as_backends(const std::vector<const StructureType*>& types) {
    std::vector<Backend> out;
    for (const StructureType* t : types) out.push_back(Backend{t});
    return out;
}

inline glm::vec3 random_unit(std::mt19937_64& rng) {
    std::normal_distribution<float> n(0.0f, 1.0f);
    for (;;) {
        glm::vec3 v(n(rng), n(rng), n(rng));
        float l = glm::length(v);
        if (l > 1e-6f) return v / l;
    }
}

inline glm::vec3 random_in(std::mt19937_64& rng, const Aabb& b) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    return b.lo + glm::vec3(u(rng), u(rng), u(rng)) * b.extent();
}

// `b` scaled about its centre; every axis at least a quarter of the longest,
// so rays from a flat scene's box do not all start in its plane.
inline Aabb grown(const Aabb& b, float factor) {
    const glm::vec3 e = b.extent();
    const float longest = std::max({e.x, e.y, e.z});
    glm::vec3 c = b.center(), h = 0.5f * factor * glm::max(e, glm::vec3(0.25f * longest));
    return Aabb{c - h, c + h};
}

// Half the rays start anywhere in twice the scene box and go anywhere; half
// start there and aim at a random point of a random triangle, so most hit.
inline std::vector<Ray> mixed_rays(const TriangleSoup& soup, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::uniform_int_distribution<size_t> pick(0, soup.size() - 1);
    const Aabb box = grown(soup.bounds(), 2.0f);
    std::vector<Ray> rays;
    rays.reserve(count);
    for (size_t i = 0; i < count; ++i) {
        glm::vec3 o = random_in(rng, box);
        glm::vec3 d;
        if (i % 2 == 0) {
            d = random_unit(rng);
        } else {
            const Triangle& t = soup.triangles[pick(rng)];
            float a = u(rng), b = u(rng);
            if (a + b > 1.0f) { a = 1.0f - a; b = 1.0f - b; }
            d = t.v[0] + a * (t.v[1] - t.v[0]) + b * (t.v[2] - t.v[0]) - o;
            if (glm::length(d) < 1e-12f) d = random_unit(rng);
        }
        rays.push_back(make_ray(o, d));
    }
    return rays;
}

// Rays from random points inside `inner` in random directions.
inline std::vector<Ray> rays_from_inside(const Aabb& inner, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<Ray> rays;
    rays.reserve(count);
    for (size_t i = 0; i < count; ++i) rays.push_back(make_ray(random_in(rng, inner), random_unit(rng)));
    return rays;
}

// The hard-case scenes every structure is held to.

// `count` unit faces on the integer lattice [0,16]^3: triangles lying exactly
// on the planes where grid cells (and Morton cells) meet.
inline TriangleSoup lattice_faces(int count, uint64_t seed) {
    TriangleSoup soup;
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> cell(0, 15), axis(0, 2);
    for (int i = 0; i < count; ++i) {
        const int a = axis(rng);
        glm::vec3 p(cell(rng), cell(rng), cell(rng));
        glm::vec3 e1(0.0f), e2(0.0f);
        e1[(a + 1) % 3] = 1.0f;
        e2[(a + 2) % 3] = 1.0f;
        soup.add(p, p + e1, p + e1 + e2, 0);
        soup.add(p, p + e1 + e2, p + e2, 0);
    }
    return soup;
}

// Axis-parallel rays along the lines of lattice_faces' unit lattice (the
// other coordinates integers in [0, 16]), from either end: where cell,
// Morton, slab and split planes all coincide with triangle edges. With
// `signed_zeros`, every third ray has a zero of either sign along a second axis.
inline void add_lattice_line_rays(std::vector<Ray>& rays, int count, uint64_t seed, bool signed_zeros = false) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> k(0, 16), axis(0, 2);
    for (int i = 0; i < count; ++i) {
        glm::vec3 o(k(rng), k(rng), k(rng)), d(0.0f);
        const int a = axis(rng);
        o[a] = i % 2 ? -1.0f : 17.0f;
        d[a] = i % 2 ? 1.0f : -1.0f;
        if (signed_zeros && i % 3 == 0) d[(a + 1) % 3] = i % 2 ? -0.0f : 0.0f;
        rays.push_back(make_ray(o, d));
    }
}

// `count` small triangles all in the plane y = 0.25: flat bounds everywhere.
inline TriangleSoup one_axis_plane(int count, uint64_t seed) {
    TriangleSoup soup;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (int i = 0; i < count; ++i) {
        glm::vec3 a(u(rng), 0.25f, u(rng));
        soup.add(a, a + glm::vec3(0.05f * u(rng), 0.0f, 0.05f), a + glm::vec3(0.05f, 0.0f, 0.05f * u(rng)), 0);
    }
    return soup;
}

// A random soup of `others` triangles plus `copies` copies of one triangle:
// identical boxes, centroids and Morton codes.
inline TriangleSoup with_duplicates(int others, int copies, uint64_t seed) {
    TriangleSoup soup;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f), s(-0.1f, 0.1f);
    for (int i = 0; i < others; ++i) {
        glm::vec3 a(u(rng), u(rng), u(rng));
        soup.add(a, a + glm::vec3(s(rng), s(rng), s(rng)), a + glm::vec3(s(rng), s(rng), s(rng)), 0);
    }
    for (int i = 0; i < copies; ++i) soup.add(glm::vec3(0.1f, 0.1f, 0.1f), glm::vec3(0.4f, 0.1f, 0.1f), glm::vec3(0.1f, 0.4f, 0.1f), 0);
    return soup;
}

// Work beyond llvmpipe's loop limit (65,535 iterations of a SIMD packet's
// loops, all loops together): rays from +z through the square x, y in
// [-0.5, 0.5] x [0.5, 1.5] meet `stack_quads` coincident quads (`stack_material`),
// which a grid's rays test copy by copy in their cells; through x in [1, 2],
// y in [0.3, 1.3] but off its diagonal, they enter the boxes of 80,000
// parallel slivers along that diagonal, 1e-5 apart in z from 0 down, and
// miss every one, so a BVH walk tests them all whatever its order.
inline void add_loop_limit_obstacles(TriangleSoup& soup, uint32_t stack_material, int stack_quads = 20000) {
    for (int k = 0; k < stack_quads; ++k) {
        soup.add(glm::vec3(-0.5f, 0.5f, 0), glm::vec3(0.5f, 0.5f, 0), glm::vec3(0.5f, 1.5f, 0), stack_material);
        soup.add(glm::vec3(-0.5f, 0.5f, 0), glm::vec3(0.5f, 1.5f, 0), glm::vec3(-0.5f, 1.5f, 0), stack_material);
    }
    for (int k = 0; k < 80000; ++k) {
        const float z = -1e-5f * float(k);
        soup.add(glm::vec3(1.0f, 0.3f, z), glm::vec3(2.0f, 1.3f, z), glm::vec3(1.999f, 1.3f, z), stack_material);
    }
}

// The comparison rule (src/trace/compare.h), shared with canopy bench.
using canopy::Agreement;
using canopy::compare_hits;
using canopy::edge_distance;

// Two traversals that run the same triangle test must give the same hit: t
// bit for bit, the same u, v, and a different id only where two triangles
// give that very t. Records failures; returns the comparison.
inline Agreement expect_exact(const std::vector<Ray>& rays, const std::vector<Hit>& reference,
                              const std::vector<Hit>& got) {
    Agreement a = compare_hits(rays, reference, got, 0.0);
    EXPECT_EQ(a.hit_miss_differ, 0u) << a.summary();
    EXPECT_EQ(a.id_differ_not_tie, 0u) << a.summary();
    EXPECT_EQ(a.t_differ, 0u) << a.summary();
    size_t same_bits = 0, same_id = 0;
    for (size_t i = 0; i < reference.size(); ++i) {
        if (is_hit(reference[i]) && reference[i].triangle == got[i].triangle) {
            ++same_id;
            same_bits += std::memcmp(&reference[i], &got[i], sizeof(Hit)) == 0;
        }
    }
    EXPECT_EQ(same_bits, same_id) << "hits on the same triangle must be bit-identical";
    return a;
}

// Runs two traversals on every ray (on all cores) and holds them to
// expect_exact: `reference` and `other` map a Ray to a Hit.
template <class Reference, class Other>
Agreement expect_traversals_agree(const std::vector<Ray>& rays, Reference reference, Other other) {
    std::vector<Hit> a(rays.size()), b(rays.size());
    tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) {
        a[i] = reference(rays[i]);
        b[i] = other(rays[i]);
    });
    return expect_exact(rays, a, b);
}

// The brute-force closest hit over the soup against `traversal`.
template <class Traversal>
Agreement expect_matches_brute_force(const TriangleSoup& soup, const std::vector<Ray>& rays, Traversal traversal) {
    return expect_traversals_agree(
        rays, [&](const Ray& r) { return trace_closest_brute_force(soup, r); }, traversal);
}

// A fresh, empty directory for the running test: `prefix`, the process id, a
// counter and the test's name, under the system's temporary directory.
inline std::filesystem::path fresh_test_dir(const std::string& prefix) {
    static std::atomic<int> counter{0};
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() /
        (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + "_" + info->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

// ../shared/scenes beside the project (present in CI), or CANOPY_SHARED_SCENES.
inline std::filesystem::path shared_scenes() {
    if (const char* env = std::getenv("CANOPY_SHARED_SCENES")) return env;
    return std::filesystem::path(CANOPY_SOURCE_DIR) / ".." / "shared" / "scenes";
}

// Pixels where some channel differs by more than `tolerance` (of 255).
inline size_t differing_pixels(const Image& a, const Image& b, int tolerance) {
    size_t n = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i)
        for (int c = 0; c < 4; ++c) {
            const int x = int((a.pixels[i] >> (8 * c)) & 0xFFu), y = int((b.pixels[i] >> (8 * c)) & 0xFFu);
            if (std::abs(x - y) > tolerance) {
                ++n;
                break;
            }
        }
    return n;
}

// A fixture with a Vulkan context under the validation layer: every test
// fails on any message the layer reports. `Base` is ::testing::Test or a
// parameterised TestWithParam<...>.
template <class Base = ::testing::Test>
class VulkanTest : public Base {
protected:
    void SetUp() override { ctx_ = std::make_unique<gpu::Context>(gpu::ContextOptions{-1, true}); }
    void TearDown() override {
        ASSERT_TRUE(ctx_->validation_enabled());
        EXPECT_EQ(ctx_->validation_messages(), 0u) << (ctx_->messages().empty() ? "" : ctx_->messages()[0]);
    }
    std::unique_ptr<gpu::Context> ctx_;
};

}  // namespace canopy::test
