// Uniform grid builder.
//
// Resolution: the heuristic of pbrt-v2's GridAccel (Pharr and Humphreys,
// "Physically Based Rendering", 2nd ed., section 4.3): density * N^(1/3) cells
// along the longest axis of the scene box (density 3 in pbrt-v2), the other
// axes as many cells as give the same cell size (rounded, at least 1), each
// axis clamped to max_resolution, and all axes shrunk together when the total
// would exceed max_cells.
//
// Insertion: a triangle goes into every cell it really overlaps, by the
// separating-axis test of T. Akenine-Moeller, "Fast 3D Triangle-Box Overlap
// Testing", JGT 6(1), 2001, run on the cells of the triangle's bounding box.
// Each cell box is first enlarged by kCellEpsilon (relative to the grid), so
// that no rounding, here or in the traversal's cell intervals, can leave a
// triangle out of a cell a ray meets it in: conservative insertion only adds
// references. A triangle on a cell plane is thus in both neighbouring cells.
//
// Layout: a count and a fill pass in compressed (CSR) form, in parallel with
// TBB: pass 1 (over triangle ranges) tests each candidate cell once, keeps the
// (cell, triangle) pairs it accepts per range and counts them per cell with
// atomic increments; an exclusive prefix sum gives cell_start; pass 2 (over the
// same ranges) scatters triangle ids through atomic per-cell cursors, and pass
// 3 sorts the (short) lists that came out of order, so refs ascend by id.
#include "accel/grid_builder.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <functional>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_scan.h>

namespace canopy {
namespace {

// Cell planes of a grid: plane i of axis a is lo + i * cell_size, except plane
// res, which is hi itself. grid_traversal.cpp and traverse_grid.glsl compute
// them with the same float operations.
struct CellPlanes {
    glm::vec3 lo, hi, cell_size, inv_cell;
    glm::ivec3 res;

    CellPlanes(const Aabb& b, const glm::ivec3& r)
        : lo(b.lo), hi(b.hi), cell_size((b.hi - b.lo) / glm::vec3(r)), inv_cell(1.0f / cell_size), res(r) {}

    float plane(int a, int i) const { return i == res[a] ? hi[a] : lo[a] + float(i) * cell_size[a]; }

    // The cells [i0, i1] of axis a whose span, enlarged by eps, meets [blo, bhi];
    // false if none does.
    bool cell_range(int a, float blo, float bhi, double eps, int& i0, int& i1) const {
        const int r = res[a];
        if (!(double(bhi) >= double(lo[a]) - eps && double(blo) <= double(hi[a]) + eps)) return false;
        auto estimate = [&](float p) {
            float f = (p - lo[a]) * inv_cell[a];
            if (!(f >= 0.0f)) f = 0.0f;
            if (f > float(r - 1)) f = float(r - 1);
            return int(f);
        };
        // The float estimate may be a cell off; the exact planes decide.
        i0 = estimate(blo);
        while (i0 > 0 && double(plane(a, i0)) + eps >= double(blo)) --i0;
        while (i0 < r - 1 && double(plane(a, i0 + 1)) + eps < double(blo)) ++i0;
        i1 = estimate(bhi);
        while (i1 < r - 1 && double(plane(a, i1 + 1)) - eps <= double(bhi)) ++i1;
        while (i1 > 0 && double(plane(a, i1)) - eps > double(bhi)) --i1;
        return i0 <= i1;
    }

    // The cell a point lies in (by the float estimate; clamped).
    glm::ivec3 cell_of(const glm::vec3& p) const {
        glm::ivec3 c;
        for (int a = 0; a < 3; ++a) {
            float f = (p[a] - lo[a]) * inv_cell[a];
            if (!(f >= 0.0f)) f = 0.0f;
            if (f > float(res[a] - 1)) f = float(res[a] - 1);
            c[a] = int(f);
        }
        return c;
    }

