// Uniform grid builder.
//
// Resolution: the heuristic of pbrt-v2's GridAccel (Pharr and Humphreys,
// "Physically Based Rendering", 2nd ed., section 4.3): density * N^(1/3) cells
// along the longest axis of the scene box (density 3 in pbrt-v2), the other
// axes as many cells as give the same cell size (rounded, at least 1), each
// axis clamped to max_resolution, and all axes shrunk together when the total
// would exceed max_cells; no cell narrower than 4 cell epsilons (far from the
// origin, where the epsilon is large).
//
// Insertion: a triangle goes into every cell it really overlaps, by the
// separating-axis test of T. Akenine-Moeller, "Fast 3D Triangle-Box Overlap
// Testing", JGT 6(1), 2001, run on the cells of the triangle's bounding box.
// Each cell box is first enlarged by cell_epsilon (relative to the grid), so
// that no rounding, here or in the traversal's cell intervals, can leave a
// triangle out of a cell a ray meets it in: conservative insertion only adds
// references. A triangle on a cell plane is thus in both neighbouring cells.
//
// Layout: compressed (cell_start offsets + refs), built in parallel with TBB on
// all cores. Pass 1, over ranges of 2048 triangles, tests each candidate cell
// once and keeps the accepted (cell, triangle) pairs of its range, in
// triangle order, with a histogram of their cells' high bits. A stable
// two-level counting sort by cell follows: the ranges scatter their pairs into
// buckets of 2^low_bits consecutive cells (offsets from the histograms' prefix
// sums), then each bucket is counted and scattered by the low bits in cache,
// writing its cells' cell_start and their refs, ascending by triangle id.
// Fresh memory is costly (a page fault per 4 KiB): the scratch arrays and the
// outputs come from accel/large_alloc.h (huge pages, and no zeroing pass
// before the parallel writes).
// Most triangles need no full test: one whose box spans a single cell in two
// axes overlaps every cell of its range, a cell holding a vertex overlaps, and
// where one axis spans a single cell the test is 2D (3 edge axes).
#include "accel/grid/grid_builder.h"

