// The uniform grid: the triangle-box test agrees with exact polygon clipping,
// every cell lists exactly the triangles that overlap it, the resolution follows
// pbrt-v2's heuristic, and the CPU 3D-DDA over the flattened grid returns
// exactly the brute-force closest hit.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <limits>

#include <tbb/parallel_for.h>

#include <glm/gtc/matrix_transform.hpp>

#include "accel/bvh/bvh_traversal.h"
#include "accel/grid/grid_builder.h"
#include "accel/grid/grid_stats.h"
#include "accel/structure.h"
#include "accel/sah/sah_builder.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "accel/grid/grid_overlay.h"
#include "test_support.h"
#include "verify/verify.h"

namespace canopy {
namespace {

using test::Agreement;

// --- Reference overlap: Sutherland-Hodgman clipping in double precision. ---

// Clips the triangle polygon against the 6 planes of [lo, hi] (points on a
// plane are inside) and reports whether anything is left. Degenerate
// triangles clip as their segment or point.
bool clip_overlaps(const Triangle& t, const glm::dvec3& lo, const glm::dvec3& hi) {
    glm::dvec3 poly[16], next[16];
    int n = 3;
    for (int i = 0; i < 3; ++i) poly[i] = glm::dvec3(t.v[i]);
    for (int a = 0; a < 3; ++a) {
        for (int side = 0; side < 2; ++side) {
            const double plane = side == 0 ? lo[a] : hi[a];
            auto inside = [&](const glm::dvec3& p) { return side == 0 ? p[a] >= plane : p[a] <= plane; };
            int m = 0;
            for (int i = 0; i < n; ++i) {
                const glm::dvec3& p = poly[i];
                const glm::dvec3& q = poly[(i + 1) % n];
                const bool pin = inside(p), qin = inside(q);
                if (pin) next[m++] = p;
                if (pin != qin) {
                    glm::dvec3 x = p + (q - p) * ((plane - p[a]) / (q[a] - p[a]));
                    x[a] = plane;
                    next[m++] = x;
                }
            }
            if (m == 0) return false;
            n = m;
            std::copy(next, next + m, poly);
        }
    }
    return true;
}

bool clip_overlaps(const Triangle& t, const Aabb& box, double grow = 0.0) {
    return clip_overlaps(t, glm::dvec3(box.lo) - grow, glm::dvec3(box.hi) + grow);
}

Triangle tri(glm::vec3 a, glm::vec3 b, glm::vec3 c) { return Triangle{{a, b, c}}; }

TEST(TriangleBoxOverlap, HandCases) {
    const Aabb box{glm::vec3(0), glm::vec3(1)};
    struct Case {
        const char* name;
        Triangle t;
        bool overlap;
    };
    const Case cases[] = {
        {"fully inside", tri({0.2f, 0.2f, 0.2f}, {0.8f, 0.3f, 0.4f}, {0.5f, 0.7f, 0.6f}), true},
        {"box inside the triangle's plane region",
         tri({-10, -10, 0.5f}, {10, -10, 0.5f}, {0, 10, 0.5f}), true},
        {"tilted plane through the box", tri({-5, -5, -4}, {5, -5, 6}, {0, 5, 1}), true},
        {"edge crosses, no vertex inside", tri({-1, 0.5f, 0.5f}, {2, 0.5f, 0.5f}, {0.5f, 5, 5}), true},
        {"disjoint, bounding boxes overlap", tri({0.8f, 2, 0.5f}, {2, 0.8f, 0.5f}, {2, 2, 0.5f}), false},
        {"disjoint, bounding boxes overlap, tilted", tri({1.5f, 0, 0}, {0, 1.5f, 0}, {0, 0, 1.5f + 1.0f}), true},
        {"disjoint beyond the corner plane", tri({3.2f, 0, 0}, {0, 3.2f, 0}, {0, 0, 3.2f}), false},
        {"touching the corner plane", tri({3, 0, 0}, {0, 3, 0}, {0, 0, 3}), true},
        {"lying on a face", tri({0.2f, 0.2f, 1}, {0.8f, 0.2f, 1}, {0.5f, 0.8f, 1}), true},
        {"touching a face from outside", tri({0.5f, 0.5f, 1}, {0.5f, 2, 3}, {2, 0.5f, 3}), true},
        {"touching a corner with a vertex", tri({1, 1, 1}, {2, 1, 3}, {3, 2, 1}), true},
        {"touching an edge with an edge", tri({1, -1, 0.5f}, {1, 2, 0.5f}, {3, 0, 0.5f}), true},
        {"just off a face", tri({0.5f, 0.5f, 1.001f}, {0.5f, 2, 3}, {2, 0.5f, 3}), false},
        {"segment through the box", tri({-1, -1, -1}, {2, 2, 2}, {2, 2, 2}), true},
        {"collinear segment through the box", tri({-1, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f}, {2, 0.5f, 0.5f}), true},
        {"segment passing the corner, boxes overlap", tri({0.5f, 1.6f, 0.5f}, {1.6f, 0.5f, 0.5f}, {1.6f, 0.5f, 0.5f}), false},
        {"segment touching the box's edge", tri({0.5f, 1.5f, 0.5f}, {1.5f, 0.5f, 0.5f}, {1.5f, 0.5f, 0.5f}), true},
        {"point inside", tri({0.5f, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f}), true},
        {"point on a corner", tri({1, 1, 1}, {1, 1, 1}, {1, 1, 1}), true},
        {"point outside", tri({1.5f, 0.5f, 0.5f}, {1.5f, 0.5f, 0.5f}, {1.5f, 0.5f, 0.5f}), false},
        {"far away", tri({5, 5, 5}, {6, 5, 5}, {5, 6, 5}), false},
    };
    for (const Case& c : cases) {
        EXPECT_EQ(clip_overlaps(c.t, box), c.overlap) << "reference disagrees with the hand answer: " << c.name;
        EXPECT_EQ(triangle_overlaps_box(c.t, box), c.overlap) << c.name;
    }
    // The box test alone (bounding boxes overlap) would say yes here.
    const Triangle t = tri({0.8f, 2, 0.5f}, {2, 0.8f, 0.5f}, {2, 2, 0.5f});
    EXPECT_FALSE(t.bounds().lo.x > box.hi.x || t.bounds().lo.y > box.hi.y);
}

TEST(TriangleBoxOverlap, AgreesWithPolygonClippingOnRandomPairs) {
    std::mt19937_64 rng(101);
    std::uniform_real_distribution<float> sym(-1.0f, 1.0f), unit(0.0f, 1.0f);
    const double margin = 1e-6;  // relative to the pair's size, below
    size_t overlap = 0, disjoint_boxes_meet = 0, disjoint = 0, undecided = 0, degenerate = 0;
    for (int i = 0; i < 300000; ++i) {
        const float size = std::exp(std::log(0.01f) + unit(rng) * std::log(300.0f));
        const glm::vec3 a(sym(rng), sym(rng), sym(rng));
        glm::vec3 b = a + size * glm::vec3(sym(rng), sym(rng), sym(rng));
        glm::vec3 c = a + size * glm::vec3(sym(rng), sym(rng), sym(rng));
        switch (i % 20) {  // zero-area triangles: segments and points
            case 0: c = b; break;
            case 1: c = a; break;
            case 2: b = c = a; break;
            case 3: b = a + glm::vec3(size * sym(rng), 0, 0); c = a + 2.0f * (b - a); break;
            default: break;
        }
        degenerate += i % 20 < 4;
        const Triangle t = tri(a, b, c);
        const glm::vec3 center = a + size * glm::vec3(sym(rng), sym(rng), sym(rng));
        const glm::vec3 half = size * (0.02f + 0.5f * glm::vec3(unit(rng), unit(rng), unit(rng)));
        const Aabb box{center - half, center + half};
        const bool sure_in = clip_overlaps(t, box, -margin * size), maybe_in = clip_overlaps(t, box, margin * size);
        if (sure_in != maybe_in) {
            ++undecided;
            continue;
        }
        const bool got = triangle_overlaps_box(t, box);
        ASSERT_EQ(got, sure_in) << "pair " << i;
        const Aabb tb = t.bounds();
        const bool boxes_meet = !(glm::any(glm::greaterThan(tb.lo, box.hi)) || glm::any(glm::lessThan(tb.hi, box.lo)));
        overlap += sure_in;
        disjoint += !sure_in;
        disjoint_boxes_meet += !sure_in && boxes_meet;
    }
    EXPECT_GT(overlap, 30000u);
    EXPECT_GT(disjoint_boxes_meet, 10000u) << "too few pairs that separate the exact test from a box test";
    EXPECT_LT(undecided, 100u);
    RecordProperty("overlap", int(overlap));
    RecordProperty("disjoint", int(disjoint));
    RecordProperty("disjoint_with_boxes_meeting", int(disjoint_boxes_meet));
}

// `count` triangles in the plane z = `z` (each within `size` of its first
// vertex, inside [0, 1]^2 grown by `size`).
void add_flat_soup(TriangleSoup& soup, float z, size_t count, float size, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f), sym(-1.0f, 1.0f);
    for (size_t i = 0; i < count; ++i) {
        const glm::vec3 a(unit(rng), unit(rng), z);
        soup.add(a, a + size * glm::vec3(sym(rng), sym(rng), 0.0f), a + size * glm::vec3(sym(rng), sym(rng), 0.0f), 0);
    }
}

// --- Structure. ---

// Bounds and the epsilon the test allows for conservative insertion: twice the
// builder's (1e-5 of the longest axis + 2e-6 of the largest coordinate).
double allowed_epsilon(const Aabb& b) {
    const glm::dvec3 e = glm::dvec3(b.hi) - glm::dvec3(b.lo);
    const glm::dvec3 m = glm::max(glm::abs(glm::dvec3(b.lo)), glm::abs(glm::dvec3(b.hi)));
    return 2.0 * (1e-5 * std::max({e.x, e.y, e.z}) + 2e-6 * std::max({m.x, m.y, m.z}));
}

void check_structure(const Grid& grid, const TriangleSoup& soup) {
    ASSERT_EQ(grid.cell_start.size(), grid.cell_count() + 1);
    ASSERT_EQ(grid.cell_start.front(), 0u);
    ASSERT_EQ(grid.cell_start.back(), grid.refs.size());
    for (size_t c = 0; c < grid.cell_count(); ++c) {
        ASSERT_LE(grid.cell_start[c], grid.cell_start[c + 1]);
        for (uint32_t k = grid.cell_start[c] + 1; k < grid.cell_start[c + 1]; ++k)
            ASSERT_LT(grid.refs[k - 1], grid.refs[k]) << "refs must ascend within a cell";
    }
    // Cells tile the bounds exactly.
    const Aabb first = grid.cell_bounds(0, 0, 0), last = grid.cell_bounds(grid.res.x - 1, grid.res.y - 1, grid.res.z - 1);
    EXPECT_EQ(first.lo, grid.bounds.lo);
    EXPECT_EQ(last.hi, grid.bounds.hi);
    for (int x = 0; x + 1 < grid.res.x; ++x) EXPECT_EQ(grid.cell_bounds(x, 0, 0).hi.x, grid.cell_bounds(x + 1, 0, 0).lo.x);

    // Every cell against all triangles (whose boxes come near it), exact clip test.
    const double eps = allowed_epsilon(grid.bounds);
    std::vector<Aabb> boxes(soup.size());
    for (size_t i = 0; i < soup.size(); ++i) boxes[i] = soup.triangles[i].bounds();
    std::atomic<size_t> missing{0}, extra{0}, refs_checked{0};
    tbb::parallel_for(0, grid.res.z, [&](int z) {
        for (int y = 0; y < grid.res.y; ++y) {
            for (int x = 0; x < grid.res.x; ++x) {
                const size_t c = grid.cell_index(x, y, z);
                const Aabb cell = grid.cell_bounds(x, y, z);
                const uint32_t* b = grid.refs.data() + grid.cell_start[c];
                const uint32_t* e = grid.refs.data() + grid.cell_start[c + 1];
                for (uint32_t id = 0; id < soup.size(); ++id) {
                    const Aabb& tb = boxes[id];
                    const bool near = !(glm::any(glm::greaterThan(glm::dvec3(tb.lo), glm::dvec3(cell.hi) + eps)) ||
                                        glm::any(glm::lessThan(glm::dvec3(tb.hi), glm::dvec3(cell.lo) - eps)));
                    const bool listed = std::binary_search(b, e, id);
                    if (!near) {
                        if (listed) ++extra;
                        continue;
                    }
                    const Triangle& t = soup.triangles[id];
                    if (clip_overlaps(t, cell) && !listed) ++missing;
                    if (listed && !clip_overlaps(t, cell, eps)) ++extra;
                    refs_checked += listed;
                }
            }
        }
    });
    EXPECT_EQ(missing.load(), 0u) << "cells must list every triangle that overlaps them";
    EXPECT_EQ(extra.load(), 0u) << "cells must list no triangle farther than epsilon";
    EXPECT_EQ(refs_checked.load(), grid.refs.size());
}

TEST(GridBuilder, CellsListExactlyTheOverlappingTriangles) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(0.15f), glm::vec3(0.85f)}, 3000, 0.15f, 21, 0);
    // Triangles on cell planes (the grid is the unit cube in 20 cells: plane i
    // is i * 0.05f, computed as the builder does), zero-area ones, and big ones.
    soup.add(glm::vec3(0), glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), 0);
    soup.add(glm::vec3(1), glm::vec3(0, 1, 1), glm::vec3(1, 0, 1), 0);
    std::mt19937_64 rng(22);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    for (int i = 0; i <= 20; ++i) {
        const float p = float(i) * (1.0f / 20.0f);
        soup.add(glm::vec3(p, unit(rng), unit(rng)), glm::vec3(p, unit(rng), unit(rng)), glm::vec3(p, unit(rng), unit(rng)), 0);
        soup.add(glm::vec3(unit(rng), p, unit(rng)), glm::vec3(unit(rng), p, unit(rng)), glm::vec3(unit(rng), p, unit(rng)), 0);
        const glm::vec3 a(unit(rng), unit(rng), unit(rng)), b(unit(rng), unit(rng), unit(rng));
        soup.add(a, b, b, 0);
        soup.add(a, a, a, 0);
        soup.add(glm::vec3(a.x, a.y, p), glm::vec3(b.x, a.y, p), glm::vec3(b.x, a.y, p), 0);
    }
    soup.add(glm::vec3(-0.0f, 0.1f, 0.0f), glm::vec3(1, 0.9f, 0.2f), glm::vec3(0.3f, 0.2f, 1), 0);
    GridBuilder::Config config;
    config.max_resolution = 20;
    const Grid grid = GridBuilder::build(soup, config);
    ASSERT_EQ(grid.res, glm::ivec3(20));
    EXPECT_EQ(grid.bounds.lo, glm::vec3(0));
    EXPECT_EQ(grid.bounds.hi, glm::vec3(1));
    check_structure(grid, soup);
}

