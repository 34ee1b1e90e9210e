#include "accel/brute_force.h"

#include "accel/intersect.h"

namespace canopy {

Hit trace_closest_brute_force(const TriangleSoup& soup, const Ray& ray, const Accuracy& accuracy) {
    const RayPrep r(ray, accuracy);
    Hit hit = miss();
    float best = r.tmax;
    for (uint32_t id = 0; id < soup.size(); ++id) {
        const Triangle& tri = soup.triangles[id];
        float t, u, v;
        if (intersect_triangle(r, tri.v[0], tri.v[1], tri.v[2], best, t, u, v)) {
            best = t;
            hit = Hit{t, id, u, v};
        }
    }
    return hit;
}

}  // namespace canopy
