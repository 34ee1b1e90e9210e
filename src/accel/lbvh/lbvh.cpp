// The lbvh structure's registration (accel/registry.h): the Karras LBVH.
#include "accel/bvh/bvh_family.h"
#include "accel/lbvh/lbvh_builder.h"

namespace canopy {

const StructureType& lbvh_structure() {
    static const StructureType type = [] {
        StructureType t = bvh_structure_type();
        t.name = "lbvh";
        t.summary = "linear BVH from Morton codes, bottom-up (Karras 2012), optionally with an SAH-built top";
        t.knobs = {leaf_size_knob(), traversal_cost_knob(),
                   Knob{"--lbvh-sah-top",
                        "LBVH: rebuild the levels above the Morton subtrees of at most N triangles by binned SAH over "
                        "their boxes (HLBVH-style; 0: off)",
                        0, 0, 1 << 20, true}};
        t.build = [](const TriangleSoup& soup, const Params& p) {
            LbvhBuilder::Config config;
            config.max_leaf_size = p.integer("--leaf-size");
            config.traversal_cost = static_cast<float>(p.number("--traversal-cost"));
            config.sah_top_cluster = p.integer("--lbvh-sah-top");
            return bvh_structure(LbvhBuilder::build_flat(soup, config));  // no canonical tree in between
        };
        return t;
    }();
    return type;
}

}  // namespace canopy