TEST(GridBuilder, FlatAndDuplicateInputIsWellFormed) {
    TriangleSoup soup;
    add_flat_soup(soup, 0.25f, 1500, 0.1f, 23);
    for (int i = 0; i < 500; ++i) soup.add(glm::vec3(0, 0, 0.25f), glm::vec3(0.3f, 0, 0.25f), glm::vec3(0, 0.3f, 0.25f), 0);
    const Grid grid = GridBuilder::build(soup);
    EXPECT_EQ(grid.res.z, 1);
    EXPECT_LT(grid.bounds.lo.z, 0.25f);
    EXPECT_GT(grid.bounds.hi.z, 0.25f);
    check_structure(grid, soup);
}

TEST(GridBuilder, ResolutionFollowsTheDensityHeuristic) {
    // N = 1000 in a cube: 3 * 1000^(1/3) = 30 cells on every axis.
    TriangleSoup cube;
    add_random_soup(cube, Aabb{glm::vec3(0.05f), glm::vec3(0.95f)}, 998, 0.05f, 24, 0);
    cube.add(glm::vec3(0), glm::vec3(0), glm::vec3(0), 0);
    cube.add(glm::vec3(1), glm::vec3(1), glm::vec3(1), 0);
    EXPECT_EQ(GridBuilder::build(cube).res, glm::ivec3(30));
    GridBuilder::Config dense;
    dense.density = 1.0f;
    EXPECT_EQ(GridBuilder::build(cube, dense).res, glm::ivec3(10));

    // A 4 x 2 x 1 box: the same cell size on every axis.
    TriangleSoup box;
    add_random_soup(box, Aabb{glm::vec3(0.05f), glm::vec3(3.95f, 1.95f, 0.95f)}, 998, 0.05f, 25, 0);
    box.add(glm::vec3(0), glm::vec3(0), glm::vec3(0), 0);
    box.add(glm::vec3(4, 2, 1), glm::vec3(4, 2, 1), glm::vec3(4, 2, 1), 0);
    EXPECT_EQ(GridBuilder::build(box).res, glm::ivec3(30, 15, 8));  // 7.5 rounds up, as in pbrt

    // Clamped per axis, then all axes shrunk together to fit max_cells.
    GridBuilder::Config small;
    small.max_resolution = 12;
    EXPECT_EQ(GridBuilder::build(box, small).res, glm::ivec3(12, 12, 8));
    small.max_resolution = 512;
    small.max_cells = 500;
    const Grid g = GridBuilder::build(box, small);
    EXPECT_LE(g.cell_count(), 500u);
    EXPECT_GE(g.cell_count(), 250u);
    EXPECT_NEAR(double(g.res.x) / g.res.y, 2.0, 0.35);
    check_structure(g, box);

    // A flat (zero-extent) axis gets one cell of positive width.
    TriangleSoup flat;
    add_flat_soup(flat, 5.0f, 1000, 0.05f, 26);
    const Grid f = GridBuilder::build(flat);
    EXPECT_EQ(f.res.z, 1);
    EXPECT_GT(f.bounds.hi.z - f.bounds.lo.z, 0.0f);
    const FlatGrid ff = flatten_grid(f, flat);
    EXPECT_TRUE(std::isfinite(ff.header.inv_cell.z));

    // No triangles at all: one empty cell, every ray misses.
    TriangleSoup none;
    const Grid e = GridBuilder::build(none);
    EXPECT_EQ(e.cell_count(), 1u);
    EXPECT_TRUE(e.refs.empty());
    EXPECT_FALSE(is_hit(trace_cpu(flatten_grid(e, none), make_ray(glm::vec3(0.5f, 0.5f, -1), glm::vec3(0, 0, 1)))));
}

