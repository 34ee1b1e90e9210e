// The secondary group of `canopy verify`'s hard cases (robustness.md H9, H10,
// H12, H14, H15, H16, H20): rays that leave a surface (self-intersection and
// light leaks, spawned exactly as the shade kernel spawns them), degenerate
// and needle triangles, coincident copies, huge extents (hit from above and
// from inside a closed box of needles), origins on the planes a structure is
// built from, and triangles on the uniform grid's cell
// planes. Each case builds its own triangles and rays from Options::seed.
#include "verify/verify.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <exception>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "render/ray_offset.h"
#include "verify/case_support.h"
#include "verify/oracle.h"

namespace canopy::verify {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------- helpers --


// Every case draws from its own stream: the suite's seed mixed with a salt.
std::mt19937_64 make_rng(const Options& options, uint64_t salt) {
    uint64_t s = options.seed * 0x9E3779B97F4A7C15ull ^ (salt + 0x632BE59BD9B4E019ull);
    s ^= s >> 31;
    return std::mt19937_64(s);
}

// Uniform in [0, 1) from 53 random bits (the same on every standard library).
double unit(std::mt19937_64& rng) { return double(rng() >> 11) * 0x1p-53; }
double uniform(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * unit(rng); }
size_t pick(std::mt19937_64& rng, size_t n) { return size_t(unit(rng) * double(n)) % n; }

glm::dvec3 random_unit(std::mt19937_64& rng) {
    for (;;) {
        const glm::dvec3 v(uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1));
        const double l2 = glm::dot(v, v);
        if (l2 > 1e-6 && l2 <= 1.0) return v / std::sqrt(l2);
    }
}

// A unit direction (float) strictly on n's side of the tangent plane.
glm::vec3 random_hemisphere(std::mt19937_64& rng, const glm::vec3& n) {
    for (;;) {
        glm::dvec3 d = random_unit(rng);
        if (glm::dot(d, glm::dvec3(n)) < 0.0) d = -d;
        const glm::vec3 f(d);
        if (glm::dot(f, n) > 0.0f) return f;
    }
}

// Random barycentrics (u, v weight v1 and v2) strictly inside a triangle.
void random_barycentrics(std::mt19937_64& rng, double& u, double& v) {
    do {
        u = unit(rng);
        v = unit(rng);
        if (u + v > 1.0) {
            u = 1.0 - u;
            v = 1.0 - v;
        }
    } while (u <= 0.0 || v <= 0.0 || u + v >= 1.0);
}

glm::dvec3 point_in(const Triangle& t, double u, double v) {
    return (1.0 - u - v) * glm::dvec3(t.v[0]) + u * glm::dvec3(t.v[1]) + v * glm::dvec3(t.v[2]);
}

// The geometric normal as the renderer computes it (renderer.cpp's
// shade_inputs): the float cross product, normalised.
glm::vec3 geometric_normal(const Triangle& t) {
    const glm::vec3 n = glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
    const float len = glm::length(n);
    return len > 0.0f ? n / len : glm::vec3(0.0f);
}

// A reflection-like ray leaving p (on a triangle with normal n, already on
// the side the ray leaves) along dir, in `accuracy`'s origin method.
Ray spawn_ray(const glm::vec3& p, const glm::vec3& n, const glm::vec3& dir, float scale, const Accuracy& accuracy) {
    return make_ray(spawn_origin(p, n, scale, accuracy), dir, spawn_tmin(dir, accuracy), kInf);
}

// A shadow ray to a point light, as shade.comp spawns it: from the spawned
// origin along light - origin, t in [tmin, 1 - tmin).
Ray spawn_shadow(const glm::vec3& p, const glm::vec3& n, const glm::vec3& light, float scale,
                 const Accuracy& accuracy) {
    const glm::vec3 o = spawn_origin(p, n, scale, accuracy);
    const glm::vec3 dir = light - o;
    const float t0 = spawn_tmin(dir, accuracy);
    return make_ray(o, dir, t0, 1.0f - t0);
}

std::string describe(const Ray& r) {
    return strprintf("o (%.9g, %.9g, %.9g) d (%.9g, %.9g, %.9g) t [%.9g, %.9g)", r.origin.x, r.origin.y, r.origin.z,
                  r.dir.x, r.dir.y, r.dir.z, r.tmin, r.tmax);
}
std::string describe(const Hit& h) {
    if (!is_hit(h)) return "miss";
    return strprintf("t %.9g tri %u", h.t, h.triangle);
}
std::string describe(const OracleHit& h) {
    if (!h.hit) return "miss";
    return strprintf("t %.9g tri %u%s", h.t, h.triangle, h.tie ? " (tie)" : "");
}

// The first failing ray of a case, for its one-line report.
struct FirstFailure {
    std::string text;
    void note(const std::string& what) {
        if (text.empty()) text = what;
    }
    std::string suffix() const { return text.empty() ? "" : "; first: " + text; }
};

double float_ulp_of(double x) {
    const float f = float(std::min(std::fabs(x), double(std::numeric_limits<float>::max())));
    return double(std::nextafter(f, kInf) - f);
}

// How far a float test's t may honestly stray: 16 ulp of t (Embree's verify),
// or 16 ulp of the largest coordinate it subtracts (the origin's and the hit
// point's), in units of the direction: where t is far below the
// coordinates, v - o is rounded at their ulp, not t's. `cosine`, the ray's
// angle to the triangle: a grazing ray stretches the rounding across the
// plane into t by 1 / |cos|.
double t_tolerance(const Ray& r, double t, double cosine = 1.0) {
    const glm::dvec3 o(origin(r)), d(direction(r));
    const glm::dvec3 p = o + (std::isfinite(t) ? t : 0.0) * d;
    const double m = std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z), std::fabs(p.x), std::fabs(p.y),
                               std::fabs(p.z)});
    const double len = glm::length(d);
    const double stretch = 1.0 / std::max(std::fabs(cosine), 1e-6);
    return std::max(16.0 * float_ulp_of(t), len > 0.0 ? 16.0 * float_ulp_of(m) * stretch / len : 0.0);
}

// The cosine between a ray and a triangle's normal, in double.
double ray_cosine(const Ray& r, const Triangle& t) {
    const glm::dvec3 n = glm::cross(glm::dvec3(t.v[1]) - glm::dvec3(t.v[0]), glm::dvec3(t.v[2]) - glm::dvec3(t.v[0]));
    const glm::dvec3 d(direction(r));
    const double l = glm::length(n) * glm::length(d);
    return l > 0.0 ? glm::dot(n, d) / l : 0.0;
}

// Whether a tracer's hit agrees with the oracle's: hit or miss, t within
// t_tolerance (plus `extra_t`), and the same triangle unless the oracle saw a
// tie, where the reported triangle must itself be hit (by the oracle, alone)
// at that t.
bool agrees(const TriangleSoup& soup, const Ray& ray, const OracleHit& o, const Hit& h, bool check_triangle = true,
            double extra_t = 0.0) {
    if (o.hit != is_hit(h)) return false;
    if (!o.hit) return true;
    const double tol = t_tolerance(ray, o.t, ray_cosine(ray, soup.triangles[o.triangle])) + extra_t;
    if (!(std::fabs(o.t - double(h.t)) <= tol)) return false;
    if (!check_triangle || h.triangle == o.triangle) return true;
    if (!o.tie || h.triangle >= soup.size()) return false;
    TriangleSoup alone;
    alone.add(soup.triangles[h.triangle].v[0], soup.triangles[h.triangle].v[1], soup.triangles[h.triangle].v[2], 0);
    const OracleHit own = trace_oracle(alone, ray);
    return own.hit && std::fabs(own.t - double(h.t)) <= tol;
}

// Whether some triangle meets the ray within rounding of its tmin (an origin
// on a surface, or a hit within an ulp of the coordinates of it), where hit
// or miss is a matter of rounding (Embree: no guarantee at tnear). The
// oracle's near_edge covers this only where tmin's own ulp is the scale (not
// at tmin = 0): here the oracle, started t_tolerance before tmin, sees a hit
// before t_tolerance after it.
bool ambiguous_at_tmin(const TriangleSoup& soup, const Ray& ray) {
    const double tau = t_tolerance(ray, ray.tmin);
    Ray window = ray;
    window.tmin = float(double(ray.tmin) - tau);
    window.tmax = float(double(ray.tmin) + tau);
    const OracleHit o = trace_oracle(soup, window);
    return o.hit || o.near_edge;
}

// A tracer's build, guarded: a builder that throws fails the case instead of
// the suite.
std::unique_ptr<Tracer> make_tracer(TracerFactory& factory, const TriangleSoup& soup, std::string& error) {
    try {
        return factory.make(soup);
    } catch (const std::exception& e) {
        error = e.what();
    } catch (...) {
        error = "unknown exception";
    }
    return nullptr;
}

