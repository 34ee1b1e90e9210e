// The geometry group of `canopy verify` (robustness.md H1-H8): rays through
// shared edges and vertices, closed meshes far from the origin, flat node
// boxes, origins on slab planes, signed zeros, and rays that can hit nothing.
// Every scene and ray set is built here from options.seed; the judgement is
// either the double-precision oracle (t within 16 ulp), what the geometry
// guarantees (a hit), or the tracer against itself (bit-identical records).
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "verify/case_support.h"
#include "verify/oracle.h"
#include "verify/verify.h"

namespace canopy::verify {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// ---- Small helpers -------------------------------------------------------

bool same_bits(const Hit& a, const Hit& b) { return std::memcmp(&a, &b, sizeof(Hit)) == 0; }


std::string describe(const Ray& r) {
    return strprintf("o=(%.9g, %.9g, %.9g) d=(%.9g, %.9g, %.9g) t=[%.9g, %.9g]", r.origin.x, r.origin.y, r.origin.z, r.dir.x,
               r.dir.y, r.dir.z, r.tmin, r.tmax);
}

std::string describe(const Hit& h) {
    if (!is_hit(h)) return strprintf("miss (t=%.9g, id=0x%x)", h.t, h.triangle);
    return strprintf("t=%.9g tri=%u u=%.9g v=%.9g", h.t, h.triangle, h.u, h.v);
}

// Keeps the first failure of a case, to print after the counts.
struct FirstFailure {
    std::string text;
    void note(const std::string& what) {
        if (text.empty()) text = what;
    }
    std::string suffix() const { return text.empty() ? std::string() : "; first failure: " + text; }
};

// Rays the geometry guarantees to hit: a miss, or a t more than 16 ulp from
// the oracle's, fails; missed[] is counted by each ray's kind. The oracle
// missing such a ray cannot happen, and fails too (counted apart).
struct MustHitCounts {
    uint64_t missed[4] = {0, 0, 0, 0}, off_t = 0, oracle_missed = 0;
    uint64_t misses() const { return missed[0] + missed[1] + missed[2] + missed[3]; }
    uint64_t failures() const { return misses() + off_t + oracle_missed; }
};

void judge_must_hit(size_t i, const std::vector<Ray>& rays, const std::vector<Hit>& hits,
                    const std::vector<OracleHit>& truth, const std::vector<int>& kind, MustHitCounts& c,
                    FirstFailure& first);

// The distance from a to b in float ulps of the larger magnitude (for the
// measured lines only).
double ulps_apart(double a, double b) {
    const float m = float(std::max(std::fabs(a), std::fabs(b)));
    const double ulp = double(std::nextafter(m, kInf) - m);
    return ulp > 0.0 ? std::fabs(a - b) / ulp : 0.0;
}

// ---- Scenes --------------------------------------------------------------

// A closed sphere: `rings` bands from pole to pole and 2 * rings segments
// around, every vertex computed once (in double, then rounded) and shared by
// all triangles that use it, one vertex per pole. Returns its vertices, for
// rays aimed at them.
std::vector<glm::vec3> add_closed_sphere(TriangleSoup& soup, const glm::dvec3& center, double radius, int rings) {
    const int around = 2 * rings;
    std::vector<glm::vec3> verts;
    verts.push_back(glm::vec3(center + glm::dvec3(0.0, radius, 0.0)));  // north pole, index 0
    for (int ring = 1; ring < rings; ++ring) {
        const double theta = kPi * ring / rings;
        for (int k = 0; k < around; ++k) {
            const double phi = 2.0 * kPi * k / around;
            const glm::dvec3 p(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
            verts.push_back(glm::vec3(center + radius * p));
        }
    }
    verts.push_back(glm::vec3(center - glm::dvec3(0.0, radius, 0.0)));  // south pole, last
    auto at = [&](int ring, int k) -> const glm::vec3& {
        if (ring == 0) return verts.front();
        if (ring == rings) return verts.back();
        return verts[1 + size_t(ring - 1) * around + size_t(k % around)];
    };
    for (int ring = 0; ring < rings; ++ring) {
        for (int k = 0; k < around; ++k) {
            const glm::vec3 &a = at(ring, k), &b = at(ring, k + 1), &c = at(ring + 1, k + 1), &d = at(ring + 1, k);
            if (ring != 0) soup.add(a, b, c, 0);          // at the north pole a == b
            if (ring != rings - 1) soup.add(a, c, d, 0);  // at the south pole c == d
        }
    }
    return verts;
}

// A closed box with exactly the corners lo and hi (each coordinate is one of
// the two given floats, nothing recomputed), 12 triangles.
void add_exact_box(TriangleSoup& soup, const glm::vec3& lo, const glm::vec3& hi) {
    auto p = [&](int x, int y, int z) { return glm::vec3(x ? hi.x : lo.x, y ? hi.y : lo.y, z ? hi.z : lo.z); };
    auto quad = [&](glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
        soup.add(a, b, c, 0);
        soup.add(a, c, d, 0);
    };
    quad(p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0));
    quad(p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1));
    quad(p(0, 0, 0), p(0, 0, 1), p(0, 1, 1), p(0, 1, 0));
    quad(p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1));
    quad(p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1));
    quad(p(0, 1, 0), p(0, 1, 1), p(1, 1, 1), p(1, 1, 0));
}