TEST(GridBuilder, FlattenedLayout) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-2, 0, 1), glm::vec3(3, 1, 2)}, 2000, 0.1f, 27, 0);
    const Grid grid = GridBuilder::build(soup);
    const FlatGrid flat = flatten_grid(grid, soup);
    const gl::GpuGridHeader& h = flat.header;
    EXPECT_EQ(h.res_x, uint32_t(grid.res.x));
    EXPECT_EQ(h.res_y, uint32_t(grid.res.y));
    EXPECT_EQ(h.res_z, uint32_t(grid.res.z));
    EXPECT_EQ(h.cell_count, grid.cell_count());
    EXPECT_EQ(h.lo.x, grid.bounds.lo.x);
    EXPECT_EQ(h.hi.z, grid.bounds.hi.z);
    EXPECT_EQ(h.cell_size.x, (grid.bounds.hi.x - grid.bounds.lo.x) / float(grid.res.x));
    EXPECT_EQ(h.inv_cell.y, 1.0f / h.cell_size.y);
    const Aabb c = grid.cell_bounds(1, 2, 3);
    EXPECT_EQ(c.lo.x, h.lo.x + 1.0f * h.cell_size.x);
    EXPECT_EQ(c.hi.z, h.lo.z + 4.0f * h.cell_size.z);
    ASSERT_EQ(flat.data.size(), grid.cell_count() + 1 + grid.refs.size());
    EXPECT_TRUE(std::equal(grid.cell_start.begin(), grid.cell_start.end(), flat.data.begin()));
    EXPECT_TRUE(std::equal(grid.refs.begin(), grid.refs.end(), flat.data.begin() + grid.cell_start.size()));
    ASSERT_EQ(flat.triangles.size(), soup.size());
    for (uint32_t i = 0; i < soup.size(); i += 97) {
        EXPECT_EQ(flat.triangles[i].id, i);
        EXPECT_EQ(flat.triangles[i].v2.y, soup.triangles[i].v[2].y);
    }
    EXPECT_EQ(flat.bytes(), sizeof(h) + flat.data.size() * 4 + flat.triangles.size() * sizeof(gl::GpuTriangle));

    // Taking the grid's storage (build_structure's way) gives the same layout.
    Grid taken = grid;
    const FlatGrid moved = flatten_grid(std::move(taken), soup);
    EXPECT_EQ(moved.data, flat.data);
    EXPECT_EQ(std::memcmp(&moved.header, &flat.header, sizeof(h)), 0);
    ASSERT_EQ(moved.triangles.size(), flat.triangles.size());
    EXPECT_EQ(std::memcmp(moved.triangles.data(), flat.triangles.data(), flat.triangles.size() * sizeof(gl::GpuTriangle)), 0);
    const FlatGrid built = flatten_grid(GridBuilder::build(soup), soup);
    EXPECT_EQ(built.data, flat.data);
}