CaseReport build_failed(const std::string& what, const std::string& error) {
    CaseReport r;
    r.passed = false;
    r.failures = 1;
    r.checked = 1;
    r.measured = "build of " + what + " failed: " + error;
    return r;
}

// Scales 1e-3 ... 1e6 (H9, H10).
std::vector<double> scene_scales() {
    std::vector<double> s;
    for (int e = -3; e <= 6; ++e) s.push_back(std::pow(10.0, e));
    return s;
}

std::string scale_name(double s) { return strprintf("%g", s); }

// ------------------------------------------------------ self-intersection --

CaseReport run_self_intersection(TracerFactory& factory, const Options& options) {
    const Accuracy& acc = factory.accuracy();
    std::mt19937_64 rng = make_rng(options, 9);
    const std::vector<double> scales = scene_scales();
    // Each primary hit spawns one reflection and one shadow ray.
    const size_t primaries = std::max<size_t>(options.rays / (2 * scales.size()), 50);
    const size_t kTriangles = 1000;
    CaseReport report;
    FirstFailure first;
    std::string per_scale;
    uint64_t spawned = 0, self_total = 0, refl_total = 0, shadow_total = 0;
    for (double S : scales) {
        TriangleSoup soup;
        while (soup.size() < kTriangles) {
            const double size = 0.01 * S;
            const glm::dvec3 c(uniform(rng, 0.5 * S + size, S - size), uniform(rng, 0.5 * S + size, S - size),
                               uniform(rng, 0.5 * S + size, S - size));
            glm::vec3 v[3];
            for (glm::vec3& p : v)
                p = glm::vec3(c + size * glm::dvec3(uniform(rng, -0.5, 0.5), uniform(rng, -0.5, 0.5),
                                                    uniform(rng, -0.5, 0.5)));
            // No slivers: the case is about the spawn rule, not thin triangles.
            const glm::dvec3 cr = glm::cross(glm::dvec3(v[1] - v[0]), glm::dvec3(v[2] - v[0]));
            if (glm::length(cr) < 0.05 * size * size) continue;
            soup.add(v[0], v[1], v[2], 0);
        }
        const float scale = ray_offset_scale(soup.bounds().extent());
        std::string error;
        std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
        if (!tracer) return build_failed("the scale " + scale_name(S) + " soup", error);

        std::vector<Ray> primary;
        primary.reserve(primaries);
        for (size_t i = 0; i < primaries; ++i) {
            const Triangle& t = soup.triangles[pick(rng, soup.size())];
            double u, v;
            random_barycentrics(rng, u, v);
            const glm::dvec3 aim = point_in(t, u, v);
            const glm::dvec3 o(uniform(rng, -S, S), uniform(rng, -S, S), uniform(rng, -S, S));
            primary.push_back(make_ray(glm::vec3(o), glm::vec3(aim - o)));
        }
        const std::vector<Hit> hits = tracer->trace(primary, Query::Closest);

        std::vector<Ray> refl, shadow;
        std::vector<uint32_t> own;
        for (size_t i = 0; i < hits.size(); ++i) {
            if (!is_hit(hits[i]) || hits[i].triangle >= soup.size()) continue;
            const Triangle& t = soup.triangles[hits[i].triangle];
            const glm::vec3 p = hit_point(t.v[0], t.v[1], t.v[2], hits[i].u, hits[i].v);
            glm::vec3 n = geometric_normal(t);
            if (glm::dot(n, direction(primary[i])) > 0.0f) n = -n;  // the side the ray arrives from
            refl.push_back(spawn_ray(p, n, random_hemisphere(rng, n), scale, acc));
            const glm::vec3 light = p + random_hemisphere(rng, n) * float(S * uniform(rng, 0.05, 0.5));
            shadow.push_back(spawn_shadow(p, n, light, scale, acc));
            own.push_back(hits[i].triangle);
        }
        const std::vector<Hit> refl_hits = tracer->trace(refl, Query::Closest);
        const std::vector<Hit> shadow_any = tracer->trace(shadow, Query::Any);
        const std::vector<Hit> shadow_closest = tracer->trace(shadow, Query::Closest);
        uint64_t self_refl = 0, self_shadow = 0;
        for (size_t i = 0; i < own.size(); ++i) {
            if (refl_hits[i].triangle == own[i]) {
                ++self_refl;
                first.note(strprintf("scale %g reflection ", S) + describe(refl[i]) + " hit its own triangle " +
                           describe(refl_hits[i]));
            }
            // Occluded by its own triangle: that hit, at t near 0, would be the
            // closest, so the closest-hit query of the same ray finds it (an
            // any-hit record need not name its occluder: Embree's says 0).
            // The any-hit query must agree that the ray is occluded.
            if (shadow_closest[i].triangle == own[i]) {
                ++self_shadow;
                first.note(strprintf("scale %g shadow ", S) + describe(shadow[i]) + " occluded by its own triangle " +
                           describe(shadow_closest[i]) + (is_hit(shadow_any[i]) ? "" : " (any-hit: miss)"));
            }
        }
        const uint64_t n_spawned = 2 * own.size();
        spawned += n_spawned;
        refl_total += self_refl;
        shadow_total += self_shadow;
        self_total += self_refl + self_shadow;
        if (self_refl + self_shadow > 0)
            per_scale += strprintf("%s %g: %llu/%llu (%.3g%%: reflection %llu, shadow %llu)", per_scale.empty() ? "" : ",", S,
                                (unsigned long long)(self_refl + self_shadow), (unsigned long long)n_spawned,
                                100.0 * double(self_refl + self_shadow) / double(std::max<uint64_t>(n_spawned, 1)),
                                (unsigned long long)self_refl, (unsigned long long)self_shadow);
    }
    report.checked = spawned;
    report.failures = self_total;
    report.passed = self_total == 0 && spawned > 0;
    report.measured = strprintf("%llu self-hits in %llu spawned rays over scales 1e-3..1e6 (reflection %llu, shadow %llu)",
                             (unsigned long long)self_total, (unsigned long long)spawned,
                             (unsigned long long)refl_total, (unsigned long long)shadow_total);
    if (!per_scale.empty()) report.measured += "; per scale:" + per_scale;
    if (self_total > 0) report.measured += first.suffix();
    return report;
}

// ------------------------------------------------------------- light-leak --

