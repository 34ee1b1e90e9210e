#version 450
#extension GL_GOOGLE_include_directive : require
#ifdef CANOPY_SPECULATIVE
#extension GL_KHR_shader_subgroup_vote : require
#endif
#ifdef CANOPY_BY_ADDRESS
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#endif
// Trace kernel over the child-bounds BVH (traverse_bvh.glsl); the kernel itself,
// shared with trace_grid.comp, is trace_kernel.glsl.
#define CANOPY_TRACE_BVH
#include "trace_kernel.glsl"
