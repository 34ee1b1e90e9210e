// The CPU reference traversal of any of our structures behind the Tracer
// interface, on all cores via TBB.
#pragma once

#include "accel/structure.h"
#include "trace/tracer.h"

namespace canopy {

class CpuTracer : public Tracer {
public:
    explicit CpuTracer(const Structure& structure, const Accuracy& accuracy = {})
        : structure_(structure), accuracy_(accuracy) {
        build_ms_ = structure.stats.build_ms;
    }
    std::string name() const override { return "cpu-" + structure_.name(); }
    std::vector<Hit> trace(std::span<const Ray> rays, Query query = Query::Closest) override;

private:
    const Structure& structure_;
    Accuracy accuracy_;
};

}  // namespace canopy
