// Every GPU buffer layout, written once, included by C++ and by GLSL.
//
// GLSL sees std430 structs; C++ sees the same fields with plain float triples
// for vec3, and static_asserts (at the end) check that every size and offset
// agrees with the std430 rules (vec3 aligned to 16 bytes, a uint may follow it
// in the same 16-byte slot). Do not copy whole structs between these buffers and
// locals in GLSL: glslang 12 can emit invalid SPIR-V for such copies, so the
// shaders read fields one by one.
#ifndef CANOPY_LAYOUT_H
#define CANOPY_LAYOUT_H

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
namespace canopy::gl {
using uint = uint32_t;
struct vec3 { float x, y, z; };
struct vec4 { float x, y, z, w; };
struct uvec2 { uint x, y; };
struct uvec4 { uint x, y, z, w; };  // a 64-bit device address as GLSL's GL_EXT_buffer_reference_uvec2 takes it: low, high
inline uvec2 address(uint64_t a) { return uvec2{uint(a), uint(a >> 32)}; }
#define CANOPY_GPU_STRUCT(name) struct alignas(16) name
#define CANOPY_CONST(type, name, value) constexpr type name = value
#else
#define CANOPY_GPU_STRUCT(name) struct name
#define CANOPY_CONST(type, name, value) const type name = value
#endif

// Workgroup size of every 1D kernel. Not tied to the subgroup size (lavapipe's
// follows the CPU's SIMD width).
CANOPY_CONST(uint, kGroupSize, 64u);
// Traversal stack entries. Builders bound the tree depth so this never overflows
// (see SahBuilder::Config::max_depth).
CANOPY_CONST(uint, kStackSize, 64u);
// Triangle id of a miss; a miss also has t = +inf.
CANOPY_CONST(uint, kNoHit, 0xFFFFFFFFu);
// Triangle id a trace kernel writes for a ray it could not finish (the driver
// cut its loops short); the host traces such rays with the CPU reference.
CANOPY_CONST(uint, kIncomplete, 0xFFFFFFFEu);
// A child reference that points nowhere (only the right child of a root that is
// a single leaf).
CANOPY_CONST(uint, kInvalidChild, 0xFFFFFFFFu);

// A ray: origin, [tmin, tmax] interval, direction (need not be unit length).
CANOPY_GPU_STRUCT(GpuRay) {
    vec3 origin; float tmin;
    vec3 dir;    float tmax;
};
#ifndef __cplusplus
// A vec3 and a float as one 16-byte word of a record here (GpuRay's origin and
// tmin, its dir and tmax): the kernels store records word by word, as
// llvmpipe stores lane by lane, once per store instruction.
uvec4 record_word(vec3 v, float w) { return uvec4(floatBitsToUint(v), floatBitsToUint(w)); }
#endif

// A closest hit, exactly the 16-byte record of the hit file format. u, v are the
// barycentric weights of the triangle's second and third vertex (Embree's
// convention): p = (1-u-v)*v0 + u*v1 + v*v2.
CANOPY_GPU_STRUCT(GpuHit) {
    float t; uint triangle; float u; float v;
};

// A triangle as the trace kernels read it (as its three 16-byte words), in
// leaf order; `id` is its triangle id in the scene (see
// src/scene/triangle_soup.h).
CANOPY_GPU_STRUCT(GpuTriangle) {
    vec3 v0; uint id;
    vec3 v1; uint material;  // index into the material buffer (kShadeHits reads it; 0 when the soup has none)
    vec3 v2; uint pad2;
};

// Per triangle, in id order: what shading needs. The vertices give the hit
// point from the barycentrics (p = (1-u-v) v0 + u v1 + v v2), from which
// secondary rays start.
CANOPY_GPU_STRUCT(GpuShadeTriangle) {
    vec3 v0;        uint material;  // index into the material buffer
    vec3 v1;        uint pad1;
    vec3 v2;        uint pad2;
    vec3 normal;    uint pad3;      // unit geometric normal, (v1-v0) x (v2-v0); 0 if degenerate
};

// A material as the shade kernel reads it (src/render/effects.h derives it
// from the glTF values). Fresnel is Schlick's: F = f0 + (f90 - f0)(1 - cos)^5.
CANOPY_GPU_STRUCT(GpuMaterial) {
    vec4 diffuse;     // rgb: Lambertian albedo (base colour times 1 - metallic); a: roughness
    vec4 emissive;    // rgb emission; a: 1 when the material is a mirror (spawns reflection rays), else 0
    vec4 f0;          // rgb: reflectance at normal incidence; a: f90 (reflectance at grazing incidence)
    // rgb: what the surface reflects diffusely and glossily, for the ambient
    // and headlight terms: diffuse + f0, or diffuse alone for a mirror (whose
    // specular part comes from its reflection ray); a: 0. Summed on the host
    // (one float add per channel, as a shader would), so headlight.glsl reads
    // 3 values instead of 7.
    vec4 albedo;
};

// A punctual light (KHR_lights_punctual) as the shade kernel reads it.
CANOPY_CONST(uint, kLightPoint, 0u);
CANOPY_CONST(uint, kLightSpot, 1u);
CANOPY_CONST(uint, kLightDirectional, 2u);
CANOPY_GPU_STRUCT(GpuLight) {
    vec3 position;  uint type;      // kLightPoint, kLightSpot or kLightDirectional
    vec3 direction; float range;    // unit, the way light travels; range 0: unlimited
    vec3 radiance;  float cos_outer;  // colour times intensity; spot: cos(outer cone angle)
    float cos_inner; float pad0; float pad1; float pad2;  // spot: cos(inner cone angle)
};

// One live path of a wave, beside its ray: the pixel it adds to and the
// weight (product of the reflectances so far) of what it finds.
CANOPY_GPU_STRUCT(GpuPath) {
    vec3 weight; uint pixel;
};

// Per wave ray, written by the shade kernel: its shadow rays are entries
// [first, first + count) of the shadow buffers, and their unoccluded
// contributions go to `pixel`.
CANOPY_GPU_STRUCT(GpuShadowRange) {
    uint pixel; uint first; uint count; uint pad0;
};

// Counters the shade kernel bumps atomically to compact the next rays.
CANOPY_GPU_STRUCT(GpuWaveCounters) {
    uint shadow;            // shadow rays written (this shade dispatch)
    uint shadow_still;      // non-zero: one of them does not move along an axis (kSpecStillRays)
    uint reflection;        // reflection rays written (this wave)
    uint reflection_still;  // the same for those
};

// Shading (shaders/shade.comp; documented in the README's "Shading" section).
// A mirror (src/render/effects.h) is a material with roughness at most
// kMirrorMaxRoughness whose largest normal-incidence reflectance is at least
// kMirrorMinReflectance: smooth metals, and smooth dielectrics (f0 = 0.04 at
// ior 1.5), whose Fresnel reflection grows to 1 at grazing angles.
CANOPY_CONST(float, kMirrorMaxRoughness, 0.1f);
CANOPY_CONST(float, kMirrorMinReflectance, 0.02f);
// A reflection ray is spawned only while the path's weight (the product of
// the Fresnel reflectances so far, largest channel) stays at least this.
CANOPY_CONST(float, kMinPathWeight, 1.0e-3f);
// A shadow ray is spawned only when the light's unoccluded contribution
// (largest channel, linear radiance, path weight included) is at least this:
// a third of one 8-bit sRGB step at black, less everywhere brighter.
CANOPY_CONST(float, kMinLightContribution, 1.0e-4f);
// Scenes with lights: an ambient term of this times the albedo, so shadows are
// not pitch black (Whitted's model has one).
CANOPY_CONST(float, kAmbient, 0.03f);

// Specialisation constant ids (shade.comp, resolve.comp, the trace kernels).
CANOPY_CONST(uint, kSpecAnyHit, 0u);       // bool: the trace kernel stops at the first hit found
CANOPY_CONST(uint, kSpecLighting, 4u);     // bool: lit by the scene's lights (else by a headlight)
CANOPY_CONST(uint, kSpecShadows, 1u);      // bool: lights are tested for occlusion by shadow rays
CANOPY_CONST(uint, kSpecReflections, 2u);  // bool: the scene has mirrors, reflection rays are spawned
CANOPY_CONST(uint, kSpecMaxDepth, 3u);     // uint: reflection rays end at this depth
CANOPY_CONST(uint, kSpecWritePixels, 5u);  // bool: one wave is all there is, shade writes the final pixels
CANOPY_CONST(uint, kSpecPackedStack, 6u);  // bool, trace_bvh: a stack entry is one uint, index << 6 | count
// The packed stack holds a child as index << kPackedCountBits | count; the
// host picks it when every index is below 2^(32 - kPackedCountBits) and every
// leaf holds fewer than 2^kPackedCountBits triangles.
CANOPY_CONST(uint, kPackedCountBits, 6u);
// The accuracy knobs (src/accel/accuracy.h says what each value means).
CANOPY_CONST(uint, kSpecTriangleTest, 7u);    // uint, trace kernels: kTriangle*
CANOPY_CONST(uint, kSpecBoxTest, 8u);         // uint, trace kernels: kBox*
CANOPY_CONST(uint, kSpecOriginMethod, 9u);    // uint, shade: kOriginBy*
CANOPY_CONST(uint, kSpecOriginEpsilon, 10u);  // float, shade: the fixed epsilon of kOriginByEpsilon
// bool, trace kernels: each ray's traversal work goes to kTraceBindingWork.
// Counted where the CPU twins count (TraversalCounts in src/accel/ray.h); when
// false the counters fold away and the kernel is the plain one.
CANOPY_CONST(uint, kSpecCountWork, 11u);
// bool, trace kernels (closest hit): the one-wave render of a scene without
// lights (headlight) and without reflection rays. The trace kernel also
// shades its ray's hit (headlight.glsl, the function shade.comp uses there,
// from the same vertices and material)
// and writes the sRGB pixel to kTraceBindingImage, so no shade pass runs and
// no kernel reads the rays and hits back. Nor are the rays read: the kernel
// makes its pixel's primary ray itself (with kSpecCameraRays, always set with
// it), so no camera kernel runs either. Nor are the hits written, but for the
// kIncomplete mark of a ray the driver cut short, or (without kStillRays) of
// a ray that does not move along an axis, left untraced: the host then runs
// the camera kernel for that tile, traces it with the plain kernel and shades
// it with the shade pass.
CANOPY_CONST(uint, kSpecShadeHits, 12u);
// bool, trace kernels: some ray of the dispatch does not move along an axis
// (|dir| < kStillDir there), which the robust box test must treat as a slab
// containment test (intersect_box.glsl). Off, that code is not compiled in:
// the BVH kernels ran 10-15% faster without it (README's tuning table). Every
// producer of rays says whether it made such a ray: the camera and shade
// kernels flag them (kCameraBindingStatus, GpuWaveCounters), the host scans
// the rays it uploads; only then is the variant with that code used.
CANOPY_CONST(uint, kSpecStillRays, 13u);
CANOPY_CONST(float, kStillDir, 1e-20f);
// uint, sort_rays.comp: which of its three stages the pipeline runs.
CANOPY_CONST(uint, kSpecSortStage, 14u);
CANOPY_CONST(uint, kSortStageKeys, 0u);     // each ray's bucket, and its rank in it (an atomic count)
CANOPY_CONST(uint, kSortStageScan, 1u);     // bucket counts to first slots (one workgroup)
CANOPY_CONST(uint, kSortStageScatter, 2u);  // each ray's index to its slot of the permutation
// bool, trace kernels: the lanes take the rays in the order of the
// permutation at kTraceBindingOrder (sort_rays.comp's), lane g the ray
// order[offset + g]; its hit still goes to the ray's own index, so nothing
// after the trace sees the order.
CANOPY_CONST(uint, kSpecRayOrder, 15u);
// bool, trace kernels (closest hit; always with kShadeHits): the kernel makes
// ray i as the camera kernel would (camera.glsl, from the CameraParams at
// kTraceBindingCamera) instead of reading it. Without kStillRays (always so
// for the BVHs), a ray it makes that does not move along an axis is left
// untraced as kIncomplete, for the host to make and trace again.
CANOPY_CONST(uint, kSpecCameraRays, 16u);
#ifdef __cplusplus
// The axes along which a ray with direction d does not move, and whether it
// has one (src/accel/ray.h: the same for a host Ray).
inline bool still_axis(const vec3& d) {
    return (d.x < 0 ? -d.x : d.x) < kStillDir || (d.y < 0 ? -d.y : d.y) < kStillDir || (d.z < 0 ? -d.z : d.z) < kStillDir;
}
#else
bvec3 still_axes(vec3 d) { return lessThan(abs(d), vec3(kStillDir)); }
bool still_axis(vec3 d) { return any(still_axes(d)); }
#endif
CANOPY_CONST(uint, kTriangleMollerTrumbore, 0u);
CANOPY_CONST(uint, kTriangleWatertight, 1u);  // Woop et al.'s edge test, t from the plane
CANOPY_CONST(uint, kTriangleWoop, 2u);        // the same edge test, t from the sheared coordinates
CANOPY_CONST(uint, kBoxPlain, 0u);
CANOPY_CONST(uint, kBoxRobust, 1u);
CANOPY_CONST(uint, kOriginByEpsilon, 0u);
CANOPY_CONST(uint, kOriginByOffset, 1u);

// Push constants of camera.comp. The kernel writes the rays of the `count`
// pixels from (first_col, first_row) on (row-major, row 0 at the top) to ray
// buffer entries [0, count): images larger than one buffer go in tiles (of at
// most 2^22 pixels).
CANOPY_GPU_STRUCT(CameraParams) {
    vec3 eye;     float tan_half_fov;
    vec3 forward; float aspect;
    vec3 right;   uint width;
    vec3 up;      uint height;
    uint first_row; uint first_col; uint count; uint pad0;
};

// The camera kernel's workgroup: each of its rays costs little. 128 (every
// Vulkan device's least maxComputeWorkGroupSize) with its two-word stores took
// 0.89x the time of 64 with field stores on lavapipe (dragon, 800x600, the two
// builds run in turn, 4 rounds, fastest of 8 renders: 6.0-6.5 -> 5.5-5.8 ms);
// 256 took about 0.85x.
CANOPY_CONST(uint, kCameraGroupSize, 128u);

// Rows per band of the primary rays' dispatch order (RangeParams::image_width).
// Measured on lavapipe, dragon, against row order: 2 rows +1-5%, 4 rows
// +5-7%, 8 rows +1-3%, 8x8 Morton tiles +1-3%.
CANOPY_CONST(uint, kCoherentRows, 4u);

// Push constants of the 1D kernels (trace, shade, resolve, finish): entries
// [offset, offset + count) of their buffers. `depth` is the wave's reflection
// depth (0: primary rays) and `lights` the light count, for the shade kernel;
// `capacity` bounds the shadow rays one shade dispatch may write, and
// `origin_scale` is the scene's size for the ray-origin offset (ray_offset.glsl).
// `image_width`, trace kernels: non-zero when the rays are an image's primary
// rays in pixel order, that many a row; the lanes then take them in
// kCoherentRows-row bands, column by column (ray_order.glsl), so that the 8
// lanes of a lavapipe SIMD packet trace a 2x4 block of pixels instead of 8 in
// a row. Only the order of the work changes: ray i's hit is still hit i.
//
// The buffers that grow with the scene can exceed what a descriptor reaches:
// the scene-reading kernels (trace_bvh, trace_grid, shade) therefore come in
// two SPIR-V variants. The plain one binds those buffers as descriptors (the
// trace kernels' as uniform texel buffers, at most maxTexelBufferElements
// texels, 2^27 on lavapipe; the shade kernel's as a storage buffer, at most
// maxStorageBufferRange, 128 MiB on lavapipe: see scene_buffers.glsl); the
// `_by_address` one (compiled with CANOPY_BY_ADDRESS) reaches them through
// the device addresses here (GL_EXT_buffer_reference), which no descriptor
// range bounds: `nodes` (the BVH's GpuBvhNode array, or the grid's uint data)
// and `triangles` (GpuTriangle) for the trace kernels, `shade_triangles`
// (GpuShadeTriangle) for the shade kernel. The host picks the by-address
// variant only when a buffer exceeds its descriptor's limit: on lavapipe it
// traces 2.5 times slower than storage-buffer descriptors (llvmpipe loads
// global memory lane by lane), and slower again than texel buffers. Per-ray
// buffers are always descriptors (the trace kernels read their rays as
// texels, every other access is a storage buffer's): the host tiles them to
// fit both limits (gpu::Context::max_ray_buffer_bytes).
CANOPY_GPU_STRUCT(RangeParams) {
    uint offset; uint count; uint depth; uint lights;
    uint capacity; float origin_scale; uint image_width; uint pad2;
    uvec2 nodes; uvec2 triangles;
    uvec2 shade_triangles; uvec2 pad3;
};

// The trace kernels' push constants: the range, then the structure's header
// block (uniform for every ray, so it costs no loads), whose words each
// structure's layout header gives a meaning (the grid's: GpuGridHeader; the
// BVH's: unused). 128 bytes, the least maxPushConstantsSize Vulkan allows.
CANOPY_GPU_STRUCT(StructureHeader) {
    uvec4 w[4];
};
CANOPY_GPU_STRUCT(TraceParams) {
    RangeParams range;
    StructureHeader header;
};

// Each structure family's own layouts (shaders/<family>/<family>_layout.h,
// which may use everything above), listed by the build: CMakeLists.txt
// generates structure_layouts.h from the family folders.
#include "structure_layouts.h"

// pbrt's conservative slab test scales each slab's far distance by
// 1 + 2*gamma(3), gamma(n) = n*eps/(1 - n*eps), eps = 2^-24: that covers the
// rounding of (bound - origin) * inv_dir, so a ray that touches a box is never
// missed (the false misses Ize 2013 shows).
CANOPY_CONST(float, kBoxFarScale, 1.0f + 2.0f * (3.0f * 5.9604644775390625e-8f) / (1.0f - 3.0f * 5.9604644775390625e-8f));
// kBoxFarScale - 1 as a float (1.5 * 2^-22), written out: glslang folds
// `kBoxFarScale - 1.0` from the unrounded value of kBoxFarScale and got one
// ulp more than C++, so padded() differed by an ulp (tests/test_parity.cpp).
CANOPY_CONST(float, kBoxPadding, 3.5762786865234375e-7f);
// The robust box test's far limit: a ray's tmax is clamped to kFarT, so no
// arithmetic of the robust kernels meets an infinity (Vulkan lets a shader
// assume none without SignedZeroInfNanPreserve), and a box the ray misses has
// entry kMissT, finite too. Hits beyond 1e30 are not found in robust mode.
CANOPY_CONST(float, kFarT, 1.0e30f);
CANOPY_CONST(float, kMissT, 3.0e38f);

// Descriptor bindings, one list per kernel.
CANOPY_CONST(uint, kCameraBindingRays, 0u);
CANOPY_CONST(uint, kCameraBindingStatus, 1u);  // uint: non-zero once a ray does not move along an axis

// (The by-address variants leave the scene buffers' bindings unused.)
CANOPY_CONST(uint, kTraceBindingRays, 0u);
CANOPY_CONST(uint, kTraceBindingHits, 1u);
CANOPY_CONST(uint, kTraceBindingNodes, 2u);      // the structure: BVH nodes, or the grid buffer
CANOPY_CONST(uint, kTraceBindingTriangles, 3u);
CANOPY_CONST(uint, kTraceBindingStatus, 4u);     // uint[1]: rays written as kIncomplete (atomic count)
// uvec2 per ray, at the ray's index (kCountWork only; always bound, a dummy
// otherwise): x = interior nodes visited (grid: cells visited), y = triangles
// tested. A descriptor in the by-address variants too (a per-ray buffer).
CANOPY_CONST(uint, kTraceBindingWork, 5u);
// kShadeHits only (always bound, dummies otherwise): the materials, and the
// RGBA8 image of the tile, at the ray's index. (The hit's triangle is the one
// the kernel just tested, in cache: its GpuTriangle has all the headlight
// needs; reading GpuShadeTriangle instead, a second 64-byte record per hit
// at random, cost 3.5% of the trace time on lavapipe.)
CANOPY_CONST(uint, kTraceBindingMaterials, 6u);
CANOPY_CONST(uint, kTraceBindingImage, 7u);
// kRayOrder only (always bound, a dummy otherwise): the permutation, four
// ray indices a texel.
CANOPY_CONST(uint, kTraceBindingOrder, 8u);
// kCameraRays only (always bound, a dummy otherwise): the CameraParams the
// kernel makes its rays from (camera.glsl), ray i of the range being the
// tile's i-th pixel, as the camera kernel's.
CANOPY_CONST(uint, kTraceBindingCamera, 9u);
CANOPY_CONST(uint, kTraceBindingCount, 10u);

CANOPY_CONST(uint, kShadeBindingRays, 0u);          // this wave's rays
CANOPY_CONST(uint, kShadeBindingHits, 1u);          // and their closest hits
CANOPY_CONST(uint, kShadeBindingTriangles, 2u);
CANOPY_CONST(uint, kShadeBindingMaterials, 3u);
CANOPY_CONST(uint, kShadeBindingLights, 4u);
CANOPY_CONST(uint, kShadeBindingPaths, 5u);         // this wave's paths (unused at depth 0: pixel i, weight 1)
CANOPY_CONST(uint, kShadeBindingAccum, 6u);         // vec4 per pixel of the tile: linear radiance
CANOPY_CONST(uint, kShadeBindingShadowRays, 7u);
CANOPY_CONST(uint, kShadeBindingShadowLight, 8u);   // vec4 per shadow ray: its unoccluded contribution
CANOPY_CONST(uint, kShadeBindingShadowRanges, 9u);  // GpuShadowRange per wave ray
CANOPY_CONST(uint, kShadeBindingNextRays, 10u);     // the next wave's reflection rays
CANOPY_CONST(uint, kShadeBindingNextPaths, 11u);
CANOPY_CONST(uint, kShadeBindingCounters, 12u);     // GpuWaveCounters
CANOPY_CONST(uint, kShadeBindingImage, 13u);        // RGBA8 per pixel of the tile (kWritePixels)
// The tile's CameraParams: a primary wave's ray directions are made again
// from it (camera.glsl), as the rays may never have been written (the trace
// kernel made them, kSpecCameraRays).
CANOPY_CONST(uint, kShadeBindingCamera, 14u);
CANOPY_CONST(uint, kShadeBindingCount, 15u);

// resolve.comp: adds each wave ray's unoccluded shadow-ray contributions.
CANOPY_CONST(uint, kResolveBindingRanges, 0u);
CANOPY_CONST(uint, kResolveBindingOcclusion, 1u);  // the any-hit results of the shadow rays
CANOPY_CONST(uint, kResolveBindingLight, 2u);
CANOPY_CONST(uint, kResolveBindingAccum, 3u);
// With kSpecWritePixels (a render with shadow rays and no reflection waves):
// the tile's RGBA8 image, written with each pixel's final colour instead of
// its radiance being added to, so no finish_image pass runs.
CANOPY_CONST(uint, kResolveBindingImage, 4u);
CANOPY_CONST(uint, kResolveBindingCount, 5u);

// sort_rays.comp: the order in which the trace kernel's lanes take a
// reflection wave's rays (kSpecRayOrder), sorted by a coarse key, the
// direction's octant (3 bits, most significant), then the Morton code of the
// origin's cell in a grid of 2^kSortCellBits cells per axis over the scene's
// box: a counting sort of the rays' indices, so rays of one SIMD packet start
// near one another and go the same way (the README's tuning table measures
// it). The rays themselves stay where the shade kernel wrote them.
CANOPY_GPU_STRUCT(SortParams) {
    vec3 lo; uint count;   // the scene box's least corner; the wave's rays
    vec3 scale; uint pad;  // cells per unit of length along each axis
};
CANOPY_CONST(uint, kSortCellBits, 4u);
CANOPY_CONST(uint, kSortBuckets, 8u << (3u * kSortCellBits));
CANOPY_CONST(uint, kSortGroupSize, 128u);
// The wave's rays, and the keys once written, are read as RGBA32UI texels (a
// gather on llvmpipe, where a storage load is a loop over the lanes).
CANOPY_CONST(uint, kSortBindingRays, 0u);         // texels
CANOPY_CONST(uint, kSortBindingKeys, 1u);         // uvec2 per ray: bucket, rank
CANOPY_CONST(uint, kSortBindingKeyTexels, 2u);    // the same buffer, as texels (the scatter reads it)
CANOPY_CONST(uint, kSortBindingBuckets, 3u);      // uint per bucket: count (zeroed first), then first slot
CANOPY_CONST(uint, kSortBindingOrder, 4u);        // uint per slot: the index of the ray that goes there
CANOPY_CONST(uint, kSortBindingCount, 5u);

// finish_image.comp: linear radiance to sRGB RGBA8.
CANOPY_CONST(uint, kFinishBindingAccum, 0u);
CANOPY_CONST(uint, kFinishBindingImage, 1u);
CANOPY_CONST(uint, kFinishBindingCount, 2u);

#ifdef __cplusplus
static_assert(kBoxPadding == kBoxFarScale - 1.0f, "kBoxPadding is kBoxFarScale - 1 in float");
static_assert(sizeof(GpuRay) == 32 && offsetof(GpuRay, tmin) == 12 && offsetof(GpuRay, dir) == 16 &&
              offsetof(GpuRay, tmax) == 28);
static_assert(sizeof(GpuHit) == 16 && offsetof(GpuHit, triangle) == 4 && offsetof(GpuHit, u) == 8 &&
              offsetof(GpuHit, v) == 12);
static_assert(sizeof(TraceParams) == 128 && offsetof(TraceParams, header) == sizeof(RangeParams));
static_assert(sizeof(StructureHeader) == 64);
static_assert(sizeof(GpuTriangle) == 48 && offsetof(GpuTriangle, id) == 12 && offsetof(GpuTriangle, v1) == 16 &&
              offsetof(GpuTriangle, v2) == 32);
static_assert(sizeof(GpuShadeTriangle) == 64 && offsetof(GpuShadeTriangle, material) == 12 &&
              offsetof(GpuShadeTriangle, v1) == 16 && offsetof(GpuShadeTriangle, v2) == 32 &&
              offsetof(GpuShadeTriangle, normal) == 48);
static_assert(sizeof(GpuMaterial) == 64 && offsetof(GpuMaterial, emissive) == 16 && offsetof(GpuMaterial, f0) == 32 &&
              offsetof(GpuMaterial, albedo) == 48);
static_assert(sizeof(GpuLight) == 64 && offsetof(GpuLight, type) == 12 && offsetof(GpuLight, direction) == 16 &&
              offsetof(GpuLight, range) == 28 && offsetof(GpuLight, radiance) == 32 &&
              offsetof(GpuLight, cos_outer) == 44 && offsetof(GpuLight, cos_inner) == 48);
static_assert(sizeof(GpuPath) == 16 && offsetof(GpuPath, pixel) == 12);
static_assert(sizeof(SortParams) == 32 && offsetof(SortParams, count) == 12 && offsetof(SortParams, scale) == 16);
static_assert(kSortBuckets % kSortGroupSize == 0, "the scan stage gives each lane whole buckets");
static_assert(sizeof(GpuShadowRange) == 16 && offsetof(GpuShadowRange, first) == 4 &&
              offsetof(GpuShadowRange, count) == 8);
static_assert(sizeof(GpuWaveCounters) == 16 && offsetof(GpuWaveCounters, shadow_still) == 4 &&
              offsetof(GpuWaveCounters, reflection) == 8 && offsetof(GpuWaveCounters, reflection_still) == 12);
static_assert(sizeof(CameraParams) == 80 && offsetof(CameraParams, first_row) == 64 &&
              offsetof(CameraParams, first_col) == 68 && offsetof(CameraParams, count) == 72 &&
              offsetof(CameraParams, tan_half_fov) == 12 &&
              offsetof(CameraParams, forward) == 16 && offsetof(CameraParams, aspect) == 28 &&
              offsetof(CameraParams, right) == 32 && offsetof(CameraParams, width) == 44 &&
              offsetof(CameraParams, up) == 48 && offsetof(CameraParams, height) == 60);
static_assert(sizeof(RangeParams) == 64 && offsetof(RangeParams, count) == 4 && offsetof(RangeParams, depth) == 8 &&
              offsetof(RangeParams, lights) == 12 && offsetof(RangeParams, capacity) == 16 &&
              offsetof(RangeParams, origin_scale) == 20 && offsetof(RangeParams, nodes) == 32 &&
              offsetof(RangeParams, triangles) == 40 && offsetof(RangeParams, shade_triangles) == 48);
static_assert(sizeof(uvec2) == 8);
}  // namespace canopy::gl
#undef CANOPY_GPU_STRUCT
#undef CANOPY_CONST
#endif

#endif  // CANOPY_LAYOUT_H
