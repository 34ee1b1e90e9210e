// The trace kernel, one for every structure, in three parts: this one (the
// bindings, the ray and the leaf test every structure shares), the
// structure family's walk (shaders/<family>/traverse_<family>.glsl, which
// defines `traverse`), and trace_main.glsl. The build writes one entry point
// per family that includes the three (trace.comp.in). One ray in, one hit
// record out: the closest hit, or with kAnyHit (a specialisation constant:
// shadow rays) the first hit found; with kCountWork, also its traversal work;
// with kShadeHits, the one-wave render's pixel instead of the hit (layout.h).
//
// A family's walk declares its structure buffer at kTraceBindingNodes (or
// reads it through range.nodes, by address), its own specialisation constants
// (the ids the host sets from GpuView::spec), and
//   bool traverse(RayPrep r, inout TraceHit hit, inout uvec2 counted)
// which keeps the best hit in `hit` (through test_slot, the leaf loop's body,
// from no_hit()), returns at the first hit with kAnyHit, counts its work in
// `counted` with kCountWork (x: the family's work unit, y: triangles tested),
// and returns false only when the driver cut its loops short.
#include "layout.h"

layout(constant_id = kSpecAnyHit) const bool kAnyHit = false;
layout(constant_id = kSpecTriangleTest) const uint kTriangleTest = kTriangleWatertight;
layout(constant_id = kSpecBoxTest) const uint kBoxTest = kBoxRobust;
layout(constant_id = kSpecCountWork) const bool kCountWork = false;
layout(constant_id = kSpecShadeHits) const bool kShadeHits = false;
layout(constant_id = kSpecStillRays) const bool kStillRays = true;
layout(constant_id = kSpecRayOrder) const bool kRayOrder = false;
layout(constant_id = kSpecCameraRays) const bool kCameraRays = false;

layout(local_size_x = kGroupSize) in;

// A GpuRay as two uvec4 words (texels, as the scene buffers: +3% primary and
// shadow rays on lavapipe) and a GpuHit as one (a storage buffer: an
// imageStore to a texel buffer was 10% slower), in their field order (layout.h).
layout(set = 0, binding = kTraceBindingRays) uniform usamplerBuffer ray_texels;
layout(std430, set = 0, binding = kTraceBindingHits) writeonly buffer Hits { uvec4 hit_words[]; };
layout(std430, set = 0, binding = kTraceBindingStatus) buffer Status { uint incomplete; };
layout(std430, set = 0, binding = kTraceBindingWork) writeonly buffer Work { uvec2 work[]; };
// Materials as texels, as the scene buffers (material.glsl).
layout(set = 0, binding = kTraceBindingMaterials) uniform usamplerBuffer material_texels;
#define MATERIAL_WORD(i) texelFetch(material_texels, int(i))
layout(std430, set = 0, binding = kTraceBindingImage) writeonly buffer Image { uint pixels[]; };
// kRayOrder: lane g takes ray order[offset + g] (four indices a texel).
layout(set = 0, binding = kTraceBindingOrder) uniform usamplerBuffer order_texels;
// kCameraRays: the camera the kernel makes its rays from.
layout(std430, set = 0, binding = kTraceBindingCamera) readonly buffer Camera { CameraParams cam; };
layout(push_constant) uniform Push { RangeParams range; StructureHeader header; };  // TraceParams

#include "scene_buffers.glsl"

#include "ray.glsl"
#include "ray_order.glsl"
#include "camera.glsl"
#include "material.glsl"
#include "headlight.glsl"
#include "srgb.glsl"
#include "intersect_triangle.glsl"
#include "intersect_box.glsl"

// What the one-wave shading keeps of a hit (kShadeHits): the hit triangle's
// (v1 - v0) x (v2 - v0), as headlight.glsl computes it, and its material
// index, so that no shading reads the triangle again; nothing otherwise.
struct HitShading {
    vec3 n;
    uint material;
};

// Tests the triangle in slot i, read as its three words (GpuTriangle: v0 and
// id, v1 and material, v2); `id` is its scene id, `hs` what shading keeps.
bool intersect_slot(RayPrep r, uint i, float tmax, out float t, out float u, out float v, out uint id,
                    out HitShading hs) {
    uvec4 w0 = TRIANGLE_WORD(3u * i), w1 = TRIANGLE_WORD(3u * i + 1u), w2 = TRIANGLE_WORD(3u * i + 2u);
    vec3 v0 = uintBitsToFloat(w0.xyz), v1 = uintBitsToFloat(w1.xyz), v2 = uintBitsToFloat(w2.xyz);
    id = w0.w;
    hs.material = w1.w;
    hs.n = vec3(0.0);
    bool hit = intersect_triangle(r, v0, v1, v2, tmax, t, u, v);
    if (kShadeHits && hit) {  // hits only: rays test many more triangles than they hit
        precise vec3 n = cross(v1 - v0, v2 - v0);
        hs.n = n;
    }
    return hit;
}

// A walk's answer so far: the best hit's distance, scene id, barycentrics
// and what shading keeps of it (id kNoHit and t = inf: none yet).
struct TraceHit {
    float t;
    uint id;
    float u, v;
    HitShading hs;
};

TraceHit no_hit() { return TraceHit(kInfinity, kNoHit, 0.0, 0.0, HitShading(vec3(0.0), 0u)); }

// The body of every structure's leaf loop: tests the triangle in slot i
// within the best hit so far, and a hit becomes the best. The caller stops at
// it when kAnyHit.
bool test_slot(RayPrep r, uint i, inout float best, inout TraceHit hit) {
    float t, u, v;
    uint id;
    HitShading hs;
    if (!intersect_slot(r, i, best, t, u, v, id, hs)) return false;
    best = t;
    hit = TraceHit(t, id, u, v, hs);
    return true;
}

