// Rays and hits on the CPU are the GPU records themselves (shaders/layout.h),
// so a ray buffer can go to any tracer unchanged.
#pragma once

#include <cmath>
#include <limits>

#include <glm/glm.hpp>

#include "layout.h"
#include "scene/triangle_soup.h"

namespace canopy {

using Ray = gl::GpuRay;
using Hit = gl::GpuHit;

// What a trace answers: the closest hit in [tmin, tmax), or any hit there
// (shadow rays: the walk stops at the first occluder it finds, whose record
// is returned; which one it is depends on the structure).
enum class Query { Closest, Any };

// What one traversal did, summed over the rays it is passed to: interior
// nodes visited (grid: cells visited) and triangles tested (canopy bench's
// nodes and triangles per ray, from the CPU reference of each kernel).
struct TraversalCounts {
    uint64_t nodes = 0;
    uint64_t triangles = 0;
};

inline Ray make_ray(const glm::vec3& o, const glm::vec3& d, float tmin = 0.0f,
                    float tmax = std::numeric_limits<float>::infinity()) {
    return Ray{{o.x, o.y, o.z}, tmin, {d.x, d.y, d.z}, tmax};
}
inline Hit miss() { return Hit{std::numeric_limits<float>::infinity(), gl::kNoHit, 0.0f, 0.0f}; }
inline bool is_hit(const Hit& h) { return h.triangle != gl::kNoHit; }
// The GPU layout's float triples and glm's vectors, both ways.
inline gl::vec3 to_gl(const glm::vec3& v) { return {v.x, v.y, v.z}; }
inline glm::vec3 to_glm(const gl::vec3& v) { return {v.x, v.y, v.z}; }

// Triangle `id` of the soup as the kernels read it (GpuTriangle): its
// vertices, its id and its material.
inline gl::GpuTriangle gpu_triangle(const TriangleSoup& soup, uint32_t id) {
    const Triangle& t = soup.triangles[id];
    return gl::GpuTriangle{to_gl(t.v[0]), id, to_gl(t.v[1]), soup.material_of(id), to_gl(t.v[2]), 0};
}

inline glm::vec3 origin(const Ray& r) { return {r.origin.x, r.origin.y, r.origin.z}; }
inline glm::vec3 direction(const Ray& r) { return {r.dir.x, r.dir.y, r.dir.z}; }

}  // namespace canopy
