// The sah structure's registration (accel/registry.h): the binned SAH BVH.
#include "accel/bvh/bvh_family.h"
#include "accel/sah/sah_builder.h"

namespace canopy {

const StructureType& sah_structure() {
    static const StructureType type = [] {
        StructureType t = bvh_structure_type();
        t.name = "sah";
        t.summary = "binned SAH BVH, top-down (Wald 2007), child-bounds nodes";
        t.knobs = {leaf_size_knob(), traversal_cost_knob()};
        t.build = [](const TriangleSoup& soup, const Params& p) {
            SahBuilder::Config config;
            config.max_leaf_size = p.integer("--leaf-size");
            config.traversal_cost = static_cast<float>(p.number("--traversal-cost"));
            return bvh_structure(flatten_child_bounds(SahBuilder::build(soup, config), soup));
        };
        return t;
    }();
    return type;
}

}  // namespace canopy
