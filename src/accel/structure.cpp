#include "accel/structure.h"

#include <chrono>
#include <functional>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>


namespace canopy {
namespace {

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

// Whether a triangle has zero area: its edge vectors' cross product is zero,
// computed in double from the float vertices (exact for the differences and
// products of coordinates of similar magnitude, so collinear points and
// repeated vertices read as exactly zero). No ray can hit such a triangle,
// but a float test can: sheared into the ray's frame, three collinear points
// round to a sliver of non-zero area (pbrt-v4's Triangle.BadCases), so the
// structures leave them out, as pbrt-v4 rejects them up front.
bool zero_area(const Triangle& t) {
    const glm::dvec3 a(t.v[0]), e1 = glm::dvec3(t.v[1]) - a, e2 = glm::dvec3(t.v[2]) - a;
    const glm::dvec3 c = glm::cross(e1, e2);
    return c.x == 0.0 && c.y == 0.0 && c.z == 0.0;
}

}  // namespace

Structure build_structure(const TriangleSoup& input, const StructureType& type, const Params& params) {
    Structure s;
    const auto start = std::chrono::steady_clock::now();
    // Zero-area triangles are left out (see zero_area); the rest keep their
    // ids. A soup of nothing else is built as it is.
    // Counted in parallel first: most scenes have none, and then the soup is
    // used as it is, without a list of ids.
    const size_t zero = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, input.size(), 8192), size_t(0),
        [&](const tbb::blocked_range<size_t>& r, size_t z) {
            for (size_t i = r.begin(); i != r.end(); ++i) z += zero_area(input.triangles[i]);
            return z;
        },
        std::plus<>());
    std::vector<uint32_t> ids;
    TriangleSoup kept;
    if (zero > 0 && zero < input.size()) {
        ids.reserve(input.size() - zero);
        for (uint32_t i = 0; i < input.size(); ++i)
            if (!zero_area(input.triangles[i])) ids.push_back(i);
    }
    const bool filtered = !ids.empty();
    if (filtered) {
        kept.triangles.reserve(ids.size());
        for (uint32_t i : ids) kept.triangles.push_back(input.triangles[i]);
        if (input.material.size() == input.size())
            for (uint32_t i : ids) kept.material.push_back(input.material[i]);
    }
    const TriangleSoup& soup = filtered ? kept : input;
    s = type.build(soup, params);
    s.type = &type;
    // Just built, so not shared yet: the ids go back to the input's.
    if (filtered)
        for (const gl::GpuTriangle& t : s.gpu.triangles) const_cast<gl::GpuTriangle&>(t).id = ids[t.id];
    const double ms = ms_between(start, std::chrono::steady_clock::now());
    s.stats = type.stats(s, params);
    s.stats.name = type.name;
    s.stats.build_ms = ms;
    s.stats.zero_area = filtered ? input.size() - ids.size() : 0;
    return s;
}

Structure build_structure(const TriangleSoup& soup, const std::string& name, const Params& params) {
    return build_structure(soup, structure_type(name), params);
}

Hit trace_cpu(const Structure& s, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy) {
    return s.type->trace_cpu(s, ray, query, counts, accuracy);
}

}  // namespace canopy