    void cell_box(int x, int y, int z, double eps, glm::dvec3& blo, glm::dvec3& bhi) const {
        const int c[3] = {x, y, z};
        for (int a = 0; a < 3; ++a) {
            blo[a] = double(plane(a, c[a])) - eps;
            bhi[a] = double(plane(a, c[a] + 1)) + eps;
        }
    }
};

// A degenerate (zero-extent) axis of the scene box gets a small positive width
// (1e-3 of the longest axis, at least a few ulps of its coordinate), so that
// cell sizes and their inverses stay finite.
Aabb padded_bounds(Aabb b) {
    const glm::vec3 e = b.hi - b.lo;
    const float longest = std::max(e.x, std::max(e.y, e.z));
    for (int a = 0; a < 3; ++a) {
        if (e[a] > 0.0f) continue;
        const float mag = std::max(std::fabs(b.lo[a]), std::fabs(b.hi[a]));
        const float w = std::max({1e-3f * longest, 4e-6f * mag, 1e-6f});
        b.lo[a] -= 0.5f * w;
        b.hi[a] += 0.5f * w;
    }
    return b;
}

// How far each cell box is enlarged for insertion: 1e-5 of the grid's longest
// axis plus about 16 ulps of its largest coordinate. Far above the rounding of
// the cell intervals the traversal computes (a few ulps of the coordinates),
// far below a cell (1/512 of the longest axis at the finest resolution).
double cell_epsilon(const Aabb& b) {
    const glm::dvec3 e = glm::dvec3(b.hi) - glm::dvec3(b.lo);
    const glm::dvec3 m = glm::max(glm::abs(glm::dvec3(b.lo)), glm::abs(glm::dvec3(b.hi)));
    return 1e-5 * std::max(e.x, std::max(e.y, e.z)) + 2e-6 * std::max(m.x, std::max(m.y, m.z));
}

// The triangle's part of the separating-axis test, in double precision (the
// float inputs convert exactly, and the products keep well below the margin
// the cell epsilon gives). Of the 13 axes, the 3 box normals are the bounding
// box test; the triangle normal and the 9 edge x box-axis cross products depend
// on the triangle only, so the triangle's interval [lo, hi] on each is computed
// once and each box costs one projection of its centre and its radius per axis.
// A degenerate (zero-area) triangle has zero vectors among these axes: there
// the interval is [0, 0] and the box radius 0, which never separates, leaving
// the axes that do exist for its segment or point.
struct TriangleAxes {
    glm::dvec3 axis[10];
    double lo[10], hi[10];
    glm::dvec3 bmin, bmax;

    explicit TriangleAxes(const Triangle& t) {
        const glm::dvec3 v0(t.v[0]), v1(t.v[1]), v2(t.v[2]);
        bmin = glm::min(v0, glm::min(v1, v2));
        bmax = glm::max(v0, glm::max(v1, v2));
        const glm::dvec3 e[3] = {v1 - v0, v2 - v1, v0 - v2};
        int k = 0;
        for (int i = 0; i < 3; ++i) {
            axis[k++] = glm::dvec3(0.0, -e[i].z, e[i].y);  // e_i x (1, 0, 0)
            axis[k++] = glm::dvec3(e[i].z, 0.0, -e[i].x);  // e_i x (0, 1, 0)
            axis[k++] = glm::dvec3(-e[i].y, e[i].x, 0.0);  // e_i x (0, 0, 1)
        }
        axis[9] = glm::cross(e[0], e[1]);
        for (int a = 0; a < 10; ++a) {
            const double p0 = glm::dot(axis[a], v0), p1 = glm::dot(axis[a], v1), p2 = glm::dot(axis[a], v2);
            lo[a] = std::min(p0, std::min(p1, p2));
            hi[a] = std::max(p0, std::max(p1, p2));
        }
    }

    // The box [blo, bhi] (any box; touching counts as overlap).
    bool overlaps(const glm::dvec3& blo, const glm::dvec3& bhi) const {
        if (bmin.x > bhi.x || bmin.y > bhi.y || bmin.z > bhi.z) return false;
        if (bmax.x < blo.x || bmax.y < blo.y || bmax.z < blo.z) return false;
        return overlaps_cross_axes(0.5 * (blo + bhi), 0.5 * (bhi - blo));
    }

