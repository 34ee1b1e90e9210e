// The kd-tree as a structure (accel/registry.h): its type, and the pieces
// its registration is made of, for its own tests.
#pragma once

#include <string>
#include <vector>

#include "accel/kdtree/kd_builder.h"
#include "accel/registry.h"
#include "accel/stats.h"

namespace canopy {

struct Structure;

const StructureType& kdtree_structure();

// The builder's configuration from the kd-tree's knobs.
KdBuilder::Config kd_config(const Params& p);
// The tree flattened for the kd kernel family (shaders/kd/kd_layout.h).
Structure kd_structure(KdTree tree);
// The tree a kd structure holds.
const KdTree& kd_tree(const Structure& s);
StructureStats kd_stats(const std::string& name, const KdTree& tree);
// The cells of the leaves that hold triangles, at most `limit`.
std::vector<Aabb> kd_leaf_cells(const KdTree& tree, size_t limit, size_t* left_out);

}  // namespace canopy