CaseReport run_light_leak(TracerFactory& factory, const Options& options) {
    const Accuracy& acc = factory.accuracy();
    std::mt19937_64 rng = make_rng(options, 10);
    const std::vector<double> scales = scene_scales();
    // Gaps (in units of S): the first four judged, the last two reported only,
    // being below what Wachter-Binder moves an origin by (2^-16 * scale near
    // zero, 256 ulp elsewhere: 1.5e-5 S and 1.5e-5 * y0 here).
    const double gaps[] = {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6};
    constexpr int kGaps = 6, kJudgedGaps = 4;
    const size_t per_gap = std::max<size_t>(options.rays / (scales.size() * 2 * kGaps), 20);
    uint64_t judged = 0, leaks = 0, selfs = 0;
    uint64_t info_rays[kGaps - kJudgedGaps] = {}, info_leaks[kGaps - kJudgedGaps] = {};
    std::string per_config;
    FirstFailure first;
    for (double S : scales) {
        uint64_t scale_leaks = 0, scale_self = 0, scale_judged = 0;
        for (int level = 0; level < 2; ++level) {
            // Receiver at y0 = 0 (offset_ray's near-zero path) or S/2 (its ulp path).
            const double y0 = level == 0 ? 0.0 : 0.5 * S;
            TriangleSoup soup;
            const float h = float(0.5 * S), fy0 = float(y0);
            // Receiver: the square [-S/2, S/2]^2 at y0, two triangles with
            // normal +y (cross(c1 - c0, c2 - c0)).
            const glm::vec3 c0(-h, fy0, -h), c1(h, fy0, -h), c2(h, fy0, h), c3(-h, fy0, h);
            soup.add(c0, c2, c1, 0);
            soup.add(c0, c3, c2, 0);
            // Occluders: one strip per gap, x in [a_k, b_k], z in [-S/4, S/4].
            struct Strip {
                double a, b;
            } strips[kGaps];
            for (int k = 0; k < kGaps; ++k) {
                const double a = -0.5 * S + S * (k + 0.1) / kGaps, b = -0.5 * S + S * (k + 0.9) / kGaps;
                strips[k] = {a, b};
                const float y = float(y0 + gaps[k] * S);
                const float q = float(0.25 * S);
                const glm::vec3 o0(float(a), y, -q), o1(float(b), y, -q), o2(float(b), y, q), o3(float(a), y, q);
                soup.add(o0, o2, o1, 0);
                soup.add(o0, o3, o2, 0);
            }
            const float scale = ray_offset_scale(soup.bounds().extent());
            std::string error;
            std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
            if (!tracer) return build_failed("the light-leak scene at scale " + scale_name(S), error);

            // Points on the receiver under strip k and lights above it, both
            // in [a + m, b - m] x [-S/8, S/8]: the segment between them stays
            // over strip k's occluder and no other.
            std::vector<Ray> rays;
            std::vector<int> gap_of;
            for (int k = 0; k < kGaps; ++k) {
                const double m = 0.1 * (strips[k].b - strips[k].a);
                for (size_t i = 0; i < per_gap; ++i) {
                    const double x = uniform(rng, strips[k].a + m, strips[k].b - m);
                    const double z = uniform(rng, -0.125 * S, 0.125 * S);
                    // Barycentrics on the receiver triangle the point lies in
                    // (s, r: the point's coordinates in the square, 0..1).
                    const double s = (x + 0.5 * S) / S, r = (z + 0.5 * S) / S;
                    const int tri = s >= r ? 0 : 1;
                    // Triangle 0 is (c0, c2, c1): p = c0 + u (c2 - c0) + v (c1 - c0) = (u + v, u).
                    // Triangle 1 is (c0, c3, c2): p = (v, u + v).
                    const float u = tri == 0 ? float(r) : float(r - s);
                    const float v = tri == 0 ? float(s - r) : float(s);
                    const Triangle& t = soup.triangles[tri];
                    const glm::vec3 p = hit_point(t.v[0], t.v[1], t.v[2], u, v);
                    const glm::vec3 light(float(uniform(rng, strips[k].a + m, strips[k].b - m)), float(y0 + 0.25 * S),
                                          float(uniform(rng, -0.125 * S, 0.125 * S)));
                    glm::vec3 n = geometric_normal(t);
                    if (glm::dot(n, light - p) < 0.0f) n = -n;
                    rays.push_back(spawn_shadow(p, n, light, scale, acc));
                    gap_of.push_back(k);
                }
            }
            const std::vector<Hit> any = tracer->trace(rays, Query::Any);
            const std::vector<Hit> closest = tracer->trace(rays, Query::Closest);
            uint64_t cfg_leaks[kGaps] = {}, cfg_self[kGaps] = {};
            for (size_t i = 0; i < rays.size(); ++i) {
                const int k = gap_of[i];
                // Blocked: the any-hit query hit, and not merely the receiver the
                // ray leaves (a self-hit would hide a leak).
                const bool leak = !is_hit(any[i]);
                // (The closest hit names the triangle: an any-hit record need not.)
                const bool self = !leak && is_hit(closest[i]) && closest[i].triangle < 2;
                if (k < kJudgedGaps) {
                    ++judged;
                    if (leak) {
                        ++leaks;
                        first.note(strprintf("S %g y0 %g gap %g S: ", S, y0, gaps[k]) + describe(rays[i]) +
                                   " expected occluded, got miss");
                    }
                    if (self) {
                        ++selfs;
                        first.note(strprintf("S %g y0 %g gap %g S: ", S, y0, gaps[k]) + describe(rays[i]) +
                                   " expected the occluder, got the receiver " + describe(closest[i]));
                    }
                } else {
                    ++info_rays[k - kJudgedGaps];
                    if (leak || self) ++info_leaks[k - kJudgedGaps];
                }
                cfg_leaks[k] += leak;
                cfg_self[k] += self;
            }
            for (int k = 0; k < kJudgedGaps; ++k) {
                scale_leaks += cfg_leaks[k];
                scale_self += cfg_self[k];
                scale_judged += per_gap;
            }
        }
        if (scale_leaks + scale_self > 0)
            per_config += strprintf(" %g: %llu leaks + %llu self of %llu,", S, (unsigned long long)scale_leaks,
                                 (unsigned long long)scale_self, (unsigned long long)scale_judged);
    }
    CaseReport report;
    report.checked = judged;
    report.failures = leaks + selfs;
    report.passed = report.failures == 0 && judged > 0;
    report.measured = strprintf(
        "%llu of %llu judged shadow rays (gaps 1e-1..1e-4 S) unblocked: %llu leaks, %llu stopped by their own "
        "receiver; below the offset (reported only): gap 1e-5 S %llu/%llu, 1e-6 S %llu/%llu unblocked",
        (unsigned long long)report.failures, (unsigned long long)judged, (unsigned long long)leaks,
        (unsigned long long)selfs, (unsigned long long)info_leaks[0], (unsigned long long)info_rays[0],
        (unsigned long long)info_leaks[1], (unsigned long long)info_rays[1]);
    if (!per_config.empty()) report.measured += "; per scale:" + per_config.substr(0, per_config.size() - 1);
    if (report.failures > 0) report.measured += first.suffix();
    return report;
}

// ------------------------------------------------------------- degenerate --