    // The 10 non-box axes only, for a box of centre c and half size h.
    bool overlaps_cross_axes(const glm::dvec3& c, const glm::dvec3& h) const {
        for (int a = 0; a < 10; ++a) {
            const double m = glm::dot(axis[a], c);
            const double r = std::fabs(axis[a].x) * h.x + std::fabs(axis[a].y) * h.y + std::fabs(axis[a].z) * h.z;
            if (lo[a] > m + r || hi[a] < m - r) return false;
        }
        return true;
    }
};

// The separating-axis test of one triangle against the cells of a grid, all
// of the same size (the last cell of an axis differs from it by rounding, far
// less than the epsilon the half size includes): per axis, the triangle's
// interval, the cell's radius, and the cell centre's projection as a linear
// function of the cell index.
struct CellSat {
    double tlo[10], thi[10], radius[10], base[10], sx[10], sy[10], sz[10];

    void prepare(const TriangleAxes& t, const CellPlanes& planes, const glm::dvec3& h) {
        const glm::dvec3 lo(planes.lo), cs(planes.cell_size);
        const glm::dvec3 c0 = lo + 0.5 * cs;
        for (int a = 0; a < 10; ++a) {
            const glm::dvec3& ax = t.axis[a];
            tlo[a] = t.lo[a];
            thi[a] = t.hi[a];
            radius[a] = std::fabs(ax.x) * h.x + std::fabs(ax.y) * h.y + std::fabs(ax.z) * h.z;
            base[a] = glm::dot(ax, c0);
            sx[a] = ax.x * cs.x;
            sy[a] = ax.y * cs.y;
            sz[a] = ax.z * cs.z;
        }
    }

