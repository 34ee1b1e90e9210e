// The buffers that grow with the scene, as the includer's arrays
// `node_words` (the BVH's GpuBvhNode array read as uvec4 words, four per
// node in its field order: see traverse_bvh.glsl), `grid` and `grid_data`,
// `triangles` (CANOPY_TRACE_BVH / CANOPY_TRACE_GRID)
// or `shade_tris` (CANOPY_SHADE). Plain variant: descriptors. CANOPY_BY_ADDRESS
// variant: buffer references at RangeParams' device addresses (layout.h says
// when each is used); #defines give them the same names, so the code that
// reads them is one. Included after the push constant block `range`.
#ifdef CANOPY_BY_ADDRESS
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer GridArray { GpuGridHeader header; uint data[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer TriangleArray { GpuTriangle triangle[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer ShadeTriangleArray { GpuShadeTriangle triangle[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer NodeWords { uvec4 w[]; };
#if defined(CANOPY_TRACE_BVH)
#define node_words NodeWords(range.nodes).w
#elif defined(CANOPY_TRACE_GRID)
#define grid GridArray(range.nodes).header
#define grid_data GridArray(range.nodes).data
#endif
#if defined(CANOPY_TRACE_BVH) || defined(CANOPY_TRACE_GRID)
#define triangles TriangleArray(range.triangles).triangle
#endif
#ifdef CANOPY_SHADE
#define shade_tris ShadeTriangleArray(range.shade_triangles).triangle
#endif
#else
#if defined(CANOPY_TRACE_BVH)
layout(std430, set = 0, binding = kTraceBindingNodes) readonly buffer Nodes { uvec4 node_words[]; };
#elif defined(CANOPY_TRACE_GRID)
layout(std430, set = 0, binding = kTraceBindingNodes) readonly buffer GridBuffer { GpuGridHeader grid; uint grid_data[]; };
#endif
#if defined(CANOPY_TRACE_BVH) || defined(CANOPY_TRACE_GRID)
layout(std430, set = 0, binding = kTraceBindingTriangles) readonly buffer Triangles { GpuTriangle triangles[]; };
#endif
#ifdef CANOPY_SHADE
layout(std430, set = 0, binding = kShadeBindingTriangles) readonly buffer ShadeTriangles { GpuShadeTriangle shade_tris[]; };
#endif
#endif