CaseReport run_degenerate(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 12);
    TriangleSoup soup;
    std::vector<bool> degenerate;
    auto add = [&](const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, bool degen) {
        soup.add(a, b, c, 0);
        degenerate.push_back(degen);
    };
    // pbrt-v4's bad case (Triangle.BadCases): three collinear points.
    add({-1113.45459f, -79.049614f, -56.2431908f}, {-1113.45459f, -87.0922699f, -56.2431908f},
        {-1113.45459f, -79.2090149f, -56.2431908f}, true);
    const Ray pbrt_ray = make_ray({-1081.47925f, 99.9999542f, 87.7701111f}, {-32.1072998f, -183.355865f, -144.607635f},
                                  0.0f, 0.9999f);

    // A floor of 16 x 16 unit quads at z = 0 (x, y in [0, 16]), and in every
    // quad zero-area triangles on its edges and diagonal: a repeated vertex,
    // collinear points (exact midpoints and quarter points), a single point.
    constexpr int kFloor = 16;
    const uint32_t floor_first = uint32_t(soup.size());
    for (int j = 0; j < kFloor; ++j)
        for (int i = 0; i < kFloor; ++i) {
            const glm::vec3 a(float(i), float(j), 0.0f), b(float(i + 1), float(j), 0.0f),
                c(float(i + 1), float(j + 1), 0.0f), d(float(i), float(j + 1), 0.0f);
            add(a, b, c, false);
            add(a, c, d, false);
        }
    const uint32_t floor_end = uint32_t(soup.size());
    std::vector<uint32_t> degen_ids;
    for (int j = 0; j < kFloor; ++j)
        for (int i = 0; i < kFloor; ++i) {
            const glm::vec3 a(float(i), float(j), 0.0f), b(float(i + 1), float(j), 0.0f),
                c(float(i + 1), float(j + 1), 0.0f);
            switch ((i + j) % 4) {
                case 0: add(a, a, c, true); break;                       // repeated vertex, on the diagonal
                case 1: add(a, 0.5f * (a + c), c, true); break;          // collinear, on the diagonal
                case 2: add(a, 0.25f * (3.0f * a + b), b, true); break;  // collinear, on an edge
                default: add(c, c, c, true); break;                      // a point, at a vertex
            }
            degen_ids.push_back(uint32_t(soup.size() - 1));
        }
    // Zero-area triangles floating above the floor (z in [1, 3]), on a 1/16
    // lattice so that midpoints and quarter points are exact.
    const uint32_t floating_first = uint32_t(soup.size());
    for (int k = 0; k < 256; ++k) {
        auto lattice = [&](double lo, double hi) { return float(std::floor(uniform(rng, lo, hi) * 16.0) / 16.0); };
        const glm::vec3 a(lattice(1, 15), lattice(1, 15), lattice(1, 3));
        glm::vec3 b(lattice(1, 15), lattice(1, 15), lattice(1, 3));
        if (k % 5 == 0) b = glm::vec3(a.x, a.y, lattice(1, 3));  // vertical
        if (k % 5 == 1) b = glm::vec3(lattice(1, 15), a.y, a.z);  // along x
        if (a == b) b.x += 0.5f;
        switch (k % 3) {
            case 0: add(a, b, a, true); break;
            case 1: add(a, 0.5f * (a + b), b, true); break;
            default: add(0.25f * (3.0f * a + b), a, b, true); break;
        }
    }
    const uint32_t floating_end = uint32_t(soup.size());

    // Needles (length / width 1e4 .. 1e6) beside the floor, x in [20, 36].
    // Axis-aligned ones (length along x, width along y, z = 0.5), traced
    // straight down at lattice origins: the float test sees exact
    // coordinates there. Rotated ones, at random orientations.
    struct Needle {
        uint32_t id;
        double width_ratio;  // width / length
        bool aligned;
    };
    std::vector<Needle> needles;
    const float widths[] = {0x1p-14f, 0x1p-17f, 0x1p-20f};  // 6.1e-5, 7.6e-6, 9.5e-7 of length 1
    for (int k = 0; k < 96; ++k) {
        const float w = widths[k % 3];
        const float x0 = 20.0f + float(k % 12), y0 = 1.0f + float(k / 12);
        add({x0, y0, 0.5f}, {x0 + 1.0f, y0, 0.5f}, {x0 + float(uniform(rng, 0.1, 0.9)), y0 + w, 0.5f}, false);
        needles.push_back({uint32_t(soup.size() - 1), double(w), true});
    }
    for (int k = 0; k < 96; ++k) {
        const double ratio = std::pow(10.0, 4.0 + 2.0 * unit(rng));
        const glm::dvec3 c(uniform(rng, -3, -1), uniform(rng, -3, -1), uniform(rng, 1, 3));
        const glm::dvec3 along = random_unit(rng);
        glm::dvec3 across = glm::normalize(glm::cross(along, random_unit(rng)));
        const double len = uniform(rng, 0.5, 2.0);
        const glm::dvec3 p0 = c - 0.5 * len * along, p1 = c + 0.5 * len * along;
        const glm::dvec3 p2 = c + uniform(rng, -0.4, 0.4) * len * along + (len / ratio) * across;
        add(glm::vec3(p0), glm::vec3(p1), glm::vec3(p2), false);
        needles.push_back({uint32_t(soup.size() - 1), 1.0 / ratio, false});
    }

    // The oracle's scene: the same triangles without the degenerate ones
    // (a zero-area triangle is never hit), ids mapped back.
    TriangleSoup solid;
    std::vector<uint32_t> solid_id;
    for (uint32_t i = 0; i < soup.size(); ++i)
        if (!degenerate[i]) {
            solid.add(soup.triangles[i].v[0], soup.triangles[i].v[1], soup.triangles[i].v[2], 0);
            solid_id.push_back(i);
        }

    // Rays: the pbrt ray (closest and any); rays at the floor; rays at the
    // degenerate triangles (points on them), closest, and any-hit ones that
    // end before the floor; rays at the needles.
    enum Kind { kPbrt, kFloorRay, kAtDegenerate, kAtDegenerateAny, kAlignedNeedle, kRotatedNeedle, kKinds };
    const char* kind_name[kKinds] = {"pbrt", "floor", "at degenerate", "at degenerate (any-hit)", "aligned needle",
                                     "rotated needle"};
    std::vector<Ray> rays;
    std::vector<int> kind;
    std::vector<double> band;        // the oracle's edge band per ray
    std::vector<double> needle_len;  // a rotated needle's length, 0 for the others
    auto push = [&](const Ray& r, int k, double b = 1e-5, double len = 0.0) {
        rays.push_back(r);
        kind.push_back(k);
        band.push_back(b);
        needle_len.push_back(len);
    };
    push(pbrt_ray, kPbrt);
    const size_t n = std::clamp<size_t>(options.rays / 25, 200, 2000);
    for (size_t i = 0; i < n; ++i) {
        const Triangle& t = soup.triangles[floor_first + pick(rng, floor_end - floor_first)];
        double u, v;
        random_barycentrics(rng, u, v);
        const glm::dvec3 aim = point_in(t, u, v);
        const glm::dvec3 o(uniform(rng, -4, 20), uniform(rng, -4, 20), uniform(rng, 2, 8));
        push(make_ray(glm::vec3(o), glm::vec3(aim - o)), kFloorRay);
    }
    for (size_t i = 0; i < n; ++i) {
        const bool on_floor = i % 2 == 0;
        const uint32_t id = on_floor ? degen_ids[pick(rng, degen_ids.size())]
                                     : floating_first + uint32_t(pick(rng, floating_end - floating_first));
        const Triangle& t = soup.triangles[id];
        // A point on the segment (or the point) the triangle is.
        const double s = unit(rng);
        // The segment's ends: the two vertices farthest apart.
        glm::dvec3 e0 = glm::dvec3(t.v[0]), e1 = glm::dvec3(t.v[1]);
        double best = -1;
        for (int a = 0; a < 3; ++a)
            for (int b = a + 1; b < 3; ++b) {
                const double d = glm::length(glm::dvec3(t.v[a]) - glm::dvec3(t.v[b]));
                if (d > best) {
                    best = d;
                    e0 = glm::dvec3(t.v[a]);
                    e1 = glm::dvec3(t.v[b]);
                }
            }
        const glm::dvec3 aim = e0 + s * (e1 - e0);
        const glm::dvec3 o(uniform(rng, -4, 20), uniform(rng, -4, 20), uniform(rng, 4, 8));
        const glm::vec3 dir = glm::vec3(aim - o);
        push(make_ray(glm::vec3(o), dir), kAtDegenerate);
        if (!on_floor) {
            // Ending halfway between the degenerate triangle and the floor.
            const double t_floor = o.z / (o.z - aim.z);  // where the line meets z = 0, in units of aim - o
            push(make_ray(glm::vec3(o), dir, 0.0f, float(0.5 * (1.0 + t_floor))), kAtDegenerateAny);
        }
    }
    for (size_t i = 0; i < n; ++i) {
        const Needle& nd = needles[pick(rng, needles.size())];
        const Triangle& t = soup.triangles[nd.id];
        double u, v;
        random_barycentrics(rng, u, v);
        const glm::dvec3 aim = point_in(t, u, v);
        if (nd.aligned) {
            // Straight down from z = 4 at a lattice point over the needle.
            const glm::vec3 o(float(aim.x), float(aim.y), 4.0f);
            push(make_ray(o, {0.0f, 0.0f, -1.0f}), kAlignedNeedle);
        } else {
            const glm::dvec3 o = aim + uniform(rng, 1, 3) * random_unit(rng);
            // The float test resolves a needle's width only to the rounding of
            // its edge functions, about ulp(M) * M / area in barycentric units
            // (M: the largest coordinate): the oracle's edge band grows to 16
            // times that. At 1e6 it spans the whole needle: not judged.
            double coord = std::max({std::fabs(o.x), std::fabs(o.y), std::fabs(o.z)});
            for (const glm::vec3& p : t.v) coord = std::max({coord, double(std::fabs(p.x)), double(std::fabs(p.y)), double(std::fabs(p.z))});
            const double ulp = coord * 0x1p-23;
            const double len = glm::length(glm::dvec3(t.v[1]) - glm::dvec3(t.v[0]));
            push(make_ray(glm::vec3(o), glm::vec3(aim - o)), kRotatedNeedle,
                 std::max(1e-5, 16.0 * ulp * coord / (nd.width_ratio * len * len)), len);
        }
    }

    std::string error;
    std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
    if (!tracer) return build_failed("the degenerate-triangle scene", error);
    std::vector<Ray> closest_rays, any_rays;
    std::vector<size_t> closest_index, any_index;
    for (size_t i = 0; i < rays.size(); ++i) {
        if (kind[i] == kAtDegenerateAny) {
            any_rays.push_back(rays[i]);
            any_index.push_back(i);
        } else {
            closest_rays.push_back(rays[i]);
            closest_index.push_back(i);
        }
        if (kind[i] == kPbrt) {
            any_rays.push_back(rays[i]);
            any_index.push_back(i);
        }
    }
    const std::vector<Hit> closest = tracer->trace(closest_rays, Query::Closest);
    const std::vector<Hit> any = tracer->trace(any_rays, Query::Any);

    uint64_t checked = 0, failures = 0, reported_degenerate = 0, skipped = 0;
    uint64_t kind_checked[kKinds] = {}, kind_failed[kKinds] = {};
    FirstFailure first;
    auto judge = [&](size_t i, const Hit& h, bool any_query) {
        const Ray& r = rays[i];
        const int k = kind[i];
        bool ok = true;
        std::string expected;
        if (is_hit(h) && h.triangle < soup.size() && degenerate[h.triangle]) {
            ok = false;
            ++reported_degenerate;
            expected = "no degenerate triangle";
        } else if (k == kPbrt) {
            ok = !is_hit(h);
            expected = "miss";
        } else {
            OracleOptions oo;
            oo.edge_band = band[i];
            OracleHit o = trace_oracle(solid, r, oo);
            if (o.hit) o.triangle = solid_id[o.triangle];
            if (o.near_edge) {
                ++skipped;
                return;
            }
            // A needle's t is as uncertain as its barycentrics times its length in depth.
            const double extra_t = k == kRotatedNeedle ? band[i] * needle_len[i] / glm::length(glm::dvec3(direction(r))) : 0.0;
            ok = any_query ? o.hit == is_hit(h) : agrees(soup, r, o, h, true, extra_t);
            if (!ok && ambiguous_at_tmin(solid, r)) {
                ++skipped;
                return;
            }
            expected = describe(o);
        }
        ++checked;
        ++kind_checked[k];
        if (!ok) {
            ++failures;
            ++kind_failed[k];
            first.note(std::string(kind_name[k]) + (any_query ? " (any) " : " ") + describe(r) + " expected " +
                       expected + ", got " + describe(h));
        }
    };
    for (size_t j = 0; j < closest.size(); ++j) judge(closest_index[j], closest[j], false);
    for (size_t j = 0; j < any.size(); ++j) judge(any_index[j], any[j], true);

    CaseReport report;
    report.checked = checked;
    report.failures = failures;
    report.passed = failures == 0 && checked > 0;
    std::string parts;
    for (int k = 0; k < kKinds; ++k)
        parts += strprintf("%s%s %llu/%llu", k ? ", " : "", kind_name[k], (unsigned long long)kind_failed[k],
                        (unsigned long long)kind_checked[k]);
    report.measured = strprintf("%llu of %llu rays wrong (%s); %llu reported a degenerate triangle; %llu near an edge "
                             "not judged",
                             (unsigned long long)failures, (unsigned long long)checked, parts.c_str(),
                             (unsigned long long)reported_degenerate, (unsigned long long)skipped) +
                      first.suffix();
    return report;
}

