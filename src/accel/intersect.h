// Ray-box and ray-triangle tests of the CPU reference traversal, in each
// accuracy mode (accel/accuracy.h). They mirror shaders/intersect_box.glsl and
// shaders/intersect_triangle.glsl operation by operation, so the CPU reference
// and the GPU kernels answer alike (bit for bit in the robust mode; the plain
// and MT tests may be contracted differently by a shader compiler).
#pragma once

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>

#include "accel/accuracy.h"
#include "accel/ray.h"

namespace canopy {

// Per-ray values both tests reuse, and the accuracy mode they run in.
struct RayPrep {
    glm::vec3 org, dir, inv_dir;
    glm::vec3 org_inv;      // plain box test: org * inv_dir
    glm::bvec3 still{false};  // robust box test: |dir| < 1e-20 on that axis, the ray does not move along it
    bool any_still = false;
    int kx, ky, kz;         // watertight test: axis of largest |dir| is kz
    glm::vec3 shear;        // (dir[kx]/dir[kz], dir[ky]/dir[kz], 1/dir[kz])
    float tmin, tmax;
    bool watertight, sheared_t, robust_box;  // sheared_t: the watertight test takes t as Woop et al. publish it

    explicit RayPrep(const Ray& r, const Accuracy& acc = {})
        : org(origin(r)), dir(direction(r)), tmin(r.tmin), tmax(r.tmax), watertight(acc.watertight()),
          sheared_t(acc.triangle == TriangleTest::Woop), robust_box(acc.robust_box()) {
        if (robust_box) {
            // A ray with a NaN or infinite component, a zero direction or an
            // empty interval can hit nothing: it is made inactive here (its
            // interval empty), so the walk ends at the root. Otherwise a NaN
            // slab, which the ordered compares ignore, would open every box.
            const bool valid = std::isfinite(org.x) && std::isfinite(org.y) && std::isfinite(org.z) &&
                               std::isfinite(dir.x) && std::isfinite(dir.y) && std::isfinite(dir.z) &&
                               (dir.x != 0.0f || dir.y != 0.0f || dir.z != 0.0f) && std::isfinite(tmin) &&
                               tmin <= tmax;
            tmax = valid ? (tmax < gl::kFarT ? tmax : gl::kFarT) : -1.0f;
            tmin = valid ? tmin : 0.0f;
        }
        // Robust: along an axis the ray does not move, 1/dir would give
        // 0 * inf = NaN for an origin on a slab plane; such axes are marked and
        // the slab test treats them as an inclusive containment test instead
        // (the inverse stays finite). Plain: 1/dir as it comes.
        for (int a = 0; a < 3; ++a) {
            still[a] = robust_box && std::fabs(dir[a]) < gl::kStillDir;
            any_still = any_still || still[a];
            inv_dir[a] = 1.0f / (still[a] ? 1.0f : dir[a]);
        }
        org_inv = org * inv_dir;
        glm::vec3 ad = glm::abs(dir);
        kz = ad.x > ad.y ? (ad.x > ad.z ? 0 : 2) : (ad.y > ad.z ? 1 : 2);
        kx = (kz + 1) % 3;
        ky = (kx + 1) % 3;
        if (dir[kz] < 0.0f) std::swap(kx, ky);  // keep the winding, so U, V, W keep their signs
        shear = glm::vec3(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0f / dir[kz]);
    }
};

// `t` raised by the robust box test's relative padding (|t| * kBoxPadding):
// a box (or a pushed child) is pruned against the best hit only beyond this,
// since the box entry and the triangle's t are rounded by different
// arithmetic and a hit an ulp before the entry must not be lost. The plain
// test prunes at t.
inline float padded(const RayPrep& r, float t) { return r.robust_box ? t + std::fabs(t) * gl::kBoxPadding : t; }

// Returns the entry distance, or gl::kMissT when the box is missed.
// Robust (accuracy.h): slabs from (b - o) * inv_dir, far distances padded by
// gl::kBoxFarScale, tmax padded likewise; an axis the ray does not move
// along bounds nothing if the origin lies within the slab (inclusive) and
// misses otherwise; the interval is narrowed by ordered compares, candidate
// first, so a NaN slab would be ignored rather than poison it.
// Plain: fma(b, inv_dir, -org_inv), min/max, no padding.
// `leave_out` gets the exit distance (undefined on a miss): the interval a
// cell walk (the kd-tree's) starts from.
inline float intersect_box(const RayPrep& r, const glm::vec3& lo, const glm::vec3& hi, float tmax, float& leave_out) {
    if (!r.robust_box) {
        glm::vec3 t0, t1;
        for (int a = 0; a < 3; ++a) {
            t0[a] = std::fma(lo[a], r.inv_dir[a], -r.org_inv[a]);
            t1[a] = std::fma(hi[a], r.inv_dir[a], -r.org_inv[a]);
        }
        const glm::vec3 tn = glm::min(t0, t1), tf = glm::max(t0, t1);
        const float enter = std::max(std::max(tn.x, tn.y), std::max(tn.z, r.tmin));
        const float leave = std::min(std::min(tf.x, tf.y), std::min(tf.z, tmax));
        leave_out = leave;
        return enter <= leave ? enter : gl::kMissT;
    }
    float enter = r.tmin, leave = padded(r, tmax);
    for (int a = 0; a < 3; ++a) {
        const float t0 = (lo[a] - r.org[a]) * r.inv_dir[a];
        const float t1 = (hi[a] - r.org[a]) * r.inv_dir[a];
        float near = t0 < t1 ? t0 : t1;
        float far = (t0 < t1 ? t1 : t0) * gl::kBoxFarScale;
        if (r.still[a]) {
            if (r.org[a] < lo[a] || r.org[a] > hi[a]) return gl::kMissT;
            near = -gl::kMissT;
            far = gl::kMissT;
        }
        enter = near > enter ? near : enter;
        leave = far < leave ? far : leave;
    }
    leave_out = leave;
    return enter <= leave ? enter : gl::kMissT;
}

inline float intersect_box(const RayPrep& r, const glm::vec3& lo, const glm::vec3& hi, float tmax) {
    float leave;
    return intersect_box(r, lo, hi, tmax, leave);
}

// Watertight ray-triangle test of Woop, Benthin and Wald, "Watertight
// Ray/Triangle Intersection", JCGT 2(1), 2013: translate to the ray origin,
// shear so the ray is +z, then 2D edge functions. Edges shared by two triangles
// are never missed (the library is built with -ffp-contract=off; the GLSL is
// `precise`). Accepts tmin <= t < tmax; writes t and Embree-style u, v.
//
// t: the paper's, from the sheared z of the vertices weighted by the edge
// functions, cancels terms as large as the vertices' distance along the
// ray's major axis: 1e11 away with t near 1e5 it keeps few of t's bits (or its
// sign, and a ray from inside a closed mesh leaks). By default t comes from
// the triangle's plane instead, t = n . (v0 - o) / n . d, with
// n = (v1 - v0) x (v2 - v0) from the untranslated vertices (nearby vertices
// subtract exactly or nearly) and each component of the cross product a
// difference of products rounded once, so a needle's normal keeps its
// direction. Every rounding left is then a relative float rounding of an
// input-sized term: t is as exact as the float triangle and ray allow. The
// edge test alone decides hit or miss; t only has to be in [tmin, tmax).
//
// a * b - c * d, each product split exactly into a float and its rounding
// error (Dekker, "A floating-point technique for extending the available
// precision", Numer. Math. 18, 1971, with Veltkamp's splitting), the two
// differences then added: within about 2 ulp of the exact value, whatever the
// cancellation. No FMA: GLSL's fma() may be a multiply and an add (llvmpipe's
// is), and Kahan's two-FMA form would lose its correction.
struct SplitFloat {
    float hi, lo;  // hi holds the upper 12 significand bits, lo the rest: x = hi + lo
};
inline SplitFloat split(float x) {
    const float c = 4097.0f * x;  // 2^12 + 1
    const float hi = c - (c - x);
    return {hi, x - hi};
}
// p = a * b rounded, and the error e with a * b = p + e exactly.
inline void two_product(float a, float b, float& p, float& e) {
    p = a * b;
    const SplitFloat sa = split(a), sb = split(b);
    e = sa.lo * sb.lo - (((p - sa.hi * sb.hi) - sa.lo * sb.hi) - sa.hi * sb.lo);
}
inline float difference_of_products(float a, float b, float c, float d) {
    float ab, ab_err, cd, cd_err;
    two_product(a, b, ab, ab_err);
    two_product(c, d, cd, cd_err);
    return (ab - cd) + (ab_err - cd_err);
}

inline float plane_t(const glm::vec3& a, const glm::vec3& v0, const glm::vec3& v1, const glm::vec3& v2,
                     const glm::vec3& dir) {
    const glm::vec3 e1 = v1 - v0, e2 = v2 - v0;
    const float nx = difference_of_products(e1.y, e2.z, e1.z, e2.y);
    const float ny = difference_of_products(e1.z, e2.x, e1.x, e2.z);
    const float nz = difference_of_products(e1.x, e2.y, e1.y, e2.x);
    return ((nx * a.x + ny * a.y) + nz * a.z) / ((nx * dir.x + ny * dir.y) + nz * dir.z);
}

inline bool intersect_triangle_watertight(const RayPrep& r, const glm::vec3& v0, const glm::vec3& v1,
                                          const glm::vec3& v2, float tmax, float& t_out, float& u_out, float& v_out) {
    const glm::vec3 a = v0 - r.org, b = v1 - r.org, c = v2 - r.org;
    const float ax = a[r.kx] - r.shear.x * a[r.kz], ay = a[r.ky] - r.shear.y * a[r.kz];
    const float bx = b[r.kx] - r.shear.x * b[r.kz], by = b[r.ky] - r.shear.y * b[r.kz];
    const float cx = c[r.kx] - r.shear.x * c[r.kz], cy = c[r.ky] - r.shear.y * c[r.kz];
    const float u = cx * by - cy * bx;
    const float v = ax * cy - ay * cx;
    const float w = bx * ay - by * ax;
    if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f)) return false;
    const float det = u + v + w;
    if (det == 0.0f) return false;
    float t;
    if (r.sheared_t) {
        const float az = r.shear.z * a[r.kz], bz = r.shear.z * b[r.kz], cz = r.shear.z * c[r.kz];
        t = (u * az + v * bz + w * cz) / det;
    } else {
        t = plane_t(a, v0, v1, v2, r.dir);
    }
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = v / det;
    v_out = w / det;
    return true;
}

