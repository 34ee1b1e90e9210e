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
#include <optional>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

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

// The separating-axis test of Akenine-Moeller (2001) in double precision (the
// float inputs convert exactly, and the rounding stays far below the margin
// the cell epsilon gives). Of its 13 axes, the 3 box normals are the bounding
// box test, done by the caller; the triangle normal and the 9 cross products
// edge x box axis depend on the triangle only, so the triangle's interval on
// each is computed once, and so is the box radius, as all cells of a grid have
// one size (the last cell of an axis differs by rounding, far below the
// epsilon). The projection of a cell's centre is linear in the cell index:
// base + x * sx + y * sy + z * sz. A degenerate (zero-area) triangle has zero
// vectors among these axes: their interval is [0, 0], the radius 0, and they
// never separate, leaving the axes its segment or point does have.
struct TriangleSat {
    static constexpr int kAxes = 10;
    double tlo[kAxes], thi[kAxes], radius[kAxes], base[kAxes], sx[kAxes], sy[kAxes], sz[kAxes];

    int axes = 0;

    // Boxes of half size h centred at c0 + (x, y, z) * step. With `only` an
    // axis (0, 1, 2) the test is 2D: the boxes contain the triangle's extent
    // along that axis, so only the projections on the other two axes matter,
    // and the 3 axes edge x unit(only) decide.
    TriangleSat(const Triangle& t, const glm::dvec3& c0, const glm::dvec3& step, const glm::dvec3& h, int only = -1) {
        const glm::dvec3 v[3] = {glm::dvec3(t.v[0]), glm::dvec3(t.v[1]), glm::dvec3(t.v[2])};
        if (only < 0) {
            // The triangle normal first: it separates most often.
            const glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
            set(n, glm::dot(n, v[0]), glm::dot(n, v[1]), glm::dot(n, v[2]), c0, step, h);
        }
        for (int i = 0; i < 3; ++i) {
            // Edge i runs from v[i] to v[i + 1], so both project alike: v[i]
            // and the opposite vertex give the interval.
            const glm::dvec3 e = v[(i + 1) % 3] - v[i];
            const glm::dvec3& p = v[i];
            const glm::dvec3& q = v[(i + 2) % 3];
            if (only < 0 || only == 0) {
                const glm::dvec3 a(0.0, e.z, -e.y);  // e x X
                set(a, a.y * p.y + a.z * p.z, a.y * q.y + a.z * q.z, a.y * q.y + a.z * q.z, c0, step, h);
            }
            if (only < 0 || only == 1) {
                const glm::dvec3 a(-e.z, 0.0, e.x);  // e x Y
                set(a, a.x * p.x + a.z * p.z, a.x * q.x + a.z * q.z, a.x * q.x + a.z * q.z, c0, step, h);
            }
            if (only < 0 || only == 2) {
                const glm::dvec3 a(e.y, -e.x, 0.0);  // e x Z
                set(a, a.x * p.x + a.y * p.y, a.x * q.x + a.y * q.y, a.x * q.x + a.y * q.y, c0, step, h);
            }
        }
    }

    void set(const glm::dvec3& a, double p0, double p1, double p2, const glm::dvec3& c0, const glm::dvec3& step,
             const glm::dvec3& h) {
        const int k = axes++;
        tlo[k] = std::min(p0, std::min(p1, p2));
        thi[k] = std::max(p0, std::max(p1, p2));
        radius[k] = std::fabs(a.x) * h.x + std::fabs(a.y) * h.y + std::fabs(a.z) * h.z;
        base[k] = glm::dot(a, c0);
        sx[k] = a.x * step.x;
        sy[k] = a.y * step.y;
        sz[k] = a.z * step.z;
    }

