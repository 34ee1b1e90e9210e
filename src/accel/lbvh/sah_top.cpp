// The LBVH's SAH-built top, HLBVH-style: J. Pantaleoni and D. Luebke,
// "HLBVH: Hierarchical LBVH Construction for Real-Time Ray Tracing of
// Dynamic Geometry", HPG 2010, and K. Garanzha, J. Pantaleoni and
// D. McAllister, "Simpler and Faster HLBVH with Work Queues", HPG 2011.
//
// Optional (Config::sah_top_cluster, off by default): the levels above the
// Morton subtrees of at most that many triangles rebuilt by a triangle-weighted
// binned SAH over the subtrees' boxes (the binned SAH of I. Wald 2007, which
// SahBuilder shares: accel/bvh/binned_sah.h), kept where that lowers the SAH
// cost.
#include "accel/lbvh/sah_top.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "accel/bvh/binned_sah.h"

namespace canopy::lbvh {
namespace {

// A node of the top tree.
struct TopNode {
    Box box;
    uint32_t first;  // interior: left child (right is first + 1); leaf: the cluster
    uint32_t tris;
    bool leaf;
};

}  // namespace

// Config::sah_top_cluster: the maximal subtrees of at most that many
// triangles (or collapsed into a leaf) are the clusters, in sorted order.
// Above them a binary tree is built top down by binned SAH (Wald 2007's
// binning, 16 bins on each axis of the centroids' box), each cluster
// weighing its triangles: cost = area(left) * tris(left) + area(right) *
// tris(right). It replaces the Morton tree's top only where its interior
// area is smaller (the clusters below are the same, so this is the SAH
// cost's difference); then the output is that tree with each of its
// leaves replaced by its cluster's subtree as built, the clusters keeping
// their triangles contiguous, in the new leaf order. Returns false,
// having written nothing, where the Morton top stays or the result would
// be deeper than max_depth (the plain emission then handles the depth).
bool emit_with_sah_top(KarrasTree& tree, const LbvhBuilder::Config& config, LargeVector<uint32_t>& ids,
                       LargeVector<gl::GpuTriangle>& sorted_triangles, Bvh* bvh, FlatBvh* flat, int& depth) {
    const uint32_t limit = static_cast<uint32_t>(config.sah_top_cluster);
    const int max_depth = tree.max_depth();
    std::vector<uint32_t> clusters;
    double morton_top_area = 0.0;
    std::vector<uint32_t> stack{0};
    while (!stack.empty()) {
        const uint32_t ref = stack.back();
        stack.pop_back();
        if ((ref & kLeafBit) || tree.info(ref).collapsed || tree.range_of(ref).count() <= limit) {
            clusters.push_back(ref);
        } else {
            morton_top_area += tree.info(ref).box.area();
            stack.push_back(tree.range_of(ref).child(1));
            stack.push_back(tree.range_of(ref).child(0));
        }
    }
    if (clusters.size() < 3) return false;  // the same tree either way
    auto first_of = [&](uint32_t ref) { return (ref & kLeafBit) ? ref & ~kLeafBit : tree.range_of(ref).first; };
    auto height_of = [&](uint32_t ref) { return (ref & kLeafBit) ? 1 : int(tree.info(ref).height); };
    const size_t count = clusters.size();
    // Each cluster's box, centre and triangles in compact arrays: the
    // SAH passes below read them many times, the 64-byte nodes once.
    std::vector<Box> box(count);
    std::vector<glm::vec3> centre(count);
    std::vector<uint32_t> weight(count);
    std::vector<int> height(count);
    for (size_t c = 0; c < count; ++c) {
        const uint32_t ref = clusters[c];
        box[c] = (ref & kLeafBit) ? tree.leaf_box(ref & ~kLeafBit) : tree.info(ref).box;
        centre[c] = 0.5f * (box[c].lo + box[c].hi);
        weight[c] = tree.triangles(ref);
        height[c] = height_of(ref);
    }

    // The top tree: 2 * count - 1 nodes, children pairs contiguous after
    // their parent, depth first (a subtree over k clusters takes 2k - 1
    // places), so large subtrees are built in parallel; a split that
    // would reach below max_depth ends the attempt.
    std::vector<TopNode> top(2 * count - 1);
    std::vector<uint32_t> items(count);
    for (uint32_t c = 0; c < count; ++c) items[c] = c;
    constexpr int kBins = 16;
    // A part of the items: their boxes' union, their centres' box, their triangles.
    struct Part {
        Box box, centres;
        uint32_t tris;
    };
    auto part_of = [&](uint32_t begin, uint32_t end) {
        Part p{box[items[begin]], {centre[items[begin]], centre[items[begin]]}, 0};
        for (uint32_t k = begin; k < end; ++k) {
            const uint32_t c = items[k];
            p.box = join(p.box, box[c]);
            p.centres = join(p.centres, Box{centre[c], centre[c]});
            p.tris += weight[c];
        }
        return p;
    };
    auto sse = [](const glm::vec3& v) { return _mm_setr_ps(v.x, v.y, v.z, 0.0f); };  // as binned_sah takes it
    // This top's cost: area(left) * tris(left) + area(right) * tris(right),
    // without the node's own term (the same for every candidate); only a
    // finite one is taken, and where none is, the items are halved. Empty
    // bins are passed over: deep in the top most of the 16 are.
    constexpr binned_sah::Sweep kSweep{.node_term = false, .take_first = false, .skip_empty = true};
    // The box of the centres of items [begin, end).
    auto centres_of = [&](uint32_t begin, uint32_t end) {
        Box b{centre[items[begin]], centre[items[begin]]};
        for (uint32_t k = begin + 1; k < end; ++k) b = join(b, Box{centre[items[k]], centre[items[k]]});
        return b;
    };
    // Partitions items [begin, end) (described by `whole`) at the best of
    // the 3 x 15 bin boundaries, binned in one pass over the items for all
    // three axes, in item order (binned_sah.h: 16 bins, each cluster
    // weighing its triangles); returns the first of the right part, and both
    // parts' descriptions: their boxes and triangles taken from the bins,
    // their centres' boxes from the partition. The LBVH's Box grows as
    // join() does, so a bin's box is its items' joined in item order, and a
    // part's its bins' joined in bin order.
    auto split = [&](uint32_t begin, uint32_t end, const Part& whole, Part& left, Part& right) -> uint32_t {
        const binned_sah::Mapping mapping(sse(whole.centres.lo), sse(whole.centres.hi), kBins);
        binned_sah::Bins<Box, kBins> bins;
        bins.clear(kBins);
        binned_sah::fill(bins, mapping, begin, end, kBins, UINT32_MAX /* one set */, [&](uint32_t k) {
            const uint32_t c = items[k];
            return binned_sah::Item<Box>{sse(centre[c]), box[c], weight[c]};
        });
        const binned_sah::Split s = binned_sah::best_split(bins, kBins, mapping, 0.0f, kSweep);
        if (s.axis < 0) {
            // All centres equal: halves.
            const uint32_t mid = begin + (end - begin) / 2;
            left = part_of(begin, mid);
            right = part_of(mid, end);
            return mid;
        }
        const binned_sah::Sides<Box> sides = binned_sah::sides(bins, kBins, s, kSweep);
        const uint32_t mid = static_cast<uint32_t>(
            std::partition(items.begin() + begin, items.begin() + end,
                           [&](uint32_t c) { return mapping.bin(s.axis, sse(centre[c])) <= s.bin; }) -
            items.begin());
        left = Part{sides.left, centres_of(begin, mid), sides.left_count};
        right = Part{sides.right, centres_of(mid, end), sides.right_count};
        return mid;
    };
    struct Result {
        double area;
        int deepest;
    };
    std::function<Result(uint32_t, uint32_t, uint32_t, uint32_t, int, const Part&)> build_top =
        [&](uint32_t at, uint32_t next, uint32_t begin, uint32_t end, int depth, const Part& whole) -> Result {
        if (end - begin == 1) {
            top[at] = TopNode{whole.box, items[begin], whole.tris, true};
            return {0.0, depth + height[items[begin]] - 1};
        }
        if (depth >= max_depth) return {0.0, max_depth + 1};
        top[at] = TopNode{whole.box, next, whole.tris, false};
        Part left, right;
        const uint32_t mid = split(begin, end, whole, left, right);
        const uint32_t n_left = mid - begin;
        Result l{}, r{};
        auto do_left = [&] { l = build_top(next, next + 2, begin, mid, depth + 1, left); };
        auto do_right = [&] { r = build_top(next + 1, next + 2 * n_left, mid, end, depth + 1, right); };
        if (end - begin > 256) {
            tbb::parallel_invoke(do_left, do_right);
        } else {
            do_left();
            do_right();
        }
        return {double(whole.box.area()) + l.area + r.area, std::max(l.deepest, r.deepest)};
    };
    const Result built = build_top(0, 1, 0, static_cast<uint32_t>(count), 1, part_of(0, static_cast<uint32_t>(count)));
    const double top_area = built.area;
    const int deepest = built.deepest;
    if (!(top_area < morton_top_area) || deepest > max_depth) return false;

    // Emitted sizes (children follow their parent: a backward pass) and
    // the clusters' new places (leaves in depth-first order).
    const size_t m = top.size();
    std::vector<uint32_t> emitted(m);
    for (size_t i = m; i-- > 0;)
        emitted[i] = top[i].leaf ? tree.emitted_as_built(clusters[top[i].first]) : 1 + emitted[top[i].first] + emitted[top[i].first + 1];
    std::vector<uint32_t> start(count);
    uint32_t at = 0;
    for (std::vector<uint32_t> walk{0}; !walk.empty();) {
        const TopNode& node = top[walk.back()];
        walk.pop_back();
        if (node.leaf) {
            start[node.first] = at;
            at += node.tris;
        } else {
            walk.push_back(node.first + 1);
            walk.push_back(node.first);
        }
    }
    // Each cluster's run of an array in sorted order, moved to its new place.
    auto move_runs = [&](const auto& from, auto& to) {
        tbb::parallel_for(size_t(0), count, [&](size_t c) {
            const uint32_t first = first_of(clusters[c]);
            std::copy(from.begin() + first, from.begin() + first + weight[c], to.begin() + start[c]);
        });
    };
    const LargeVector<uint32_t> order(ids.begin(), ids.end());
    move_runs(order, ids);
    tree.set_sorted(order.data(), sorted_triangles.data());  // leaf_box and emit_as_built read sorted positions

    if (bvh) bvh->nodes = LargeArray<BvhNode>(emitted[0]);
    if (flat) flat->nodes.resize((emitted[0] - 1) / 2);  // emit_top writes every one (the top has 3+ leaves)
    tree.set_outputs(bvh ? bvh->nodes.data() : nullptr, flat ? flat->nodes.data() : nullptr);
    auto shift_of = [&](uint32_t t) { return start[top[t].first] - first_of(clusters[top[t].first]); };
    auto interior = [&](uint32_t t) { return !top[t].leaf || tree.interior_as_built(clusters[top[t].first]); };
    auto child = [&](uint32_t t, const Place& p) {
        return top[t].leaf ? tree.as_built_child(clusters[top[t].first], p, shift_of(t)) : Child{top[t].box, p.g, 0};
    };
    std::function<void(uint32_t, const Place&)> emit_top = [&](uint32_t i, const Place& p) {
        const TopNode& node = top[i];
        if (node.leaf) {
            tree.emit_as_built(clusters[node.first], p, shift_of(i));
            return;
        }
        const uint32_t l = node.first, r = node.first + 1;
        Place pl, pr;
        KarrasTree::children_places(p, emitted[l], interior(l), interior(r), pl, pr);
        tree.put_interior(p, node.box, child(l, pl), child(r, pr));
        if (node.tris > kParallelEmit) {
            tbb::parallel_invoke([&] { emit_top(l, pl); }, [&] { emit_top(r, pr); });
        } else {
            emit_top(l, pl);
            emit_top(r, pr);
        }
    };
    emit_top(0, Place{0, 1, 0, 1});
    depth = deepest;
    // The gathered triangles, moved as the ids were (emit_top read them
    // by sorted position).
    LargeVector<gl::GpuTriangle> moved;
    moved.resize(sorted_triangles.size());  // every element written below
    move_runs(sorted_triangles, moved);
    sorted_triangles = std::move(moved);
    tree.set_sorted(ids.data(), sorted_triangles.data());
    return true;
}

}  // namespace canopy::lbvh
