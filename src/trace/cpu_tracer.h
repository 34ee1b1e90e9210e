// The CPU reference traversal of our own flattened BVH behind the Tracer
// interface, on all cores via TBB.
#pragma once

#include "accel/flatten.h"
#include "trace/tracer.h"

namespace canopy {

class CpuBvhTracer : public Tracer {
public:
    explicit CpuBvhTracer(const FlatBvh& bvh, double build_ms = 0.0) : bvh_(bvh) { build_ms_ = build_ms; }
    std::string name() const override { return "cpu-sah"; }
    std::vector<Hit> trace(std::span<const Ray> rays) override;

private:
    const FlatBvh& bvh_;
};

}  // namespace canopy