// --- Traversal. ---

Agreement check_against_brute_force(const TriangleSoup& soup, const FlatGrid& flat, const std::vector<Ray>& rays) {
    return test::expect_matches_brute_force(soup, rays, [&](const Ray& r) { return trace_cpu(flat, r); });
}

// Rays along the axes and the diagonals of two axes (exactly zero components),
// from `box`; every other one starts on a cell plane of `grid` in each axis it
// does not move along, so it runs inside the plane.
std::vector<Ray> axis_parallel_rays(const Grid& grid, const Aabb& box, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> pick(0, 5);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<Ray> rays;
    rays.reserve(count);
    for (size_t i = 0; i < count; ++i) {
        glm::vec3 o = test::random_in(rng, box);
        glm::vec3 d(0.0f);
        const int a = pick(rng) % 3, b = (a + 1 + pick(rng) % 2) % 3;
        d[a] = pick(rng) < 3 ? 1.0f : -1.0f;
        if (i % 3 == 0) d[b] = (pick(rng) < 3 ? 1.0f : -1.0f) * (0.1f + unit(rng));
        if (i % 2 == 0) {
            for (int k = 0; k < 3; ++k) {
                if (d[k] != 0.0f) continue;
                std::uniform_int_distribution<int> plane(0, grid.res[k]);
                const int p = plane(rng);
                glm::ivec3 c(0);
                c[k] = std::min(p, grid.res[k] - 1);
                const Aabb cb = grid.cell_bounds(c.x, c.y, c.z);
                o[k] = p == grid.res[k] ? cb.hi[k] : cb.lo[k];
            }
        }
        rays.push_back(make_ray(o, d));
    }
    return rays;
}

