// A BVH's figures for `canopy stats`: its SAH cost, and everything read from its GPU layout.
#pragma once

#include <string>

#include "accel/bvh/bvh.h"
#include "accel/bvh/flat_bvh.h"
#include "accel/stats.h"

namespace canopy {

// SAH cost of a binary BVH: (C_trav * sum of interior areas + C_tri * sum of
// leaf area * triangles) / root area; with C_trav = C_tri = 1 by default.
double sah_cost(const Bvh& bvh, double traversal_cost = 1.0, double triangle_cost = 1.0);

// A BVH's figures read from its GPU layout, which holds the whole tree (so a
// builder that emits that layout directly needs no canonical tree for them):
// nodes and leaves of the binary tree, depth, references, bytes, SAH cost.
StructureStats bvh_stats(const std::string& name, const FlatBvh& flat, double build_ms, double traversal_cost = 1.0,
                         double triangle_cost = 1.0);
}  // namespace canopy
