// The kd-tree's layout (src/accel/kdtree/), included by layout.h inside its
// namespace, after its macros and common structs.

// The kd-tree's header, which the trace kernel takes in the push constants'
// structure block (TraceParams::header, read word by word by traverse_kd.glsl
// in this field order). The structure buffer holds the nodes, two uints each
// in depth-first order (KdTree in src/accel/kdtree/kd_builder.h: interior, the
// split position's bits and (above child << 2) | axis; leaf, its first
// reference and (count << 2) | 3), then from word `ref_base` on the triangle
// ids the leaves list, read from a storage buffer. The triangle buffer holds
// the triangles in id order.
CANOPY_GPU_STRUCT(GpuKdHeader) {
    vec3 lo; uint node_count;
    vec3 hi; uint ref_base;
    uvec4 pad0;
    uvec4 pad1;
};

#ifdef __cplusplus
static_assert(sizeof(GpuKdHeader) == sizeof(StructureHeader) && offsetof(GpuKdHeader, node_count) == 12 &&
              offsetof(GpuKdHeader, hi) == 16 && offsetof(GpuKdHeader, ref_base) == 28);
#endif
