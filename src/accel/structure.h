// The front door to every structure: which one (an enum), how each builder is
// configured, and the built, flattened result every tracer takes.
#pragma once

#include <string>
#include <variant>

#include "accel/bvh/flat_bvh.h"
#include "accel/grid/grid_builder.h"
#include "accel/lbvh/lbvh_builder.h"
#include "accel/sah/sah_builder.h"
#include "accel/stats.h"

namespace canopy {

// Embree is not ours to build, but it answers the same question, so it sits in
// the same list; build_structure() refuses it.
enum class Accel { Sah, Lbvh, Grid, Embree };

const char* accel_name(Accel a);
// "sah", "lbvh", "grid", "embree" (any case); throws std::invalid_argument.
Accel parse_accel(const std::string& name);

struct BuildOptions {
    SahBuilder::Config sah;
    LbvhBuilder::Config lbvh;
    GridBuilder::Config grid;
};

// A structure ready for the trace kernels: a child-bounds BVH (SAH or LBVH) or
// a grid, plus its statistics. stats.build_ms covers the build and the
// flattening, everything from the triangle soup to the GPU layout.
struct Structure {
    Accel accel = Accel::Sah;
    std::variant<FlatBvh, FlatGrid> flat;
    StructureStats stats;

    const FlatBvh* bvh() const { return std::get_if<FlatBvh>(&flat); }
    const FlatGrid* grid() const { return std::get_if<FlatGrid>(&flat); }
};

// Zero-area triangles (collinear or repeated vertices) are left out: no ray
// can hit one, though a float triangle test can (structure.cpp).
Structure build_structure(const TriangleSoup& soup, Accel accel, const BuildOptions& options = {});

// The CPU reference traversal of whichever structure it is.
Hit trace_cpu(const Structure& s, const Ray& ray, Query query = Query::Closest, TraversalCounts* counts = nullptr,
              const Accuracy& accuracy = {});

}  // namespace canopy
