#include "verify/oracle.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/glm.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace canopy::verify {
namespace {

using dvec3 = glm::dvec3;

// Watertight test in double. Returns whether the ray's line meets the
// triangle (inclusive at edges) at some t, with the barycentrics; `margin` is
// the least normalised edge value: >= 0 inside, < 0 outside, its size the
// barycentric distance to the nearest edge (undefined when det == 0).
struct Candidate {
    bool inside = false;
    bool degenerate = false;  // det == 0: zero area seen along the ray, or parallel
    double t = 0.0, u = 0.0, v = 0.0, margin = 0.0;
    double det = 0.0;  // the sum of the edge functions: the projected triangle's doubled area
};

struct DoubleRay {
    dvec3 org, dir;
    int kx, ky, kz;
    dvec3 shear;
    explicit DoubleRay(const Ray& r) : org(glm::dvec3(origin(r))), dir(glm::dvec3(direction(r))) {
        const dvec3 ad = glm::abs(dir);
        kz = ad.x > ad.y ? (ad.x > ad.z ? 0 : 2) : (ad.y > ad.z ? 1 : 2);
        kx = (kz + 1) % 3;
        ky = (kx + 1) % 3;
        if (dir[kz] < 0.0) std::swap(kx, ky);
        shear = dvec3(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]);
    }
};

Candidate test(const DoubleRay& r, const Triangle& tri) {
    Candidate c;
    const dvec3 a = dvec3(tri.v[0]) - r.org, b = dvec3(tri.v[1]) - r.org, cc = dvec3(tri.v[2]) - r.org;
    const double ax = a[r.kx] - r.shear.x * a[r.kz], ay = a[r.ky] - r.shear.y * a[r.kz];
    const double bx = b[r.kx] - r.shear.x * b[r.kz], by = b[r.ky] - r.shear.y * b[r.kz];
    const double cx = cc[r.kx] - r.shear.x * cc[r.kz], cy = cc[r.ky] - r.shear.y * cc[r.kz];
    const double e0 = cx * by - cy * bx, e1 = ax * cy - ay * cx, e2 = bx * ay - by * ax;
    const double det = e0 + e1 + e2;
    if (det == 0.0 || !std::isfinite(det)) {
        c.degenerate = true;
        return c;
    }
    c.det = det;
    const double b0 = e0 / det, b1 = e1 / det, b2 = e2 / det;
    c.margin = std::min({b0, b1, b2});
    c.inside = c.margin >= 0.0;
    // t from the plane, relative to the origin (intersect.h): the sheared
    // form would cancel terms as large as the vertices' distance from it.
    const dvec3 n = glm::cross(dvec3(tri.v[1]) - dvec3(tri.v[0]), dvec3(tri.v[2]) - dvec3(tri.v[0]));
    c.t = glm::dot(n, a) / glm::dot(n, r.dir);
    if (!std::isfinite(c.t)) {
        c.degenerate = true;
        return c;
    }
    c.u = b1;
    c.v = b2;
    return c;
}

double float_ulp(double x) {
    const float f = static_cast<float>(std::min(std::fabs(x), double(std::numeric_limits<float>::max())));
    return double(std::nextafter(f, std::numeric_limits<float>::infinity()) - f);
}

}  // namespace

LineTest line_test(const Triangle& tri, const Ray& ray) {
    LineTest out;
    const DoubleRay r(ray);
    const Candidate c = test(r, tri);
    if (c.degenerate) return out;
    double largest = 0.0;
    for (const glm::vec3& v : tri.v) {
        const dvec3 a = glm::abs(dvec3(v) - r.org);
        largest = std::max({largest, a.x, a.y, a.z});
    }
    out.valid = true;
    out.margin = c.margin;
    out.float_band = 32.0 * 0x1p-24 * largest * largest / std::fabs(c.det);
    return out;
}

double plane_t(const Triangle& tri, const Ray& ray) {
    const dvec3 v0(tri.v[0]);
    const dvec3 n = glm::cross(dvec3(tri.v[1]) - v0, dvec3(tri.v[2]) - v0);
    const double along = glm::dot(n, dvec3(direction(ray)));
    if (along == 0.0 || !std::isfinite(along)) return std::numeric_limits<double>::quiet_NaN();
    return glm::dot(n, v0 - dvec3(origin(ray))) / along;
}

