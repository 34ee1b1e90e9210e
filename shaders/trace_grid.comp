#version 450
#extension GL_GOOGLE_include_directive : require
#ifdef CANOPY_BY_ADDRESS
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#endif
// Trace kernel over the uniform grid: one ray in, one hit record out; closest
// or (kAnyHit) any hit; with kCountWork, its work. Same bindings, push and
// specialisation constants as trace_bvh.comp.
#include "layout.h"

layout(constant_id = kSpecAnyHit) const bool kAnyHit = false;
layout(constant_id = kSpecTriangleTest) const uint kTriangleTest = kTriangleWatertight;
layout(constant_id = kSpecBoxTest) const uint kBoxTest = kBoxRobust;
layout(constant_id = kSpecCountWork) const bool kCountWork = false;
layout(constant_id = kSpecShadeHits) const bool kShadeHits = false;

layout(local_size_x = kGroupSize) in;

layout(std430, set = 0, binding = kTraceBindingRays) readonly buffer Rays { GpuRay rays[]; };
layout(std430, set = 0, binding = kTraceBindingHits) writeonly buffer Hits { GpuHit hits[]; };
layout(std430, set = 0, binding = kTraceBindingStatus) buffer Status { uint incomplete; };
layout(std430, set = 0, binding = kTraceBindingWork) writeonly buffer Work { uvec2 work[]; };
layout(std430, set = 0, binding = kTraceBindingMaterials) readonly buffer Materials { GpuMaterial materials[]; };
layout(std430, set = 0, binding = kTraceBindingImage) writeonly buffer Image { uint pixels[]; };
layout(push_constant) uniform Push { RangeParams range; };

#define CANOPY_TRACE_GRID
#include "scene_buffers.glsl"

#include "ray.glsl"
#include "headlight.glsl"
#include "srgb.glsl"
#include "intersect_triangle.glsl"
#include "traverse_grid.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) return;
    i += range.offset;
    RayPrep r = prepare_ray(rays[i].origin, rays[i].dir, rays[i].tmin, rays[i].tmax);
    float t, u, v;
    uint id;
    uint slot;  // the hit triangle's index in `triangles`
    uvec2 counted;
    if (!trace_grid(r, t, id, u, v, slot, counted)) {
        id = kIncomplete;
        atomicAdd(incomplete, 1u);
    }
    hits[i].t = t;
    hits[i].triangle = id;
    hits[i].u = u;
    hits[i].v = v;
    // An unfinished ray's counts are partial: the host replaces them.
    if (kCountWork) work[i] = counted;
    // An unfinished ray's pixel is left to the shade pass the host then runs.
    if (kShadeHits && id != kIncomplete)
        pixels[i] = srgb_pixel(id == kNoHit ? kBackground
                                            : headlit(triangles[slot].material, triangles[slot].v0, triangles[slot].v1,
                                                      triangles[slot].v2, normalize(r.dir)));
}
