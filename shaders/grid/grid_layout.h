// The uniform grid's layout (src/accel/grid/), included by layout.h inside
// its namespace, after its macros and common structs.

// The grid's header, which the trace kernel takes in the push constants'
// structure block (TraceParams::header, read word by word by
// traverse_grid.glsl in this field order). The structure buffer holds
// `cell_count + 1` uint offsets (cell c lists refs [offset[c], offset[c+1])),
// then the triangle ids those ranges index ("refs"), read from a storage
// buffer. Cells are numbered x fastest: c = x + res_x * (y + res_y * z). The
// triangle buffer holds the triangles in id order.
CANOPY_GPU_STRUCT(GpuGridHeader) {
    vec3 lo;        uint res_x;
    vec3 hi;        uint res_y;
    vec3 cell_size; uint res_z;
    vec3 inv_cell;  uint cell_count;
};

#ifdef __cplusplus
static_assert(sizeof(GpuGridHeader) == sizeof(StructureHeader) && offsetof(GpuGridHeader, res_x) == 12 &&
              offsetof(GpuGridHeader, hi) == 16 && offsetof(GpuGridHeader, res_y) == 28 &&
              offsetof(GpuGridHeader, cell_size) == 32 && offsetof(GpuGridHeader, res_z) == 44 &&
              offsetof(GpuGridHeader, inv_cell) == 48 && offsetof(GpuGridHeader, cell_count) == 60);
#endif
