// The grid structure's registration (accel/registry.h): the uniform grid.
#include <cstring>

#include "accel/grid/grid_builder.h"
#include "accel/grid/grid_overlay.h"
#include "accel/grid/grid_stats.h"
#include "accel/structure.h"

namespace canopy {
namespace {

GridBuilder::Config config_of(const Params& p) {
    GridBuilder::Config config;
    config.density = static_cast<float>(p.number("--grid-density"));
    return config;
}

}  // namespace

const StructureType& grid_structure() {
    static const StructureType type = [] {
        StructureType t;
        t.name = "grid";
        t.colour = "#ff7f0e";
        t.summary = "uniform grid, every cell listing the triangles that overlap it, walked by 3D-DDA (Amanatides and Woo 1987)";
        t.family = "grid";
        t.work_unit = "cells";
        // Its reflection waves sorted on the device: faster on 5 of 6 scenes
        // measured, equal on the sixth (docs/tuning.md).
        t.traits.sorted_reflections = true;
        t.knobs = {Knob{"--grid-density", "Grid cells along the longest axis = density * N^(1/3) for N triangles",
                        3.0, 0.01, 100.0, false}};
        t.build = [](const TriangleSoup& soup, const Params& p) {
            Structure s;
            const FlatGrid& f = s.hold(flatten_grid(GridBuilder::build(soup, config_of(p)), soup));
            s.gpu.data = std::as_bytes(std::span(f.data.data(), f.data.size()));
            s.gpu.texels = false;  // single words: a storage buffer (shaders/scene_buffers.glsl)
            s.gpu.triangles = std::span(f.triangles.data(), f.triangles.size());
            std::memcpy(&s.gpu.header, &f.header, sizeof f.header);
            return s;
        };
        t.gpu_bytes = [](const TriangleSoup& soup, const Params& p) {
            // The cell offsets, and one reference per triangle at least.
            const Grid shape = GridBuilder::shape(soup, config_of(p));
            return uint64_t(shape.cell_count() + 1 + soup.size()) * sizeof(uint32_t);
        };
        t.stats = [](const Structure& s, const Params&) { return grid_stats(s.name(), *s.get<FlatGrid>(), 0.0); };
        t.trace_cpu = [](const Structure& s, const Ray& ray, Query query, TraversalCounts* counts,
                         const Accuracy& accuracy) { return trace_cpu(*s.get<FlatGrid>(), ray, query, counts, accuracy); };
        t.overlay_levels = [](const Structure&) { return 1; };
        t.overlay_boxes = [](const Structure& s, int, size_t limit, size_t* left_out) {
            return grid_cells(*s.get<FlatGrid>(), limit, left_out);
        };
        return t;
    }();
    return type;
}

}  // namespace canopy
