#version 450
#extension GL_GOOGLE_include_directive : require
#ifdef CANOPY_BY_ADDRESS
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#endif
// Shade kernel, one wave ray per invocation: adds what the ray's hit emits and
// reflects into its pixel's radiance, and writes the next rays, compacted:
// - kLighting (the scene has lights) with kShadows: one shadow ray per light
//   that can contribute (shading.glsl says when), its contribution kept
//   beside it for resolve.comp to add if the ray reaches the light; the ray's
//   shadow rays are contiguous, [first, first + count) in GpuShadowRange.
//   kLighting without kShadows (--no-shadows) adds every contribution at once.
// - kReflections (the scene has mirrors): one reflection ray per mirror hit
//   while depth < kMaxDepth and the path weight stays >= kMinPathWeight.
// All are specialisation constants: a scene without lights or mirrors gets a
// pipeline in which that code is folded away. Without lights the scene is lit
// by a headlight at the eye (headlight.glsl). With kWritePixels (no shadow
// rays, no reflections: one wave is the whole render) the kernel writes the
// final sRGB pixels itself and finish_image.comp does not run; without lights
// either, the trace kernel usually shades the hits itself (kShadeHits in
// layout.h) and this kernel runs only after rays had to be finished on the CPU.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

layout(constant_id = kSpecLighting) const bool kLighting = false;
layout(constant_id = kSpecShadows) const bool kShadows = false;
layout(constant_id = kSpecReflections) const bool kReflections = false;
layout(constant_id = kSpecMaxDepth) const uint kMaxDepth = 0u;
layout(constant_id = kSpecWritePixels) const bool kWritePixels = false;
layout(constant_id = kSpecOriginMethod) const uint kOriginMethod = kOriginByOffset;
layout(constant_id = kSpecOriginEpsilon) const float kOriginEpsilon = 1e-4;

layout(std430, set = 0, binding = kShadeBindingRays) readonly buffer Rays { GpuRay rays[]; };
layout(std430, set = 0, binding = kShadeBindingHits) readonly buffer Hits { GpuHit hits[]; };
// Materials and lights as 16-byte words (texels, as the trace kernels' scene buffers).
layout(set = 0, binding = kShadeBindingMaterials) uniform usamplerBuffer material_texels;
layout(set = 0, binding = kShadeBindingLights) uniform usamplerBuffer light_texels;
#define MATERIAL_WORD(i) texelFetch(material_texels, int(i))
#define LIGHT_WORD(i) texelFetch(light_texels, int(i))
layout(std430, set = 0, binding = kShadeBindingPaths) readonly buffer Paths { GpuPath paths[]; };
layout(std430, set = 0, binding = kShadeBindingAccum) buffer Accum { vec4 accum[]; };
// The records this kernel writes, as 16-byte words in their field order
// (layout.h): one store each instead of one per field (llvmpipe stores lane
// by lane, once per store instruction). Reads stay by field: where only some
// fields are used, whole words were slower.
layout(std430, set = 0, binding = kShadeBindingShadowRays) writeonly buffer ShadowRays { uvec4 shadow_ray_words[]; };
layout(std430, set = 0, binding = kShadeBindingShadowLight) writeonly buffer ShadowLight { vec4 shadow_light[]; };
layout(std430, set = 0, binding = kShadeBindingShadowRanges) writeonly buffer ShadowRanges { uvec4 range_words[]; };
layout(std430, set = 0, binding = kShadeBindingNextRays) writeonly buffer NextRays { uvec4 next_ray_words[]; };
layout(std430, set = 0, binding = kShadeBindingNextPaths) writeonly buffer NextPaths { uvec4 next_path_words[]; };
layout(std430, set = 0, binding = kShadeBindingCounters) buffer Counters { GpuWaveCounters counters; };
layout(std430, set = 0, binding = kShadeBindingImage) writeonly buffer Image { uint pixels[]; };
layout(std430, set = 0, binding = kShadeBindingCamera) readonly buffer Camera { CameraParams cam; };
layout(push_constant) uniform Push { RangeParams range; };

#define CANOPY_SHADE
#include "scene_buffers.glsl"

#define kInfinity uintBitsToFloat(0x7F800000u)
#include "ray_offset.glsl"
#include "material.glsl"
#include "shading.glsl"
#include "headlight.glsl"
#include "srgb.glsl"
#include "ray_order.glsl"
#include "camera.glsl"

