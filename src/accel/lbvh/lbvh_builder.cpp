// Linear BVH after T. Karras, "Maximizing Parallelism in the Construction of
// BVHs, Octrees, and k-d Trees", High Performance Graphics 2012: the front
// that runs its steps, each in the file of its idea.
//
// 1. Morton codes of the triangles' centroids (morton.cpp).
// 2. A stable MSD radix sort of (code, id) pairs (radix_sort.cpp); the
//    sorted ids are Bvh::prim_indices.
// 3. The binary radix tree over the sorted keys, every internal node on its
//    own (karras_tree.cpp).
// 4. Bottom-up: bounds, the area-weighted SAH cost of each subtree and the
//    leaf-collapse decisions (karras_tree.cpp).
// 5. Emission top-down, of the canonical Bvh (build), the GPU layout
//    (build_flat) or both, subtrees too deep for the traversal stack
//    replaced by balanced ones (karras_tree.cpp).
//
// Optional (Config::sah_top_cluster, off by default): the levels above the
// Morton subtrees of at most that many triangles rebuilt by a triangle-weighted
// binned SAH over the subtrees' boxes, HLBVH-style (emit_with_sah_top,
// sah_top.cpp), kept where that lowers the SAH cost.
//
// Speed. Fresh pages are costly (a page fault per 4 KiB, every build), so the
// builder touches little memory: 8 bytes per internal node from the radix
// tree pass (its range's other end and its split), 32 from the bottom-up pass
// (box, emitted size, height, collapse), sorted codes and ids left in
// whichever buffer the sort ended in, and the large scratch arrays ask for
// transparent huge pages (Linux, madvise mode), one fault per 2 MiB. The
// soup is read at random (in sorted order) once: the bottom-up pass gathers
// each leaf's triangle into the GPU layout as it meets it, a few ahead
// fetched, and the emission reads that copy in order. build_flat emits the
// GPU layout directly (each interior node's GPU node written where the
// canonical one would be, numbered as flatten_child_bounds numbers them), so
// build_structure needs neither the canonical tree nor a flattening pass.
#include "accel/lbvh/lbvh_builder.h"

#include "accel/large_alloc.h"
#include "accel/lbvh/karras_tree.h"
#include "accel/lbvh/morton.h"
#include "accel/lbvh/radix_sort.h"
#include "accel/lbvh/sah_top.h"

#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace canopy {
namespace {

using lbvh::Buffer;
using lbvh::kLeafBit;

class Build {
public:
    Build(const TriangleSoup& soup, const LbvhBuilder::Config& config) : soup_(soup), n_(checked_size(soup)), config_(config) {}

    // Builds into `bvh` (the canonical tree) or `flat` (the GPU layout), or both.
    void run(Bvh* bvh, FlatBvh* flat) {
        if (n_ < 2) {
            // No triangles: an empty root, as SahBuilder gives; one: a leaf.
            Bvh small;
            small.nodes = LargeArray<BvhNode>(1);
            small.nodes[0] = BvhNode{};
            if (n_ == 1) {
                small.prim_indices = {0};
                small.nodes[0] = BvhNode{lbvh::to_aabb(lbvh::bounds(soup_.triangles[0])), 0, 1};
            }
            if (flat) *flat = flatten_child_bounds(small, soup_);
            if (bvh) *bvh = std::move(small);
            return;
        }
        LargeVector<uint32_t> own_ids;
        LargeVector<uint32_t>& ids = bvh ? bvh->prim_indices : own_ids;
        LargeVector<gl::GpuTriangle> sorted_triangles;  // the GPU layout's triangles
        lbvh::KarrasTree tree(soup_, config_, n_);
        Buffer<lbvh::Topo> topo = sort(ids);
        sorted_triangles.resize(n_);  // bottom_up gathers every one
        tree.build(codes_, std::move(topo), ids.data(), sorted_triangles.data());
        int depth = 0;
        if (!(config_.sah_top_cluster > 0 && lbvh::emit_with_sah_top(tree, config_, ids, sorted_triangles, bvh, flat, depth)))
            depth = tree.emit_tree(bvh, flat);
        if (flat) {
            flat->triangles = std::move(sorted_triangles);
            flat->depth = depth;
            if (depth > static_cast<int>(gl::kStackSize))
                throw std::runtime_error("BVH depth " + std::to_string(depth) + " exceeds the traversal stack (" +
                                         std::to_string(gl::kStackSize) + ")");
        }
    }

private:
    // Sorted positions are 31-bit (kLeafBit marks a leaf reference).
    static uint32_t checked_size(const TriangleSoup& soup) {
        if (soup.size() >= kLeafBit) throw std::length_error("LBVH: more than 2^31 - 1 triangles");
        return static_cast<uint32_t>(soup.size());
    }

    // Steps 1 and 2: Morton codes, sorted into codes_; `order` receives the
    // sorted ids. Returns the storage of the radix tree's records.
    Buffer<lbvh::Topo> sort(LargeVector<uint32_t>& order) {
        const size_t n = n_;
        key_buf_[0] = lbvh::uninitialised<uint64_t>(n);
        key_buf_[1] = lbvh::uninitialised<uint64_t>(n);
        LargeVector<uint32_t> scratch_ids;
        scratch_ids.resize(n);  // written before read
        order.resize(n);
        uint64_t* keys[2] = {key_buf_[0].get(), key_buf_[1].get()};
        uint32_t* ids[2] = {order.data(), scratch_ids.data()};
        lbvh::morton_codes(soup_, keys[0], ids[0]);
        // The result stays where the last scatter left it (no copy back): in
        // the scratch buffers, the ids' then swapped into `order`.
        const int result = lbvh::sort_part(keys[0], ids[0], keys[1], ids[1], n, 63, false) ? 1 : 0;
        if (result == 1) std::swap(order, scratch_ids);
        codes_ = keys[result];
        // The other key buffer, n * 8 bytes already faulted in, becomes the
        // radix tree's n - 1 Topo records (8 bytes each).
        static_assert(sizeof(lbvh::Topo) == sizeof(uint64_t) && alignof(lbvh::Topo) <= alignof(uint64_t));
        return Buffer<lbvh::Topo>(reinterpret_cast<lbvh::Topo*>(key_buf_[1 - result].release()));
    }

    const TriangleSoup& soup_;
    const uint32_t n_;
    const LbvhBuilder::Config& config_;
    Buffer<uint64_t> key_buf_[2];
    const uint64_t* codes_ = nullptr;  // sorted Morton codes
};

}  // namespace

Bvh LbvhBuilder::build(const TriangleSoup& soup, const Config& config) {
    Bvh bvh;
    Build(soup, config).run(&bvh, nullptr);
    return bvh;
}

FlatBvh LbvhBuilder::build_flat(const TriangleSoup& soup, const Config& config) {
    FlatBvh flat;
    Build(soup, config).run(nullptr, &flat);
    return flat;
}

void LbvhBuilder::build_both(const TriangleSoup& soup, const Config& config, Bvh& bvh, FlatBvh& flat) {
    Build(soup, config).run(&bvh, &flat);
}

}  // namespace canopy