// Mixed rays with a random [tmin, tmax] window (aimed rays reach their target at t = 1).
std::vector<Ray> limited_rays(const TriangleSoup& soup, size_t count, uint64_t seed) {
    std::vector<Ray> rays = test::mixed_rays(soup, count, seed);
    std::mt19937_64 rng(seed + 1);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    for (Ray& r : rays) {
        r.tmin = unit(rng) < 0.3f ? 0.0f : unit(rng);
        r.tmax = unit(rng) < 0.2f ? std::numeric_limits<float>::infinity() : r.tmin + 1.5f * unit(rng);
    }
    return rays;
}

// Rays from far outside the grid (20 times its size away) aimed into it.
std::vector<Ray> rays_from_afar(const TriangleSoup& soup, size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    const Aabb b = soup.bounds();
    const float r = 20.0f * glm::length(b.extent());
    std::vector<Ray> rays;
    for (size_t i = 0; i < count; ++i) {
        const glm::vec3 o = b.center() + r * test::random_unit(rng);
        rays.push_back(make_ray(o, test::random_in(rng, b) - o));
    }
    return rays;
}

TEST(GridTraversal, MatchesBruteForceOnRandomSoup) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 2000, 0.15f, 31, 0);
    const Grid grid = GridBuilder::build(soup);
    const FlatGrid flat = flatten_grid(grid, soup);
    Agreement a = check_against_brute_force(soup, flat, test::mixed_rays(soup, 100000, 32));
    EXPECT_GT(a.hits, 40000u) << a.summary();
    Agreement b = check_against_brute_force(soup, flat, axis_parallel_rays(grid, test::grown(soup.bounds(), 1.5f), 100000, 33));
    EXPECT_GT(b.hits, 20000u) << b.summary();
    // Rays with [tmin, tmax] windows, and rays from far outside the grid.
    std::vector<Ray> rays = limited_rays(soup, 50000, 34);
    const std::vector<Ray> afar = rays_from_afar(soup, 50000, 35);
    rays.insert(rays.end(), afar.begin(), afar.end());
    Agreement c = check_against_brute_force(soup, flat, rays);
    EXPECT_GT(c.hits, 20000u) << c.summary();
}

