// Binned SAH split selection, after I. Wald, "On fast Construction of
// SAH-based Bounding Volume Hierarchies", IEEE Symposium on Interactive Ray
// Tracing 2007: the centroids' box of a node is cut into bins of equal width
// on each axis, every item is counted into the bin its centroid falls in
// (with its box), and the SAH cost of every boundary between bins is
// evaluated by one sweep from each end of the axis; the cheapest wins.
//
// Both BVH builders split this way: SahBuilder at every node it bins
// (src/accel/sah/sah_builder.cpp) and the LBVH's SAH-built top over its
// clusters (src/accel/lbvh/sah_top.cpp). What differs between them is a
// parameter, so that each gets exactly the splits, boxes and float results
// it has always had:
//   - the box (the Box parameter): SahBuilder's is two SSE registers, grown
//     by _mm_min_ps(acc, new) from +-1e30 and weighed by half its area; the
//     LBVH's is glm, grown by glm::min(acc, new) from +-inf (as if from its
//     first item) and weighed by its area. The two keep different bits where
//     coordinates tie as 0 and -0, so each keeps its own.
//   - the bins per axis (the nb argument; SahBuilder: fewer for small nodes,
//     the LBVH: always 16) and the items' weight (SahBuilder: 1 per
//     primitive; the LBVH: a cluster's triangles);
//   - the cost (Sweep): SahBuilder's is C_trav * A + C_tri * (A_L N_L +
//     A_R N_R), its first candidate taken whatever its value; the LBVH top's
//     is A_L N_L + A_R N_R alone, only a finite one taken (none: it halves).
//   - empty bins (Sweep::skip_empty): SahBuilder's sweep grows every bin
//     into its sums, without a branch on the counts; the LBVH's passes over
//     the empty ones, which deep in its top are most of them.
//   - the order items are binned in: SahBuilder alternates two bin sets and
//     bins large nodes in parallel, merging the sets (fill's two_sets_from,
//     Bins::merge); the LBVH bins in item order.
// Shared as they are: the bin of a centroid (Mapping), one bin set's
// contents (Bins), the sweep and its tie-breaking (the first of equal costs,
// axes x, y, z and boundaries left to right: best_split) and the children's
// bounds taken from the bins (sides).
//
// Costs are compared multiplied by the node's area rather than divided by
// it, so flat or point-like nodes (area 0) need no special case.
#pragma once

#include <cmath>
#include <cstdint>

#include <immintrin.h>

namespace canopy::binned_sah {

inline float lane(__m128 v, int i) {
    alignas(16) float f[4];
    _mm_store_ps(f, v);
    return f[i];
}

// Which bin a centroid falls in, on all three axes at once (lane 3 carries
// no meaning); the one mapping binning and partitioning share, so both see
// the same split. A flat axis (extent 0) has scale 0 and no split.
struct Mapping {
    __m128 lo, scale, top;
    Mapping(__m128 centroids_lo, __m128 centroids_hi, int nbins)
        : lo(centroids_lo), top(_mm_set1_ps(static_cast<float>(nbins - 1))) {
        alignas(16) float s[4] = {0.0f, 0.0f, 0.0f, 0.0f};
        for (int a = 0; a < 3; ++a) {
            const float e = lane(centroids_hi, a) - lane(centroids_lo, a);
            s[a] = e > 0.0f ? nbins / e : 0.0f;
        }
        scale = _mm_load_ps(s);
    }
    // Bin coordinates before clamping: bin k holds [k, k+1).
    __m128 position(__m128 c) const { return _mm_mul_ps(_mm_sub_ps(c, lo), scale); }
    __m128i bins3(__m128 c) const {
        return _mm_cvttps_epi32(_mm_min_ps(_mm_max_ps(position(c), _mm_setzero_ps()), top));
    }
    int bin(int axis, __m128 c) const {
        alignas(16) int32_t k[4];
        _mm_store_si128(reinterpret_cast<__m128i*>(k), bins3(c));
        return k[axis];
    }
    bool flat(int axis) const { return lane(scale, axis) == 0.0f; }  // all centroids on one plane
};

// One bin set: per axis and bin, the box of the items in it and their
// weight. Box: trivially default constructible (declaring a set writes
// nothing; clear() writes only the nb bins a node uses), with
// `static Box empty()`, `void grow(const Box&)` and `float sah_area() const`
// (the area the SAH weighs: any fixed multiple of the surface area).
template <class Box, int kMaxBins>
struct Bins {
    Box box[3][kMaxBins];
    uint32_t count[3][kMaxBins];

