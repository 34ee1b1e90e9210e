#include "trace/embree_bvh.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <vector>

#include "trace/embree_tracer.h"

namespace canopy {
namespace {

// The tree rtcBuildBVH returns, built through its callbacks in Embree's
// thread-local memory; freed with the RTCBVH.
struct Node {
    bool leaf;
    uint32_t count;          // leaf: primitives
    Node* child[2];
    RTCBounds bounds[2];
};

void* create_node(RTCThreadLocalAllocator alloc, unsigned int, void*) {
    void* p = rtcThreadLocalAlloc(alloc, sizeof(Node), 16);
    return new (p) Node{false, 0, {nullptr, nullptr}, {}};
}
void set_children(void* node, void** children, unsigned int count, void*) {
    for (unsigned int i = 0; i < count && i < 2; ++i) static_cast<Node*>(node)->child[i] = static_cast<Node*>(children[i]);
}
void set_bounds(void* node, const RTCBounds** bounds, unsigned int count, void*) {
    for (unsigned int i = 0; i < count && i < 2; ++i) static_cast<Node*>(node)->bounds[i] = *bounds[i];
}
void* create_leaf(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive*, size_t count, void*) {
    void* p = rtcThreadLocalAlloc(alloc, sizeof(Node), 16);
    return new (p) Node{true, static_cast<uint32_t>(count), {nullptr, nullptr}, {}};
}

double area(const RTCBounds& b) {
    double x = std::max(0.0f, b.upper_x - b.lower_x), y = std::max(0.0f, b.upper_y - b.lower_y),
           z = std::max(0.0f, b.upper_z - b.lower_z);
    return 2.0 * (x * y + y * z + z * x);
}

struct Walk {
    double interior_area = 0.0, leaf_cost = 0.0;
    size_t nodes = 0, leaves = 0, refs = 0;
    int depth = 0;
};

void walk(const Node* n, const RTCBounds& b, int depth, Walk& w) {
    ++w.nodes;
    w.depth = std::max(w.depth, depth);
    if (n->leaf) {
        ++w.leaves;
        w.refs += n->count;
        w.leaf_cost += area(b) * n->count;
        return;
    }
    w.interior_area += area(b);
    for (int i = 0; i < 2; ++i)
        if (n->child[i]) walk(n->child[i], n->bounds[i], depth + 1, w);
}

}  // namespace

StructureStats embree_scene_stats(const TriangleSoup& soup, RTCBuildQuality quality, const char* name) {
    EmbreeTracer tracer(soup, quality);
    StructureStats s;
    s.name = name;
    s.build_ms = tracer.build_ms();
    s.references = soup.size();
    return s;
}

StructureStats embree_bvh2_stats(const TriangleSoup& soup, RTCBuildQuality quality, int max_leaf_size) {
    RTCDevice device = rtcNewDevice(nullptr);
    if (!device) throw std::runtime_error("rtcNewDevice failed");
    std::vector<RTCBuildPrimitive> prims(soup.size());
    RTCBounds all{1e30f, 1e30f, 1e30f, 0, -1e30f, -1e30f, -1e30f, 0};
    for (size_t i = 0; i < soup.size(); ++i) {
        const Aabb b = soup.triangles[i].bounds();
        prims[i] = RTCBuildPrimitive{b.lo.x, b.lo.y, b.lo.z, 0, b.hi.x, b.hi.y, b.hi.z, static_cast<unsigned>(i)};
        all.lower_x = std::min(all.lower_x, b.lo.x), all.lower_y = std::min(all.lower_y, b.lo.y);
        all.lower_z = std::min(all.lower_z, b.lo.z), all.upper_x = std::max(all.upper_x, b.hi.x);
        all.upper_y = std::max(all.upper_y, b.hi.y), all.upper_z = std::max(all.upper_z, b.hi.z);
    }
    RTCBVH bvh = rtcNewBVH(device);
    RTCBuildArguments args = rtcDefaultBuildArguments();
    args.buildQuality = quality;
    args.maxBranchingFactor = 2;
    args.maxDepth = 64;
    args.minLeafSize = 1;
    args.maxLeafSize = std::clamp(max_leaf_size, 1, int(RTC_BUILD_MAX_PRIMITIVES_PER_LEAF));
    args.traversalCost = 1.0f;
    args.intersectionCost = 1.0f;
    args.bvh = bvh;
    args.primitives = prims.data();
    args.primitiveCount = prims.size();
    args.primitiveArrayCapacity = prims.size();
    args.createNode = create_node;
    args.setNodeChildren = set_children;
    args.setNodeBounds = set_bounds;
    args.createLeaf = create_leaf;
    const auto start = std::chrono::steady_clock::now();
    const Node* root = static_cast<const Node*>(rtcBuildBVH(&args));
    StructureStats s;
    s.name = "embree-bvh2";
    s.build_ms = ms_since(start);
    if (root) {
        Walk w;
        walk(root, all, 1, w);
        const double root_area = area(all);
        s.nodes = w.nodes;
        s.leaves = w.leaves;
        s.max_depth = w.depth;
        s.references = w.refs;
        s.mean_leaf_tris = w.leaves ? double(w.refs) / w.leaves : 0.0;
        s.sah_cost = root_area > 0 ? (w.interior_area + w.leaf_cost) / root_area : 0.0;
    }
    rtcReleaseBVH(bvh);
    rtcReleaseDevice(device);
    if (!root) throw std::runtime_error("rtcBuildBVH failed");
    return s;
}

}  // namespace canopy