double plane_t_conditioning(const Triangle& tri, const Ray& ray, double t, double roundings) {
    const dvec3 v0(tri.v[0]);
    const dvec3 cross = glm::cross(dvec3(tri.v[1]) - v0, dvec3(tri.v[2]) - v0);
    const double len = glm::length(cross);
    if (!(len > 0.0)) return std::numeric_limits<double>::infinity();
    const dvec3 n = glm::abs(cross / len);
    const dvec3 o(origin(ray)), d(direction(ray));
    const double along = std::fabs(glm::dot(cross / len, d));
    if (!(along > 0.0)) return std::numeric_limits<double>::infinity();
    double vertices = 0.0;
    for (const glm::vec3& v : tri.v) vertices = std::max(vertices, glm::dot(n, glm::abs(dvec3(v))));
    const double moved = vertices + glm::dot(n, glm::abs(o)) + std::fabs(t) * glm::dot(n, glm::abs(d));
    return roundings * 0x1p-24 * moved / along;
}

bool within_ulps(double a, double b, double ulps) {
    if (a == b) return true;
    if (!std::isfinite(a) || !std::isfinite(b)) return false;
    return std::fabs(a - b) <= ulps * float_ulp(std::max(std::fabs(a), std::fabs(b)));
}

OracleHit trace_oracle(const TriangleSoup& soup, const Ray& ray, const OracleOptions& options) {
    OracleHit best;
    const double tmin = ray.tmin, tmax = ray.tmax;
    const glm::vec3 d = direction(ray), o = origin(ray);
    bool valid = std::isfinite(tmin) && !std::isnan(tmax) && tmin <= tmax && (d.x != 0.0f || d.y != 0.0f || d.z != 0.0f);
    for (int a = 0; a < 3; ++a) valid = valid && std::isfinite(d[a]) && std::isfinite(o[a]);
    if (!valid) return best;
    const DoubleRay r(ray);
    // Near misses and near-interval hits, kept by distance so the ones beyond
    // the closest hit can be ignored afterwards.
    double nearest_knife = std::numeric_limits<double>::infinity();
    for (uint32_t id = 0; id < soup.size(); ++id) {
        const Candidate c = test(r, soup.triangles[id]);
        if (c.degenerate) continue;
        const bool in_interval = c.t >= tmin && c.t < tmax;
        const bool near_interval_end = within_ulps(c.t, tmin) || (std::isfinite(tmax) && within_ulps(c.t, tmax));
        if (c.inside && in_interval) {
            if (!best.hit || c.t < best.t) {
                if (best.hit && std::fabs(best.t - c.t) <= options.tie_band * std::max(std::fabs(c.t), 1e-30)) best.tie = true;
                else best.tie = false;
                best.hit = true;
                best.t = c.t;
                best.triangle = id;
                best.u = c.u;
                best.v = c.v;
                best.near_edge = c.margin < options.edge_band || near_interval_end;
            } else if (std::fabs(best.t - c.t) <= options.tie_band * std::max(std::fabs(c.t), 1e-30)) {
                best.tie = true;
            }
            if (near_interval_end) nearest_knife = std::min(nearest_knife, c.t);
        } else if ((c.inside || c.margin > -options.edge_band) && (in_interval || near_interval_end)) {
            nearest_knife = std::min(nearest_knife, c.t);  // a near miss, or a hit just outside [tmin, tmax)
        }
    }
    if (nearest_knife < std::numeric_limits<double>::infinity() && (!best.hit || nearest_knife <= best.t))
        best.near_edge = true;
    return best;
}

std::vector<OracleHit> trace_oracle(const TriangleSoup& soup, std::span<const Ray> rays, const OracleOptions& options) {
    std::vector<OracleHit> out(rays.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 64), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t i = range.begin(); i != range.end(); ++i) out[i] = trace_oracle(soup, rays[i], options);
    });
    return out;
}

}  // namespace canopy::verify
