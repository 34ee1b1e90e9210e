// What the binary BVHs (the sah and lbvh structures) share as registered
// structures: the child-bounds layout and its kernel family (shaders/bvh/),
// the CPU twin of its walk, its statistics and overlay, and the knobs both
// builders read.
#pragma once

#include "accel/bvh/flat_bvh.h"
#include "accel/structure.h"

namespace canopy {

// A StructureType with the family's parts filled in; the structure adds its
// name, summary, knobs and build.
StructureType bvh_structure_type();

// The knobs both BVH builders read.
Knob leaf_size_knob();
Knob traversal_cost_knob();

// A flattened BVH as a Structure: it holds `flat`, binds the node array as
// texels, and packs the kernels' stack entries where every reference fits.
Structure bvh_structure(FlatBvh flat);

}  // namespace canopy