// ------------------------------------------------------------- coincident --

CaseReport run_coincident(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 14);
    constexpr int k = 16;
    constexpr int kCopies = 10000;
    TriangleSoup soup;
    for (int j = 0; j < k; ++j)
        for (int i = 0; i < k; ++i) {
            const float x0 = float(i) / k, x1 = float(i + 1) / k, y0 = float(j) / k, y1 = float(j + 1) / k;
            soup.add({x0, y0, 0.0f}, {x1, y0, 0.0f}, {x1, y1, 0.0f}, 0);
            soup.add({x0, y0, 0.0f}, {x1, y1, 0.0f}, {x0, y1, 0.0f}, 0);
        }
    const Triangle last = soup.triangles.back();
    for (int c = 0; c < kCopies; ++c) soup.add(last.v[0], last.v[1], last.v[2], 0);

    std::string error;
    std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
    if (!tracer) return build_failed(strprintf("a plane with its last triangle duplicated %d times", kCopies), error);

    // Half the rays at the duplicated triangle, half anywhere on the plane
    // (and a little beyond it, for misses), from above and below.
    const size_t n = std::clamp<size_t>(options.rays / 25, 200, 4000);
    std::vector<Ray> rays;
    for (size_t i = 0; i < n; ++i) {
        glm::dvec3 aim;
        if (i % 2 == 0) {
            double u, v;
            random_barycentrics(rng, u, v);
            aim = point_in(last, u, v);
        } else {
            aim = glm::dvec3(uniform(rng, -0.05, 1.05), uniform(rng, -0.05, 1.05), 0.0);
        }
        const double side = i % 4 < 2 ? 1.0 : -1.0;
        const glm::dvec3 o(uniform(rng, -1, 2), uniform(rng, -1, 2), side * uniform(rng, 0.2, 2));
        rays.push_back(make_ray(glm::vec3(o), glm::vec3(aim - o)));
    }
    const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
    const std::vector<OracleHit> oracle = trace_oracle(soup, rays);
    uint64_t checked = 0, failures = 0, skipped = 0, at_copies = 0;
    FirstFailure first;
    for (size_t i = 0; i < rays.size(); ++i) {
        if (oracle[i].near_edge) {
            ++skipped;
            continue;
        }
        ++checked;
        if (oracle[i].hit && oracle[i].tie) ++at_copies;
        if (!agrees(soup, rays[i], oracle[i], hits[i]) && !ambiguous_at_tmin(soup, rays[i])) {
            ++failures;
            first.note(describe(rays[i]) + " expected " + describe(oracle[i]) + ", got " + describe(hits[i]));
        }
    }
    CaseReport report;
    report.checked = checked;
    report.failures = failures;
    report.passed = failures == 0 && checked > 0;
    report.measured = strprintf("built %zu triangles (%d copies) in %.1f ms; %llu of %llu rays disagree with the oracle "
                             "(%llu hit the copies); %llu near an edge or at tmin not judged",
                             soup.size(), kCopies, tracer->build_ms(), (unsigned long long)failures,
                             (unsigned long long)checked, (unsigned long long)at_copies,
                             (unsigned long long)skipped) +
                      first.suffix();
    return report;
}

// ----------------------------------------------------------- huge-extents --

CaseReport run_huge_extents(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 15);
    const size_t per_extent = std::clamp<size_t>(options.rays / 20, 100, 10000);
    uint64_t checked = 0, failures = 0;
    std::string per;
    FirstFailure first;
    for (int e = 3; e <= 12; ++e) {
        const double E = std::pow(10.0, e);
        const float h = float(0.5 * E), top = 120000.0f;
        TriangleSoup soup;
        // The box [-E/2, E/2]^2 x [0, 120000]: top face first (triangles 0, 1).
        const glm::vec3 b0(-h, -h, 0), b1(h, -h, 0), b2(h, h, 0), b3(-h, h, 0);
        const glm::vec3 t0(-h, -h, top), t1(h, -h, top), t2(h, h, top), t3(-h, h, top);
        auto quad = [&](const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d) {
            soup.add(a, b, c, 0);
            soup.add(a, c, d, 0);
        };
        quad(t0, t1, t2, t3);
        quad(b0, b3, b2, b1);
        quad(b0, b1, t1, t0);
        quad(b1, b2, t2, t1);
        quad(b2, b3, t3, t2);
        quad(b3, b0, t0, t3);
        std::string error;
        std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
        if (!tracer) return build_failed(strprintf("the box of extent %g", E), error);
        std::vector<Ray> rays;
        for (size_t i = 0; i < per_extent; ++i) {
            glm::vec3 o;
            if (i == 0) o = glm::vec3(0.0f);  // the centre, on the top face's diagonal
            else if (i % 2 == 1) o = glm::vec3(float(uniform(rng, -1, 1)), float(uniform(rng, -1, 1)), 0.0f);
            else o = glm::vec3(float(uniform(rng, -0.99, 0.99) * h), float(uniform(rng, -0.99, 0.99) * h), 0.0f);
            o.z = 120500.0f;
            rays.push_back(make_ray(o, {0.0f, 0.0f, -1.0f}));
        }
        const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
        const std::vector<OracleHit> oracle = trace_oracle(soup, rays);
        uint64_t bad = 0;
        for (size_t i = 0; i < rays.size(); ++i) {
            ++checked;
            const OracleHit& o = oracle[i];
            // The oracle must itself see the top face at 500 (else the scene is
            // not what this case says); the tracer must report the top face at
            // the oracle's t.
            const bool oracle_ok = o.hit && o.triangle < 2 && within_ulps(o.t, 500.0);
            const bool ok = oracle_ok && is_hit(hits[i]) && hits[i].triangle < 2 && within_ulps(o.t, hits[i].t);
            if (!ok) {
                ++bad;
                first.note(strprintf("extent %g: ", E) + describe(rays[i]) + " expected the top face at " +
                           describe(o) + ", got " + describe(hits[i]));
            }
        }
        failures += bad;
        if (bad) per += strprintf("%s %g: %llu/%zu", per.empty() ? "" : ",", E, (unsigned long long)bad, rays.size());
    }
    CaseReport report;
    report.checked = checked;
    report.failures = failures;
    report.passed = failures == 0 && checked > 0;
    report.measured = strprintf("%llu of %llu rays did not hit the top face at t = 500 (extents 1e3..1e12)",
                             (unsigned long long)failures, (unsigned long long)checked);
    if (!per.empty()) report.measured += "; per extent:" + per;
    report.measured += first.suffix();
    return report;
}

// ------------------------------------------------------------- needle-box --

constexpr int kNeedleBoxGrid = 32;          // the top face's quads per side
constexpr double kNeedleBoxHeight = 1e5;
constexpr double kNeedleBoxTurn = 0.5;      // radians about z, the second orientation

// A closed box S wide (x, y in [-S/2, S/2] before the turn) and 1e5 tall (z in
// [0, 1e5]), turned about z: the top face a 32 x 32 grid of quads, the bottom
// face one quad, each side a fan of needles from its two bottom corners to the
// top grid's edge vertices, which they share (no T-junction: the mesh is
// closed). At S = 1e12 a needle is 3e10 long at the top, up to 1e12 along its
// sides and 1e5 tall.
struct NeedleBox {
    TriangleSoup soup;
    double half = 0.0, cos_turn = 1.0, sin_turn = 0.0;
    uint32_t side_begin = 0;  // ids from here on: the side fans
    glm::vec3 place(double x, double y, double z) const {
        return glm::vec3(float(cos_turn * x - sin_turn * y), float(sin_turn * x + cos_turn * y), float(z));
    }
};

