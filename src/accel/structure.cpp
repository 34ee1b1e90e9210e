#include "accel/structure.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <stdexcept>

#include "accel/cpu_traversal.h"

namespace canopy {
namespace {

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

const char* accel_name(Accel a) {
    switch (a) {
        case Accel::Sah: return "sah";
        case Accel::Lbvh: return "lbvh";
        case Accel::Grid: return "grid";
        case Accel::Embree: return "embree";
    }
    return "?";
}

Accel parse_accel(const std::string& name) {
    std::string n = name;
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
    for (Accel a : {Accel::Sah, Accel::Lbvh, Accel::Grid, Accel::Embree})
        if (n == accel_name(a)) return a;
    throw std::invalid_argument("unknown structure '" + name + "' (sah, lbvh, grid or embree)");
}

Structure build_structure(const TriangleSoup& soup, Accel accel, const BuildOptions& options) {
    Structure s;
    s.accel = accel;
    const auto start = std::chrono::steady_clock::now();
    switch (accel) {
        case Accel::Sah:
        case Accel::Lbvh: {
            const Bvh bvh = accel == Accel::Sah ? SahBuilder::build(soup, options.sah)
                                                : LbvhBuilder::build(soup, options.lbvh);
            FlatBvh flat = flatten_child_bounds(bvh, soup);
            const double ms = ms_between(start, std::chrono::steady_clock::now());
            s.stats = bvh_stats(accel_name(accel), bvh, flat, ms);
            s.flat = std::move(flat);
            break;
        }
        case Accel::Grid: {
            const Grid grid = GridBuilder::build(soup, options.grid);
            FlatGrid flat = flatten_grid(grid, soup);
            const double ms = ms_between(start, std::chrono::steady_clock::now());
            s.stats = grid_stats("grid", grid, flat, ms);
            s.flat = std::move(flat);
            break;
        }
        case Accel::Embree:
            throw std::invalid_argument("build_structure: Embree builds its own structure (use EmbreeTracer)");
    }
    return s;
}

Hit trace_cpu(const Structure& s, const Ray& ray, Query query, TraversalCounts* counts, const Accuracy& accuracy) {
    if (const FlatBvh* b = s.bvh()) return trace_cpu(*b, ray, query, counts, accuracy);
    return trace_cpu(*s.grid(), ray, query, counts, accuracy);
}

}  // namespace canopy