// The integer height field of H4: vertices (x, (7x + 13z) mod 5, z) for
// x, z in 0..n, each cell split along its (x, z)-(x+1, z+1) diagonal, moved
// by `shift` in x and z.
struct Lattice {
    static constexpr int n = 64;
    float shift = 0.0f;
    static float height(int x, int z) { return float((7 * x + 13 * z) % 5); }
    glm::vec3 vertex(int x, int z) const { return {shift + float(x), height(x, z), shift + float(z)}; }
    void add_cell(TriangleSoup& soup, int x, int z) const {
        const glm::vec3 a = vertex(x, z), b = vertex(x + 1, z), c = vertex(x + 1, z + 1), d = vertex(x, z + 1);
        soup.add(a, b, c, 0);
        soup.add(a, c, d, 0);
    }
    TriangleSoup soup() const {
        TriangleSoup s;
        for (int z = 0; z < n; ++z)
            for (int x = 0; x < n; ++x) add_cell(s, x, z);
        return s;
    }
    // The cells whose footprint can hold the point (x, z) (in unshifted
    // units): a vertical ray there can only meet their triangles, so the
    // oracle needs no others.
    TriangleSoup cells_around(double x, double z) const {
        TriangleSoup s;
        const int cx = int(std::floor(x)), cz = int(std::floor(z));
        for (int j = cz - 1; j <= cz; ++j)
            for (int i = cx - 1; i <= cx; ++i)
                if (i >= 0 && i < n && j >= 0 && j < n) add_cell(s, i, j);
        return s;
    }
};

// A vertical ray down onto the lattice at (x, z) (unshifted units).
Ray lattice_ray(const Lattice& l, double x, double z) {
    return make_ray({l.shift + float(x), 10.0f, l.shift + float(z)}, {0.0f, -1.0f, 0.0f});
}

// The lattice's vertical rays: through every interior vertex, the middle of
// every cell diagonal and of every edge along x; with kinds 0, 1, 2.
struct LatticeRays {
    std::vector<Ray> rays;
    std::vector<int> kind;
    std::vector<glm::dvec2> at;  // (x, z), unshifted
};
LatticeRays lattice_rays(const Lattice& l, bool vertices_only) {
    LatticeRays out;
    auto add = [&](double x, double z, int kind) {
        out.rays.push_back(lattice_ray(l, x, z));
        out.kind.push_back(kind);
        out.at.push_back({x, z});
    };
    for (int z = 1; z < Lattice::n; ++z)
        for (int x = 1; x < Lattice::n; ++x) add(x, z, 0);
    if (vertices_only) return out;
    for (int z = 0; z < Lattice::n; ++z)
        for (int x = 0; x < Lattice::n; ++x) add(x + 0.5, z + 0.5, 1);
    for (int z = 1; z < Lattice::n; ++z)
        for (int x = 0; x < Lattice::n; ++x) add(x + 0.5, z, 2);
    return out;
}

void judge_must_hit(size_t i, const std::vector<Ray>& rays, const std::vector<Hit>& hits,
                    const std::vector<OracleHit>& truth, const std::vector<int>& kind, MustHitCounts& c,
                    FirstFailure& first) {
    if (!truth[i].hit) {
        ++c.oracle_missed;
        first.note("oracle misses " + describe(rays[i]));
    } else if (!is_hit(hits[i])) {
        ++c.missed[kind[i]];
        first.note(describe(rays[i]) + strprintf(" expected t=%.9g, got ", truth[i].t) + describe(hits[i]));
    } else if (!within_ulps(hits[i].t, truth[i].t)) {
        ++c.off_t;
        first.note(describe(rays[i]) + strprintf(" expected t=%.9g, got ", truth[i].t) + describe(hits[i]));
    }
}

// ---- H1: shared edge -----------------------------------------------------

