#include "trace/compare.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <glm/glm.hpp>

namespace canopy {

std::string Agreement::summary() const {
    std::ostringstream s;
    s << rays << " rays, " << hits << " reference hits, " << hit_miss_differ << " hit/miss differ, " << id_differ_tie
      << " ties on shared edges, " << edge_ambiguous << " on silhouette edges, " << id_differ_not_tie
      << " wrong triangle, " << t_differ << " wrong t, max relative t difference " << max_rel_t;
    if (!first_failure.empty()) s << "; first: " << first_failure;
    return s.str();
}

double edge_distance(const TriangleSoup& soup, const Ray& ray, uint32_t id) {
    const Triangle& t = soup.triangles[id];
    const glm::dvec3 o(origin(ray)), d(direction(ray)), a(t.v[0]), e1 = glm::dvec3(t.v[1]) - a,
        e2 = glm::dvec3(t.v[2]) - a;
    const glm::dvec3 p = glm::cross(d, e2), q = glm::cross(o - a, e1);
    const double det = glm::dot(e1, p);
    if (det == 0.0) return 0.0;
    const double u = glm::dot(o - a, p) / det, v = glm::dot(d, q) / det;
    return std::min({std::fabs(u), std::fabs(v), std::fabs(1.0 - u - v)});
}

Agreement compare_hits(const std::vector<Ray>& rays, const std::vector<Hit>& reference,
                       const std::vector<Hit>& other, double rel_tol, const TriangleSoup* soup, bool grazing) {
    auto grazing_factor = [&](const Ray& ray, uint32_t id) {
        if (!soup || !grazing || id >= soup->size()) return 1.0;
        const Triangle& t = soup->triangles[id];
        glm::dvec3 n = glm::cross(glm::dvec3(t.v[1] - t.v[0]), glm::dvec3(t.v[2] - t.v[0]));
        glm::dvec3 d(direction(ray));
        double c = std::fabs(glm::dot(n, d)) / std::max(glm::length(n) * glm::length(d), 1e-300);
        return 1.0 / std::max(c, 1e-3);
    };
    Agreement a;
    a.rays = reference.size();
    for (size_t i = 0; i < reference.size(); ++i) {
        const Hit& r = reference[i];
        const Hit& o = other[i];
        a.hits += is_hit(r);
        auto fail = [&](const char* what) {
            if (!a.first_failure.empty()) return;
            std::ostringstream s;
            s << what << " at ray " << i << " (o " << rays[i].origin.x << ' ' << rays[i].origin.y << ' '
              << rays[i].origin.z << " d " << rays[i].dir.x << ' ' << rays[i].dir.y << ' ' << rays[i].dir.z
              << "): reference t " << r.t << " id " << r.triangle << ", other t " << o.t << " id " << o.triangle;
            a.first_failure = s.str();
        };
        if (is_hit(r) != is_hit(o)) {
            ++a.hit_miss_differ;
            fail("hit/miss differ");
            continue;
        }
        if (!is_hit(r)) continue;
        const double dt = std::fabs(double(r.t) - double(o.t));
        const double rel = dt / std::max(std::fabs(double(r.t)), 1e-30);
        const double tol = rel_tol * std::max(grazing_factor(rays[i], r.triangle), grazing_factor(rays[i], o.triangle));
        a.max_rel_t = std::max(a.max_rel_t, rel);
        const double len = glm::length(glm::dvec3(direction(rays[i])));
        const double scale = double(std::max({std::fabs(rays[i].origin.x), std::fabs(rays[i].origin.y), std::fabs(rays[i].origin.z)})) + std::fabs(double(r.t)) * len;
        if (r.triangle != o.triangle) {
            if (rel <= tol) {
                ++a.id_differ_tie;
            } else if (soup && std::min(edge_distance(*soup, rays[i], r.triangle),
                                        edge_distance(*soup, rays[i], o.triangle)) < 1e-5) {
                ++a.edge_ambiguous;
            } else {
                ++a.id_differ_not_tie;
                fail("different triangle at a different t");
            }
        } else if (dt * len > tol * scale) {
            ++a.t_differ;
            fail("same triangle, different t");
        }
    }
    return a;
}


}  // namespace canopy