#include "accel/large_alloc.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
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

    // The cell of axis a that coordinate p falls in, clamped (NaN to 0).
    int index(int a, float p) const {
        float f = (p - lo[a]) * inv_cell[a];
        if (!(f >= 0.0f)) f = 0.0f;
        if (f > float(res[a] - 1)) f = float(res[a] - 1);
        return int(f);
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
struct BoxFrame {
    glm::dvec3 c0, step, h;  // boxes of half size h centred at c0 + (x, y, z) * step
};

struct SatAxes {
    int count = 0;
    double tlo[10], thi[10], radius[10], base[10], sx[10], sy[10], sz[10];

    void add(const glm::dvec3& a, double p0, double p1, double p2, const BoxFrame& f) {
        const int k = count++;
        tlo[k] = std::min(p0, std::min(p1, p2));
        thi[k] = std::max(p0, std::max(p1, p2));
        radius[k] = std::fabs(a.x) * f.h.x + std::fabs(a.y) * f.h.y + std::fabs(a.z) * f.h.z;
        base[k] = glm::dot(a, f.c0);
        sx[k] = a.x * f.step.x;
        sy[k] = a.y * f.step.y;
        sz[k] = a.z * f.step.z;
    }

    void add_normal(const glm::dvec3 v[3], const BoxFrame& f) {
        const glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
        add(n, glm::dot(n, v[0]), glm::dot(n, v[1]), glm::dot(n, v[2]), f);
    }

    // The 9 axes edge x box axis, or with `only` a box axis (0, 1, 2) its 3.
    void add_edges(const glm::dvec3 v[3], const BoxFrame& f, int only) {
        for (int i = 0; i < 3; ++i) {
            // Edge i runs from v[i] to v[i + 1], so both project alike: v[i]
            // and the opposite vertex give the interval.
            const glm::dvec3 e = v[(i + 1) % 3] - v[i];
            const glm::dvec3& p = v[i];
            const glm::dvec3& q = v[(i + 2) % 3];
            if (only < 0 || only == 0) {
                const glm::dvec3 a(0.0, e.z, -e.y);  // e x X
                const double qa = a.y * q.y + a.z * q.z;
                add(a, a.y * p.y + a.z * p.z, qa, qa, f);
            }
            if (only < 0 || only == 1) {
                const glm::dvec3 a(-e.z, 0.0, e.x);  // e x Y
                const double qa = a.x * q.x + a.z * q.z;
                add(a, a.x * p.x + a.z * p.z, qa, qa, f);
            }
            if (only < 0 || only == 2) {
                const glm::dvec3 a(e.y, -e.x, 0.0);  // e x Z
                const double qa = a.x * q.x + a.y * q.y;
                add(a, a.x * p.x + a.y * p.y, qa, qa, f);
            }
        }
    }

    // Whether one of axes [from, to) separates the triangle from box (x, y, z).
    bool separates(int from, int to, int x, int y, int z) const {
        const double fx = x, fy = y, fz = z;
        for (int k = from; k < to; ++k) {
            const double m = base[k] + fx * sx[k] + fy * sy[k] + fz * sz[k];
            if (tlo[k] > m + radius[k] || thi[k] < m - radius[k]) return true;
        }
        return false;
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
    const glm::dvec3 v[3] = {glm::dvec3(t.v[0]), glm::dvec3(t.v[1]), glm::dvec3(t.v[2])};
    const BoxFrame frame{0.5 * (lo + hi), glm::dvec3(0.0), 0.5 * (hi - lo)};
    SatAxes sat;
    sat.add_normal(v, frame);
    sat.add_edges(v, frame, -1);
    return !sat.separates(0, sat.count, 0, 0, 0);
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

Grid GridBuilder::shape(const TriangleSoup& soup, const Config& config) {
    Grid grid;
    const size_t n = soup.size();

    // Bounds (in parallel: a 200k-triangle soup is several MB).
    struct Box {
        float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    };
    const Box box = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, n, 8192), Box{},
        [&](const tbb::blocked_range<size_t>& r, Box b) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const glm::vec3* v = soup.triangles[i].v;
                for (int a = 0; a < 3; ++a) {
                    const float l = std::min(v[0][a], std::min(v[1][a], v[2][a]));
                    const float h = std::max(v[0][a], std::max(v[1][a], v[2][a]));
                    b.lo[a] = std::min(b.lo[a], l);
                    b.hi[a] = std::max(b.hi[a], h);
                }
            }
            return b;
        },
        [](Box a, const Box& b) {
            for (int k = 0; k < 3; ++k) {
                a.lo[k] = std::min(a.lo[k], b.lo[k]);
                a.hi[k] = std::max(a.hi[k], b.hi[k]);
            }
            return a;
        });
    Aabb bounds{glm::vec3(box.lo[0], box.lo[1], box.lo[2]), glm::vec3(box.hi[0], box.hi[1], box.hi[2])};
    if (bounds.empty()) bounds = Aabb{glm::vec3(0.0f), glm::vec3(1.0f)};
    grid.bounds = padded_bounds(bounds);
    const glm::vec3 ext = grid.bounds.hi - grid.bounds.lo;

    // Resolution (pbrt-v2).
    const int axis = grid.bounds.longest_axis();
    const double cells_per_unit =
        double(config.density) * std::cbrt(double(std::max<size_t>(n, 1))) / double(ext[axis]);
    const int max_res = std::max(config.max_resolution, 1);
    for (int a = 0; a < 3 && n > 0; ++a) grid.res[a] = std::clamp(round_to_int(double(ext[a]) * cells_per_unit), 1, max_res);
    // Cell ids are 32-bit (layout.h), so 2^30 cells at most whatever the config says.
    const size_t max_cells = std::clamp<size_t>(config.max_cells, 1, size_t(1) << 30);
    if (grid.cell_count() > max_cells) {
        const double s = std::cbrt(double(max_cells) / double(grid.cell_count()));
        for (int a = 0; a < 3; ++a) grid.res[a] = std::max(1, int(double(grid.res[a]) * s));
        while (grid.cell_count() > max_cells) {
            int big = grid.res.x >= grid.res.y && grid.res.x >= grid.res.z ? 0 : (grid.res.y >= grid.res.z ? 1 : 2);
            --grid.res[big];
        }
    }

    // Far from the origin the cell epsilon (16 ulps of the coordinates) can
    // outgrow the cells the density asks for (verify's far-sphere: cells of
    // 0.06 at x = 148376, where the epsilon is 0.45, gave 3,662 references
    // per triangle); no axis gets cells narrower than 4 epsilons.
    const double eps = cell_epsilon(grid.bounds);
    for (int a = 0; a < 3; ++a)
        grid.res[a] = std::clamp(int(std::min(double(ext[a]) / (4.0 * eps), double(grid.res[a]))), 1, grid.res[a]);
    return grid;
}

