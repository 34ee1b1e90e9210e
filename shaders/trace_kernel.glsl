// The trace kernel, one for both structures: the includer (trace_bvh.comp or
// trace_grid.comp) defines CANOPY_TRACE_BVH or CANOPY_TRACE_GRID. One ray in,
// one hit record out: the closest hit, or with kAnyHit (a specialisation
// constant: shadow rays) the first hit found; with kCountWork, also its
// traversal work; with kShadeHits, the one-wave render's pixel instead of the
// hit (layout.h).
#include "layout.h"

layout(constant_id = kSpecAnyHit) const bool kAnyHit = false;
layout(constant_id = kSpecTriangleTest) const uint kTriangleTest = kTriangleWatertight;
layout(constant_id = kSpecBoxTest) const uint kBoxTest = kBoxRobust;
layout(constant_id = kSpecCountWork) const bool kCountWork = false;
layout(constant_id = kSpecShadeHits) const bool kShadeHits = false;
layout(constant_id = kSpecStillRays) const bool kStillRays = true;
layout(constant_id = kSpecRayOrder) const bool kRayOrder = false;
layout(constant_id = kSpecCameraRays) const bool kCameraRays = false;
#ifdef CANOPY_TRACE_BVH
layout(constant_id = kSpecPackedStack) const bool kPackedStack = false;
#endif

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
layout(push_constant) uniform Push { RangeParams range; GpuGridHeader grid; };  // TraceParams

#include "scene_buffers.glsl"

#include "ray.glsl"
#include "ray_order.glsl"
#include "camera.glsl"
#include "material.glsl"
#include "headlight.glsl"
#include "srgb.glsl"
#include "intersect_triangle.glsl"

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

#ifdef CANOPY_TRACE_BVH
#include "intersect_box.glsl"
#include "bvh/traverse_bvh.glsl"
#define CANOPY_TRACE trace_bvh
#else
#include "grid/traverse_grid.glsl"
#define CANOPY_TRACE trace_grid
#endif

void main() {
    // The camera's fields, read while every lane still runs: llvmpipe loads a
    // uniform address once for all lanes only then (after a lane has left,
    // lane by lane: 4-5 ms of the 800x600 one-wave render on lavapipe).
    vec3 cam_eye, cam_forward, cam_right, cam_up;
    float cam_aspect, cam_tan;
    uint cam_width, cam_height, cam_row, cam_col;
    if (kCameraRays) {
        cam_eye = cam.eye;
        cam_forward = cam.forward;
        cam_right = cam.right;
        cam_up = cam.up;
        cam_aspect = cam.aspect;
        cam_tan = cam.tan_half_fov;
        cam_width = cam.width;
        cam_height = cam.height;
        cam_row = cam.first_row;
        cam_col = cam.first_col;
    }
    uint g = gl_GlobalInvocationID.x;
    if (g >= range.count) return;
    uint k = range.offset + g;
    uint i = kRayOrder ? texelFetch(order_texels, int(k >> 2u))[k & 3u]
                       : range.offset + coherent_ray(g, range.count, range.image_width);
    vec3 origin, dir;
    float tmin, tmax;
    if (kCameraRays) {  // the pixel's primary ray, as camera.comp makes it
        origin = cam_eye;
        dir = camera_dir(cam_forward, cam_right, cam_up, cam_aspect, cam_tan, cam_width, cam_height,
                         tile_pixel(cam_row, cam_col, cam_width, i));
        tmin = 0.0;
        tmax = uintBitsToFloat(0x7F800000u);
    } else {
        uvec4 w0 = texelFetch(ray_texels, int(2u * i)), w1 = texelFetch(ray_texels, int(2u * i + 1u));
        origin = uintBitsToFloat(w0.xyz);
        dir = uintBitsToFloat(w1.xyz);
        tmin = uintBitsToFloat(w0.w);
        tmax = uintBitsToFloat(w1.w);
    }
    float t, u, v;
    uint id;
    HitShading hs;
    uvec2 counted;
    // Made here, a ray that does not move along an axis reaches a kernel
    // compiled without the code for it: it is left to the host (layout.h).
    if (kCameraRays && !kStillRays && still_axis(dir)) {
        id = kIncomplete;
        atomicAdd(incomplete, 1u);
    } else {
        RayPrep r = prepare_ray(origin, dir, tmin, tmax);
        if (!CANOPY_TRACE(r, t, id, u, v, hs, counted)) {
            id = kIncomplete;
            atomicAdd(incomplete, 1u);
        }
    }
    // The one-wave render (kShadeHits) needs no hits, only the mark of an
    // unfinished ray (the host then traces the tile again without shading):
    // skipping the 16-byte store cut its cost over the primary rays alone by
    // about a third (README).
    if (!kShadeHits || id == kIncomplete)
        hit_words[i] = uvec4(floatBitsToUint(t), id, floatBitsToUint(u), floatBitsToUint(v));
    // An unfinished ray's counts are partial: the host replaces them.
    if (kCountWork) work[i] = counted;
    // An unfinished ray's pixel is left to the shade pass the host then runs.
    if (kShadeHits && id != kIncomplete) {
        vec3 color = kBackground;
        if (id != kNoHit) {
            Material m = material(hs.material);
            color = headlit_normal(m.emissive.rgb, m.albedo.rgb, hs.n, dir);  // unit already (camera.glsl)
        }
        pixels[i] = srgb_pixel(color);
    }
}
