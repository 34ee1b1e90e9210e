// The sah structure's registration (accel/registry.h): the binned SAH BVH.
#include "accel/bvh/bvh_family.h"
#include "accel/sah/sah_builder.h"

namespace canopy {

const StructureType& sah_structure() {
    static const StructureType type = bvh_structure_type(
        {"sah", "binned SAH BVH, top-down (Wald 2007), child-bounds nodes", "#1f77b4",
         {leaf_size_knob(), traversal_cost_knob()}, [](const TriangleSoup& soup, const Params& p) {
             SahBuilder::Config config;
             config.max_leaf_size = p.integer("--leaf-size");
             config.traversal_cost = static_cast<float>(p.number("--traversal-cost"));
             return flatten_child_bounds(SahBuilder::build(soup, config), soup);
         }});
    return type;
}

}  // namespace canopy