CaseReport run_shared_edge(TracerFactory& factory, const Options& options) {
    TriangleSoup soup;
    soup.add({-5, -5, 0}, {5, -5, 0}, {5, 5, 0}, 0);
    soup.add({-5, -5, 0}, {5, 5, 0}, {-5, 5, 0}, 0);
    std::mt19937_64 rng(options.seed);
    std::uniform_real_distribution<float> xy(-5.0f, 5.0f), height(0.5f, 10.0f), inner(-4.9f, 4.9f);
    const size_t each = std::max<size_t>(1000, options.rays / 2);
    std::vector<Ray> rays;
    std::vector<int> kind;  // 0: the H1 ray, 1: aimed at the diagonal, 2: aimed inside
    rays.push_back(make_ray({0.0f, 0.0f, 10.0f}, {0.30458447f, 0.30458447f, -0.9024725f}));
    kind.push_back(0);
    for (size_t i = 0; i < each; ++i) {
        const glm::vec3 o(xy(rng), xy(rng), height(rng));
        const float s = inner(rng);
        rays.push_back(make_ray(o, glm::vec3(s, s, 0.0f) - o));
        kind.push_back(1);
    }
    for (size_t i = 0; i < each; ++i) {
        const glm::vec3 o(xy(rng), xy(rng), height(rng));
        rays.push_back(make_ray(o, glm::vec3(inner(rng), inner(rng), 0.0f) - o));
        kind.push_back(2);
    }
    auto tracer = factory.make(soup);
    const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
    const std::vector<OracleHit> truth = trace_oracle(soup, rays);
    MustHitCounts c;
    FirstFailure first;
    for (size_t i = 0; i < rays.size(); ++i) judge_must_hit(i, rays, hits, truth, kind, c, first);
    const uint64_t* missed = c.missed;
    const uint64_t misses = c.misses(), off_t = c.off_t, oracle_missed = c.oracle_missed;
    CaseReport rep;
    rep.checked = rays.size();
    rep.failures = c.failures();
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %zu rays missed (H1 ray %s, diagonal %llu, interior %llu), %llu hits off by > 16 ulp",
                       (unsigned long long)misses, rays.size(),
                       is_hit(hits[0]) ? strprintf("hit t=%.7g", hits[0].t).c_str() : "MISSED",
                       (unsigned long long)missed[1], (unsigned long long)missed[2], (unsigned long long)off_t);
    if (oracle_missed) rep.measured += strprintf(", oracle missed %llu", (unsigned long long)oracle_missed);
    rep.measured += first.suffix();
    return rep;
}

// ---- H2: far sphere ------------------------------------------------------

CaseReport run_far_sphere(TracerFactory& factory, const Options& options) {
    const glm::dvec3 center(148376.0, 1234.0, -223423.0);
    TriangleSoup soup;
    const std::vector<glm::vec3> verts = add_closed_sphere(soup, center, 2.0, 50);
    std::mt19937_64 rng(options.seed);
    std::uniform_real_distribution<float> sym(-1.0f, 1.0f);
    std::uniform_int_distribution<size_t> pick_vertex(0, verts.size() - 1), pick_tri(0, soup.size() - 1);
    std::uniform_int_distribution<int> pick_edge(0, 2);
    const glm::vec3 c(center);
    const size_t n = std::max<size_t>(3, options.rays);
    std::vector<Ray> rays;
    std::vector<int> kind;
    rays.reserve(n);
    for (size_t i = 0; i < n; ++i) {
        const int k = int(i * 3 / n);  // thirds: random, vertex, edge midpoint
        const glm::vec3 o = c + glm::vec3(sym(rng), sym(rng), sym(rng));
        glm::vec3 d;
        if (k == 0) {
            do d = glm::vec3(sym(rng), sym(rng), sym(rng));
            while (d == glm::vec3(0.0f));
        } else if (k == 1) {
            d = verts[pick_vertex(rng)] - o;
        } else {
            const Triangle& t = soup.triangles[pick_tri(rng)];
            const int e = pick_edge(rng);
            d = 0.5f * (t.v[e] + t.v[(e + 1) % 3]) - o;
        }
        rays.push_back(make_ray(o, d));
        kind.push_back(k);
    }
    auto tracer = factory.make(soup);
    const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
    uint64_t missed[3] = {0, 0, 0};
    FirstFailure first;
    for (size_t i = 0; i < rays.size(); ++i)
        if (!is_hit(hits[i])) {
            ++missed[kind[i]];
            first.note(describe(rays[i]) + " expected a hit (origin inside a closed mesh), got a miss");
        }
    CaseReport rep;
    rep.checked = rays.size();
    rep.failures = missed[0] + missed[1] + missed[2];
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %zu rays missed (random %llu, vertex %llu, edge %llu)",
                       (unsigned long long)rep.failures, rays.size(), (unsigned long long)missed[0],
                       (unsigned long long)missed[1], (unsigned long long)missed[2]) +
                   first.suffix();
    return rep;
}

