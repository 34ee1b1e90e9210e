#include "accel/grid/grid_stats.h"

namespace canopy {

StructureStats grid_stats(const std::string& name, const FlatGrid& flat, double build_ms) {
    StructureStats s;
    s.name = name;
    s.build_ms = build_ms;
    s.bytes = flat.bytes();
    const size_t cells = flat.header.cell_count;
    const uint32_t* cell_start = flat.data.data();  // cells + 1 offsets, then the refs
    s.nodes = cells;
    for (size_t c = 0; c < cells; ++c) s.leaves += cell_start[c + 1] > cell_start[c];
    s.references = flat.data.size() - (cells + 1);
    s.mean_leaf_tris = s.leaves ? double(s.references) / s.leaves : 0.0;
    return s;
}

}  // namespace canopy
