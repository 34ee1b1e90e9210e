#version 450
#extension GL_GOOGLE_include_directive : require
// Finish kernel: each pixel's linear radiance, clamped to [0, 1], to sRGB RGBA8.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

layout(std430, set = 0, binding = kFinishBindingAccum) readonly buffer Accum { vec4 accum[]; };
layout(std430, set = 0, binding = kFinishBindingImage) writeonly buffer Image { uint pixels[]; };
layout(push_constant) uniform Push { RangeParams range; };

#include "srgb.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) return;
    i += range.offset;
    pixels[i] = srgb_pixel(accum[i].rgb);
}
