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
layout(std430, set = 0, binding = kResolveBindingImage) writeonly buffer Image { uint pixels[]; };
layout(constant_id = kSpecWritePixels) const bool kWritePixels = false;
layout(push_constant) uniform Push { RangeParams range; };

#include "srgb.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) return;
    i += range.offset;
    uint first = ranges[i].first, count = ranges[i].count, pixel = ranges[i].pixel;
    if (count == 0u && !kWritePixels) return;
    vec3 sum = vec3(0.0);
    for (uint j = first; j < first + count; ++j)
        if (occlusion[j].triangle == kNoHit) sum += shadow_light[j].rgb;
    // The last wave (no reflections follow): the pixel, as finish_image
    // would write it from the sum.
    if (kWritePixels) pixels[pixel] = srgb_pixel(accum[pixel].rgb + sum);
    else accum[pixel].rgb += sum;
}