TEST(GridTraversal, MatchesBruteForceWithTrianglesOnCellPlanes) {
    // The unit cube in 16^3 cells (plane i is exactly i / 16), with axis-aligned
    // quads lying on cell planes, their edges on cell planes too.
    TriangleSoup soup;
    add_box(soup, glm::mat4(1.0f), 0);
    std::mt19937_64 rng(51);
    std::uniform_int_distribution<int> plane(1, 15), lo(0, 12), len(1, 4);
    for (int i = 0; i < 600; ++i) {
        const int a = i % 3, b = (a + 1) % 3, c = (a + 2) % 3;
        const float p = float(plane(rng)) / 16.0f;
        const int b0 = lo(rng), c0 = lo(rng), b1 = b0 + len(rng), c1 = c0 + len(rng);
        glm::vec3 q[4];
        for (glm::vec3& v : q) v[a] = p;
        q[0][b] = b0 / 16.0f; q[0][c] = c0 / 16.0f;
        q[1][b] = b1 / 16.0f; q[1][c] = c0 / 16.0f;
        q[2][b] = b1 / 16.0f; q[2][c] = c1 / 16.0f;
        q[3][b] = b0 / 16.0f; q[3][c] = c1 / 16.0f;
        add_quad(soup, q[0], q[1], q[2], q[3], 0);
    }
    add_random_soup(soup, Aabb{glm::vec3(0.1f), glm::vec3(0.9f)}, 800, 0.05f, 52, 0);
    GridBuilder::Config config;
    config.max_resolution = 16;
    const Grid grid = GridBuilder::build(soup, config);
    ASSERT_EQ(grid.res, glm::ivec3(16));
    for (int i = 0; i < 16; ++i) ASSERT_EQ(grid.cell_bounds(i, i, i).lo, glm::vec3(float(i) / 16.0f));
    const FlatGrid flat = flatten_grid(grid, soup);
    Agreement a = check_against_brute_force(soup, flat, test::mixed_rays(soup, 100000, 53));
    EXPECT_GT(a.hits, 50000u) << a.summary();
    Agreement b = check_against_brute_force(soup, flat, axis_parallel_rays(grid, soup.bounds(), 100000, 54));
    EXPECT_GT(b.hits, 50000u) << b.summary();
}

TEST(GridTraversal, MatchesBruteForceOnCoplanarTriangles) {
    // Every triangle in the plane z = 0.5: a flat scene box, one cell in z.
    TriangleSoup soup;
    add_flat_soup(soup, 0.5f, 2000, 0.05f, 61);
    const Grid grid = GridBuilder::build(soup);
    ASSERT_EQ(grid.res.z, 1);
    const FlatGrid flat = flatten_grid(grid, soup);
    // Aimed from a volume around the plane; mixed_rays' own box would be flat too.
    std::mt19937_64 rng(62);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<Ray> rays;
    const Aabb around{glm::vec3(-0.5f, -0.5f, -0.5f), glm::vec3(1.5f, 1.5f, 1.5f)};
    for (int i = 0; i < 100000; ++i) {
        const glm::vec3 o = test::random_in(rng, around);
        glm::vec3 target = test::random_in(rng, Aabb{glm::vec3(0, 0, 0.5f), glm::vec3(1, 1, 0.5f)});
        if (i % 4 == 0) rays.push_back(make_ray(glm::vec3(o.x, o.y, i % 8 == 0 ? 2.0f : -1.0f),
                                                glm::vec3(0, 0, i % 8 == 0 ? -1.0f : 1.0f)));
        else if (i % 4 == 1) rays.push_back(make_ray(o, test::random_unit(rng)));
        else rays.push_back(make_ray(o, target - o));
    }
    Agreement a = check_against_brute_force(soup, flat, rays);
    EXPECT_GT(a.hits, 30000u) << a.summary();
}

TEST(GridTraversal, MatchesBruteForceOnDuplicateTriangles) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 1000, 0.2f, 71, 0);
    for (int i = 0; i < 1500; ++i) soup.add(glm::vec3(-0.5f, -0.5f, 0), glm::vec3(0.5f, -0.5f, 0.1f), glm::vec3(0, 0.5f, -0.1f), 0);
    const FlatGrid flat = flatten_grid(GridBuilder::build(soup), soup);
    Agreement a = check_against_brute_force(soup, flat, test::mixed_rays(soup, 100000, 72));
    EXPECT_GT(a.hits, 40000u) << a.summary();
    // Straight down onto the stack of copies: one of them at t = 1.
    const Hit h = trace_cpu(flat, make_ray(glm::vec3(0, -0.2f, 1), glm::vec3(0, 0, -1)));
    ASSERT_TRUE(is_hit(h));
    EXPECT_GE(h.triangle, 1000u);
}

