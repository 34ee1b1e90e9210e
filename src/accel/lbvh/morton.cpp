// Morton codes of the triangles' centroids (step 1 of the LBVH after T.
// Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees, and
// k-d Trees", High Performance Graphics 2012).
//
// Per triangle, in parallel: the centre of its bounds. The centres' bounds
// give the quantisation grid: 2^21 cells per axis, cell
// q = min(2^21 - 1, floor((c - lo) * (2^21 / extent))) in float; an axis of
// zero (or non-finite) centroid extent quantises to 0 instead of dividing.
// The three 21-bit cells interleave (x highest) into a 63-bit Morton code.
#include "accel/lbvh/morton.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "accel/lbvh/box.h"

namespace canopy::lbvh {
namespace {

constexpr size_t kGrain = 4096;  // parallel_for grain for per-element passes

// 21 low bits of x spread to every third bit.
uint64_t spread_bits(uint64_t x) {
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
}

}  // namespace

void morton_codes(const TriangleSoup& soup, uint64_t* keys, uint32_t* ids) {
    const size_t n = soup.size();
    struct Bounds {
        glm::vec3 lo{INFINITY}, hi{-INFINITY};
    };
    const Bounds cb = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, n, kGrain), Bounds{},
        [&](const tbb::blocked_range<size_t>& r, Bounds acc) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const Box b = bounds(soup.triangles[i]);
                const glm::vec3 c = 0.5f * (b.lo + b.hi);  // Aabb::center()
                acc.lo = glm::min(acc.lo, c);
                acc.hi = glm::max(acc.hi, c);
            }
            return acc;
        },
        [](Bounds a, const Bounds& b) {
            a.lo = glm::min(a.lo, b.lo);
            a.hi = glm::max(a.hi, b.hi);
            return a;
        });
    glm::vec3 scale;
    for (int a = 0; a < 3; ++a) {
        const float extent = cb.hi[a] - cb.lo[a];
        const float s = 2097152.0f / extent;  // 2^21 cells
        scale[a] = (extent > 0.0f && std::isfinite(s)) ? s : 0.0f;
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, kGrain), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const Box b = bounds(soup.triangles[i]);
            const glm::vec3 c = 0.5f * (b.lo + b.hi);
            uint64_t q[3];
            for (int a = 0; a < 3; ++a) {
                const float f = (c[a] - cb.lo[a]) * scale[a];
                q[a] = f >= 2097151.0f ? 2097151u : static_cast<uint64_t>(std::max(f, 0.0f));
            }
            keys[i] = spread_bits(q[0]) << 2 | spread_bits(q[1]) << 1 | spread_bits(q[2]);
            ids[i] = static_cast<uint32_t>(i);
        }
    });
}

}  // namespace canopy::lbvh
