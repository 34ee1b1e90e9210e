// The LBVH's box: plain glm corners, and the bounds of a triangle in the
// soup's layout or the GPU's. Shared by the Morton codes, the Karras tree
// and the SAH-built top.
#pragma once

#include <cmath>

#include <glm/glm.hpp>

#include "layout.h"
#include "scene/triangle_soup.h"

namespace canopy::lbvh {

// Trivially constructible box: written before read.
struct Box {
    glm::vec3 lo, hi;
    float area() const {
        const glm::vec3 e = hi - lo;
        return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
    // For the binned SAH (accel/bvh/binned_sah.h): the bins start empty and
    // grow as join() does, so a bin's box is its items' joined in order.
    static Box empty() { return Box{glm::vec3(INFINITY), glm::vec3(-INFINITY)}; }
    void grow(const Box& b);
    float sah_area() const { return area(); }
};

inline Box join(const Box& a, const Box& b) { return Box{glm::min(a.lo, b.lo), glm::max(a.hi, b.hi)}; }
inline void Box::grow(const Box& b) { *this = join(*this, b); }
inline Aabb to_aabb(const Box& b) { return Aabb{b.lo, b.hi}; }

[[gnu::always_inline]] inline Box bounds(const Triangle& t) {
    return Box{glm::min(glm::min(t.v[0], t.v[1]), t.v[2]), glm::max(glm::max(t.v[0], t.v[1]), t.v[2])};
}

[[gnu::always_inline]] inline Box bounds(const gl::GpuTriangle& t) {
    const glm::vec3 a(t.v0.x, t.v0.y, t.v0.z), b(t.v1.x, t.v1.y, t.v1.z), c(t.v2.x, t.v2.y, t.v2.z);
    return Box{glm::min(glm::min(a, b), c), glm::max(glm::max(a, b), c)};
}

}  // namespace canopy::lbvh
