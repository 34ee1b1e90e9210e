// The LBVH's SAH-built top, HLBVH-style (J. Pantaleoni and D. Luebke, "HLBVH:
// Hierarchical LBVH Construction for Real-Time Ray Tracing of Dynamic
// Geometry", HPG 2010; K. Garanzha, J. Pantaleoni and D. McAllister,
// "Simpler and Faster HLBVH with Work Queues", HPG 2011): the levels of the
// Karras tree above its small subtrees rebuilt by binned SAH over the
// subtrees' boxes, where the Morton splits are poorest.
#pragma once

#include <cstdint>

#include "accel/bvh/bvh.h"
#include "accel/bvh/flat_bvh.h"
#include "accel/lbvh/karras_tree.h"

namespace canopy::lbvh {

// Config::sah_top_cluster (> 0): emits the tree with its top rebuilt into
// `bvh` and/or `flat`'s nodes, moving `ids` and `sorted_triangles` (the
// sorted order, the tree's) to the new leaf order, and sets `depth`; or
// returns false, having written nothing, where the Morton top stays.
bool emit_with_sah_top(KarrasTree& tree, const LbvhBuilder::Config& config, LargeVector<uint32_t>& ids,
                       LargeVector<gl::GpuTriangle>& sorted_triangles, Bvh* bvh, FlatBvh* flat, int& depth);

}  // namespace canopy::lbvh
