#version 450
#extension GL_GOOGLE_include_directive : require
// Shade kernel: primary hits lit by a headlight (a light at the eye), times the
// base colour, plus emission; misses get the background. Writes sRGB RGBA8.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

layout(std430, set = 0, binding = kShadeBindingRays) readonly buffer Rays { GpuRay rays[]; };
layout(std430, set = 0, binding = kShadeBindingHits) readonly buffer Hits { GpuHit hits[]; };
layout(std430, set = 0, binding = kShadeBindingTriangles) readonly buffer ShadeTriangles { GpuShadeTriangle shade_tris[]; };
layout(std430, set = 0, binding = kShadeBindingMaterials) readonly buffer Materials { GpuMaterial materials[]; };
layout(std430, set = 0, binding = kShadeBindingImage) writeonly buffer Image { uint pixels[]; };
layout(push_constant) uniform Push { RangeParams range; };

float to_srgb(float c) {
    c = clamp(c, 0.0, 1.0);
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1.0 / 2.4) - 0.055;
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) return;
    i += range.offset;
    vec3 color = vec3(0.05, 0.05, 0.08);
    uint id = hits[i].triangle;
    if (id != kNoHit) {
        uint m = shade_tris[id].material;
        vec3 n = shade_tris[id].normal;
        vec3 d = normalize(rays[i].dir);
        float headlight = abs(dot(n, d));
        color = materials[m].base_color.rgb * (0.1 + 0.9 * headlight) + materials[m].emissive.rgb;
    }
    uvec3 c = uvec3(round(255.0 * vec3(to_srgb(color.r), to_srgb(color.g), to_srgb(color.b))));
    pixels[i] = c.r | (c.g << 8) | (c.b << 16) | (255u << 24);
}
