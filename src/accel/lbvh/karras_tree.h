// The binary radix tree of T. Karras, "Maximizing Parallelism in the
// Construction of BVHs, Octrees, and k-d Trees", High Performance Graphics
// 2012, over the sorted Morton codes: built with every internal node on its
// own, given bounds, SAH costs and leaf-collapse decisions bottom-up, and
// emitted top-down into the canonical Bvh and/or the GPU layout, with
// subtrees too deep for the traversal stack rebuilt balanced
// (karras_tree.cpp says how). The SAH-built top (sah_top.h) emits the
// subtrees it keeps through the emission interface below.
#pragma once

#include <algorithm>
#include <cstdint>

#include "accel/bvh/bvh.h"
#include "accel/bvh/flat_bvh.h"
#include "accel/large_alloc.h"
#include "accel/lbvh/box.h"
#include "accel/lbvh/lbvh_builder.h"
#include "accel/ray.h"
#include "layout.h"

namespace canopy::lbvh {

constexpr uint32_t kLeafBit = 0x80000000u;  // child reference to a sorted triangle, not an internal node
constexpr size_t kPrefetch = 16;            // leaves ahead whose triangle bottom_up prefetches
constexpr uint32_t kParallelEmit = 4096;    // subtrees with more triangles emit their children in parallel

// Large scratch arrays: accel/large_alloc.h (huge pages where allowed, never zeroed).
template <class T>
using Buffer = LargeBuffer<T>;

template <class T>
Buffer<T> uninitialised(size_t n) {
    return allocate_uninitialised<T>(n);
}

// Internal node i of the binary radix tree (node 0 is the root) as the radix
// tree pass writes it: node i is one end of the sorted range it covers.
struct Topo {
    uint32_t other;  // the range's other end
    uint32_t split;  // the left child's last position: left [first, split], right [split + 1, last]
};

// A node's range and children, from its Topo.
struct Range {
    uint32_t first, last, split;
    uint32_t count() const { return last - first + 1; }
    // Internal node index, or sorted position | kLeafBit.
    uint32_t child(int k) const {
        return k == 0 ? (first == split ? split | kLeafBit : split) : (last == split + 1 ? (split + 1) | kLeafBit : split + 1);
    }
};

// What the bottom-up pass gives an internal node: half a cache line.
struct alignas(32) Info {
    Box box;
    uint32_t nodes;     // canonical nodes its subtree emits as built (1 if collapsed)
    uint16_t height;    // longest path to a leaf, in nodes, after collapsing (1 if collapsed)
    uint8_t collapsed;  // emitted as one leaf over its range
};

// Where a subtree goes: canonical node `at`, its descendants from `next` on
// (children pair first, then the left subtree's, then the right's); in the
// GPU layout, which holds the interior nodes only, in the canonical order
// (as flatten_child_bounds numbers them), its node `g` if interior, its
// descendants' interior nodes from `gnext` on. Each interior node writes its
// own GPU node, both children's boxes in it.
struct Place {
    uint32_t at, next, g, gnext;
};

// A child as its parent's GPU node holds it: count 0 for an interior
// node, index then its GPU node; else its first triangle and count.
struct Child {
    Box box;
    uint32_t index, count;
};

class KarrasTree {
public:
    // n: the soup's triangles (at least 2; sorted positions are 31-bit).
    KarrasTree(const TriangleSoup& soup, const LbvhBuilder::Config& config, uint32_t n);

    // Steps 3 and 4 over the sorted codes and ids (order, Bvh::prim_indices):
    // the radix tree into `topo` (n - 1 records), then the bottom-up pass,
    // which gathers each triangle into `sorted_triangles` (n) at its sorted
    // position. The codes are read by this call only.
    void build(const uint64_t* codes, Buffer<Topo> topo, const uint32_t* order, gl::GpuTriangle* sorted_triangles);

    // Step 5: the whole tree, as planned for the depth limit, into `bvh`'s
    // nodes and/or `flat`'s; returns its depth.
    int emit_tree(Bvh* bvh, FlatBvh* flat);

    // The emission interface (also the SAH-built top's).
    int max_depth() const { return max_depth_; }
    const Info& info(uint32_t i) const { return info_[i]; }
    Range range_of(uint32_t i) const {
        const Topo t = topo_[i];
        return Range{std::min(i, t.other), std::max(i, t.other), t.split};
    }
    uint32_t triangles(uint32_t ref) const { return (ref & kLeafBit) ? 1u : range_of(ref).count(); }
    // The nodes the subtree `ref` takes emitted as built (bottom_up's count).
    uint32_t emitted_as_built(uint32_t ref) const { return (ref & kLeafBit) ? 1u : info_[ref].nodes; }

