// What a structure costs and how good it is: the figures `canopy stats` prints.
#pragma once

#include <optional>
#include <cstddef>
#include <string>

namespace canopy {

struct StructureStats {
    std::string name;
    double build_ms = 0.0;
    // Each structure counts in its own work unit (StructureType::work_unit):
    // a tree its nodes and leaves, a grid its cells and non-empty cells.
    size_t nodes = 0;
    size_t leaves = 0;
    int max_depth = 0;           // a tree's longest root-to-leaf path in nodes (root alone = 1); 0 if flat
    double mean_leaf_tris = 0.0; // per leaf, or per non-empty cell
    size_t references = 0;       // triangle references (> triangles in a grid: duplicates)
    size_t bytes = 0;            // on the GPU: structure plus triangle buffers
    std::optional<double> sah_cost;  // BVHs only
    size_t zero_area = 0;        // zero-area triangles left out of the structure (build_structure)
};

}  // namespace canopy
