#include "accel/stats.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace canopy {

double sah_cost(const Bvh& bvh, double traversal_cost, double triangle_cost) {
    if (bvh.nodes.empty()) return 0.0;
    double sum = 0.0;
    std::vector<uint32_t> stack{0};
    while (!stack.empty()) {
        const BvhNode& n = bvh.nodes[stack.back()];
        stack.pop_back();
        if (n.is_leaf()) {
            sum += triangle_cost * n.box.area() * n.count;
        } else {
            sum += traversal_cost * n.box.area();
            stack.push_back(n.first);
            stack.push_back(n.first + 1);
        }
    }
    const double root = bvh.nodes[0].box.area();
    return root > 0.0 ? sum / root : 0.0;
}

StructureStats bvh_stats(const std::string& name, const Bvh& bvh, const FlatBvh& flat, double build_ms) {
    StructureStats s;
    s.name = name;
    s.build_ms = build_ms;
    s.bytes = flat.bytes();
    s.sah_cost = sah_cost(bvh);
    std::vector<std::pair<uint32_t, int>> stack{{0, 1}};
    while (!stack.empty() && !bvh.nodes.empty()) {
        auto [i, depth] = stack.back();
        stack.pop_back();
        const BvhNode& n = bvh.nodes[i];
        ++s.nodes;
        s.max_depth = std::max(s.max_depth, depth);
        if (n.is_leaf()) {
            ++s.leaves;
            s.references += n.count;
        } else {
            stack.push_back({n.first, depth + 1});
            stack.push_back({n.first + 1, depth + 1});
        }
    }
    s.mean_leaf_tris = s.leaves ? double(s.references) / s.leaves : 0.0;
    return s;
}

StructureStats grid_stats(const std::string& name, const FlatGrid& flat, double build_ms) {
    StructureStats s;
    s.name = name;
    s.build_ms = build_ms;
    s.bytes = flat.bytes();
    const size_t cells = flat.header.cell_count;
    const uint32_t* cell_start = flat.data.data();  // cells + 1 offsets, then the refs
    s.nodes = cells;
    for (size_t c = 0; c < cells; ++c) s.leaves += cell_start[c + 1] > cell_start[c];
    s.references = flat.data.size() - (cells + 1);
    s.mean_leaf_tris = s.leaves ? double(s.references) / s.leaves : 0.0;
    return s;
}

}  // namespace canopy
