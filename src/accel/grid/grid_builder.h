// Uniform grid: the scene box cut into res_x * res_y * res_z equal cells, each
// listing every triangle that really overlaps it (the exact triangle-box test
// of Akenine-Moeller 2001), in a compact layout: cell offsets plus one list of
// triangle ids. Traced by 3D-DDA (Amanatides and Woo 1987).
#pragma once

#include "accel/accuracy.h"
#include "accel/large_alloc.h"

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "accel/ray.h"
#include "layout.h"
#include "scene/triangle_soup.h"

namespace canopy {

struct Grid {
    Aabb bounds;                       // the scene's box (cells tile it exactly)
    glm::ivec3 res{1, 1, 1};           // cells per axis
    // Storage from accel/large_alloc.h (huge pages, resize() does not zero).
    LargeVector<uint32_t> cell_start;  // cell_count() + 1 offsets into refs; x fastest
    LargeVector<uint32_t> refs;        // triangle ids, grouped by cell, ascending within a cell

    size_t cell_count() const { return size_t(res.x) * res.y * res.z; }
    size_t cell_index(int x, int y, int z) const { return size_t(x) + size_t(res.x) * (size_t(y) + size_t(res.y) * z); }
    Aabb cell_bounds(int x, int y, int z) const;
};

class GridBuilder {
public:
    struct Config {
        // Cells along the longest axis = density * N^(1/3) (pbrt-v2 uses 3); the
        // other axes get cells of the same size. `--grid-density` sets it.
        float density = 3.0f;
        int max_resolution = 512;         // per axis
        size_t max_cells = size_t(1) << 24;  // all axes shrink together until the grid fits
    };

    static Grid build(const TriangleSoup& soup, const Config& config);
    // The grid's bounds and resolution alone, no cell filled: what build
    // starts from (one pass over the vertices).
    static Grid shape(const TriangleSoup& soup, const Config& config);
    static Grid build(const TriangleSoup& soup) { return build(soup, Config{}); }
};

// Separating-axis triangle/box overlap test of T. Akenine-Moeller, "Fast 3D
// Triangle-Box Overlap Testing", JGT 6(1), 2001. Touching counts as overlap.
bool triangle_overlaps_box(const Triangle& t, const Aabb& box);

// The grid as the trace kernel reads it (layout.h: GpuGridHeader).
struct FlatGrid {
    gl::GpuGridHeader header{};
    LargeVector<uint32_t> data;              // cell_count + 1 offsets, then refs
    LargeVector<gl::GpuTriangle> triangles;  // id order
    size_t bytes() const {
        return sizeof(header) + data.size() * sizeof(uint32_t) + triangles.size() * sizeof(gl::GpuTriangle);
    }
};

FlatGrid flatten_grid(const Grid& grid, const TriangleSoup& soup);
// The same, taking the grid's storage instead of copying it: GridBuilder
// reserves cell_start for the refs too, so they are appended in place and
// the offsets, the larger part, are not copied at all.
FlatGrid flatten_grid(Grid&& grid, const TriangleSoup& soup);

// 3D-DDA closest (or any) hit over the flattened grid: the algorithm of
// shaders/traverse_grid.glsl, operation by operation.
Hit trace_cpu(const FlatGrid& grid, const Ray& ray, Query query = Query::Closest, TraversalCounts* counts = nullptr,
              const Accuracy& accuracy = {});

}  // namespace canopy