// Moller and Trumbore, "Fast, Minimum Storage Ray/Triangle Intersection",
// JGT 2(1), 1997, without an epsilon on the determinant (only exactly 0 is
// parallel): u, v in [0, 1], u + v <= 1, computed from the edge vectors, so
// the two triangles of an edge round it differently and a ray through it can
// miss both.
inline bool intersect_triangle_mt(const RayPrep& r, const glm::vec3& v0, const glm::vec3& v1, const glm::vec3& v2,
                                  float tmax, float& t_out, float& u_out, float& v_out) {
    const glm::vec3 e1 = v1 - v0, e2 = v2 - v0;
    const glm::vec3 pv = glm::cross(r.dir, e2);
    const float det = glm::dot(e1, pv);
    if (det == 0.0f) return false;
    const float inv_det = 1.0f / det;
    const glm::vec3 s = r.org - v0;
    const float u = glm::dot(s, pv) * inv_det;
    if (!(u >= 0.0f && u <= 1.0f)) return false;
    const glm::vec3 q = glm::cross(s, e1);
    const float v = glm::dot(r.dir, q) * inv_det;
    if (!(v >= 0.0f && u + v <= 1.0f)) return false;
    const float t = glm::dot(e2, q) * inv_det;
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = u;
    v_out = v;
    return true;
}

inline bool intersect_triangle(const RayPrep& r, const glm::vec3& v0, const glm::vec3& v1, const glm::vec3& v2,
                               float tmax, float& t_out, float& u_out, float& v_out) {
    return r.watertight ? intersect_triangle_watertight(r, v0, v1, v2, tmax, t_out, u_out, v_out)
                        : intersect_triangle_mt(r, v0, v1, v2, tmax, t_out, u_out, v_out);
}

// The body of every structure's leaf loop, the twin of test_slot in
// shaders/trace_head.glsl: tests `tri` within the best hit so far, and a hit
// becomes the best. The caller stops at it for an any-hit query.
inline bool test_triangle(const RayPrep& r, const gl::GpuTriangle& tri, float& best, Hit& hit) {
    float t, u, v;
    if (!intersect_triangle(r, to_glm(tri.v0), to_glm(tri.v1), to_glm(tri.v2), best, t, u, v)) return false;
    best = t;
    hit = Hit{t, tri.id, u, v};
    return true;
}

}  // namespace canopy
