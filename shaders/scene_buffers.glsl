// The buffers that grow with the scene. The trace kernels read them through
// NODE_WORD(i) (CANOPY_TRACE_BVH: the GpuBvhNode array as 16-byte words, four
// per node in its field order), GRID_WORD(i) (CANOPY_TRACE_GRID: the grid's
// uint data) and TRIANGLE_WORD(i) (GpuTriangle, three 16-byte words per
// triangle); the shade kernel (CANOPY_SHADE) reads SHADE_TRIANGLE_WORD(i)
// (GpuShadeTriangle, four words per triangle). Included after the push
// constant block `range`.
//
// Plain variant: the BVH nodes and both kernels' triangles are uniform texel
// buffers of RGBA32UI texels, read by texelFetch; the grid's data is a
// storage buffer. On lavapipe a storage-buffer load
// is a loop over the SIMD lanes with a branch per lane and per component
// (llvmpipe's emit_load_mem), a texel fetch a gather whose cost hardly
// depends on the components: 16-byte words are cheaper as texels (dragon,
// SAH: +22-35% on every ray kind), single words (the grid's offsets and refs)
// as storage (measured: R32UI texels cost the grid 10-30% on random rays).
// GPUs have read scene data through the texture path since Aila and Laine
// (2009).
// CANOPY_BY_ADDRESS variant, for buffers beyond maxTexelBufferElements or
// maxStorageBufferRange: buffer references at RangeParams' device addresses
// (layout.h says when each is used). The macros give both the same names, so
// the code that reads them is one.
#ifdef CANOPY_BY_ADDRESS
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer Words { uvec4 w[]; };
layout(buffer_reference, std430, buffer_reference_align = 4) readonly buffer Uints { uint u[]; };
#if defined(CANOPY_TRACE_BVH) || defined(CANOPY_TRACE_GRID)
#define NODE_WORD(i) Words(range.nodes).w[i]
#define GRID_WORD(i) Uints(range.nodes).u[i]
#define TRIANGLE_WORD(i) Words(range.triangles).w[i]
#endif
#ifdef CANOPY_SHADE
#define SHADE_TRIANGLE_WORD(i) Words(range.shade_triangles).w[i]
#endif
#else
#if defined(CANOPY_TRACE_BVH) || defined(CANOPY_TRACE_GRID)
#ifdef CANOPY_TRACE_BVH
layout(set = 0, binding = kTraceBindingNodes) uniform usamplerBuffer node_texels;
#define NODE_WORD(i) texelFetch(node_texels, int(i))
#else
layout(std430, set = 0, binding = kTraceBindingNodes) readonly buffer GridData { uint grid_data[]; };
#define GRID_WORD(i) grid_data[i]
#endif
layout(set = 0, binding = kTraceBindingTriangles) uniform usamplerBuffer triangle_texels;
#define TRIANGLE_WORD(i) texelFetch(triangle_texels, int(i))
#endif
#ifdef CANOPY_SHADE
layout(set = 0, binding = kShadeBindingTriangles) uniform usamplerBuffer shade_triangle_texels;
#define SHADE_TRIANGLE_WORD(i) texelFetch(shade_triangle_texels, int(i))
#endif
#endif
