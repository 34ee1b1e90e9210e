// The double-precision oracle of `canopy verify` and the tests: every
// triangle, Woop, Benthin and Wald's watertight test evaluated in double
// (the float ray and vertices are exact in double, and the test's rounding is
// 2^-29 times smaller than float's), so its answer stands for the exact one
// except where the exact answer itself is on a knife's edge. Those rays are
// flagged, so a comparison can leave them out or judge them by what the
// geometry guarantees instead.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "accel/ray.h"
#include "scene/triangle_soup.h"

namespace canopy::verify {

struct OracleHit {
    bool hit = false;
    double t = 0.0;                 // closest hit's distance (in units of the ray's direction)
    uint32_t triangle = gl::kNoHit;
    double u = 0.0, v = 0.0;        // barycentric weights of v1 and v2 (Embree's convention)
    // Float rounding could turn this hit into a miss or this miss into a hit:
    // the ray passes within `edge_band` (barycentric) of an edge of the
    // closest triangle, or of a triangle it misses in front of the hit (or
    // anywhere, for a miss), or its t is within 16 ulp of tmin or tmax.
    bool near_edge = false;
    // Another triangle is hit within `tie_band` (relative) of t: which
    // triangle a tracer reports is a matter of rounding.
    bool tie = false;
};

struct OracleOptions {
    double edge_band = 1e-5;
    double tie_band = 1e-5;
};

OracleHit trace_oracle(const TriangleSoup& soup, const Ray& ray, const OracleOptions& options = {});
// All rays, on all cores.
std::vector<OracleHit> trace_oracle(const TriangleSoup& soup, std::span<const Ray> rays,
                                    const OracleOptions& options = {});

// |a - b| <= ulps * ulp(max(|a|, |b|)) in float, the tolerance Embree's
// verify uses for t (16 ulp).
bool within_ulps(double a, double b, double ulps = 16.0);

}  // namespace canopy::verify
