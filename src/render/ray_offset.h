// Secondary-ray origins without a fixed epsilon (Wächter and Binder, Ray
// Tracing Gems 2019, ch. 6, with its constants in units of the scene's size):
// the CPU twin of shaders/ray_offset.glsl, bit for
// bit (the library is built with -ffp-contract=off, the GLSL uses `precise`).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <glm/glm.hpp>

#include "accel/accuracy.h"

namespace canopy {

// p = (1-u-v) v0 + u v1 + v v2 (u, v weight v1 and v2: Embree's convention).
inline glm::vec3 hit_point(const glm::vec3& v0, const glm::vec3& v1, const glm::vec3& v2, float u, float v) {
    const float w = 1.0f - u - v;
    glm::vec3 p;
    for (int a = 0; a < 3; ++a) p[a] = v0[a] * w + v1[a] * u + v2[a] * v;
    return p;
}

// The scene's size for offset_ray: the largest extent of its bounds (1 for
// an empty or point-like scene).
inline float ray_offset_scale(const glm::vec3& extent) {
    const float e = std::max(extent.x, std::max(extent.y, extent.z));
    return e > 0.0f && std::isfinite(e) ? e : 1.0f;
}

// Moves `p` off its surface along `n` (the geometric normal, length at most
// 1, on the side the new ray leaves): by 256 * n ulps per axis in the float's
// integer representation, or by 2^-16 * scale * n where |p| < scale / 32
// (see shaders/ray_offset.glsl for why the paper's constants are scaled).
inline glm::vec3 offset_ray(const glm::vec3& p, const glm::vec3& n, float scale) {
    constexpr float kIntScale = 256.0f;
    const float near_zero = scale * (1.0f / 32.0f);
    const float float_scale = scale * (1.0f / 65536.0f);
    glm::vec3 out;
    for (int a = 0; a < 3; ++a) {
        const int32_t of = static_cast<int32_t>(kIntScale * n[a]);
        // In uint32_t: the GLSL's int addition wraps, C++'s signed one may not
        // (p = -0.0 is INT_MIN; that sum is never used, as |p| < near_zero).
        uint32_t bits;
        std::memcpy(&bits, &p[a], sizeof bits);
        bits += static_cast<uint32_t>(p[a] < 0.0f ? -of : of);
        float p_i;
        std::memcpy(&p_i, &bits, sizeof p_i);
        out[a] = std::fabs(p[a]) < near_zero ? p[a] + float_scale * n[a] : p_i;
    }
    return out;
}

// A secondary ray's start in `accuracy`'s origin method: offset_ray and t
// from 0, or the hit point itself and t from accuracy.epsilon (scene units)
// along `dir` (a shadow ray to a point light also ends that much before it).
// The CPU twin of spawn_origin and spawn_tmin in shaders/ray_offset.glsl.
inline glm::vec3 spawn_origin(const glm::vec3& p, const glm::vec3& n, float scale, const Accuracy& accuracy) {
    return accuracy.origin == OriginMethod::Offset ? offset_ray(p, n, scale) : p;
}
inline float spawn_tmin(const glm::vec3& dir, const Accuracy& accuracy) {
    return accuracy.origin == OriginMethod::Offset ? 0.0f : accuracy.epsilon / glm::length(dir);
}

}  // namespace canopy
