#include "trace/ray_order.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <tbb/parallel_sort.h>

namespace canopy {
namespace {

// The 10 low bits of x spread to every third bit.
uint32_t spread3(uint32_t x) {
    x &= 0x3FFu;
    x = (x | (x << 16)) & 0x030000FFu;
    x = (x | (x << 8)) & 0x0300F00Fu;
    x = (x | (x << 4)) & 0x030C30C3u;
    x = (x | (x << 2)) & 0x09249249u;
    return x;
}

}  // namespace

std::vector<uint32_t> morton_order(std::span<const Ray> rays) {
    glm::vec3 lo(INFINITY), hi(-INFINITY);
    for (const Ray& r : rays) {
        const glm::vec3 o = origin(r);
        if (std::isfinite(o.x) && std::isfinite(o.y) && std::isfinite(o.z)) {
            lo = glm::min(lo, o);
            hi = glm::max(hi, o);
        }
    }
    const glm::vec3 span = glm::max(hi - lo, glm::vec3(1e-30f));
    std::vector<uint64_t> keyed(rays.size());
    for (size_t i = 0; i < rays.size(); ++i) {
        const Ray& r = rays[i];
        const glm::vec3 o = origin(r);
        uint32_t q[3];
        for (int a = 0; a < 3; ++a) {
            const float f = (o[a] - lo[a]) / span[a] * 1023.0f;
            q[a] = f >= 0.0f ? uint32_t(std::min(f, 1023.0f)) : 0u;  // NaN and below: 0
        }
        const uint32_t octant = (r.dir.x > 0.0f ? 4u : 0u) | (r.dir.y > 0.0f ? 2u : 0u) | (r.dir.z > 0.0f ? 1u : 0u);
        const uint64_t key = (uint64_t(octant) << 30) | spread3(q[0]) | (spread3(q[1]) << 1) | (spread3(q[2]) << 2);
        keyed[i] = (key << 31) | uint64_t(i);  // the index breaks ties: stable, and recovered below
    }
    tbb::parallel_sort(keyed.begin(), keyed.end());
    std::vector<uint32_t> order(rays.size());
    for (size_t k = 0; k < keyed.size(); ++k) order[k] = uint32_t(keyed[k] & 0x7FFFFFFFu);
    return order;
}

}  // namespace canopy
