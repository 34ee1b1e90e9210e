// The triangles, which grow with the scene. The trace kernels read them
// through TRIANGLE_WORD(i) (GpuTriangle, three 16-byte words per triangle);
// the shade kernel (CANOPY_SHADE) reads SHADE_TRIANGLE_WORD(i)
// (GpuShadeTriangle, four words per triangle). Included after the push
// constant block `range`. The structure's own buffer (kTraceBindingNodes) is
// declared by its traversal (shaders/<family>/traverse_<family>.glsl), as
// texels where its words are 16 bytes (the BVH's nodes), as a storage buffer
// where they are single uints (the grid's offsets and refs), for the reasons
// below; by address, it is Words(range.nodes) or Uints(range.nodes).
//
// Plain variant: the triangles are uniform texel buffers of RGBA32UI texels,
// read by texelFetch. On lavapipe a storage-buffer load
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
#ifdef CANOPY_SHADE
#define SHADE_TRIANGLE_WORD(i) Words(range.shade_triangles).w[i]
#else
#define TRIANGLE_WORD(i) Words(range.triangles).w[i]
#endif
#else
#ifdef CANOPY_SHADE
layout(set = 0, binding = kShadeBindingTriangles) uniform usamplerBuffer shade_triangle_texels;
#define SHADE_TRIANGLE_WORD(i) texelFetch(shade_triangle_texels, int(i))
#else
layout(set = 0, binding = kTraceBindingTriangles) uniform usamplerBuffer triangle_texels;
#define TRIANGLE_WORD(i) texelFetch(triangle_texels, int(i))
#endif
#endif