NeedleBox needle_box(double size, double turn) {
    NeedleBox b;
    b.half = 0.5 * size;
    b.cos_turn = std::cos(turn);
    b.sin_turn = std::sin(turn);
    const int g = kNeedleBoxGrid;
    const double h = b.half, top_z = kNeedleBoxHeight;
    std::vector<glm::vec3> top((g + 1) * (g + 1));
    auto at = [&](int i, int j) -> glm::vec3& { return top[size_t(j) * (g + 1) + size_t(i)]; };
    for (int j = 0; j <= g; ++j)
        for (int i = 0; i <= g; ++i) at(i, j) = b.place(-h + size * i / g, -h + size * j / g, top_z);
    for (int j = 0; j < g; ++j)
        for (int i = 0; i < g; ++i) {
            b.soup.add(at(i, j), at(i + 1, j), at(i + 1, j + 1), 0);
            b.soup.add(at(i, j), at(i + 1, j + 1), at(i, j + 1), 0);
        }
    const glm::vec3 corner[4] = {b.place(-h, -h, 0), b.place(h, -h, 0), b.place(h, h, 0), b.place(-h, h, 0)};
    b.soup.add(corner[0], corner[2], corner[1], 0);
    b.soup.add(corner[0], corner[3], corner[2], 0);
    b.side_begin = uint32_t(b.soup.size());
    for (int side = 0; side < 4; ++side) {
        // The side's top edge, from above corner `side` to above the next one.
        std::vector<glm::vec3> edge;
        for (int k = 0; k <= g; ++k) {
            const int i = side == 0 ? k : side == 1 ? g : side == 2 ? g - k : 0;
            const int j = side == 0 ? 0 : side == 1 ? k : side == 2 ? g : g - k;
            edge.push_back(at(i, j));
        }
        const glm::vec3 b0 = corner[side], b1 = corner[(side + 1) % 4];
        for (int k = 0; k < g; ++k) b.soup.add(k < g / 2 ? b0 : b1, edge[k + 1], edge[k], 0);
        b.soup.add(b0, b1, edge[g / 2], 0);
    }
    return b;
}

// A point strictly inside the box: uniform, or within 1e-6 .. 1e-1 of its
// extent from a side, the top or the bottom (every face is at least 8 float
// roundings of the coordinates away).
glm::vec3 inside_needle_box(std::mt19937_64& rng, const NeedleBox& b) {
    auto near_face = [&](double extent) { return extent * (1.0 - std::pow(10.0, uniform(rng, -6.0, -1.0))); };
    double x = uniform(rng, -0.999, 0.999) * b.half, y = uniform(rng, -0.999, 0.999) * b.half;
    double z = uniform(rng, 0.001, 0.999) * kNeedleBoxHeight;
    switch (pick(rng, 4)) {
        case 0: x = (pick(rng, 2) ? 1.0 : -1.0) * near_face(b.half); break;
        case 1: y = (pick(rng, 2) ? 1.0 : -1.0) * near_face(b.half); break;
        case 2: z = pick(rng, 2) ? near_face(kNeedleBoxHeight) : kNeedleBoxHeight - near_face(kNeedleBoxHeight); break;
        default: break;
    }
    return b.place(x, y, z);
}

CaseReport run_needle_box(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 21);
    constexpr int kKinds = 5;
    enum Kind { kRandom, kLevel, kVertex, kEdge, kTilted };
    const char* kind_name[kKinds] = {"random", "level", "vertex", "edge", "tilted"};
    const size_t per_box = std::clamp<size_t>(options.rays / 14, 100, 8000);
    uint64_t checked = 0, leaks = 0, wrong_t = 0, wrong_triangle = 0, neighbours = 0;
    uint64_t kind_failed[kKinds] = {};
    std::string per;
    FirstFailure first;
    for (int e = 6; e <= 12; ++e) {
        const double size = std::pow(10.0, e);
        uint64_t scale_failed = 0;
        for (double turn : {0.0, kNeedleBoxTurn}) {
            const NeedleBox box = needle_box(size, turn);
            const TriangleSoup& soup = box.soup;
            std::string error;
            std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
            if (!tracer) return build_failed(strprintf("the needle box of size %g", size), error);
            std::vector<Ray> rays;
            std::vector<Kind> kinds;
            const size_t sides = soup.size() - box.side_begin;
            for (size_t i = 0; i < per_box; ++i) {
                const Kind kind = i % 8 < 2 ? kRandom : i % 8 == 2 ? kLevel : i % 8 == 3 ? kVertex
                                : i % 8 == 4 ? kEdge : kTilted;
                glm::vec3 o = inside_needle_box(rng, box);
                glm::dvec3 d = random_unit(rng);
                if (kind == kLevel) {
                    // Nearly level, so that it reaches a side before the top or bottom.
                    d.z = uniform(rng, -1.0, 1.0) * kNeedleBoxHeight / size;
                } else if (kind == kVertex || kind == kEdge) {
                    const Triangle& t = soup.triangles[box.side_begin + pick(rng, sides)];
                    const size_t k = pick(rng, 3);
                    const glm::dvec3 target = kind == kVertex ? glm::dvec3(t.v[k])
                                                              : 0.5 * (glm::dvec3(t.v[k]) + glm::dvec3(t.v[(k + 1) % 3]));
                    d = target - glm::dvec3(o);
                } else if (kind == kTilted) {
                    // 100 .. 1000 above the top, 10 .. 85 degrees from straight down.
                    const double x = uniform(rng, -0.9, 0.9) * box.half, y = uniform(rng, -0.9, 0.9) * box.half;
                    o = box.place(x, y, kNeedleBoxHeight + std::pow(10.0, uniform(rng, 2.0, 3.0)));
                    const double tilt = uniform(rng, 10.0, 85.0) * 3.14159265358979 / 180.0;
                    const double azimuth = uniform(rng, 0.0, 2.0 * 3.14159265358979);
                    d = glm::dvec3(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), -std::cos(tilt));
                }
                if (glm::vec3(d) == glm::vec3(0.0f)) d = glm::dvec3(0.0, 0.0, 1.0);
                rays.push_back(make_ray(o, glm::vec3(d)));
                kinds.push_back(kind);
            }
            const std::vector<Hit> hits = tracer->trace(rays, Query::Closest);
            const std::vector<OracleHit> oracle = trace_oracle(soup, rays);
            for (size_t i = 0; i < rays.size(); ++i) {
                ++checked;
                const Ray& ray = rays[i];
                const Hit& h = hits[i];
                const OracleHit& o = oracle[i];
                std::string why;
                if (!o.hit) {
                    why = "the oracle itself misses the box";  // the scene is not what this case says
                } else if (!is_hit(h) || h.triangle >= soup.size()) {
                    why = kinds[i] == kTilted ? "missed the top face" : "leaked out of the closed box";
                    ++leaks;
                } else {
                    const Triangle& tri = soup.triangles[h.triangle];
                    const double exact = plane_t(tri, ray);
                    const double tol = std::max(1e-5 * std::fabs(exact), plane_t_conditioning(tri, ray, exact));
                    // Another triangle than the oracle's is a matter of rounding where the ray's line
                    // passes within the float test's band of the reported one (oracle.h: line_test) and,
                    // if the reported hit lies beyond the oracle's, within that of the oracle's too; or
                    // where the oracle flags an edge or a tie and the ray passes within its edge band of
                    // the reported one.
                    bool triangle_ok = h.triangle == o.triangle;
                    if (!triangle_ok) {
                        const LineTest mine = line_test(tri, ray), right = line_test(soup.triangles[o.triangle], ray);
                        TriangleSoup alone;
                        alone.add(tri.v[0], tri.v[1], tri.v[2], 0);
                        const OracleHit own = trace_oracle(alone, ray);
                        triangle_ok = ((o.near_edge || o.tie) && (own.hit || own.near_edge)) ||
                                      (mine.valid && mine.margin >= -mine.float_band &&
                                       (double(h.t) <= o.t + tol || right.margin <= right.float_band));
                        neighbours += triangle_ok;
                    }
                    if (!(std::fabs(double(h.t) - exact) <= tol)) {
                        why = strprintf("t off its triangle's exact %.9g by %.3g (allowed %.3g)", exact,
                                        std::fabs(double(h.t) - exact), tol);
                        ++wrong_t;
                    } else if (!triangle_ok) {
                        why = "the wrong triangle";
                        ++wrong_triangle;
                    }
                }
                if (why.empty()) continue;
                ++kind_failed[kinds[i]];
                ++scale_failed;
                first.note(strprintf("size %g%s, %s ray ", size, turn != 0.0 ? " turned" : "", kind_name[kinds[i]]) +
                           describe(ray) + ": " + why + "; expected " + describe(o) + ", got " + describe(h));
            }
        }
        if (scale_failed) per += strprintf("%s %g: %llu", per.empty() ? "" : ",", size, (unsigned long long)scale_failed);
    }
    uint64_t failures = 0;  // the three kinds of error, and any ray the oracle itself misses
    for (uint64_t k : kind_failed) failures += k;
    std::string parts;
    for (int k = 0; k < kKinds; ++k)
        parts += strprintf("%s%s %llu", k ? ", " : "", kind_name[k], (unsigned long long)kind_failed[k]);
    CaseReport report;
    report.checked = checked;
    report.failures = failures;
    report.passed = report.failures == 0 && checked > 0;
    report.measured = strprintf("%llu of %llu rays wrong (%s): %llu leaks or misses, %llu t, %llu triangle (sizes "
                                "1e6..1e12, level and turned); %llu hit a neighbour of the oracle's within rounding",
                                (unsigned long long)report.failures, (unsigned long long)checked, parts.c_str(),
                                (unsigned long long)leaks, (unsigned long long)wrong_t,
                                (unsigned long long)wrong_triangle, (unsigned long long)neighbours);
    if (!per.empty()) report.measured += "; per size:" + per;
    report.measured += first.suffix();
    return report;
}