Grid GridBuilder::build(const TriangleSoup& soup, const Config& config) {
    Grid grid = shape(soup, config);
    const size_t n = soup.size();
    const CellPlanes planes(grid.bounds, grid.res);
    const size_t cells = grid.cell_count();
    const double eps = cell_epsilon(grid.bounds);

    // Pass 1: the accepted (cell, triangle) pairs of each triangle range, in
    // triangle order, in the range's slot of one pool of 4 pairs per triangle
    // (huge pages: many small fresh lists cost a page fault per 4 KiB), the
    // rare excess in the range's own spill list after them.
    const size_t chunk = 2048;
    const size_t chunks = (n + chunk - 1) / chunk;
    const size_t slot = 4 * chunk;
    const LargeBuffer<Pair> pool = allocate_uninitialised<Pair>(chunks * slot);
    std::vector<size_t> pool_used(chunks);
    std::vector<std::vector<Pair>> spill(chunks);
    int bits = 0;
    while ((size_t(1) << bits) < cells) ++bits;
    const int low_bits = bits <= 11 ? bits : std::max(11, bits - 8);  // at most 256 buckets for level 1
    const uint32_t high_buckets = uint32_t(((cells - 1) >> low_bits) + 1);
    std::vector<std::vector<uint32_t>> histograms(chunks);
    const glm::dvec3 cs(planes.cell_size);
    const BoxFrame frame{glm::dvec3(planes.lo) + 0.5 * cs, cs, 0.5 * cs + eps};
    const float feps = float(eps);
    const uint32_t rx = uint32_t(grid.res.x), ry = uint32_t(grid.res.y);
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        Pair* const out = pool.get() + ci * slot;
        size_t used = 0;
        std::vector<Pair>& more = spill[ci];
        std::vector<uint32_t>& hist = histograms[ci];
        hist.assign(high_buckets, 0);
        auto emit = [&](uint32_t cell, size_t id) {
            if (used < slot) {
                out[used++] = Pair{cell, uint32_t(id)};
            } else {
                more.push_back(Pair{cell, uint32_t(id)});
            }
            ++hist[cell >> low_bits];
        };
        const size_t end = std::min(n, (ci + 1) * chunk);
        for (size_t id = ci * chunk; id < end; ++id) {
            const Triangle& t = soup.triangles[id];
            // The cells of the triangle's box grown by the epsilon (the float
            // rounding here is far below the epsilon).
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                const float blo = std::min(t.v[0][a], std::min(t.v[1][a], t.v[2][a]));
                const float bhi = std::max(t.v[0][a], std::max(t.v[1][a], t.v[2][a]));
                lo[a] = planes.index(a, blo - feps);
                hi[a] = planes.index(a, bhi + feps);
            }
            const int spans = (lo[0] < hi[0]) + (lo[1] < hi[1]) + (lo[2] < hi[2]);
            // Where the box spans one cell in two axes, the triangle's
            // projection on the third covers every cell of the range: all
            // overlap (a single cell included).
            if (spans <= 1) {
                for (int z = lo[2]; z <= hi[2]; ++z)
                    for (int y = lo[1]; y <= hi[1]; ++y)
                        for (int x = lo[0]; x <= hi[0]; ++x) emit(uint32_t(x) + rx * (uint32_t(y) + ry * uint32_t(z)), id);
                continue;
            }
            // A cell holding a vertex overlaps too; the others take the
            // separating-axis test: in 2D (3 edge axes) where one axis spans
            // one cell, as that cell's slab holds the whole triangle; else the
            // normal first, then the 9 edge axes.
            uint32_t vc[3];
            for (int k = 0; k < 3; ++k) {
                int c[3];
                for (int a = 0; a < 3; ++a) c[a] = lo[a] == hi[a] ? lo[a] : planes.index(a, t.v[k][a]);
                vc[k] = uint32_t(c[0]) + rx * (uint32_t(c[1]) + ry * uint32_t(c[2]));
            }
            const int only = spans == 3 ? -1 : (lo[0] == hi[0] ? 0 : (lo[1] == hi[1] ? 1 : 2));
            glm::dvec3 v[3];
            SatAxes sat;
            bool edges = false;
            auto overlaps = [&](int x, int y, int z) {
                if (sat.count == 0) {
                    for (int k = 0; k < 3; ++k) v[k] = glm::dvec3(t.v[k]);
                    if (only < 0) {
                        sat.add_normal(v, frame);
                    } else {
                        sat.add_edges(v, frame, only);
                        edges = true;
                    }
                }
                if (!edges) {
                    if (sat.separates(0, 1, x, y, z)) return false;
                    sat.add_edges(v, frame, -1);
                    edges = true;
                }
                return !sat.separates(0, sat.count, x, y, z);
            };
            for (int z = lo[2]; z <= hi[2]; ++z) {
                for (int y = lo[1]; y <= hi[1]; ++y) {
                    const uint32_t row = rx * (uint32_t(y) + ry * uint32_t(z));
                    for (int x = lo[0]; x <= hi[0]; ++x) {
                        const uint32_t cell = uint32_t(x) + row;
                        if (cell == vc[0] || cell == vc[1] || cell == vc[2] || overlaps(x, y, z)) emit(cell, id);
                    }
                }
            }
        }
        pool_used[ci] = used;
    });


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
    // Scratch written before read: huge pages, no zeroing.
    const LargeBuffer<Pair> bucketed = allocate_uninitialised<Pair>(total);
    tbb::parallel_for(size_t(0), chunks, [&](size_t ci) {
        uint32_t* o = offsets.data() + ci * high_buckets;
        const Pair* in = pool.get() + ci * slot;
        for (size_t k = 0; k < pool_used[ci]; ++k) bucketed[o[in[k].cell >> low_bits]++] = in[k];
        for (const Pair& p : spill[ci]) bucketed[o[p.cell >> low_bits]++] = p;
    });
    // Every element written below (LargeVector: not zeroed first). Room for
    // the refs after the offsets: flatten_grid(Grid&&) appends them and takes
    // this storage as the GPU layout.
    grid.refs.resize(total);
    grid.cell_start.reserve(cells + 1 + total);
    grid.cell_start.resize(cells + 1);
    grid.cell_start[cells] = uint32_t(total);
    const uint32_t low_mask = (1u << low_bits) - 1u;
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, high_buckets, 1), [&](const tbb::blocked_range<uint32_t>& r) {
        std::vector<uint32_t> local(size_t(1) << low_bits);
        for (uint32_t d = r.begin(); d != r.end(); ++d) {
            const size_t first_cell = size_t(d) << low_bits;
            const size_t cell_end = std::min(cells, first_cell + local.size());
            std::fill(local.begin(), local.end(), 0u);
            const Pair* b = bucketed.get() + bucket_start[d];
            const Pair* e = bucketed.get() + bucket_start[d + 1];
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
    return grid;
}

namespace {

// The header and the triangles; the caller fills flat.data.
FlatGrid flat_header_and_triangles(const Grid& grid, const TriangleSoup& soup) {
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
    flat.triangles.resize(soup.size());  // every element written below
    tbb::parallel_for(size_t(0), soup.size(), [&](size_t i) { flat.triangles[i] = gpu_triangle(soup, uint32_t(i)); });
    return flat;
}

}  // namespace

FlatGrid flatten_grid(const Grid& grid, const TriangleSoup& soup) {
    FlatGrid flat = flat_header_and_triangles(grid, soup);
    // Appended rather than resized and copied over: one pass over the memory
    // instead of zeroing it first.
    flat.data.reserve(grid.cell_start.size() + grid.refs.size());
    flat.data.insert(flat.data.end(), grid.cell_start.begin(), grid.cell_start.end());
    flat.data.insert(flat.data.end(), grid.refs.begin(), grid.refs.end());
    return flat;
}

FlatGrid flatten_grid(Grid&& grid, const TriangleSoup& soup) {
    FlatGrid flat = flat_header_and_triangles(grid, soup);
    // Within the capacity the builder reserved, so no reallocation (and
    // were there one, the result would still be right).
    grid.cell_start.insert(grid.cell_start.end(), grid.refs.begin(), grid.refs.end());
    flat.data = std::move(grid.cell_start);
    grid = Grid{};
    return flat;
}

}  // namespace canopy