void main() {
    // The camera's fields, read while every lane still runs (llvmpipe then
    // loads them once for all lanes; trace_kernel.glsl).
    vec3 cam_forward = cam.forward, cam_right = cam.right, cam_up = cam.up;
    float cam_aspect = cam.aspect, cam_tan = cam.tan_half_fov;
    uint cam_width = cam.width, cam_height = cam.height, cam_row = cam.first_row, cam_col = cam.first_col;
    uint g = gl_GlobalInvocationID.x;
    if (g >= range.count) return;
    // Primary waves (range.image_width set): the rays of an image taken in
    // bands of rows, as the trace kernel takes them, so that the shadow and
    // reflection rays a SIMD packet writes come from a 2x4 block of pixels.
    uint i = range.offset + coherent_ray(g, range.count, range.image_width);
    uint pixel = i;
    vec3 weight = vec3(1.0);
    if (range.depth > 0u) {
        pixel = paths[i].pixel;
        weight = paths[i].weight;
    }
    // A primary ray is the camera's (the camera kernel's bit for bit, unit
    // already, as the one-wave kernel takes it).
    vec3 d = range.depth == 0u ? camera_dir(cam_forward, cam_right, cam_up, cam_aspect, cam_tan, cam_width, cam_height,
                                            tile_pixel(cam_row, cam_col, cam_width, i))
                               : normalize(rays[i].dir);
    vec3 color;
    uint shadow_first = 0u, shadow_count = 0u;
    uint id = hits[i].triangle;
    if (id == kNoHit) {
        color = weight * kBackground;
    } else {
        // GpuShadeTriangle's words: v0, material; v1; v2; normal.
        uvec4 t0 = SHADE_TRIANGLE_WORD(4u * id);
        vec3 v0 = uintBitsToFloat(t0.xyz), v1 = uintBitsToFloat(SHADE_TRIANGLE_WORD(4u * id + 1u).xyz),
             v2 = uintBitsToFloat(SHADE_TRIANGLE_WORD(4u * id + 2u).xyz);
        Material m = material(t0.w);
        vec3 n = uintBitsToFloat(SHADE_TRIANGLE_WORD(4u * id + 3u).xyz);
        if (dot(n, d) > 0.0) n = -n;  // the side the ray arrives from
        vec3 v = -d;
        bool mirror = m.emissive.a > 0.5;
        vec3 albedo = m.albedo.rgb;  // (layout.h)
        color = kLighting ? weight * m.emissive.rgb : vec3(0.0);
        vec3 p = hit_point(v0, v1, v2, hits[i].u, hits[i].v);
        vec3 origin = spawn_origin(p, n, range.origin_scale);
        if (kLighting && !kShadows) {
            color += weight * kAmbient * albedo;
            for (uint k = 0u; k < range.lights; ++k) {
                vec3 c, dir; float tmax;
                if (light_sample(k, m, p, n, v, weight, origin, c, dir, tmax)) color += c;
            }
        } else if (kLighting) {
            color += weight * kAmbient * albedo;
            // Two passes over the lights: count, reserve a contiguous range, write.
            uint wanted = 0u;
            for (uint k = 0u; k < range.lights; ++k) {
                vec3 c, dir; float tmax;
                if (light_sample(k, m, p, n, v, weight, origin, c, dir, tmax)) ++wanted;
            }
            if (wanted > 0u) {
                shadow_first = atomicAdd(counters.shadow, wanted);
                if (shadow_first + wanted <= range.capacity) {  // the host sizes dispatches so it always is
                    uint j = shadow_first;
                    for (uint k = 0u; k < range.lights; ++k) {
                        vec3 c, dir; float tmax;
                        if (!light_sample(k, m, p, n, v, weight, origin, c, dir, tmax)) continue;
                        float t0 = spawn_tmin(dir);
                        float end = tmax <= 1.0 ? tmax - t0 : tmax;  // a point light's end moved in by epsilon too
                        shadow_ray_words[2u * j] = record_word(origin, t0);
                        shadow_ray_words[2u * j + 1u] = record_word(dir, end);
                        shadow_light[j] = vec4(c, 0.0);
                        // Rays that do not move along an axis need the trace
                        // kernels' code for them (layout.h, kSpecStillRays).
                        if (still_axis(dir)) atomicOr(counters.shadow_still, 1u);
                        ++j;
                    }
                    shadow_count = wanted;
                }
            }
        } else {
            color = weight * headlit(m.emissive.rgb, m.albedo.rgb, v0, v1, v2, d);
        }
        if (kReflections && mirror && range.depth < kMaxDepth) {
            vec3 w = weight * schlick(m.f0.rgb, m.f0.a, dot(n, v));
            if (max3(w) >= kMinPathWeight) {
                uint j = atomicAdd(counters.reflection, 1u);
                vec3 r = reflect(d, n);
                next_ray_words[2u * j] = record_word(origin, spawn_tmin(r));
                next_ray_words[2u * j + 1u] = record_word(r, kInfinity);
                if (still_axis(r)) atomicOr(counters.reflection_still, 1u);
                next_path_words[j] = uvec4(floatBitsToUint(w), pixel);
            }
        }
    }
    if (kShadows) {
        range_words[i] = uvec4(pixel, shadow_first, shadow_count, 0u);  // GpuShadowRange
    }
    if (kWritePixels) pixels[pixel] = srgb_pixel(color);  // no later wave adds to it
    else if (range.depth == 0u) accum[pixel] = vec4(color, 1.0);
    else accum[pixel].rgb += color;
}
