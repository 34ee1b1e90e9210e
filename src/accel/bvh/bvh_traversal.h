// The BVH's reference traversal on the CPU: the flattened BVH exactly as the
// GPU kernel walks it.
#pragma once

#include "accel/accuracy.h"
#include "accel/bvh/flat_bvh.h"
#include "accel/ray.h"

namespace canopy {

// Stack-based closest hit, nearer child first, or any hit, farther child
// first: the algorithm of shaders/traverse_bvh.glsl.
// With `counts`, adds the interior nodes visited and triangles tested.
// `accuracy` picks the box and triangle tests (its origin method is the
// renderer's business).
Hit trace_cpu(const FlatBvh& bvh, const Ray& ray, Query query = Query::Closest, TraversalCounts* counts = nullptr,
              const Accuracy& accuracy = {});

}  // namespace canopy
