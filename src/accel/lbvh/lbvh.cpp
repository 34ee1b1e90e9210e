// The lbvh structure's registration (accel/registry.h): the Karras LBVH,
// emitted in the GPU layout directly, with no canonical tree in between.
#include "accel/bvh/bvh_family.h"
#include "accel/lbvh/lbvh_builder.h"

namespace canopy {
namespace {

LbvhBuilder::Config config_from(const Params& p) {
    LbvhBuilder::Config c;
    c.max_leaf_size = p.integer("--leaf-size");
    c.traversal_cost = static_cast<float>(p.number("--traversal-cost"));
    c.sah_top_cluster = p.integer("--lbvh-sah-top");
    return c;
}

}  // namespace

const StructureType& lbvh_structure() {
    static const Knob sah_top{"--lbvh-sah-top",
                              "LBVH: rebuild the levels above the Morton subtrees of at most N triangles by binned SAH "
                              "over their boxes (HLBVH-style; 0: off)",
                              0, 0, 1 << 20, true};
    static const StructureType type = bvh_structure_type(
        {"lbvh", "linear BVH from Morton codes, bottom-up (Karras 2012), optionally with an SAH-built top", "#2ca02c",
         {leaf_size_knob(), traversal_cost_knob(), sah_top},
         [](const TriangleSoup& soup, const Params& p) { return LbvhBuilder::build_flat(soup, config_from(p)); }});
    return type;
}

}  // namespace canopy