// ----------------------------------------------------------- inside-boxes --

// Directions: random, and a third with one or two components exactly zero.
glm::vec3 direction_with_zeros(std::mt19937_64& rng, size_t i) {
    glm::vec3 d(random_unit(rng));
    switch (i % 6) {
        case 1: d[pick(rng, 3)] = 0.0f; break;
        case 3: {
            const size_t keep = pick(rng, 3);
            for (size_t a = 0; a < 3; ++a)
                if (a != keep) d[a] = 0.0f;
            if (d[keep] == 0.0f) d[keep] = 1.0f;
            break;
        }
        default: break;
    }
    if (d == glm::vec3(0.0f)) d = glm::vec3(0.0f, 0.0f, 1.0f);
    return d;
}

// Origins on the planes a BVH's boxes are made of: each coordinate a vertex
// coordinate (a leaf box face is a union of triangle bounds, so every face
// lies at one), all three from one vertex, or a triangle bounds' centre.
glm::vec3 origin_on_planes(std::mt19937_64& rng, const TriangleSoup& soup, size_t i) {
    const auto vertex = [&]() -> const glm::vec3& { return soup.triangles[pick(rng, soup.size())].v[pick(rng, 3)]; };
    switch (i % 3) {
        case 0: return glm::vec3(vertex().x, vertex().y, vertex().z);
        case 1: {
            const Aabb b = soup.triangles[pick(rng, soup.size())].bounds();
            return b.center();
        }
        default: {
            // One coordinate of a triangle bounds' face, the others its centre's.
            const Aabb b = soup.triangles[pick(rng, soup.size())].bounds();
            glm::vec3 o = b.center();
            const size_t a = pick(rng, 3);
            o[a] = rng() % 2 ? b.lo[a] : b.hi[a];
            return o;
        }
    }
}

TriangleSoup random_soup(std::mt19937_64& rng, size_t count) {
    TriangleSoup soup;
    for (size_t i = 0; i < count; ++i) {
        const glm::dvec3 c(uniform(rng, 0, 1), uniform(rng, 0, 1), uniform(rng, 0, 1));
        glm::vec3 v[3];
        for (glm::vec3& p : v) p = glm::vec3(c + 0.08 * glm::dvec3(uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -1, 1)));
        soup.add(v[0], v[1], v[2], 0);
    }
    return soup;
}

// A closed UV sphere (shared vertices, single poles), off the origin.
TriangleSoup closed_sphere(int rings, int segments, const glm::dvec3& centre, double radius) {
    TriangleSoup soup;
    auto p = [&](int r, int s) {
        if (r == 0) return glm::vec3(centre + glm::dvec3(0, 0, radius));
        if (r == rings) return glm::vec3(centre - glm::dvec3(0, 0, radius));
        const double th = M_PI * r / rings, ph = 2 * M_PI * (s % segments) / segments;
        return glm::vec3(centre + radius * glm::dvec3(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)));
    };
    for (int r = 0; r < rings; ++r)
        for (int s = 0; s < segments; ++s) {
            const glm::vec3 a = p(r, s), b = p(r + 1, s), c = p(r + 1, s + 1), d = p(r, s + 1);
            if (r != 0) soup.add(a, b, d, 0);
            if (r != rings - 1) soup.add(b, c, d, 0);
        }
    return soup;
}

// Traces `rays` with the tracer and the oracle and counts disagreements on
// the rays the oracle does not flag near an edge.
struct OracleTally {
    uint64_t checked = 0, failures = 0, skipped = 0;  // skipped: near an edge or at tmin
    FirstFailure first;
    void run(Tracer& tracer, const TriangleSoup& soup, const std::vector<Ray>& rays, const std::string& label,
             bool check_triangle = true) {
        const std::vector<Hit> hits = tracer.trace(rays, Query::Closest);
        const std::vector<OracleHit> oracle = trace_oracle(soup, rays);
        for (size_t i = 0; i < rays.size(); ++i) {
            if (oracle[i].near_edge) {
                ++skipped;
                continue;
            }
            if (agrees(soup, rays[i], oracle[i], hits[i], check_triangle)) {
                ++checked;
            } else if (ambiguous_at_tmin(soup, rays[i])) {
                ++skipped;
            } else {
                ++checked;
                ++failures;
                first.note(label + " " + describe(rays[i]) + " expected " + describe(oracle[i]) + ", got " +
                           describe(hits[i]));
            }
        }
    }
};

CaseReport run_inside_boxes(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 16);
    const size_t n = std::clamp<size_t>(options.rays / 20, 300, 5000);
    const TriangleSoup soups[2] = {random_soup(rng, 2000), closed_sphere(32, 48, {3.5, -1.25, 2.0}, 1.5)};
    const char* names[2] = {"random soup", "closed sphere"};
    OracleTally tally;
    for (int s = 0; s < 2; ++s) {
        std::string error;
        std::unique_ptr<Tracer> tracer = make_tracer(factory, soups[s], error);
        if (!tracer) return build_failed(names[s], error);
        std::vector<Ray> rays;
        for (size_t i = 0; i < n; ++i)
            rays.push_back(make_ray(origin_on_planes(rng, soups[s], i), direction_with_zeros(rng, i / 3)));
        tally.run(*tracer, soups[s], rays, names[s]);
    }
    CaseReport report;
    report.checked = tally.checked;
    report.failures = tally.failures;
    report.passed = tally.failures == 0 && tally.checked > 0;
    report.measured = strprintf("%llu of %llu rays disagree with the oracle (origins on vertex planes and bounds "
                             "centres, a random soup and a closed sphere); %llu near an edge or at tmin not judged",
                             (unsigned long long)tally.failures, (unsigned long long)tally.checked,
                             (unsigned long long)tally.skipped) +
                      tally.first.suffix();
    return report;
}

// ---------------------------------------------------------- grid-boundary --

}  // namespace

TriangleSoup grid_boundary_scene(std::mt19937_64& rng) {
    constexpr int kRes = kGridBoundaryCells, kTriangles = 512;
    // The scene box is [0, 24]^3 and holds 512 triangles, so the default
    // grid (density 3: 3 * 512^(1/3) = 24 cells per axis) has unit cells and
    // every cell plane at an integer. Triangles lie in those planes (axis-
    // aligned, corners on the integer and half-integer lattice), the faces of
    // the box included; the rest cross them.
    TriangleSoup soup;
    auto lattice = [&](int lo, int hi) { return float(lo + int(pick(rng, size_t(2 * (hi - lo)) + 1))) * 0.5f; };
    // The box's faces: a triangle on each, reaching its corners' planes.
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            glm::vec3 p0(0.0f), p1(0.0f), p2(0.0f);
            const int b = (a + 1) % 3, c = (a + 2) % 3;
            p0[a] = p1[a] = p2[a] = side ? float(kRes) : 0.0f;
            p1[b] = float(kRes);
            p2[c] = float(kRes);
            if (side) p0[b] = p0[c] = float(kRes);
            soup.add(p0, p1, p2, 0);
        }
    while (soup.size() < size_t(kTriangles)) {
        glm::vec3 v[3];
        if (soup.size() % 4 != 3) {
            // In a cell plane: axis a at an integer, the others on the lattice, 1-4 cells wide.
            const int a = int(pick(rng, 3));
            const float plane = float(pick(rng, kRes + 1));
            const glm::vec3 base(lattice(0, kRes - 4), lattice(0, kRes - 4), lattice(0, kRes - 4));
            for (glm::vec3& p : v) {
                p = base + glm::vec3(lattice(0, 4), lattice(0, 4), lattice(0, 4));
                p[a] = plane;
            }
        } else {
            // Crossing planes, vertices on the lattice.
            const glm::vec3 base(lattice(0, kRes - 4), lattice(0, kRes - 4), lattice(0, kRes - 4));
            for (glm::vec3& p : v) p = base + glm::vec3(lattice(0, 4), lattice(0, 4), lattice(0, 4));
        }
        const glm::vec3 cr = glm::cross(v[1] - v[0], v[2] - v[0]);
        if (cr == glm::vec3(0.0f)) continue;
        soup.add(v[0], v[1], v[2], 0);
    }
    return soup;
}