    bool overlaps(int x, int y, int z) const {
        const double fx = x, fy = y, fz = z;
        for (int a = 0; a < 10; ++a) {
            const double m = base[a] + fx * sx[a] + fy * sy[a] + fz * sz[a];
            if (tlo[a] > m + radius[a] || thi[a] < m - radius[a]) return false;
        }
        return true;
    }
};

// Rounds half up, like pbrt's Round2Int.
int round_to_int(double x) { return int(std::floor(x + 0.5)); }

struct Pair {
    uint32_t cell, tri;
};

}  // namespace

bool triangle_overlaps_box(const Triangle& t, const Aabb& box) {
    return TriangleAxes(t).overlaps(glm::dvec3(box.lo), glm::dvec3(box.hi));
}

Aabb Grid::cell_bounds(int x, int y, int z) const {
    const CellPlanes planes(bounds, res);
    const glm::ivec3 c(x, y, z);
    Aabb b;
    for (int a = 0; a < 3; ++a) {
        b.lo[a] = planes.plane(a, c[a]);
        b.hi[a] = planes.plane(a, c[a] + 1);
    }
    return b;
}

#define TICK(name) do { auto _n = std::chrono::steady_clock::now(); if (getenv("GRID_PROF")) fprintf(stderr, "%s %.2f  ", name, std::chrono::duration<double, std::milli>(_n - _t).count()); _t = _n; } while (0)
static std::atomic<long> g_tris, g_cand, g_sat, g_prep;
Grid GridBuilder::build(const TriangleSoup& soup, const Config& config) {
    auto _t = std::chrono::steady_clock::now();
    Grid grid;
    const size_t n = soup.size();

    // Bounds (in parallel: a 200k-triangle soup is several MB).
    Aabb bounds = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, n, 4096), Aabb{},
        [&](const tbb::blocked_range<size_t>& r, Aabb b) {
            for (size_t i = r.begin(); i != r.end(); ++i)
                for (const glm::vec3& v : soup.triangles[i].v) b.grow(v);
            return b;
        },
        [](Aabb a, const Aabb& b) { a.grow(b); return a; });
    if (bounds.empty()) bounds = Aabb{glm::vec3(0.0f), glm::vec3(1.0f)};
    grid.bounds = padded_bounds(bounds);
    const glm::vec3 ext = grid.bounds.hi - grid.bounds.lo;

    TICK("bounds");
    // Resolution (pbrt-v2).
    const int axis = grid.bounds.longest_axis();
    const double cells_per_unit =
        double(config.density) * std::cbrt(double(std::max<size_t>(n, 1))) / double(ext[axis]);
    const int max_res = std::max(config.max_resolution, 1);
    for (int a = 0; a < 3; ++a) grid.res[a] = std::clamp(round_to_int(double(ext[a]) * cells_per_unit), 1, max_res);
    const size_t max_cells = std::max<size_t>(config.max_cells, 1);
    if (grid.cell_count() > max_cells) {
        const double s = std::cbrt(double(max_cells) / double(grid.cell_count()));
        for (int a = 0; a < 3; ++a) grid.res[a] = std::max(1, int(double(grid.res[a]) * s));
        while (grid.cell_count() > max_cells) {
            int big = grid.res.x >= grid.res.y && grid.res.x >= grid.res.z ? 0 : (grid.res.y >= grid.res.z ? 1 : 2);
            --grid.res[big];
        }
    }

    const CellPlanes planes(grid.bounds, grid.res);
    const size_t cells = grid.cell_count();
    const double eps = cell_epsilon(grid.bounds);

    std::vector<uint32_t> count(cells, 0);
    TICK("alloc");
    // Pass 1: accepted (cell, triangle) pairs per triangle range, counted per cell.
    const size_t chunk = 2048;
    const size_t chunks = (n + chunk - 1) / chunk;
    std::vector<std::vector<Pair>> pairs(chunks);
    const glm::dvec3 half_cell = 0.5 * glm::dvec3(planes.cell_size) + eps;
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        std::vector<Pair>& out = pairs[ci];
        out.reserve(4 * chunk);
        const size_t end = std::min(n, (ci + 1) * chunk);
        for (size_t id = ci * chunk; id < end; ++id) {
            const Triangle& t = soup.triangles[id];
            glm::ivec3 c0, c1;
            bool inside = true;
            for (int a = 0; a < 3 && inside; ++a) {
                const float blo = std::min(t.v[0][a], std::min(t.v[1][a], t.v[2][a]));
                const float bhi = std::max(t.v[0][a], std::max(t.v[1][a], t.v[2][a]));
                inside = planes.cell_range(a, blo, bhi, eps, c0[a], c1[a]);
            }
            if (!inside) continue;  // only NaN vertices: the scene box holds every triangle
            auto emit = [&](int x, int y, int z) {
                const uint32_t cell = uint32_t(grid.cell_index(x, y, z));
                out.push_back(Pair{cell, uint32_t(id)});
                std::atomic_ref<uint32_t>(count[cell]).fetch_add(1, std::memory_order_relaxed);
            };
            // The box test passed (cell_range): a triangle whose box lies in
            // one cell overlaps it.
            g_tris++; g_cand += (c1.x-c0.x+1)*(c1.y-c0.y+1)*(c1.z-c0.z+1);
            if (c0 == c1) {
                emit(c0.x, c0.y, c0.z);
                continue;
            }
            // A cell holding a vertex (within rounding, far less than the
            // epsilon) overlaps too; the others take the separating-axis test.
            glm::ivec3 vc[3];
            for (int k = 0; k < 3; ++k) vc[k] = planes.cell_of(t.v[k]);
            CellSat sat;
            bool prepared = false;
            for (int z = c0.z; z <= c1.z; ++z) {
                for (int y = c0.y; y <= c1.y; ++y) {
                    for (int x = c0.x; x <= c1.x; ++x) {
                        const glm::ivec3 c(x, y, z);
                        if (c != vc[0] && c != vc[1] && c != vc[2]) {
                            if (!prepared) {
                                sat.prepare(TriangleAxes(t), planes, half_cell);
                                prepared = true; g_prep++;
                            }
                            g_sat++;
                            if (!sat.overlaps(x, y, z)) continue;
                        }
                        emit(x, y, z);
                    }
                }
            }
        }
    });

    TICK("pass1");
    // Exclusive prefix sum: cell_start.
    grid.cell_start.resize(cells + 1);
    const uint32_t total = tbb::parallel_scan(
        tbb::blocked_range<size_t>(0, cells, 1 << 16), uint32_t(0),
        [&](const tbb::blocked_range<size_t>& r, uint32_t sum, bool final) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                if (final) grid.cell_start[i] = sum;
                sum += count[i];
            }
            return sum;
        },
        [](uint32_t a, uint32_t b) { return a + b; });
    grid.cell_start[cells] = total;

    TICK("scan");
    // Pass 2: scatter through per-cell cursors (count counts down to 0).
    grid.refs.resize(total);
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        for (const Pair& p : pairs[ci]) {
            const uint32_t k = std::atomic_ref<uint32_t>(count[p.cell]).fetch_sub(1, std::memory_order_relaxed) - 1;
            grid.refs[grid.cell_start[p.cell] + k] = p.tri;
        }
    });
    TICK("pass2");
    // Pass 3: within a cell the ids came in descending order from each range,
    // ranges interleaved by the threads; sort the lists that need it.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cells, 1 << 14), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c != r.end(); ++c) {
            uint32_t* b = grid.refs.data() + grid.cell_start[c];
            uint32_t* e = grid.refs.data() + grid.cell_start[c + 1];
            if (e - b < 2) continue;
            if (std::is_sorted(b, e, std::greater<uint32_t>())) {
                std::reverse(b, e);
            } else if (!std::is_sorted(b, e)) {
                std::sort(b, e);
            }
        }
    });
    TICK("pass3"); if (getenv("GRID_PROF")) fprintf(stderr, "tris %ld cand %ld sat %ld prep %ld ", g_tris.load(), g_cand.load(), g_sat.load(), g_prep.load()); g_tris=g_cand=g_sat=g_prep=0;
    if (getenv("GRID_PROF")) fprintf(stderr, "\n");
    return grid;
}

