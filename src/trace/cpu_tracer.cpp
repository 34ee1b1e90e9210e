#include "trace/cpu_tracer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace canopy {

std::vector<Hit> CpuTracer::trace(std::span<const Ray> rays, Query query) {
    std::vector<Hit> hits(rays.size());
    const auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 256), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t i = range.begin(); i != range.end(); ++i) hits[i] = trace_cpu(structure_, rays[i], query, nullptr, accuracy_);
    });
    trace_ms_ = ms_since(start);
    return hits;
}

}  // namespace canopy
