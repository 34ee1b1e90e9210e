#include "accel/kdtree/kd_builder.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <glm/glm.hpp>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "accel/intersect.h"

namespace canopy {

float KdTree::split(uint32_t n) const { return std::bit_cast<float>(nodes[2 * n]); }

namespace {

// Rounded outwards: the largest float at most x, the smallest at least x.
float float_down(double x) {
    const float f = static_cast<float>(x);
    return double(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float float_up(double x) {
    const float f = static_cast<float>(x);
    return double(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

}  // namespace

Aabb clipped_bounds(const Triangle& t, const Aabb& cell) {
    // Sutherland-Hodgman against the cell's six planes; a triangle gains at
    // most one vertex per plane.
    glm::dvec3 poly[9], next[9];
    int n = 3;
    for (int k = 0; k < 3; ++k) poly[k] = glm::dvec3(t.v[k]);
    for (int axis = 0; axis < 3 && n > 0; ++axis) {
        for (int side = 0; side < 2 && n > 0; ++side) {
            const double plane = side == 0 ? double(cell.lo[axis]) : double(cell.hi[axis]);
            auto inside = [&](const glm::dvec3& p) { return side == 0 ? p[axis] >= plane : p[axis] <= plane; };
            int m = 0;
            for (int i = 0; i < n; ++i) {
                const glm::dvec3& a = poly[i];
                const glm::dvec3& b = poly[(i + 1) % n];
                const bool ia = inside(a), ib = inside(b);
                if (ia) next[m++] = a;
                if (ia != ib) {
                    const double s = (plane - a[axis]) / (b[axis] - a[axis]);
                    glm::dvec3 p = a + s * (b - a);
                    p[axis] = plane;  // on the plane, whatever the rounding of s
                    next[m++] = p;
                }
            }
            n = m;
            std::copy(next, next + n, poly);
        }
    }
    Aabb b;
    if (n == 0) return b;
    glm::dvec3 lo(poly[0]), hi(poly[0]);
    for (int i = 1; i < n; ++i) {
        lo = glm::min(lo, poly[i]);
        hi = glm::max(hi, poly[i]);
    }
    for (int a = 0; a < 3; ++a) {
        b.lo[a] = std::max(float_down(lo[a]), cell.lo[a]);
        b.hi[a] = std::min(float_up(hi[a]), cell.hi[a]);
    }
    return b;
}

namespace {

struct Item {
    uint32_t id;
    Aabb box;  // the triangle's part inside the node's cell
};

// An event of the SAH sweep: where a clipped box starts, ends, or lies flat
// along the axis, for the node's item `item`. Sorted by position, then ends
// before flats before starts.
struct Event {
    float pos;
    uint32_t item_type;  // item << 2 | type
    uint32_t item() const { return item_type >> 2; }
    uint32_t type() const { return item_type & 3u; }
    bool operator<(const Event& o) const {
        return pos < o.pos || (pos == o.pos && (item_type & 3u) < (o.item_type & 3u));
    }
};
constexpr uint32_t kEnd = 0, kPlanar = 1, kStart = 2;

void add_events(std::vector<Event>& out, const Aabb& box, int axis, uint32_t item) {
    if (box.lo[axis] == box.hi[axis]) {
        out.push_back({box.lo[axis], item << 2 | kPlanar});
    } else {
        out.push_back({box.lo[axis], item << 2 | kStart});
        out.push_back({box.hi[axis], item << 2 | kEnd});
    }
}

// A node's triangles and, for the SAH, each axis's events in sweep order.
// Wald and Havran's O(N log N): the root's events are sorted once; a child
// keeps its parent's order for the triangles wholly on its side and merges in
// the freshly sorted events of the (few) triangles clipped on both sides.
struct NodeData {
    std::vector<Item> items;
    std::vector<Event> events[3];
};

// A subtree's nodes and references, numbered from its own root: built
// apart (in parallel for large nodes), then appended to its parent's.
struct Fragment {
    std::vector<uint32_t> nodes, refs;
    int depth = 0;
    uint32_t node_count() const { return uint32_t(nodes.size() / 2); }
    // `sub` as this fragment's next nodes: its child links and reference
    // offsets shifted to this fragment's numbering.
    void append(const Fragment& sub) {
        const uint32_t node_base = node_count(), ref_base = uint32_t(refs.size());
        for (size_t i = 0; i < sub.nodes.size(); i += 2) {
            const bool leaf = (sub.nodes[i + 1] & 3u) == KdTree::kLeaf;
            nodes.push_back(leaf ? sub.nodes[i] + ref_base : sub.nodes[i]);
            nodes.push_back(leaf ? sub.nodes[i + 1] : sub.nodes[i + 1] + (node_base << 2));
        }
        refs.insert(refs.end(), sub.refs.begin(), sub.refs.end());
        depth = std::max(depth, sub.depth);
    }
};

// Nodes with more triangles than this build their two subtrees in parallel.
constexpr size_t kParallelNode = 8192;

struct SplitChoice {
    int axis = -1;
    float pos = 0.0f;
    bool planar_left = true;  // triangles lying in the plane go below it
    float cost = std::numeric_limits<float>::infinity();
};

Aabb below(const Aabb& cell, int axis, float pos) {
    Aabb b = cell;
    b.hi[axis] = pos;
    return b;
}
Aabb above(const Aabb& cell, int axis, float pos) {
    Aabb b = cell;
    b.lo[axis] = pos;
    return b;
}

class Builder {
public:
    Builder(const TriangleSoup& soup, const KdBuilder::Config& config) : soup_(soup), config_(config) {
        const double n = double(std::max<size_t>(soup.size(), 1));
        max_depth_ = config.max_depth > 0 ? config.max_depth : int(std::lround(8.0 + 1.3 * std::log2(n)));
        max_depth_ = std::min(max_depth_, int(gl::kStackSize) - 1);
    }

    bool sah() const { return config_.split == KdBuilder::Split::Sah; }

    // The root's data: every triangle, whole, and (SAH) its sorted events.
    NodeData root() const {
        NodeData d;
        d.items.reserve(soup_.size());
        for (uint32_t i = 0; i < soup_.size(); ++i) d.items.push_back({i, soup_.triangles[i].bounds()});
        if (sah())
            for (int a = 0; a < 3; ++a) {
                d.events[a].reserve(2 * d.items.size());
                for (uint32_t i = 0; i < d.items.size(); ++i) add_events(d.events[a], d.items[i].box, a, i);
                std::sort(d.events[a].begin(), d.events[a].end());
            }
        return d;
    }

    void node(NodeData& data, const Aabb& cell, int depth, int bad_refines, Fragment& out) const {
        const uint32_t index = out.node_count();
        out.nodes.push_back(0);
        out.nodes.push_back(0);
        const size_t n = data.items.size();
        SplitChoice choice;
        if (n > size_t(std::max(config_.leaf_size, 0)) && depth < max_depth_) {
            choice = sah() ? sah_split(data, cell) : median_split(data.items, cell);
            if (sah() && choice.axis >= 0) {
                // pbrt-v3's termination: a split costlier than the leaf is
                // accepted up to three times down a path, never when it is
                // over four times the leaf's cost for a small node.
                const float leaf_cost = config_.intersect_cost * float(n);
                if (choice.cost > leaf_cost) ++bad_refines;
                if ((choice.cost > 4.0f * leaf_cost && n < 16) || bad_refines >= 3) choice.axis = -1;
            }
        }
        NodeData left, right;
        if (choice.axis >= 0) {
            split(data, cell, choice, left, right);
            // A split that hands every triangle to both sides makes no progress.
            if (left.items.size() == n && right.items.size() == n) choice.axis = -1;
        }
        if (choice.axis < 0) {
            out.nodes[2 * index] = uint32_t(out.refs.size());
            out.nodes[2 * index + 1] = uint32_t(n) << 2 | KdTree::kLeaf;
            for (const Item& it : data.items) out.refs.push_back(it.id);
            out.depth = std::max(out.depth, depth);
            return;
        }
        data = NodeData{};  // freed before the children are built
        out.nodes[2 * index] = std::bit_cast<uint32_t>(choice.pos);
        const Aabb lcell = below(cell, choice.axis, choice.pos), rcell = above(cell, choice.axis, choice.pos);
        uint32_t above_index;
        if (n > kParallelNode) {
            Fragment lo, hi;
            tbb::parallel_invoke([&] { node(left, lcell, depth + 1, bad_refines, lo); },
                                 [&] { node(right, rcell, depth + 1, bad_refines, hi); });
            out.append(lo);
            above_index = out.node_count();
            out.append(hi);
        } else {
            node(left, lcell, depth + 1, bad_refines, out);
            left = NodeData{};
            above_index = out.node_count();
            node(right, rcell, depth + 1, bad_refines, out);
        }
        if (out.node_count() >= (1u << 30)) throw std::runtime_error("kd-tree: more than 2^30 nodes");
        out.nodes[2 * index + 1] = above_index << 2 | uint32_t(choice.axis);
    }

private:
    // Wald and Havran's sweep over each axis's sorted events, with the
    // triangles lying in a candidate plane tried on either side.
    SplitChoice sah_split(const NodeData& data, const Aabb& cell) const {
        SplitChoice best[3];
        if (!(cell.area() > 0.0f)) return best[0];
        auto sweep = [&](int axis) { best[axis] = sah_axis(data, cell, axis); };
        if (data.items.size() > kParallelNode) {
            tbb::parallel_for(0, 3, sweep);
        } else {
            for (int a = 0; a < 3; ++a) sweep(a);
        }
        SplitChoice b = best[0];
        for (int a = 1; a < 3; ++a)
            if (best[a].cost < b.cost) b = best[a];
        return b;
    }

    // One axis's sweep. A side's area, as a fraction of the cell's, is
    // (2 e1 e2 + 2 (e1 + e2) w) / A for its width w along the axis and the
    // cell's other extents e1, e2.
    SplitChoice sah_axis(const NodeData& data, const Aabb& cell, int axis) const {
        SplitChoice best;
        const float lo = cell.lo[axis], hi = cell.hi[axis];
        if (!(hi > lo)) return best;  // a flat cell cannot be cut along its flat axis
        const glm::vec3 e = cell.extent();
        const float e1 = e[(axis + 1) % 3], e2 = e[(axis + 2) % 3];
        const float inv_area = 1.0f / cell.area();
        const float cap = 2.0f * e1 * e2 * inv_area, side = 2.0f * (e1 + e2) * inv_area;
        const size_t n = data.items.size();
        const std::vector<Event>& events = data.events[axis];
        size_t n_left = 0, n_right = n;
        for (size_t i = 0; i < events.size();) {
            const float p = events[i].pos;
            size_t ends = 0, planar = 0, starts = 0;
            for (; i < events.size() && events[i].pos == p && events[i].type() == kEnd; ++i) ++ends;
            for (; i < events.size() && events[i].pos == p && events[i].type() == kPlanar; ++i) ++planar;
            for (; i < events.size() && events[i].pos == p && events[i].type() == kStart; ++i) ++starts;
            n_right -= planar + ends;
            // Inside the cell; on its faces only to cut off the triangles lying there.
            if ((p > lo && p < hi) || (planar > 0 && (p == lo || p == hi))) {
                const float below_area = cap + side * (p - lo);
                const float above_area = cap + side * (hi - p);
                for (bool planar_left : {true, false}) {
                    // On a face, the triangles lying there go into the flat cell, or
                    // nothing would be cut off (the other side is the whole cell).
                    if ((p == lo && !planar_left) || (p == hi && planar_left)) continue;
                    const size_t nl = n_left + (planar_left ? planar : 0);
                    const size_t nr = n_right + (planar_left ? 0 : planar);
                    const float bonus = nl == 0 || nr == 0 ? 1.0f - config_.empty_bonus : 1.0f;
                    const float cost = config_.traversal_cost +
                                       config_.intersect_cost * bonus * (below_area * float(nl) + above_area * float(nr));
                    if (cost < best.cost) best = SplitChoice{axis, p, planar_left, cost};
                }
            }
            n_left += starts + planar;
        }
        return best;
    }

    // The lecture's split: the cell's longest axis, at the median of the
    // triangles' (clipped) centres along it; none where that falls on the
    // cell's face.
    SplitChoice median_split(const std::vector<Item>& items, const Aabb& cell) const {
        SplitChoice c;
        const int axis = cell.longest_axis();
        std::vector<float> centres;
        centres.reserve(items.size());
        for (const Item& it : items) centres.push_back(0.5f * (it.box.lo[axis] + it.box.hi[axis]));
        auto mid = centres.begin() + std::ptrdiff_t(centres.size() / 2);
        std::nth_element(centres.begin(), mid, centres.end());
        if (*mid > cell.lo[axis] && *mid < cell.hi[axis]) {
            c.axis = axis;
            c.pos = *mid;
            c.cost = 0.0f;
        }
        return c;
    }

    // Below, above or both, by the part of the triangle in the cell: a box
    // that ends at the plane is below only, one that starts there above only,
    // one lying in it on the chosen side. A triangle on both sides is
    // clipped anew to each child's cell; one wholly on a side keeps its box,
    // and (SAH) its events keep their order.
    void split(const NodeData& data, const Aabb& cell, const SplitChoice& c, NodeData& left, NodeData& right) const {
        const Aabb lcell = below(cell, c.axis, c.pos), rcell = above(cell, c.axis, c.pos);
        constexpr uint32_t kNone = ~0u;
        const size_t n = data.items.size();
        std::vector<uint32_t> to_left(n, kNone), to_right(n, kNone);
        std::vector<uint32_t> both;
        for (uint32_t i = 0; i < n; ++i) {
            const Item& it = data.items[i];
            const float lo = it.box.lo[c.axis], hi = it.box.hi[c.axis];
            bool l, r;
            if (lo == hi && lo == c.pos) {
                l = c.planar_left;
                r = !c.planar_left;
            } else {
                l = lo < c.pos;
                r = hi > c.pos;
            }
            if (l && r) {
                both.push_back(i);
                to_left[i] = uint32_t(left.items.size());
                left.items.push_back({it.id, child_box(it, lcell)});
                to_right[i] = uint32_t(right.items.size());
                right.items.push_back({it.id, child_box(it, rcell)});
            } else if (l) {
                to_left[i] = uint32_t(left.items.size());
                left.items.push_back(it);
            } else {
                to_right[i] = uint32_t(right.items.size());
                right.items.push_back(it);
            }
        }
        if (!sah()) return;
        auto axis_events = [&](int a) {
            // One pass over the parent's events: each triangle wholly on one
            // side keeps its events, renumbered, in order.
            std::vector<Event> kept[2];
            kept[0].reserve(data.events[a].size());
            kept[1].reserve(data.events[a].size());
            for (const Event& e : data.events[a]) {
                const uint32_t i = e.item(), l = to_left[i], r = to_right[i];
                if (r == kNone) kept[0].push_back({e.pos, l << 2 | e.type()});
                else if (l == kNone) kept[1].push_back({e.pos, r << 2 | e.type()});
            }
            for (int k = 0; k < 2; ++k) {
                NodeData& side = k == 0 ? left : right;
                const std::vector<uint32_t>& map = k == 0 ? to_left : to_right;
                std::vector<Event> fresh;
                fresh.reserve(2 * both.size());
                for (uint32_t i : both) add_events(fresh, side.items[map[i]].box, a, map[i]);
                std::sort(fresh.begin(), fresh.end());
                side.events[a].resize(kept[k].size() + fresh.size());
                std::merge(kept[k].begin(), kept[k].end(), fresh.begin(), fresh.end(), side.events[a].begin());
            }
        };
        if (n > kParallelNode) {
            tbb::parallel_for(0, 3, axis_events);
        } else {
            for (int a = 0; a < 3; ++a) axis_events(a);
        }
    }

    // The triangle's part in a child cell; where double clipping finds none
    // (a triangle that only touches the cell, within rounding), the parent's
    // box held to the cell, so no reference is ever dropped.
    Aabb child_box(const Item& it, const Aabb& child) const {
        Aabb b = clipped_bounds(soup_.triangles[it.id], child);
        if (!b.empty()) return b;
        for (int a = 0; a < 3; ++a) {
            b.lo[a] = std::clamp(it.box.lo[a], child.lo[a], child.hi[a]);
            b.hi[a] = std::clamp(it.box.hi[a], b.lo[a], child.hi[a]);
        }
        return b;
    }

    const TriangleSoup& soup_;
    const KdBuilder::Config& config_;
    int max_depth_ = 0;
};

}  // namespace

KdTree KdBuilder::build(const TriangleSoup& soup, const Config& config) {
    if (config.leaf_size < 1 || config.max_depth < 0 || !(config.traversal_cost > 0.0f) ||
        !(config.intersect_cost > 0.0f) || !(config.empty_bonus >= 0.0f && config.empty_bonus < 1.0f))
        throw std::invalid_argument("kd-tree: leaf size >= 1, max depth >= 0, positive costs and an empty bonus "
                                    "in [0, 1) expected");
    KdTree tree;
    for (const Triangle& t : soup.triangles) tree.bounds.grow(t.bounds());
    if (tree.bounds.empty()) tree.bounds = Aabb{glm::vec3(0.0f), glm::vec3(0.0f)};
    tree.triangles.reserve(soup.size());
    for (uint32_t i = 0; i < soup.size(); ++i) tree.triangles.push_back(gpu_triangle(soup, i));
    const Builder builder(soup, config);
    NodeData root = builder.root();
    Fragment all;
    builder.node(root, tree.bounds, 0, 0, all);
    tree.nodes = std::move(all.nodes);
    tree.refs = std::move(all.refs);
    tree.depth = all.depth;
    return tree;
}

namespace {

struct Todo {
    uint32_t node;
    float tmin, tmax;
};

}  // namespace

Hit trace_cpu(const KdTree& tree, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy) {
    const RayPrep r(ray, accuracy);
    Hit hit = miss();
    float best = r.tmax;
    float leave = 0.0f;
    const float enter = intersect_box(r, tree.bounds.lo, tree.bounds.hi, best, leave);
    if (!(enter < gl::kMissT) || tree.nodes.empty()) return hit;
    Todo stack[gl::kStackSize];
    int sp = 0;
    Todo cur{0, enter, leave};
    for (;;) {
        // A cell that starts beyond the best hit holds no closer one. It is
        // skipped, not taken as the end: a ray lying in a split plane pushes
        // the second side with its whole interval, below later, farther cells.
        if (padded(r, best) < cur.tmin) {
            if (sp == 0) return hit;
            cur = stack[--sp];
            continue;
        }
        const uint32_t n = cur.node;
        if (!tree.is_leaf(n)) {
            if (counts) ++counts->nodes;
            const uint32_t axis = tree.axis(n);
            const float p = tree.split(n);
            const float o = r.org[axis];
            const bool below_first = o < p || (o == p && r.dir[axis] <= 0.0f);
            const uint32_t first = below_first ? n + 1 : tree.above(n), second = below_first ? tree.above(n) : n + 1;
            if (r.still[axis]) {
                // Along the plane: the side holding the origin, both when it lies in it.
                if (o == p) stack[sp++] = Todo{second, cur.tmin, cur.tmax};
                cur.node = first;
                continue;
            }
            const float tp = (p - o) * r.inv_dir[axis];
            const float pad = r.robust_box ? std::fabs(tp) * gl::kBoxPadding : 0.0f;
            // tp's sign is exact (p - o is, where they are close). At 0 the origin
            // lies on the plane: the ray runs in the first side, and meets the
            // second only at t = 0 (a triangle lying in the plane, there).
            if (tp == 0.0f) {
                if (cur.tmin <= 0.0f) stack[sp++] = Todo{second, cur.tmin, cur.tmin};
                cur.node = first;
            } else if (tp < 0.0f || tp - pad > padded(r, cur.tmax)) {
                cur.node = first;  // the plane lies behind the origin, or beyond the interval
            } else if (tp + pad < cur.tmin) {
                cur.node = second;  // crossed before the interval starts
            } else {
                stack[sp++] = Todo{second, std::max(tp - pad, cur.tmin), cur.tmax};
                cur = Todo{first, cur.tmin, std::min(tp + pad, cur.tmax)};
            }
            continue;
        }
        const uint32_t begin = tree.first_ref(n), end = begin + tree.ref_count(n);
        for (uint32_t i = begin; i < end; ++i) {
            if (counts) ++counts->triangles;
            if (test_triangle(r, tree.triangles[tree.refs[i]], best, hit) && query == Query::Any) return hit;
        }
        if (sp == 0) return hit;
        cur = stack[--sp];
    }
}

}  // namespace canopy