// ---- H3: axis-aligned plane ----------------------------------------------

CaseReport run_axis_plane(TracerFactory& factory, const Options& options) {
    constexpr float X = 148376.0f;
    constexpr int cells = 50;
    TriangleSoup soup;
    auto coord = [](int i) { return -6.0f + 12.0f * float(i) / float(cells); };
    for (int j = 0; j < cells; ++j)
        for (int i = 0; i < cells; ++i) {
            const glm::vec3 a(X, coord(i), coord(j)), b(X, coord(i + 1), coord(j)), c(X, coord(i + 1), coord(j + 1)),
                d(X, coord(i), coord(j + 1));
            soup.add(a, b, c, 0);
            soup.add(a, c, d, 0);
        }
    std::mt19937_64 rng(options.seed);
    std::uniform_real_distribution<float> sym(-1.0f, 1.0f);
    std::vector<Ray> rays;
    rays.reserve(options.rays);
    for (size_t i = 0; i < std::max<size_t>(1, options.rays); ++i)
        rays.push_back(make_ray({X - 3.0f, 0.0f, 0.0f}, {1.0f, sym(rng), sym(rng)}));
    auto tracer = factory.make(soup);
    const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
    uint64_t missed = 0;
    double worst_ulps = 0.0;  // t against the exact 3 (plane 3 units ahead, dir.x = 1); not judged
    FirstFailure first;
    for (size_t i = 0; i < rays.size(); ++i) {
        if (!is_hit(hits[i])) {
            ++missed;
            first.note(describe(rays[i]) + " expected a hit at t=3, got a miss");
        } else {
            worst_ulps = std::max(worst_ulps, ulps_apart(hits[i].t, 3.0));
        }
    }
    CaseReport rep;
    rep.checked = rays.size();
    rep.failures = missed;
    rep.passed = missed == 0;
    rep.measured = strprintf("%llu of %zu rays missed (hits' t within %.0f ulp of 3)", (unsigned long long)missed,
                       rays.size(), worst_ulps) +
                   first.suffix();
    return rep;
}

// ---- H4: integer lattice -------------------------------------------------

CaseReport run_lattice(TracerFactory& factory, const Options&) {
    uint64_t missed[4] = {0, 0, 0, 0}, off_t = 0, oracle_missed = 0, total = 0;
    FirstFailure first;
    for (float shift : {0.0f, 1e5f}) {
        const Lattice lattice{shift};
        const TriangleSoup soup = lattice.soup();
        const LatticeRays lr = lattice_rays(lattice, shift != 0.0f);
        auto tracer = factory.make(soup);
        const std::vector<Hit> hits = tracer->trace(lr.rays, Query::Closest);
        for (size_t i = 0; i < lr.rays.size(); ++i) {
            const OracleHit truth = trace_oracle(lattice.cells_around(lr.at[i].x, lr.at[i].y), lr.rays[i]);
            const int k = shift != 0.0f ? 3 : lr.kind[i];
            if (!truth.hit) {
                ++oracle_missed;
                first.note("oracle misses " + describe(lr.rays[i]));
            } else if (!is_hit(hits[i])) {
                ++missed[k];
                first.note(describe(lr.rays[i]) + strprintf(" expected t=%.9g, got ", truth.t) + describe(hits[i]));
            } else if (!within_ulps(hits[i].t, truth.t)) {
                ++off_t;
                first.note(describe(lr.rays[i]) + strprintf(" expected t=%.9g, got ", truth.t) + describe(hits[i]));
            }
        }
        total += lr.rays.size();
    }
    CaseReport rep;
    rep.checked = total;
    const uint64_t misses = missed[0] + missed[1] + missed[2] + missed[3];
    rep.failures = misses + off_t + oracle_missed;
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %llu rays missed (vertex %llu, diagonal %llu, edge %llu, shifted vertex %llu), "
                       "%llu hits off by > 16 ulp",
                       (unsigned long long)misses, (unsigned long long)total, (unsigned long long)missed[0],
                       (unsigned long long)missed[1], (unsigned long long)missed[2], (unsigned long long)missed[3],
                       (unsigned long long)off_t);
    if (oracle_missed) rep.measured += strprintf(", oracle missed %llu", (unsigned long long)oracle_missed);
    rep.measured += first.suffix();
    return rep;
}

// ---- H5: origins on slab planes ------------------------------------------