    void clear(int nb) {
        const Box empty = Box::empty();
        for (int a = 0; a < 3; ++a)
            for (int k = 0; k < nb; ++k) {
                box[a][k] = empty;
                count[a][k] = 0;
            }
    }
    // An item on all three axes, k its bins (Mapping::bins3).
    void add(__m128i k, const Box& b, uint32_t weight) {
        const int k0 = _mm_cvtsi128_si32(k), k1 = _mm_cvtsi128_si32(_mm_srli_si128(k, 4)),
                  k2 = _mm_cvtsi128_si32(_mm_srli_si128(k, 8));
        box[0][k0].grow(b);
        box[1][k1].grow(b);
        box[2][k2].grow(b);
        count[0][k0] += weight;
        count[1][k1] += weight;
        count[2][k2] += weight;
    }
    void merge(const Bins& o, int nb) {
        for (int a = 0; a < 3; ++a)
            for (int k = 0; k < nb; ++k) {
                box[a][k].grow(o.box[a][k]);
                count[a][k] += o.count[a][k];
            }
    }
};

// What fill() needs of an item: its centroid (as Mapping takes it), box and
// weight.
template <class Box>
struct Item {
    __m128 centroid;
    Box box;
    uint32_t weight;
};

// Bins items [begin, end) of a node into `bins` (cleared), in order; item(i)
// returns item i's Item. From two_sets_from items on, items alternate
// between `bins` and a second set merged into it at the end: neighbouring
// items mostly share bins, and two sets halve the chains of
// read-modify-writes to one bin (the grown boxes may then differ from
// item-order folding in the sign of a zero coordinate).

template <class Box, int kMaxBins, class GetItem>
void fill(Bins<Box, kMaxBins>& bins, const Mapping& mapping, uint32_t begin, uint32_t end, int nb,
          uint32_t two_sets_from, const GetItem& item) {
    auto add = [&](Bins<Box, kMaxBins>& to, uint32_t i) {
        const Item<Box> it = item(i);
        to.add(mapping.bins3(it.centroid), it.box, it.weight);
    };
    if (end - begin < two_sets_from) {
        for (uint32_t i = begin; i < end; ++i) add(bins, i);
        return;
    }
    Bins<Box, kMaxBins> odd;
    odd.clear(nb);
    uint32_t i = begin;
    for (; i + 1 < end; i += 2) {
        add(bins, i);
        add(odd, i + 1);
    }
    if (i < end) add(bins, i);
    bins.merge(odd, nb);
}

// How the sweep forms a split's cost, which candidate wins, and which bins
// it visits.
struct Sweep {
    // With node_term: C_trav * A + C_tri * (A_L N_L + A_R N_R), A the node's
    // area; without: A_L N_L + A_R N_R alone (traversal, triangle and the
    // node's area then unused).
    bool node_term = true;
    float traversal = 1.0f, triangle = 1.0f;
    // true: the first candidate is taken whatever its cost, then each that
    // is strictly cheaper; false: only a candidate cheaper than +inf.
    bool take_first = true;
    // true: empty bins are passed over (a branch per bin; the boundary after
    // an empty bin costs exactly what the one before it does, so it never
    // wins); false: every bin is grown into the sums, an empty one changing
    // nothing (no branch on the data).
    bool skip_empty = false;
};

struct Split {
    int axis = -1;     // -1: no candidate (every axis flat, or every boundary has an empty side)
    int bin = 0;       // the left side holds bins [0, bin]
    float cost = 0.0f; // area-weighted, as Sweep forms it
};

// The cheapest boundary of the nb bins per axis, boundaries with an empty
// side skipped. Each axis is swept from the right storing only the cost
// share, then from the left evaluating every boundary. `area`: the node's
// (Box::sah_area), for the node term.
template <class Box, int kMaxBins>
Split best_split(const Bins<Box, kMaxBins>& bins, int nb, const Mapping& mapping, float area, const Sweep& form) {
    Split best;
    if (!form.take_first) best.cost = INFINITY;
    float right_cost[kMaxBins];
    uint32_t right_count[kMaxBins];
    for (int axis = 0; axis < 3; ++axis) {
        if (mapping.flat(axis)) continue;  // no split on this axis
        const Box* b = bins.box[axis];
        const uint32_t* c = bins.count[axis];
        Box acc = Box::empty();
        uint32_t count = 0;
        float share = 0.0f;
        for (int k = nb - 1; k > 0; --k) {
            if (!(form.skip_empty && c[k] == 0)) {
                acc.grow(b[k]);
                count += c[k];
                share = acc.sah_area() * count;
            }
            right_cost[k] = share;
            right_count[k] = count;
        }
        acc = Box::empty();
        count = 0;
        for (int k = 0; k < nb - 1; ++k) {
            if (form.skip_empty && c[k] == 0) continue;
            acc.grow(b[k]);
            count += c[k];
            if (count == 0 || right_count[k + 1] == 0) continue;
            const float sides = acc.sah_area() * count + right_cost[k + 1];
            const float cost = form.node_term ? form.traversal * area + form.triangle * sides : sides;
            if ((form.take_first && best.axis < 0) || cost < best.cost) {
                best.axis = axis;
                best.bin = k;
                best.cost = cost;
            }
        }
    }
    return best;
}

// The two children of a split (axis >= 0) as its bins give them: their
// boxes and weights.
template <class Box>
struct Sides {
    Box left, right;
    uint32_t left_count, right_count;
};

template <class Box, int kMaxBins>
Sides<Box> sides(const Bins<Box, kMaxBins>& bins, int nb, const Split& s, const Sweep& form) {
    Sides<Box> out{Box::empty(), Box::empty(), 0, 0};
    for (int k = 0; k < nb; ++k) {
        if (form.skip_empty && bins.count[s.axis][k] == 0) continue;
        const bool left = k <= s.bin;
        (left ? out.left : out.right).grow(bins.box[s.axis][k]);
        (left ? out.left_count : out.right_count) += bins.count[s.axis][k];
    }
    return out;
}

}  // namespace canopy::binned_sah
