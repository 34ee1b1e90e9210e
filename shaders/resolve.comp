#version 450
#extension GL_GOOGLE_include_directive : require
// Resolve kernel, one wave ray per invocation: adds the contributions of its
// shadow rays that reached their light (any-hit result: a miss) to its pixel.
// A wave holds at most one ray per pixel, so no two invocations share a pixel.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

layout(std430, set = 0, binding = kResolveBindingRanges) readonly buffer ShadowRanges { GpuShadowRange ranges[]; };
layout(std430, set = 0, binding = kResolveBindingOcclusion) readonly buffer Occlusion { GpuHit occlusion[]; };
layout(std430, set = 0, binding = kResolveBindingLight) readonly buffer ShadowLight { vec4 shadow_light[]; };
layout(std430, set = 0, binding = kResolveBindingAccum) buffer Accum { vec4 accum[]; };
layout(push_constant) uniform Push { RangeParams range; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) return;
    i += range.offset;
    uint first = ranges[i].first, count = ranges[i].count;
    if (count == 0u) return;
    vec3 sum = vec3(0.0);
    for (uint j = first; j < first + count; ++j)
        if (occlusion[j].triangle == kNoHit) sum += shadow_light[j].rgb;
    accum[ranges[i].pixel].rgb += sum;
}