TEST(GridTraversal, NanAndDegenerateRaysTerminate) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(-1), glm::vec3(1)}, 2000, 0.2f, 81, 0);
    const FlatGrid flat = flatten_grid(GridBuilder::build(soup), soup);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    // NaN anywhere: a miss (brute force misses too), and the walk ends.
    const Ray nan_rays[] = {
        make_ray(glm::vec3(nan, 0, 0), glm::vec3(1, 0, 0)),
        make_ray(glm::vec3(0), glm::vec3(nan, 1, 0)),
        make_ray(glm::vec3(0), glm::vec3(0, 1, 0), nan, nan),
        make_ray(glm::vec3(0), glm::vec3(0, 1, 0), 0.0f, nan),
        make_ray(glm::vec3(0), glm::vec3(nan)),
    };
    for (const Ray& r : nan_rays) {
        const Hit g = trace_cpu(flat, r);
        EXPECT_FALSE(is_hit(trace_closest_brute_force(soup, r)));
        EXPECT_FALSE(is_hit(g));
        EXPECT_EQ(g.t, inf);
    }
    // Zero, tiny, infinite directions, an empty interval: the walk ends, and
    // agrees with brute force where the direction is finite.
    const Ray odd_rays[] = {
        make_ray(glm::vec3(0), glm::vec3(0)),
        make_ray(glm::vec3(0), glm::vec3(1e-30f, 1e-30f, 1e-30f)),
        make_ray(glm::vec3(0.1f, 0.2f, 0.3f), glm::vec3(1e-30f, -2e-30f, 1e-31f)),
        make_ray(glm::vec3(0), glm::vec3(1, 1e-25f, 0)),
        make_ray(glm::vec3(0), glm::vec3(1, 0, 0), 0.5f, 0.25f),
        make_ray(glm::vec3(0), glm::vec3(1, 0, 0), inf, inf),
    };
    for (const Ray& r : odd_rays) {
        const Hit g = trace_cpu(flat, r), b = trace_closest_brute_force(soup, r);
        EXPECT_EQ(g.t, b.t);
        EXPECT_EQ(is_hit(g), is_hit(b));
    }
    trace_cpu(flat, make_ray(glm::vec3(inf, 0, 0), glm::vec3(-1, 0, 0)));
    trace_cpu(flat, make_ray(glm::vec3(0), glm::vec3(inf, 1, 0)));
}

// --- A real model. ---

TEST(GridTraversal, MatchesSahBvhOnSharedModel) {
    const auto path = test::shared_scenes() / "stanford_bunny.glb";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no shared scenes at " << path;
    const Scene scene = load_gltf(path);
    const TriangleSoup& soup = scene.soup;
    const FlatGrid grid = flatten_grid(GridBuilder::build(soup), soup);
    const FlatBvh bvh = flatten_child_bounds(SahBuilder::build(soup), soup);
    const std::vector<Ray> rays = test::mixed_rays(soup, 100000, 91);
    Agreement agreement = test::expect_traversals_agree(
        rays, [&](const Ray& r) { return trace_cpu(bvh, r); },
        [&](const Ray& r) { return trace_cpu(grid, r); });
    EXPECT_GT(agreement.hits, 40000u) << agreement.summary();
}

// Real geometry: the resolution follows the heuristic, every triangle is in at
// least one cell and every reference is a triangle. (Build speed belongs to
// `canopy stats`, not to a test.)
TEST(GridBuilder, StatisticsOnDragon) {
    const auto path = test::shared_scenes() / "stanford_dragon_res2.glb";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no shared scenes at " << path;
    const Scene scene = load_gltf(path);
    const TriangleSoup& soup = scene.soup;
    const Grid grid = GridBuilder::build(soup);
    const int longest = std::max({grid.res.x, grid.res.y, grid.res.z});
    EXPECT_EQ(longest, int(std::lround(3.0 * std::cbrt(double(soup.size())))));
    std::vector<uint8_t> seen(soup.size(), 0);
    for (uint32_t id : grid.refs) {
        ASSERT_LT(id, soup.size());
        seen[id] = 1;
    }
    EXPECT_EQ(size_t(std::count(seen.begin(), seen.end(), uint8_t(1))), soup.size());
    size_t non_empty = 0;
    for (size_t c = 0; c < grid.cell_count(); ++c) non_empty += grid.cell_start[c + 1] > grid.cell_start[c];
    std::printf("dragon: %zu triangles; grid %d x %d x %d = %zu cells, %zu non-empty, %.3f refs per triangle\n",
                soup.size(), grid.res.x, grid.res.y, grid.res.z, grid.cell_count(), non_empty,
                double(grid.refs.size()) / double(soup.size()));
}

TEST(GridStats, CountsReferencesAndNonEmptyCells) {
    TriangleSoup soup;
    add_random_soup(soup, Aabb{glm::vec3(0), glm::vec3(1)}, 500, 0.2f, 3, 0);
    const Structure s = build_structure(soup, "grid");
    const FlatGrid& g = *s.get<FlatGrid>();
    size_t nonempty = 0;
    for (size_t c = 0; c < g.header.cell_count; ++c) nonempty += g.data[c + 1] > g.data[c];
    EXPECT_EQ(s.stats.nodes, g.header.cell_count);
    EXPECT_EQ(s.stats.leaves, nonempty);
    EXPECT_EQ(s.stats.references, g.data.size() - g.header.cell_count - 1);
    EXPECT_GT(s.stats.references, soup.size());  // triangles of size 0.2 in cells of ~0.13 span several
    EXPECT_FALSE(s.stats.sah_cost);
    EXPECT_EQ(s.stats.bytes, g.bytes());
}

