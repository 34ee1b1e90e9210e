// The project's rule for comparing two tracers' hits on the same rays: what
// the tests hold every structure to (against Embree and the CPU reference),
// and what canopy bench checks before it reports a kernel's speed.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "accel/ray.h"
#include "scene/triangle_soup.h"

namespace canopy {

struct Agreement {
    size_t rays = 0, hits = 0;       // hits counted in the reference
    size_t hit_miss_differ = 0;      // one tracer hit, the other missed
    size_t id_differ_tie = 0;        // different triangle, same t (within tolerance): a shared edge
    size_t id_differ_not_tie = 0;    // different triangle at a different t: wrong
    size_t edge_ambiguous = 0;       // different t because the ray passes within float error of an edge
    size_t t_differ = 0;             // same triangle, t outside tolerance: wrong
    double max_rel_t = 0.0;
    std::string first_failure;

    // Rays on which the two tracers see the same surface: a hit/miss
    // difference or an edge the ray passes within float error of (where one
    // tracer hits the edge's triangle and the other the surface behind it) is
    // the same kind of rounding disagreement, and both count against it.
    double hit_miss_agreement() const {
        return rays ? 1.0 - double(hit_miss_differ + edge_ambiguous) / rays : 1.0;
    }
    std::string summary() const;
};

// The comparison rule of the project: where both hit, the triangle id may
// differ only if both t agree within `rel_tol` relative (a tie on a shared
// edge). Where the id is the same, the two hit points must agree within
// `rel_tol` of the coordinates' magnitude (|o| + t|d|, max norm): relative t
// is the wrong yardstick there, as a hit at t much smaller than |o| carries an
// absolute error of about eps * |o|.
//
// With `soup` given, two different triangles at different t are an edge
// ambiguity (counted with the hit/miss differences) when, in double precision,
// the ray passes within 1e-5 (barycentric) of the edge of either. With
// `grazing` too, both bounds are divided by |cos| of the angle between the ray
// and the hit triangle's normal (at least 1e-3): a grazing hit's t is
// ill-conditioned by exactly that factor, whichever tracer computes it.
// (edge_distance: the smallest barycentric distance, in double precision, of
// the ray's line to the edges of triangle `id`.)
double edge_distance(const TriangleSoup& soup, const Ray& ray, uint32_t id);

Agreement compare_hits(const std::vector<Ray>& rays, const std::vector<Hit>& reference,
                       const std::vector<Hit>& other, double rel_tol, const TriangleSoup* soup = nullptr,
                       bool grazing = false);

}  // namespace canopy