    bool overlaps(int x, int y, int z) const {
        const double fx = x, fy = y, fz = z;
        for (int k = 0; k < axes; ++k) {
            const double m = base[k] + fx * sx[k] + fy * sy[k] + fz * sz[k];
            if (tlo[k] > m + radius[k] || thi[k] < m - radius[k]) return false;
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
    const glm::dvec3 lo(box.lo), hi(box.hi);
    for (int a = 0; a < 3; ++a) {
        const double tlo = std::min(t.v[0][a], std::min(t.v[1][a], t.v[2][a]));
        const double thi = std::max(t.v[0][a], std::max(t.v[1][a], t.v[2][a]));
        if (!(tlo <= hi[a] && thi >= lo[a])) return false;
    }
    return TriangleSat(t, 0.5 * (lo + hi), glm::dvec3(0.0), 0.5 * (hi - lo)).overlaps(0, 0, 0);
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

    TICK("alloc");
    // Pass 1: the accepted (cell, triangle) pairs of each triangle range, in
    // triangle order.
    const size_t chunk = 2048;
    const size_t chunks = (n + chunk - 1) / chunk;
    std::vector<std::vector<Pair>> pairs(chunks);
    int bits = 0;
    while ((size_t(1) << bits) < cells) ++bits;
    const int low_bits = std::min(bits, 11);
    const uint32_t high_buckets = uint32_t(((cells - 1) >> low_bits) + 1);
    std::vector<std::vector<uint32_t>> histograms(chunks);
    const glm::dvec3 cs(planes.cell_size);
    const glm::dvec3 c0 = glm::dvec3(planes.lo) + 0.5 * cs;
    const glm::dvec3 half_cell = 0.5 * cs + eps;
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        std::vector<Pair>& out = pairs[ci];
        out.reserve(5 * chunk);
        std::vector<uint32_t>& hist = histograms[ci];
        hist.assign(high_buckets, 0);
        const size_t end = std::min(n, (ci + 1) * chunk);
        for (size_t id = ci * chunk; id < end; ++id) {
            const Triangle& t = soup.triangles[id];
            glm::ivec3 lo, hi;
            bool inside = true;
            for (int a = 0; a < 3 && inside; ++a) {
                const float blo = std::min(t.v[0][a], std::min(t.v[1][a], t.v[2][a]));
                const float bhi = std::max(t.v[0][a], std::max(t.v[1][a], t.v[2][a]));
                inside = planes.cell_range(a, blo, bhi, eps, lo[a], hi[a]);
            }
            if (!inside) continue;  // only NaN vertices: the scene box holds every triangle
            // The box test passed (cell_range). Where the box spans one cell
            // in two axes, the triangle's projection on the third covers every
            // cell of the range: all overlap.
            const int spans = (lo.x < hi.x) + (lo.y < hi.y) + (lo.z < hi.z);
            if (spans <= 1) {
                for (int z = lo.z; z <= hi.z; ++z)
                    for (int y = lo.y; y <= hi.y; ++y)
                        for (int x = lo.x; x <= hi.x; ++x)
                            out.push_back(Pair{uint32_t(grid.cell_index(x, y, z)), uint32_t(id)});
                continue;
            }
            // A cell holding a vertex (by the float estimate, off by far less
            // than the epsilon) overlaps too; the others take the test, in 2D
            // where one axis spans one cell (that cell's slab holds the whole
            // triangle).
            glm::ivec3 vc[3];
            for (int k = 0; k < 3; ++k) vc[k] = planes.cell_of(t.v[k]);
            const int only = spans == 3 ? -1 : (lo.x == hi.x ? 0 : (lo.y == hi.y ? 1 : 2));
            std::optional<TriangleSat> sat;
            for (int z = lo.z; z <= hi.z; ++z) {
                for (int y = lo.y; y <= hi.y; ++y) {
                    for (int x = lo.x; x <= hi.x; ++x) {
                        const glm::ivec3 c(x, y, z);
                        if (c != vc[0] && c != vc[1] && c != vc[2]) {
                            if (!sat) sat.emplace(t, c0, cs, half_cell, only);
                            if (!sat->overlaps(x, y, z)) continue;
                        }
                        out.push_back(Pair{uint32_t(grid.cell_index(x, y, z)), uint32_t(id)});
                    }
                }
            }
        }
    });
    TICK("pass1");
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        for (const Pair& p : pairs[ci]) ++histograms[ci][p.cell >> low_bits];
    });
    TICK("hist");

    // Two-level counting sort of the pairs by cell, stable, so refs stay
    // ascending by id within a cell. Level 1 scatters the ranges' pairs by the
    // cell's high bits (their histograms were counted in pass 1) into buckets
    // of 2^low_bits consecutive cells; level 2 sorts each bucket by the low bits
    // with counters that stay in cache, and writes its cells' cell_start and
    // refs directly.
    std::vector<uint32_t> offsets(chunks * high_buckets);
    for (size_t ci = 0; ci < chunks; ++ci)
        std::copy(histograms[ci].begin(), histograms[ci].end(), offsets.begin() + std::ptrdiff_t(ci * high_buckets));
    std::vector<uint32_t> bucket_start(high_buckets + 1);
    size_t total = 0;
    for (uint32_t d = 0; d < high_buckets; ++d) {
        bucket_start[d] = uint32_t(total);
        for (size_t ci = 0; ci < chunks; ++ci) {
            const uint32_t c = offsets[ci * high_buckets + d];
            offsets[ci * high_buckets + d] = uint32_t(total);
            total += c;
        }
        if (total > size_t(UINT32_MAX)) throw std::runtime_error("grid: more than 2^32 references");
    }
    bucket_start[high_buckets] = uint32_t(total);
    std::vector<Pair> bucketed(total);
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        uint32_t* o = offsets.data() + ci * high_buckets;
        for (const Pair& p : pairs[ci]) bucketed[o[p.cell >> low_bits]++] = p;
        std::vector<Pair>().swap(pairs[ci]);
    });
    TICK("sort");
    grid.refs.resize(total);
    grid.cell_start.resize(cells + 1);
    grid.cell_start[cells] = uint32_t(total);
    const uint32_t low_mask = (1u << low_bits) - 1u;
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, high_buckets, 1), [&](const tbb::blocked_range<uint32_t>& r) {
        std::vector<uint32_t> local(size_t(1) << low_bits);
        for (uint32_t d = r.begin(); d != r.end(); ++d) {
            const size_t first_cell = size_t(d) << low_bits;
            const size_t cell_end = std::min(cells, first_cell + local.size());
            std::fill(local.begin(), local.end(), 0u);
            const Pair* b = bucketed.data() + bucket_start[d];
            const Pair* e = bucketed.data() + bucket_start[d + 1];
            for (const Pair* p = b; p != e; ++p) ++local[p->cell & low_mask];
            uint32_t sum = bucket_start[d];
            for (size_t c = first_cell; c < cell_end; ++c) {
                const uint32_t k = local[c - first_cell];
                local[c - first_cell] = sum;
                grid.cell_start[c] = sum;
                sum += k;
            }
            for (const Pair* p = b; p != e; ++p) grid.refs[local[p->cell & low_mask]++] = p->tri;
        }
    });
    TICK("fill");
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
