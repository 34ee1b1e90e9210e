// The double-precision oracle of `canopy verify` and the tests: every
// triangle, Woop, Benthin and Wald's watertight edge test evaluated in double,
// t from the triangle's plane (the float ray and vertices are exact in double,
// and the test's rounding is 2^-29 times smaller than float's), so its answer
// stands for the exact one except where the exact answer itself is on a
// knife's edge. Those rays are flagged, so a comparison can leave them out or
// judge them by what the geometry guarantees instead.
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

// The exact t at which the ray's line meets the triangle's plane (the float
// triangle and ray, in double), NaN when the ray is parallel to it or the
// triangle has no plane.
double plane_t(const Triangle& triangle, const Ray& ray);

// How far the t of a float tracer may honestly stray from plane_t on a hit
// of this triangle: the change of t when each coordinate of the vertices, the
// origin and the direction moves by `roundings` float roundings of itself
// (the plane moves by sum |n_j| |x_j| eps, n the unit normal, seen along the
// ray over |n . d|). Where the triangle sits far from the origin along its
// normal, or the ray grazes it, float input pins t no better than this.
double plane_t_conditioning(const Triangle& triangle, const Ray& ray, double t, double roundings = 8.0);

// One triangle against the ray's line, in double: `margin`, the least
// barycentric weight (>= 0: the line meets it), and `float_band`, the margin
// within which a float watertight test's rounding of its sheared coordinates
// and edge functions can flip that answer (32 float roundings of the largest
// translated coordinate, squared, over the determinant: wide for a needle seen
// edge-on, where the projected triangle is thinner than the rounding).
// `valid` is false where the determinant is 0.
struct LineTest {
    bool valid = false;
    double margin = 0.0, float_band = 0.0;
};
LineTest line_test(const Triangle& triangle, const Ray& ray);

// |a - b| <= ulps * ulp(max(|a|, |b|)) in float, the tolerance Embree's
// verify uses for t (16 ulp).
bool within_ulps(double a, double b, double ulps = 16.0);

}  // namespace canopy::verify
