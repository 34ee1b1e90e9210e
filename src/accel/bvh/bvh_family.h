// What the binary BVHs (the sah and lbvh structures) share as registered
// structures: the child-bounds layout and its kernel family (shaders/bvh/),
// the CPU twin of its walk, its statistics and overlay, and the knobs both
// builders read.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "accel/bvh/flat_bvh.h"
#include "accel/structure.h"

namespace canopy {

// What a BVH structure's registration gives: its own parts. The builder
// returns the flattened tree; the family does the rest.
struct BvhStructure {
    std::string name, summary, colour;
    std::vector<Knob> knobs;
    std::function<FlatBvh(const TriangleSoup&, const Params&)> build;
};

// The StructureType of a BVH: its own parts, the family's for the rest.
StructureType bvh_structure_type(BvhStructure own);

// The knobs both BVH builders read.
Knob leaf_size_knob();
Knob traversal_cost_knob();

// A flattened BVH as a Structure: it holds `flat`, binds the node array as
// texels, and packs the kernels' stack entries where every reference fits.
Structure bvh_structure(FlatBvh flat);

}  // namespace canopy