CaseReport run_slab_origins(TracerFactory& factory, const Options&) {
    constexpr int n = 16;
    TriangleSoup soup;
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            const glm::vec3 a(x, y, 0), b(x + 1, y, 0), c(x + 1, y + 1, 0), d(x, y + 1, 0);
            soup.add(a, b, c, 0);
            soup.add(a, c, d, 0);
        }
    // The H5 box, above the grid and outside every grid ray's footprint.
    const glm::vec3 lo(3.223f, 0.241f, 2.119f), hi(3.225f, 0.243f, 2.121f);
    add_exact_box(soup, lo, hi);

    std::vector<Ray> rays;
    std::vector<int> kind;  // 0: grid, on planes in x and y; 1: on one plane; 2: on none; 3: H5 box
    for (float side : {1.0f, -1.0f}) {
        const glm::vec3 d(0.0f, 0.0f, -side);
        for (int yy = 0; yy <= 2 * n; ++yy)
            for (int xx = 0; xx <= 2 * n; ++xx) {
                rays.push_back(make_ray({0.5f * float(xx), 0.5f * float(yy), 5.0f * side}, d));
                kind.push_back((xx % 2) + (yy % 2));
            }
        // The box: origins on its max corner (the H5 ray), its min corner, the
        // other two corners and the middles of its four vertical edges, all
        // on the box's (and its leaf's) slab planes in x and y.
        const float xs[3] = {lo.x, 0.5f * (lo.x + hi.x), hi.x}, ys[3] = {lo.y, 0.5f * (lo.y + hi.y), hi.y};
        for (float x : xs)
            for (float y : ys) {
                if (x != lo.x && x != hi.x && y != lo.y && y != hi.y) continue;
                rays.push_back(make_ray({x, y, side > 0 ? 2.221f : 2.0f}, d));
                kind.push_back(3);
            }
    }
    auto tracer = factory.make(soup);
    const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
    const std::vector<OracleHit> truth = trace_oracle(soup, rays);
    MustHitCounts c;
    FirstFailure first;
    std::string h5;
    for (size_t i = 0; i < rays.size(); ++i) {
        const bool is_h5 = rays[i].origin.x == hi.x && rays[i].origin.y == hi.y && rays[i].dir.z < 0.0f;
        if (is_h5 && truth[i].hit) h5 = is_hit(hits[i]) ? strprintf("H5 ray t=%.7g", hits[i].t) : "H5 ray MISSED";
        judge_must_hit(i, rays, hits, truth, kind, c, first);
    }
    const uint64_t* missed = c.missed;
    const uint64_t misses = c.misses(), off_t = c.off_t, oracle_missed = c.oracle_missed;
    CaseReport rep;
    rep.checked = rays.size();
    rep.failures = c.failures();
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %zu rays missed (on 2 planes %llu, on 1 plane %llu, on none %llu, H5 box %llu; %s), "
                       "%llu hits off by > 16 ulp",
                       (unsigned long long)misses, rays.size(), (unsigned long long)missed[0],
                       (unsigned long long)missed[1], (unsigned long long)missed[2], (unsigned long long)missed[3],
                       h5.c_str(), (unsigned long long)off_t);
    if (oracle_missed) rep.measured += strprintf(", oracle missed %llu", (unsigned long long)oracle_missed);
    rep.measured += first.suffix();
    return rep;
}

// ---- H6: negative zero ---------------------------------------------------

// Appends every variant of `r` with the signs of its zero direction
// components flipped (2^k of them, the ray itself first).
void add_sign_variants(std::vector<Ray>& out, const Ray& r) {
    int zeros[3], k = 0;
    for (int a = 0; a < 3; ++a)
        if ((&r.dir.x)[a] == 0.0f) zeros[k++] = a;
    for (int mask = 0; mask < (1 << k); ++mask) {
        Ray v = r;
        for (int b = 0; b < k; ++b)
            if (mask & (1 << b)) (&v.dir.x)[zeros[b]] = -(&v.dir.x)[zeros[b]];
        out.push_back(v);
    }
}

