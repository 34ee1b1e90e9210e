// Secondary-ray origins without a fixed epsilon: C. Wächter and N. Binder, "A
// Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing Gems
// (2019), ch. 6. The hit point, computed from the barycentrics, is moved along
// the geometric normal by a fixed number of ulps (256 * n per axis, in the
// integer representation of the float), which scales with the point's
// magnitude. Near zero, where ulps get tiny, the paper moves it by a fixed
// distance instead (2^-16 * n where |p| < 1/32), constants that assume a scene
// of size about 1. Here both are in units of the scene's size `scale` (the
// largest extent of its bounds): 2^-16 * scale * n where |p| < scale / 32.
// With the paper's absolute constants, a floor at y = 0 got a fixed 1.5e-5
// offset whatever the scene's size: at scale 1e-3 shadow rays started above a
// receiver's occluder 1e-5 away (light leaks), and at scale 1e5 grazing shadow
// rays re-hit their own floor (acne); tests/test_renderer.cpp holds both cases.
// Mirrors src/render/ray_offset.h bit for bit: `precise` keeps the arithmetic
// from being contracted into FMAs, as the C++ side is built with
// -ffp-contract=off.

// p = (1-u-v) v0 + u v1 + v v2 (u, v weight v1 and v2: Embree's convention).
vec3 hit_point(vec3 v0, vec3 v1, vec3 v2, float u, float v) {
    precise float w = 1.0 - u - v;
    precise vec3 p = v0 * w + v1 * u + v2 * v;
    return p;
}

// `n`: the geometric normal (any length up to 1) on the side the new ray leaves.
vec3 offset_ray(vec3 p, vec3 n, float scale) {
    const float kIntScale = 256.0;
    precise float near_zero = scale * (1.0 / 32.0);
    precise float float_scale = scale * (1.0 / 65536.0);
    ivec3 of_i = ivec3(kIntScale * n);
    vec3 p_i = intBitsToFloat(floatBitsToInt(p) + mix(of_i, -of_i, lessThan(p, vec3(0.0))));
    precise vec3 p_f = p + float_scale * n;
    return mix(p_i, p_f, lessThan(abs(p), vec3(near_zero)));
}

// A secondary ray's start in the includer's kOriginMethod (src/accel/accuracy.h):
// offset_ray and t from 0, or the hit point itself and t from kOriginEpsilon
// (scene units) along `dir`. Mirrors spawn_origin and spawn_tmin in
// src/render/ray_offset.h.
vec3 spawn_origin(vec3 p, vec3 n, float scale) { return kOriginMethod == kOriginByOffset ? offset_ray(p, n, scale) : p; }
float spawn_tmin(vec3 dir) { return kOriginMethod == kOriginByOffset ? 0.0 : kOriginEpsilon / length(dir); }