namespace {

CaseReport run_grid_boundary(TracerFactory& factory, const Options& options) {
    std::mt19937_64 rng = make_rng(options, 20);
    constexpr int kRes = kGridBoundaryCells;
    const TriangleSoup soup = grid_boundary_scene(rng);
    // The cell planes of the default uniform grid over this scene (unit cells
    // of [0, 24]^3, planes at the integers; the grid's own suite holds the
    // grid to it): the structure under test may not be a grid, but the rays
    // are the grid's hard ones.
    const Aabb gb{glm::vec3(0.0f), glm::vec3(float(kRes))};
    auto max_plane = [&](int a) { return gb.hi[a]; };
    auto random_plane = [&](int) { return float(pick(rng, size_t(kRes) + 1)); };

    std::string error;
    std::unique_ptr<Tracer> tracer = make_tracer(factory, soup, error);
    if (!tracer) return build_failed("the grid-plane scene", error);

    enum Kind { kEnterMax, kLeaveMax, kAlongPlane, kInside, kOutside, kKinds };
    const char* kind_name[kKinds] = {"entering a max face", "leaving through a max face", "along a cell plane",
                                     "from inside", "from outside"};
    const size_t per_kind = std::clamp<size_t>(options.rays / 50, 200, 2000);
    OracleTally tally;
    uint64_t kind_failed[kKinds] = {};
    for (int k = 0; k < kKinds; ++k) {
        std::vector<Ray> rays;
        for (size_t i = 0; i < per_kind; ++i) {
            glm::vec3 o, d;
            const int a = int(pick(rng, 3));
            const glm::vec3 inside(float(uniform(rng, gb.lo.x, gb.hi.x)), float(uniform(rng, gb.lo.y, gb.hi.y)),
                                   float(uniform(rng, gb.lo.z, gb.hi.z)));
            switch (k) {
                case kEnterMax:
                    // From beyond (or exactly on) a max face, inward; half the
                    // time the other coordinates on cell planes too.
                    o = inside;
                    if (i % 2) o[(a + 1) % 3] = random_plane((a + 1) % 3);
                    o[a] = i % 3 == 0 ? max_plane(a) : max_plane(a) + float(uniform(rng, 0.01, 8));
                    d = glm::vec3(random_unit(rng));
                    d[a] = -std::fabs(d[a]) - 0.05f;
                    if (i % 5 == 0) d[(a + 2) % 3] = 0.0f;
                    break;
                case kLeaveMax:
                    // From inside toward a max face (the faces hold triangles).
                    o = inside;
                    if (i % 2) o[(a + 1) % 3] = random_plane((a + 1) % 3);
                    d = glm::vec3(random_unit(rng));
                    d[a] = std::fabs(d[a]) + 0.05f;
                    if (i % 3 == 0) d = glm::vec3(0.0f), d[a] = 1.0f;
                    break;
                case kAlongPlane: {
                    // On a cell plane of axis a, moving within it.
                    o = inside;
                    o[a] = random_plane(a);
                    if (i % 2) o[(a + 1) % 3] = random_plane((a + 1) % 3);
                    if (i % 4 == 1) o -= 2.0f * glm::vec3(a == 0 ? 0 : 1, a == 1 ? 0 : 1, a == 2 ? 0 : 1);  // start outside
                    d = glm::vec3(random_unit(rng));
                    d[a] = 0.0f;
                    if (i % 3 == 0) d[(a + 1) % 3] = 0.0f;  // along a cell edge line too
                    if (d == glm::vec3(0.0f)) d[(a + 2) % 3] = 1.0f;
                    break;
                }
                case kInside:
                    o = inside;
                    if (i % 2) o[a] = random_plane(a);
                    d = direction_with_zeros(rng, i);
                    break;
                default: {
                    // From outside the box, at a random point of it.
                    const glm::dvec3 c = glm::dvec3(gb.center());
                    const glm::dvec3 out = c + 40.0 * random_unit(rng);
                    o = glm::vec3(out);
                    if (i % 3 == 0) o[a] = random_plane(a), d = glm::vec3(inside - o), d[a] = 0.0f;
                    else d = glm::vec3(glm::dvec3(inside) - out);
                    if (d == glm::vec3(0.0f)) d = glm::vec3(0.0f, 0.0f, 1.0f);
                    break;
                }
            }
            rays.push_back(make_ray(o, d));
        }
        const uint64_t before = tally.failures;
        tally.run(*tracer, soup, rays, kind_name[k]);
        kind_failed[k] = tally.failures - before;
    }
    std::string parts;
    for (int k = 0; k < kKinds; ++k)
        parts += strprintf("%s%s %llu", k ? ", " : "", kind_name[k], (unsigned long long)kind_failed[k]);
    CaseReport report;
    report.checked = tally.checked;
    report.failures = tally.failures;
    report.passed = tally.failures == 0 && tally.checked > 0;
    report.measured =
        strprintf("%llu of %llu rays disagree with the oracle (%s); %llu near an edge or at tmin not judged",
               (unsigned long long)tally.failures, (unsigned long long)tally.checked, parts.c_str(),
               (unsigned long long)tally.skipped) +
        tally.first.suffix();
    return report;
}

}  // namespace

std::vector<HardCase> secondary_cases() {
    return {
        {"self-intersection",
         "H9: reflection and shadow rays spawned from hits on random triangles (size 0.01 S in [S/2, S]^3), "
         "S = 1e-3 .. 1e6",
         "no spawned ray hits (reflection) or is occluded by (shadow) the triangle it leaves, at any scale",
         run_self_intersection},
        {"light-leak",
         "H10: shadow rays from a receiver quad (at y = 0 and y = S/2) past an occluder a gap above it, "
         "gaps 1e-1 .. 1e-6 S, S = 1e-3 .. 1e6",
         "every shadow ray under an occluder 1e-4 S or more above the receiver is blocked by the occluder "
         "(gaps of 1e-5 and 1e-6 S, below the offset, reported only)",
         run_light_leak},
        {"degenerate",
         "H12: pbrt-v4's collinear triangle and ray, zero-area triangles among floor quads and floating, needles "
         "(length / width 1e4 .. 1e6)",
         "the pbrt ray misses; no ray reports a zero-area triangle; every other ray agrees with the oracle "
         "(hit, t 16 ulp of t or of the coordinates, triangle) unless it flags the ray near an edge (rotated "
         "needles: an edge band of 16 float roundings across the width)",
         run_degenerate},
        {"coincident",
         "H14: a 1 x 1 plane of 512 triangles whose last triangle is duplicated 10,000 times, rays at the plane",
         "the build succeeds and every ray's hit or miss and t (16 ulp) agree with the oracle, the triangle any "
         "of the coincident copies (one the oracle hits at that t)",
         run_coincident},
        {"huge-extents",
         "H15: a box of x, y extent E (1e3 .. 1e12) and z 0 .. 120000, rays straight down from z = 120500",
         "every ray hits the top face at t = 500 (16 ulp, per the oracle), nothing else",
         run_huge_extents},
        {"needle-box",
         "H15 inside: closed boxes of size S (1e6 .. 1e12) by 1e5, needle fans for sides, level and turned 0.5 rad "
         "about z; rays from inside (random, nearly level, aimed at the fans' vertices and edge midpoints) and "
         "tilted onto the top from 100 .. 1000 above",
         "every ray hits (none leaks from inside), its t within 1e-5 (relative) of its triangle's exact t or "
         "within 8 float roundings of the input (verify/oracle.h), its triangle the oracle's unless the oracle "
         "flags an edge or a tie (then one the ray passes within the edge band of)",
         run_needle_box},
        {"inside-boxes",
         "H16: origins on vertex-coordinate planes and at triangle bounds' centres, directions with zero "
         "components, in a random soup and a closed sphere",
         "hit or miss, t (16 ulp of t, or of the coordinates over the cosine) and triangle (unless a tie) equal "
         "the oracle on every ray it does not flag near an edge, nor with a surface within rounding of tmin",
         run_inside_boxes},
        {"grid-boundary",
         "H20: triangles on the default uniform grid's cell planes (unit cells), rays entering and leaving "
         "through its max faces, along cell planes, from inside and outside",
         "hit or miss, t (16 ulp of t, or of the coordinates over the cosine) and triangle (unless a tie) equal "
         "the oracle on every ray it does not flag near an edge, nor with a surface within rounding of tmin",
         run_grid_boundary},
    };
}

}  // namespace canopy::verify
