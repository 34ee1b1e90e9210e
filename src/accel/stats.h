// What a structure costs and how good it is: the figures `canopy stats` prints.
#pragma once

#include <optional>
#include <string>

#include "accel/bvh/bvh.h"
#include "accel/bvh/flat_bvh.h"
#include "accel/grid/grid_builder.h"

namespace canopy {

struct StructureStats {
    std::string name;
    double build_ms = 0.0;
    size_t nodes = 0;            // BVH: nodes of the canonical binary tree; grid: cells
    size_t leaves = 0;           // BVH: leaves; grid: non-empty cells
    int max_depth = 0;           // BVH: longest root-to-leaf path in nodes (root alone = 1); grid: 0
    double mean_leaf_tris = 0.0; // per leaf, or per non-empty cell
    size_t references = 0;       // triangle references (> triangles in a grid: duplicates)
    size_t bytes = 0;            // on the GPU: structure plus triangle buffers
    std::optional<double> sah_cost;  // BVHs only
    size_t zero_area = 0;        // zero-area triangles left out of the structure (build_structure)
};

// SAH cost of a binary BVH: (C_trav * sum of interior areas + C_tri * sum of
// leaf area * triangles) / root area; with C_trav = C_tri = 1 by default.
double sah_cost(const Bvh& bvh, double traversal_cost = 1.0, double triangle_cost = 1.0);

// A BVH's figures read from its GPU layout, which holds the whole tree (so a
// builder that emits that layout directly needs no canonical tree for them):
// nodes and leaves of the binary tree, depth, references, bytes, SAH cost.
StructureStats bvh_stats(const std::string& name, const FlatBvh& flat, double build_ms, double traversal_cost = 1.0,
                         double triangle_cost = 1.0);
StructureStats grid_stats(const std::string& name, const FlatGrid& flat, double build_ms);

}  // namespace canopy