    // The triangle at a sorted position, from the gathered copy: read in
    // sorted order, so in order in memory.
    [[gnu::always_inline]] Box leaf_box(uint32_t sorted) const { return bounds(sorted_triangles_[sorted]); }

    // The outputs emission writes (null: not written), and the sorted ids and
    // gathered triangles it reads.
    void set_outputs(BvhNode* out, gl::GpuBvhNode* gout) {
        out_ = out;
        gout_ = gout;
    }
    void set_sorted(const uint32_t* order, gl::GpuTriangle* sorted_triangles) {
        order_ = order;
        sorted_triangles_ = sorted_triangles;
    }

    // The places of an interior node's children, from the canonical size of
    // the left subtree and which children are interior.
    static void children_places(const Place& p, uint32_t left_nodes, bool left_interior, bool right_interior,
                                Place& left, Place& right) {
        const uint32_t il = left_interior, ir = right_interior;
        const uint32_t below = p.gnext + il + ir;  // the children's descendants
        left = Place{p.next, p.next + 2, p.gnext, below};
        right = Place{p.next + 1, p.next + 1 + left_nodes, p.gnext + il, below + (left_nodes - 1) / 2 - il};
    }

    void put_interior(const Place& p, const Box& box, const Child& l, const Child& r) {
        if (out_) out_[p.at] = BvhNode{to_aabb(box), p.next, 0};
        if (gout_)
            gout_[p.g] = gl::GpuBvhNode{to_gl(l.box.lo), l.index, to_gl(l.box.hi), l.count,
                                        to_gl(r.box.lo), r.index, to_gl(r.box.hi), r.count};
    }
    void put_leaf(const Place& p, const Box& box, uint32_t first, uint32_t count) {
        if (out_) out_[p.at] = BvhNode{to_aabb(box), first, count};
    }

    // Subtree `ref` emitted as built: interior, or one leaf.
    bool interior_as_built(uint32_t ref) const { return !(ref & kLeafBit) && !info_[ref].collapsed; }
    Child as_built_child(uint32_t ref, const Place& p, uint32_t shift) const {
        if (ref & kLeafBit) {
            const uint32_t i = ref & ~kLeafBit;
            __builtin_prefetch(&sorted_triangles_[std::min<size_t>(i + kPrefetch, n_ - 1)]);
            return Child{leaf_box(i), i + shift, 1};
        }
        const Info& info = info_[ref];
        if (info.collapsed) return Child{info.box, range_of(ref).first + shift, range_of(ref).count()};
        return Child{info.box, p.g, 0};
    }

    // The subtree as the radix tree and the collapse decisions have it; its
    // triangles sit `shift` places after their sorted positions in
    // Bvh::prim_indices (unsigned wrap-around: shift may move them forward).
    void emit_as_built(uint32_t ref, const Place& p, uint32_t shift = 0);

private:
    // Step 3.
    int key_delta(int64_t i, int64_t j) const;
    int64_t longer_pairs(int64_t from, int64_t d, int dmin) const;
    int64_t pair_with(int64_t first, int64_t count, int dnode) const;
    void radix_tree();

    // Step 4.
    Box gather(uint32_t i);
    float bottom_up(uint32_t ref);

    // The depth limit and step 5.
    int balanced_height(uint32_t count) const;
    uint32_t balanced_nodes(uint32_t count) const;
    enum class Plan { Leaf, AsBuilt, Descend, Balanced };
    Plan plan(uint32_t ref, int depth) const;
    uint32_t node_count(uint32_t ref, int depth) const;
    int deepest(uint32_t ref, int depth) const;
    bool interior_planned(uint32_t ref, int depth) const;
    Child planned_child(uint32_t ref, int depth, const Place& p) const;
    void emit(uint32_t ref, const Place& p, int depth);
    Box emit_balanced(uint32_t first, uint32_t count, const Place& p);

    const TriangleSoup& soup_;
    const uint32_t n_;
    const LbvhBuilder::Config& config_;
    uint32_t leaf_size_ = 1;
    int max_depth_ = 64;
    const uint64_t* codes_ = nullptr;        // sorted Morton codes (build only)
    const uint32_t* order_ = nullptr;        // sorted triangle ids (Bvh::prim_indices)
    gl::GpuTriangle* sorted_triangles_ = nullptr;  // the triangles at their sorted positions (gather)
    Buffer<Topo> topo_;                      // n - 1 internal nodes: ranges and splits
    Buffer<Info> info_;                      // and what the bottom-up pass gives them
    Buffer<uint8_t> prefix_buf_;             // neighbour pairs' prefix bytes (radix_tree)
    uint8_t* prefix_ = nullptr;
    BvhNode* out_ = nullptr;          // the canonical tree being emitted, or null
    gl::GpuBvhNode* gout_ = nullptr;  // the GPU layout being emitted, or null
};

}  // namespace canopy::lbvh
