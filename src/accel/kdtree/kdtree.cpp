// The kd-tree structure's type (accel/registry.h): build, flattening for the
// kd kernel family (shaders/kd/), statistics, CPU walk and overlay cells.
#include "accel/kdtree/kdtree.h"

#include <cstring>

#include "accel/structure.h"

namespace canopy {
namespace {

// The tree as the kernels read it: its nodes then its references in one
// buffer of uints, beside the tree itself for the CPU walk.
struct FlatKd {
    KdTree tree;
    gl::GpuKdHeader header{};
    std::vector<uint32_t> words;
};

// Every node with its cell, walked from the root, each node before its
// children, the below child first.
template <class Visit>
void for_each_node(const KdTree& tree, Visit visit) {
    struct Item {
        uint32_t node;
        Aabb cell;
    };
    if (tree.nodes.empty()) return;
    std::vector<Item> todo{{0, tree.bounds}};
    while (!todo.empty()) {
        const Item it = todo.back();
        todo.pop_back();
        visit(it.node, it.cell);
        if (tree.is_leaf(it.node)) continue;
        const int a = int(tree.axis(it.node));
        Aabb lo = it.cell, hi = it.cell;
        lo.hi[a] = hi.lo[a] = tree.split(it.node);
        todo.push_back({tree.above(it.node), hi});
        todo.push_back({it.node + 1, lo});
    }
}

}  // namespace

KdBuilder::Config kd_config(const Params& p) {
    KdBuilder::Config c;
    c.split = p.integer("--kd-split") == 1 ? KdBuilder::Split::Median : KdBuilder::Split::Sah;
    c.max_depth = p.integer("--kd-max-depth");
    c.leaf_size = p.integer("--kd-leaf-size");
    c.intersect_cost = float(p.number("--kd-intersect-cost"));
    c.empty_bonus = float(p.number("--kd-empty-bonus"));
    return c;
}

Structure kd_structure(KdTree tree) {
    Structure s;
    FlatKd flat;
    flat.tree = std::move(tree);
    const KdTree& t = flat.tree;
    flat.words.reserve(t.nodes.size() + t.refs.size());
    flat.words.insert(flat.words.end(), t.nodes.begin(), t.nodes.end());
    flat.words.insert(flat.words.end(), t.refs.begin(), t.refs.end());
    flat.header.lo = to_gl(t.bounds.lo);
    flat.header.hi = to_gl(t.bounds.hi);
    flat.header.node_count = uint32_t(t.node_count());
    flat.header.ref_base = uint32_t(t.nodes.size());
    const FlatKd& f = s.hold(std::move(flat));
    s.gpu.data = std::as_bytes(std::span(f.words.data(), f.words.size()));
    s.gpu.texels = false;  // single words: a storage buffer (shaders/scene_buffers.glsl)
    s.gpu.triangles = std::span(f.tree.triangles.data(), f.tree.triangles.size());
    std::memcpy(&s.gpu.header, &f.header, sizeof f.header);
    return s;
}

const KdTree& kd_tree(const Structure& s) { return s.get<FlatKd>()->tree; }

StructureStats kd_stats(const std::string& name, const KdTree& tree) {
    StructureStats s;
    s.name = name;
    s.nodes = tree.node_count();
    s.references = tree.refs.size();
    s.max_depth = tree.nodes.empty() ? 0 : tree.depth + 1;
    s.bytes = sizeof(gl::GpuKdHeader) + (tree.nodes.size() + tree.refs.size()) * sizeof(uint32_t) +
              tree.triangles.size() * sizeof(gl::GpuTriangle);
    // The SAH cost with both costs 1, as the BVHs' is counted: each cell's
    // area over the root's, once per interior node and once per triangle a
    // leaf tests.
    const double root = tree.bounds.area();
    double leaf_cost = 0.0, interior_cost = 0.0;
    size_t non_empty = 0;
    for_each_node(tree, [&](uint32_t n, const Aabb& cell) {
        const double area = root > 0.0 ? double(cell.area()) / root : 0.0;
        if (!tree.is_leaf(n)) {
            interior_cost += area;
            return;
        }
        ++s.leaves;
        non_empty += tree.ref_count(n) > 0;
        leaf_cost += area * double(tree.ref_count(n));
    });
    const double cost = leaf_cost + interior_cost;
    s.sah_cost = cost;
    s.mean_leaf_tris = non_empty ? double(s.references) / double(non_empty) : 0.0;
    return s;
}

std::vector<Aabb> kd_leaf_cells(const KdTree& tree, size_t limit, size_t* left_out) {
    std::vector<Aabb> cells;
    size_t left = 0;
    for_each_node(tree, [&](uint32_t n, const Aabb& cell) {
        if (!tree.is_leaf(n) || tree.ref_count(n) == 0) return;
        if (cells.size() < limit) cells.push_back(cell);
        else ++left;
    });
    if (left_out) *left_out = left;
    return cells;
}

const StructureType& kdtree_structure() {
    static const StructureType type = [] {
        StructureType t;
        t.name = "kdtree";
        t.colour = "#2ca02c";
        t.summary = "kd-tree, SAH over perfect splits (Wald and Havran 2006, pbrt-v3's costs), walked front to back";
        t.family = "kd";
        t.work_unit = "nodes";
        t.traits.still_ray_code = true;
        t.knobs = {
            choice_knob("--kd-split",
                        "kd-tree split: the surface area heuristic over perfect splits, or the lecture's median "
                        "split (the median triangle along the cell's longest axis)",
                        {"sah", "median"}),
            Knob{"--kd-max-depth", "kd-tree: the deepest leaf (0: pbrt-v3's 8 + 1.3 log2 N)", 0, 0, 63, true},
            Knob{"--kd-leaf-size", "kd-tree: a node of at most N triangles is a leaf", 1, 1, 64, true},
            Knob{"--kd-intersect-cost",
                 "kd-tree SAH: the cost of a triangle test, a traversal step costing 1 (pbrt-v3's 80)", 80, 1, 1000,
                 false},
            Knob{"--kd-empty-bonus", "kd-tree SAH: the discount on a split with an empty side (pbrt-v3's 0.5)", 0.5,
                 0, 0.95, false},
        };
        t.build = [](const TriangleSoup& soup, const Params& p) {
            return kd_structure(KdBuilder::build(soup, kd_config(p)));
        };
        t.gpu_bytes = [](const TriangleSoup& soup, const Params&) {
            // One leaf holding every reference at least: two node words and one per triangle.
            return uint64_t(2 + soup.size()) * sizeof(uint32_t);
        };
        t.stats = [](const Structure& s, const Params&) { return kd_stats(s.name(), kd_tree(s)); };
        t.trace_cpu = [](const Structure& s, const Ray& ray, Query query, TraversalCounts* counts,
                         const Accuracy& accuracy) { return trace_cpu(kd_tree(s), ray, query, counts, accuracy); };
        t.overlay_levels = [](const Structure&) { return 1; };
        t.overlay_boxes = [](const Structure& s, int, size_t limit, size_t* left_out) {
            return kd_leaf_cells(kd_tree(s), limit, left_out);
        };
        return t;
    }();
    return type;
}

}  // namespace canopy