FlatGrid flatten_grid(const Grid& grid, const TriangleSoup& soup) {
    FlatGrid flat;
    gl::GpuGridHeader& h = flat.header;
    const CellPlanes planes(grid.bounds, grid.res);
    h.lo = {grid.bounds.lo.x, grid.bounds.lo.y, grid.bounds.lo.z};
    h.hi = {grid.bounds.hi.x, grid.bounds.hi.y, grid.bounds.hi.z};
    h.cell_size = {planes.cell_size.x, planes.cell_size.y, planes.cell_size.z};
    h.inv_cell = {1.0f / planes.cell_size.x, 1.0f / planes.cell_size.y, 1.0f / planes.cell_size.z};
    h.res_x = uint32_t(grid.res.x);
    h.res_y = uint32_t(grid.res.y);
    h.res_z = uint32_t(grid.res.z);
    h.cell_count = uint32_t(grid.cell_count());
    flat.data.resize(grid.cell_start.size() + grid.refs.size());
    std::copy(grid.cell_start.begin(), grid.cell_start.end(), flat.data.begin());
    std::copy(grid.refs.begin(), grid.refs.end(), flat.data.begin() + std::ptrdiff_t(grid.cell_start.size()));
    flat.triangles.resize(soup.size());
    tbb::parallel_for(size_t(0), soup.size(), [&](size_t i) {
        const Triangle& t = soup.triangles[i];
        gl::GpuTriangle& g = flat.triangles[i];
        g.v0 = {t.v[0].x, t.v[0].y, t.v[0].z};
        g.v1 = {t.v[1].x, t.v[1].y, t.v[1].z};
        g.v2 = {t.v[2].x, t.v[2].y, t.v[2].z};
        g.id = uint32_t(i);
        g.pad1 = g.pad2 = 0;
    });
    return flat;
}

}  // namespace canopy