CaseReport run_negative_zero(TracerFactory& factory, const Options& options) {
    struct Group {
        size_t first, count;
    };
    // Variants that differ, by the largest difference: hit against miss, t,
    // triangle (at the same t), or only u, v (e.g. +0 against -0).
    uint64_t groups_total = 0, groups_differing = 0, rays_total = 0, zero_sign_only = 0;
    uint64_t by_kind[4] = {0, 0, 0, 0};
    FirstFailure first;
    std::string h6 = "H6 ray not traced";
    bool h6_ok = false;
    auto judge = [&](const std::vector<Ray>& rays, const std::vector<Group>& groups, const std::vector<Hit>& hits) {
        for (const Group& g : groups) {
            ++groups_total;
            int worst = -1;
            for (size_t j = 1; j < g.count; ++j) {
                const Hit &a = hits[g.first], &b = hits[g.first + j];
                if (same_bits(a, b)) continue;
                // The same hit, but a zero u or v of the other sign: the same
                // point, reported, not failed.
                if (std::memcmp(&a.t, &b.t, sizeof a.t) == 0 && a.triangle == b.triangle && a.u == b.u && a.v == b.v) {
                    ++zero_sign_only;
                    continue;
                }
                const int k = is_hit(a) != is_hit(b) ? 0 : a.t != b.t ? 1 : a.triangle != b.triangle ? 2 : 3;
                if (worst < 0) {
                    const Ray& r = rays[g.first + j];
                    first.note(describe(rays[g.first]) + " gives " + describe(a) + " but with dir " +
                               strprintf("(%g, %g, %g)", r.dir.x, r.dir.y, r.dir.z) + " gives " + describe(b));
                }
                worst = worst < 0 ? k : std::min(worst, k);
            }
            if (worst >= 0) {
                ++groups_differing;
                ++by_kind[worst];
            }
        }
        rays_total += rays.size();
    };
    {
        // The H6 scene and ray, and more rays up the z axis across it.
        TriangleSoup soup;
        soup.add({1, -1, 1}, {1, 1, 1}, {-1, 1, 1}, 0);
        soup.add({1, -1, 2.1f}, {1, 1, 2.1f}, {-1, 1, 2.1f}, 0);
        std::mt19937_64 rng(options.seed);
        std::uniform_real_distribution<float> sym(-1.0f, 1.0f);
        std::vector<Ray> rays;
        std::vector<Group> groups;
        for (int i = 0; i < 257; ++i) {
            const glm::vec3 o = i == 0 ? glm::vec3(0.25f, 0.25f, 0.0f) : glm::vec3(sym(rng), sym(rng), 0.0f);
            const size_t start = rays.size();
            add_sign_variants(rays, make_ray(o, {0.0f, 0.0f, 1.0f}, 0.0f, 100.0f));
            groups.push_back({start, rays.size() - start});
        }
        auto tracer = factory.make(soup);
        const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
        judge(rays, groups, hits);
        bool all_variants = true;
        for (size_t j = 0; j < groups[0].count; ++j) {
            const Hit& h = hits[j];
            all_variants = all_variants && is_hit(h) && h.triangle == 0 && within_ulps(h.t, 1.0);
        }
        h6_ok = all_variants;
        h6 = is_hit(hits[0]) ? strprintf("H6 ray t=%.7g u=%.7g v=%.7g", hits[0].t, hits[0].u, hits[0].v) : "H6 ray MISSED";
        if (!h6_ok) {
            h6 += " (a variant is not the z = 1 triangle at t = 1)";
            first.note(describe(rays[0]) + " expected triangle 0 at t=1 in all 4 sign variants");
        }
    }
    {
        // The lattice's vertical rays (two zero components), and rays with one
        // zero component through the cell centres.
        const Lattice lattice{0.0f};
        const TriangleSoup soup = lattice.soup();
        const LatticeRays lr = lattice_rays(lattice, false);
        std::mt19937_64 rng(options.seed + 1);
        std::uniform_real_distribution<float> slope(-0.5f, 0.5f);
        std::vector<Ray> rays;
        std::vector<Group> groups;
        for (const Ray& r : lr.rays) {
            const size_t start = rays.size();
            add_sign_variants(rays, r);
            groups.push_back({start, rays.size() - start});
        }
        for (int z = 2; z < Lattice::n - 2; z += 3)
            for (int x = 2; x < Lattice::n - 2; x += 3)
                for (int axis : {0, 2}) {
                    glm::vec3 d(0.0f, -1.0f, 0.0f);
                    d[axis] = slope(rng);
                    const size_t start = rays.size();
                    add_sign_variants(rays, make_ray({x + 0.5f, 10.0f, z + 0.5f}, d));
                    groups.push_back({start, rays.size() - start});
                }
        auto tracer = factory.make(soup);
        const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
        judge(rays, groups, hits);
    }
    CaseReport rep;
    rep.checked = groups_total + 1;
    rep.failures = groups_differing + (h6_ok ? 0 : 1);
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %llu rays' sign variants differ (hit/miss %llu, t %llu, triangle %llu, u/v %llu; "
                       "%llu rays traced; %llu variants differ only in the sign of a zero u or v); %s",
                       (unsigned long long)groups_differing, (unsigned long long)groups_total,
                       (unsigned long long)by_kind[0], (unsigned long long)by_kind[1], (unsigned long long)by_kind[2],
                       (unsigned long long)by_kind[3], (unsigned long long)rays_total,
                       (unsigned long long)zero_sign_only, h6.c_str()) +
                   first.suffix();
    return rep;
}

