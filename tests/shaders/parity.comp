#version 450
#extension GL_GOOGLE_include_directive : require
// Parity kernel of tests/test_parity.cpp: runs the GLSL twins of the CPU
// functions (shaders/ray_offset.glsl, ray.glsl, intersect_box.glsl,
// intersect_triangle.glsl) on test records, so the host can compare the bits
// with src/render/ray_offset.h and src/accel/intersect.h.
//
// One record per invocation: kInStride floats in, kOutStride uints out (the
// bits of each result). The record layout is repeated in test_parity.cpp
// (kIn*, kOut*); the buffers are flat arrays read and written element by
// element (glslang 12 can emit invalid SPIR-V for struct copies between buffer
// layouts, shaders/layout.h). What a record means depends on the push constant
// `op`:
//   kOpOffset    in: p, scale, n, v0, u, v1, v, v2
//                out: offset_ray(p, n, scale), spawn_origin(p, n, scale),
//                     hit_point(v0, v1, v2, u, v), offset_ray(hit_point, n, scale)
//   kOpBox       in: ray (org, tmin, dir, tmax), box lo, hi, the tmax argument
//                     (or, with the flag set, the prepared ray's own tmax)
//                out: intersect_box, padded(tmax argument), the RayPrep fields
//   kOpTriangle  in: ray, v0, v1, v2, the tmax argument as for kOpBox
//                out: intersect_triangle_watertight's (hit, t, u, v), RayPrep fields
#include "layout.h"

layout(constant_id = kSpecTriangleTest) const uint kTriangleTest = kTriangleWatertight;
layout(constant_id = kSpecBoxTest) const uint kBoxTest = kBoxRobust;
// The box test with its code for rays that do not move along an axis (layout.h).
layout(constant_id = kSpecStillRays) const bool kStillRays = true;
layout(constant_id = kSpecOriginMethod) const uint kOriginMethod = kOriginByOffset;
layout(constant_id = kSpecOriginEpsilon) const float kOriginEpsilon = 1e-4;

layout(local_size_x = kGroupSize) in;

const uint kInStride = 24u;
const uint kOutStride = 24u;
const uint kOpOffset = 0u;
const uint kOpBox = 1u;
const uint kOpTriangle = 2u;

// Input fields (float index within a record).
const uint kInA = 0u;      // vec3: p (kOpOffset) or the ray origin
const uint kInS = 3u;      // float: scale, or the ray's tmin
const uint kInB = 4u;      // vec3: n, or the ray direction
const uint kInTmax = 7u;   // float: the ray's tmax
const uint kInC = 8u;      // vec3: v0, or the box's lo
const uint kInU = 11u;     // float: u (kOpOffset), or the tmax argument
const uint kInD = 12u;     // vec3: v1, or the box's hi
const uint kInV = 15u;     // float: v (kOpOffset), or 1.0: pass the prepared ray's own tmax
const uint kInE = 16u;     // vec3: v2

layout(std430, set = 0, binding = 0) readonly buffer In { float data_in[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Out { uint data_out[]; };
layout(push_constant) uniform Push { uint count; uint op; uint pad0; uint pad1; };

#include "ray.glsl"
#include "intersect_box.glsl"
#include "intersect_triangle.glsl"
#include "ray_offset.glsl"

float in_f(uint base, uint field) { return data_in[base + field]; }
vec3 in_v(uint base, uint field) {
    return vec3(data_in[base + field], data_in[base + field + 1u], data_in[base + field + 2u]);
}
void out_f(uint base, uint field, float x) { data_out[base + field] = floatBitsToUint(x); }
void out_v(uint base, uint field, vec3 x) {
    data_out[base + field] = floatBitsToUint(x.x);
    data_out[base + field + 1u] = floatBitsToUint(x.y);
    data_out[base + field + 2u] = floatBitsToUint(x.z);
}

// The RayPrep fields, from output field 8 on (see test_parity.cpp).
void out_prep(uint o, RayPrep r) {
    out_v(o, 8u, r.inv_dir);
    out_v(o, 11u, r.org_inv);
    out_f(o, 14u, r.tmin);
    out_f(o, 15u, r.tmax);
    data_out[o + 16u] = (r.still.x ? 1u : 0u) | (r.still.y ? 2u : 0u) | (r.still.z ? 4u : 0u) | (r.any_still ? 8u : 0u);
    data_out[o + 17u] = uint(r.kx) | uint(r.ky) << 4 | uint(r.kz) << 8;
    out_v(o, 18u, r.shear);
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= count) return;
    uint b = i * kInStride, o = i * kOutStride;
    for (uint k = 0u; k < kOutStride; ++k) data_out[o + k] = 0u;
    if (op == kOpOffset) {
        vec3 p = in_v(b, kInA), n = in_v(b, kInB);
        float scale = in_f(b, kInS);
        vec3 h = hit_point(in_v(b, kInC), in_v(b, kInD), in_v(b, kInE), in_f(b, kInU), in_f(b, kInV));
        out_v(o, 0u, offset_ray(p, n, scale));
        out_v(o, 3u, spawn_origin(p, n, scale));
        out_v(o, 6u, h);
        out_v(o, 9u, offset_ray(h, n, scale));
        return;
    }
    RayPrep r = prepare_ray(in_v(b, kInA), in_v(b, kInB), in_f(b, kInS), in_f(b, kInTmax));
    float tmax = in_f(b, kInV) == 1.0 ? r.tmax : in_f(b, kInU);
    if (op == kOpBox) {
        out_f(o, 0u, intersect_box(r, in_v(b, kInC), in_v(b, kInD), tmax));
        out_f(o, 1u, padded(tmax));
    } else {
        float t, u, v;
        bool hit = intersect_triangle_watertight(r, in_v(b, kInC), in_v(b, kInD), in_v(b, kInE), tmax, t, u, v);
        data_out[o] = hit ? 1u : 0u;
        out_f(o, 1u, t);
        out_f(o, 2u, u);
        out_f(o, 3u, v);
    }
    out_prep(o, r);
}