// The verify suite's grid-boundary case (H20) puts its triangles and rays on
// the integer planes of [0, 24]^3: they must be this grid's cell planes, as
// the grid builds itself over that scene by default.
TEST(GridBuilder, VerifysGridBoundarySceneHasItsPlanesAtTheIntegers) {
    for (uint64_t seed : {20u, 21u, 1234u}) {
        std::mt19937_64 rng(seed);
        const TriangleSoup soup = verify::grid_boundary_scene(rng);
        const Grid grid = GridBuilder::build(soup);
        const int n = verify::kGridBoundaryCells;
        ASSERT_EQ(grid.res, glm::ivec3(n)) << seed;
        EXPECT_EQ(grid.bounds.lo, glm::vec3(0.0f));
        EXPECT_EQ(grid.bounds.hi, glm::vec3(float(n)));
        for (int i = 0; i < n; ++i) {
            const Aabb c = grid.cell_bounds(i, i, i);
            EXPECT_EQ(c.lo, glm::vec3(float(i))) << i;
            EXPECT_EQ(c.hi, glm::vec3(float(i + 1))) << i;
        }
    }
}

// --- The viewer's boxes: the grid's non-empty cells (grid_overlay.h). ---

void check_grid_cells(const TriangleSoup& soup) {
    const Grid grid = GridBuilder::build(soup);
    const FlatGrid flat = flatten_grid(grid, soup);
    std::vector<Aabb> want;
    for (int z = 0; z < grid.res.z; ++z) {
        for (int y = 0; y < grid.res.y; ++y) {
            for (int x = 0; x < grid.res.x; ++x) {
                const size_t c = grid.cell_index(x, y, z);
                if (grid.cell_start[c + 1] > grid.cell_start[c]) want.push_back(grid.cell_bounds(x, y, z));
            }
        }
    }
    ASSERT_GT(want.size(), 10u);
    ASSERT_LT(want.size(), grid.cell_count());  // the soup leaves cells empty: the test can tell
    size_t left = 12345;
    const std::vector<Aabb> all = grid_cells(flat, std::numeric_limits<size_t>::max(), &left);
    EXPECT_EQ(left, 0u);
    ASSERT_EQ(all.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) ASSERT_TRUE(test::same_box(all[i], want[i])) << "cell " << i;
    // Every cell box lies in the grid's box.
    for (const Aabb& b : all) ASSERT_TRUE(test::inside(b, grid.bounds));
    // A limit: the first cells in order, and how many were left out.
    for (size_t limit : {size_t(0), size_t(1), want.size() / 3, want.size() - 1, want.size()}) {
        const std::vector<Aabb> some = grid_cells(flat, limit, &left);
        ASSERT_EQ(some.size(), limit);
        EXPECT_EQ(left, want.size() - limit);
        for (size_t i = 0; i < limit; ++i) ASSERT_TRUE(test::same_box(some[i], want[i]));
    }
    EXPECT_EQ(grid_cells(flat, 3).size(), 3u);  // left_out is optional
}

TEST(GridCells, AreExactlyTheNonEmptyCells) {
    check_grid_cells(test::clustered_soup());
    // A grid whose far plane lo + res * cell_size rounds away from hi on some
    // axis (the builder uses hi itself there): small triangles in two opposite
    // corners of random boxes, until one is found.
    std::mt19937_64 rng(30);
    bool found = false;
    for (int attempt = 0; attempt < 200 && !found; ++attempt) {
        const glm::vec3 lo(test::uniform(rng, -3, 3), test::uniform(rng, -3, 3), test::uniform(rng, -3, 3));
        const glm::vec3 hi = lo + glm::vec3(test::uniform(rng, 0.5, 4), test::uniform(rng, 0.5, 4), test::uniform(rng, 0.5, 4));
        TriangleSoup soup;
        add_random_soup(soup, Aabb{lo, lo + 0.1f * (hi - lo)}, 200, 0.02f, 2 * attempt, 0);
        add_random_soup(soup, Aabb{hi - 0.1f * (hi - lo), hi}, 200, 0.02f, 2 * attempt + 1, 0);
        const FlatGrid flat = flatten_grid(GridBuilder::build(soup), soup);
        const gl::GpuGridHeader& h = flat.header;
        found = h.lo.x + float(h.res_x) * h.cell_size.x != h.hi.x || h.lo.y + float(h.res_y) * h.cell_size.y != h.hi.y ||
                h.lo.z + float(h.res_z) * h.cell_size.z != h.hi.z;
        if (found) check_grid_cells(soup);
    }
    EXPECT_TRUE(found);
}

}  // namespace
}  // namespace canopy