// ---- H7/H8: invalid rays -------------------------------------------------

// Sets one component of v (which one varies with i), or all three every
// fourth ray.
void put(gl::vec3& v, size_t i, float value) {
    if (i % 4 == 3) v = {value, value, value};
    else (&v.x)[i % 4] = value;
}

CaseReport run_invalid_rays(TracerFactory& factory, const Options& options) {
    TriangleSoup soup;
    add_closed_sphere(soup, glm::dvec3(0.0), 2.0, 100);
    const size_t n = std::max<size_t>(10000, options.rays / 10);
    std::mt19937_64 rng(options.seed);
    std::uniform_real_distribution<float> sym(-1.0f, 1.0f), inner(-0.85f, 0.85f), unit(0.5f, 2.0f);
    std::vector<Ray> normal;
    normal.reserve(n);
    for (size_t i = 0; i < n; ++i) {
        glm::vec3 p;
        do p = glm::vec3(sym(rng), sym(rng), sym(rng));
        while (glm::dot(p, p) > 1.0f || glm::dot(p, p) < 1e-4f);
        const glm::vec3 o = 10.0f * glm::normalize(p);
        normal.push_back(make_ray(o, glm::vec3(inner(rng), inner(rng), inner(rng)) - o));
    }
    using Edit = void (*)(Ray&, size_t, float);
    struct Batch {
        const char* name;
        bool valid;  // must reproduce the normal batch's hits
        Edit edit;
    };
    const Batch batches[] = {
        {"origin NaN", false, [](Ray& r, size_t i, float) { put(r.origin, i, kNaN); }},
        {"origin+dir NaN", false, [](Ray& r, size_t i, float) { put(r.origin, i, kNaN); put(r.dir, i + 1, kNaN); }},
        {"tmin=tmax=NaN", false, [](Ray& r, size_t, float) { r.tmin = r.tmax = kNaN; }},
        {"origin inf", false, [](Ray& r, size_t i, float) { put(r.origin, i, (i & 4) ? -kInf : kInf); }},
        {"dir inf", false, [](Ray& r, size_t i, float) { put(r.dir, i, (i & 4) ? -kInf : kInf); }},
        {"origin+dir inf", false,
         [](Ray& r, size_t i, float) { put(r.origin, i, (i & 4) ? -kInf : kInf); put(r.dir, i + 2, (i & 8) ? -kInf : kInf); }},
        {"dir 0", false, [](Ray& r, size_t i, float) { r.dir = (i & 1) ? gl::vec3{-0.0f, 0.0f, -0.0f} : gl::vec3{0, 0, 0}; }},
        {"tmin=inf tmax=0", false, [](Ray& r, size_t, float) { r.tmin = kInf; r.tmax = 0.0f; }},
        {"tmin>tmax", false, [](Ray& r, size_t, float s) { r.tmin = s; r.tmax = 0.5f * s; }},
        {"tmax=0", false, [](Ray& r, size_t, float) { r.tmin = 0.0f; r.tmax = 0.0f; }},
        {"tmin=-0 tmax=inf", true, [](Ray& r, size_t, float) { r.tmin = -0.0f; r.tmax = kInf; }},
    };
    auto tracer = factory.make(soup);
    // The normal batch: its hits, and its best time of 3.
    std::vector<Hit> normal_hits;
    double normal_ms = std::numeric_limits<double>::infinity();
    for (int attempt = 0; attempt < 3; ++attempt) {
        normal_hits = tracer->trace(normal, Query::Closest);
        normal_ms = std::min(normal_ms, tracer->trace_ms());
    }
    uint64_t normal_hit_count = 0;
    for (const Hit& h : normal_hits) normal_hit_count += is_hit(h);
    uint64_t wrong = 0, checked = 0, slow = 0;
    double worst_ratio = 0.0;
    const char* worst_name = "";
    FirstFailure first;
    std::string wrong_batches;
    for (const Batch& b : batches) {
        std::vector<Ray> rays = normal;
        for (size_t i = 0; i < rays.size(); ++i) b.edit(rays[i], i, unit(rng));
        double best = std::numeric_limits<double>::infinity();
        std::vector<Hit> hits;
        // Best of up to 10 tries, stopping once within the bound (Embree's
        // NaNTest), or once the tries have taken as long as 10 at the bound
        // (a batch that walks the whole tree would otherwise take minutes).
        double spent = 0.0;
        for (int attempt = 0; attempt < 10; ++attempt) {
            std::vector<Hit> h = tracer->trace(rays, Query::Closest);
            if (attempt == 0) hits = std::move(h);
            best = std::min(best, tracer->trace_ms());
            spent += tracer->trace_ms();
            if (best <= 2.5 * normal_ms || spent > 25.0 * normal_ms) break;
        }
        uint64_t bad = 0;
        for (size_t i = 0; i < rays.size(); ++i) {
            const Hit& want = b.valid ? normal_hits[i] : miss();
            if (!same_bits(hits[i], want)) {
                ++bad;
                first.note(std::string(b.name) + ": " + describe(rays[i]) + " expected " + describe(want) + ", got " +
                           describe(hits[i]));
            }
        }
        checked += rays.size() + 1;
        wrong += bad;
        if (bad) wrong_batches += strprintf("%s%s %llu", wrong_batches.empty() ? "" : ", ", b.name, (unsigned long long)bad);
        const double ratio = normal_ms > 0.0 ? best / normal_ms : (best > 0.0 ? kInf : 0.0);
        if (ratio > worst_ratio || worst_name[0] == 0) {
            worst_ratio = ratio;
            worst_name = b.name;
        }
        if (!(ratio <= 2.5)) {
            ++slow;
            first.note(strprintf("%s: best %.3f ms against the normal batch's %.3f ms", b.name, best, normal_ms));
        }
    }
    CaseReport rep;
    rep.checked = checked;
    rep.failures = wrong + slow;
    rep.passed = rep.failures == 0;
    rep.measured = strprintf("%llu of %llu rays in 11 batches of %zu answered wrongly%s%s%s; %llu batches slower than 2.5x, "
                       "worst %.2fx (%s; normal batch %.3f ms, %llu hits)",
                       (unsigned long long)wrong, (unsigned long long)(checked - 11), n,
                       wrong_batches.empty() ? "" : " (", wrong_batches.c_str(), wrong_batches.empty() ? "" : ")",
                       (unsigned long long)slow, worst_ratio, worst_name, normal_ms,
                       (unsigned long long)normal_hit_count) +
                   first.suffix();
    return rep;
}

}  // namespace

