// Ray-box and ray-triangle tests of the CPU reference traversal. They mirror
// shaders/intersect_box.glsl and shaders/intersect_triangle.glsl operation by
// operation, so the CPU reference and the GPU kernels answer alike.
#pragma once

#include <algorithm>
#include <cmath>

#include <glm/glm.hpp>

#include "accel/ray.h"

namespace canopy {

// Per-ray values both tests reuse.
struct RayPrep {
    glm::vec3 org, dir, inv_dir;
    glm::bvec3 still{false};  // |dir| < 1e-20 on that axis: the ray does not move along it
    bool any_still = false;
    int kx, ky, kz;         // watertight test: axis of largest |dir| is kz
    glm::vec3 shear;        // (dir[kx]/dir[kz], dir[ky]/dir[kz], 1/dir[kz])
    float tmin, tmax;

    explicit RayPrep(const Ray& r) : org(origin(r)), dir(direction(r)), tmin(r.tmin), tmax(r.tmax) {
        // Along an axis the ray does not move, 1/dir would give 0 * inf = NaN
        // for an origin on a slab plane; such axes are marked and the slab
        // test treats them as an inclusive containment test instead (the
        // inverse stays finite so the arithmetic never sees inf).
        for (int a = 0; a < 3; ++a) {
            still[a] = std::fabs(dir[a]) < 1e-20f;
            any_still = any_still || still[a];
            inv_dir[a] = 1.0f / (still[a] ? 1.0f : dir[a]);
        }
        glm::vec3 ad = glm::abs(dir);
        kz = ad.x > ad.y ? (ad.x > ad.z ? 0 : 2) : (ad.y > ad.z ? 1 : 2);
        kx = (kz + 1) % 3;
        ky = (kx + 1) % 3;
        if (dir[kz] < 0.0f) std::swap(kx, ky);  // keep the winding, so U, V, W keep their signs
        shear = glm::vec3(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0f / dir[kz]);
    }
};

// `t` moved away from zero by the box test's relative padding: a box (or a
// pushed child) is pruned against the best hit only beyond this, since the
// box entry and the triangle's t are rounded by different arithmetic and a
// hit an ulp before the entry must not be lost.
inline float padded(float t) { return t + std::fabs(t) * (gl::kBoxFarScale - 1.0f); }

// Slab test, far distances padded by gl::kBoxFarScale (pbrt's conservative
// bound), tmax padded likewise; an axis the ray does not move along bounds
// nothing if the origin lies within the slab (inclusive) and misses otherwise.
// Returns the entry distance, or +inf when the box is missed.
inline float intersect_box(const RayPrep& r, const glm::vec3& lo, const glm::vec3& hi, float tmax) {
    glm::vec3 t0 = (lo - r.org) * r.inv_dir;
    glm::vec3 t1 = (hi - r.org) * r.inv_dir;
    glm::vec3 tn = glm::min(t0, t1);
    glm::vec3 tf = glm::max(t0, t1) * gl::kBoxFarScale;
    if (r.any_still) {
        for (int a = 0; a < 3; ++a) {
            if (!r.still[a]) continue;
            if (r.org[a] < lo[a] || r.org[a] > hi[a]) return INFINITY;
            tn[a] = -INFINITY;
            tf[a] = INFINITY;
        }
    }
    float enter = std::max(std::max(tn.x, tn.y), std::max(tn.z, r.tmin));
    float leave = std::min(std::min(tf.x, tf.y), std::min(tf.z, padded(tmax)));
    return enter <= leave ? enter : INFINITY;
}

// Watertight ray-triangle test of Woop, Benthin and Wald, "Watertight
// Ray/Triangle Intersection", JCGT 2(1), 2013: translate to the ray origin,
// shear so the ray is +z, then 2D edge functions. Edges shared by two triangles
// are never missed. Accepts tmin <= t < tmax; writes t and Embree-style u, v.
inline bool intersect_triangle(const RayPrep& r, const glm::vec3& v0, const glm::vec3& v1, const glm::vec3& v2,
                               float tmax, float& t_out, float& u_out, float& v_out) {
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
    const float az = r.shear.z * a[r.kz], bz = r.shear.z * b[r.kz], cz = r.shear.z * c[r.kz];
    const float t = (u * az + v * bz + w * cz) / det;
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = v / det;
    v_out = w / det;
    return true;
}

}  // namespace canopy
