// Embree as the quality and speed reference of `canopy stats`: its scene build
// at each quality, and its own binary BVH (rtcBuildBVH, branching factor 2),
// whose SAH cost is the bar our builders are held to.
#pragma once

#include <embree3/rtcore.h>

#include "accel/stats.h"
#include "scene/triangle_soup.h"

namespace canopy {

// Builds an Embree scene at `quality` (as EmbreeTracer does) and reports the
// time of rtcCommitScene, the build itself.
StructureStats embree_scene_stats(const TriangleSoup& soup, RTCBuildQuality quality, const char* name);

// rtcBuildBVH with branching factor 2 and the same leaf size and SAH costs our
// builders use; nodes, leaves, depth and SAH cost are measured on the tree it
// returns. bytes is 0: Embree's own layout is not ours to count.
StructureStats embree_bvh2_stats(const TriangleSoup& soup, RTCBuildQuality quality, int max_leaf_size);

}  // namespace canopy