std::vector<HardCase> geometry_cases() {
    return {
        {"shared-edge",
         "H1: a flat quad of two triangles sharing a diagonal; the H1 ray and random rays aimed at the diagonal and inside",
         "every ray hits (each crosses the quad's interior) with t within 16 ulp of the oracle; no near-edge exemption",
         run_shared_edge},
        {"far-sphere",
         "H2: closed sphere (r 2, 50 x 100 segments, shared vertices) at (148376, 1234, -223423); rays from inside, "
         "random and aimed at vertices and edge midpoints",
         "0 misses: a ray from inside a closed mesh must hit it (the geometry, not the oracle, decides)",
         run_far_sphere},
        {"axis-plane",
         "H3: plane x = 148376 of 50 x 50 quads (every node box flat in x); rays from 3 units before it, dir (1, U, U)",
         "0 misses: every ray crosses the plane inside its extent", run_axis_plane},
        {"lattice",
         "H4: 64 x 64 integer height field y = (7x + 13z) mod 5, vertical rays through vertices and edges; again "
         "shifted by 1e5",
         "0 misses and t within 16 ulp of the oracle on every ray (the mesh is continuous at the vertices and edges "
         "they pass through, so near-edge rays are judged too)",
         run_lattice},
        {"slab-origins",
         "H5: vertical rays with origins on the slab planes of a 16 x 16 grid of quads (integer and half-integer x, y) "
         "and on the faces of the H5 box",
         "every ray hits (the geometry covers each footprint) with t within 16 ulp of the oracle; no near-edge "
         "exemption",
         run_slab_origins},
        {"negative-zero",
         "H6: the H6 triangles and the lattice's vertical rays, each traced with every sign (+0 / -0) of its zero "
         "direction components",
         "all sign variants of a ray give the same hit record bit for bit (a +0 / -0 u or v alone is counted, not "
         "failed), and the H6 ray hits the z = 1 triangle at t = 1 (16 ulp)",
         run_negative_zero},
        {"invalid-rays",
         "H7/H8: sphere r 2 at the origin; batches with NaN or inf origins and directions, zero directions, empty "
         "and NaN intervals, and tmin = -0",
         "every invalid ray returns exactly the miss record, tmin = -0 the normal hits (bitwise), and each batch's "
         "best of up to 10 traces takes at most 2.5x the normal batch's best",
         run_invalid_rays},
    };
}

}  // namespace canopy::verify
