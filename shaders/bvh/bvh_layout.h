// The BVH family's layout (the sah and lbvh structures), included by
// layout.h inside its namespace, after its macros and common structs.

// Binary BVH node in the child-bounds layout of Aila and Laine (2009), 64 bytes.
// Chosen over pbrt's 32-byte own-box node because one fetch gives both
// children's boxes, so the kernel orders them by real entry distance and never
// visits (or pushes) a child whose box the ray misses; as only interior nodes
// are stored, the total size is the same as the 32-byte layout.
// A child with count == 0 is an interior node (index into the node array); with
// count > 0 it is a leaf of `count` triangles starting at `index` in the
// triangle array (kTraceBindingTriangles). The node array is the structure
// buffer, read as texels; the header block is unused.
// traverse_bvh.glsl reads a node as four uvec4 words in this field order (the
// static_assert below holds it).
CANOPY_GPU_STRUCT(GpuBvhNode) {
    vec3 left_lo;  uint left_index;
    vec3 left_hi;  uint left_count;
    vec3 right_lo; uint right_index;
    vec3 right_hi; uint right_count;
};

#ifdef __cplusplus
static_assert(sizeof(GpuBvhNode) == 64 && offsetof(GpuBvhNode, left_index) == 12 &&
              offsetof(GpuBvhNode, left_hi) == 16 && offsetof(GpuBvhNode, left_count) == 28 &&
              offsetof(GpuBvhNode, right_lo) == 32 && offsetof(GpuBvhNode, right_index) == 44 &&
              offsetof(GpuBvhNode, right_hi) == 48 && offsetof(GpuBvhNode, right_count) == 60);
#endif
