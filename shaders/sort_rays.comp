#version 450
#extension GL_GOOGLE_include_directive : require
// The order in which the trace kernel's lanes take a reflection wave's rays
// (kSpecRayOrder), by a coarse key, the direction's octant, then the Morton
// code of the origin's cell (layout.h, SortParams): a counting sort of the
// rays' indices in three dispatches, one per stage (kSpecSortStage). The rays
// a SIMD packet of lanes traces then start near one another and go the same
// way, so its lanes walk similar paths. Nothing moves but the order: every
// hit is written at its ray's index, so the pixels are the same.
#include "layout.h"

layout(local_size_x = kSortGroupSize) in;
layout(constant_id = kSpecSortStage) const uint kStage = kSortStageKeys;

// Rays as two 16-byte words (GpuRay).
layout(set = 0, binding = kSortBindingRays) uniform usamplerBuffer ray_texels;
layout(std430, set = 0, binding = kSortBindingKeys) writeonly buffer Keys { uvec2 keys[]; };
layout(set = 0, binding = kSortBindingKeyTexels) uniform usamplerBuffer key_texels;  // two rays' keys a texel
layout(std430, set = 0, binding = kSortBindingBuckets) buffer Buckets { uint buckets[]; };
layout(std430, set = 0, binding = kSortBindingOrder) writeonly buffer Order { uint order[]; };
layout(push_constant) uniform Push { SortParams p; };

const uint kCells = 1u << kSortCellBits;

// The low kSortCellBits bits of x spread to every third bit.
uint spread3(uint x) {
    uint r = 0u;
    for (uint b = 0u; b < kSortCellBits; ++b) r |= ((x >> b) & 1u) << (3u * b);
    return r;
}

uint sort_key(vec3 o, vec3 d) {
    uvec3 c;
    for (int a = 0; a < 3; ++a) {
        float f = (o[a] - p.lo[a]) * p.scale[a];
        // NaN and below the box: cell 0; above it: the last cell.
        c[a] = f >= 0.0 ? uint(min(f, float(kCells - 1u))) : 0u;
    }
    uint octant = (d.x > 0.0 ? 4u : 0u) | (d.y > 0.0 ? 2u : 0u) | (d.z > 0.0 ? 1u : 0u);
    return octant << (3u * kSortCellBits) | spread3(c.x) | spread3(c.y) << 1u | spread3(c.z) << 2u;
}

shared uint group_sums[kSortGroupSize];

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (kStage == kSortStageKeys) {
        if (i >= p.count) return;
        uint key = sort_key(uintBitsToFloat(texelFetch(ray_texels, int(2u * i)).xyz),
                            uintBitsToFloat(texelFetch(ray_texels, int(2u * i + 1u)).xyz));
        keys[i] = uvec2(key, atomicAdd(buckets[key], 1u));
    } else if (kStage == kSortStageScan) {
        // One workgroup: each lane sums its run of buckets, lane 0 scans the
        // lanes' sums, then each lane turns its run's counts into first slots.
        const uint run = kSortBuckets / kSortGroupSize;
        uint lane = gl_LocalInvocationID.x, first = lane * run, sum = 0u;
        for (uint b = 0u; b < run; ++b) sum += buckets[first + b];
        group_sums[lane] = sum;
        barrier();
        if (lane == 0u) {
            uint total = 0u;
            for (uint l = 0u; l < kSortGroupSize; ++l) {
                uint s = group_sums[l];
                group_sums[l] = total;
                total += s;
            }
        }
        barrier();
        uint slot = group_sums[lane];
        for (uint b = 0u; b < run; ++b) {
            uint n = buckets[first + b];
            buckets[first + b] = slot;
            slot += n;
        }
    } else {
        if (i >= p.count) return;
        uvec4 pair = texelFetch(key_texels, int(i >> 1u));
        uvec2 k = (i & 1u) == 0u ? pair.xy : pair.zw;
        order[buckets[k.x] + k.y] = i;
    }
}
