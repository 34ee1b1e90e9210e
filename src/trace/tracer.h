// One question, several answerers: closest (or any) hits for a batch of rays.
// The GPU kernels, Embree and the CPU reference traversal implement it, so any
// two can be compared on identical rays with one loop.
#pragma once

#include <chrono>
#include <span>
#include <string>
#include <vector>

#include "accel/ray.h"

namespace canopy {

class Tracer {
public:
    virtual ~Tracer() = default;
    virtual std::string name() const = 0;
    // Query::Any (shadow rays): each hit record is some hit in [tmin, tmax),
    // not necessarily the closest, or a miss.
    virtual std::vector<Hit> trace(std::span<const Ray> rays, Query query = Query::Closest) = 0;
    // Build time of the structure, and the time of the last trace() (GPU
    // timestamps for the GPU tracer, wall clock otherwise), in milliseconds.
    double build_ms() const { return build_ms_; }
    double trace_ms() const { return trace_ms_; }

protected:
    double build_ms_ = 0.0;
    double trace_ms_ = 0.0;
};

// Wall-clock milliseconds since `start` (std::chrono::steady_clock).
double ms_since(std::chrono::steady_clock::time_point start);

}  // namespace canopy
