// Any of our structures traced on the GPU: the child-bounds BVH (SAH or LBVH)
// by shaders/trace_closest.comp, the grid by shaders/trace_grid.comp. Both
// kernels share one interface (layout.h: rays, hits, structure, triangles;
// RangeParams), so this class only picks the SPIR-V and uploads the buffers.
// It runs on ray buffers already on the device (the renderer's waves) or on
// rays from the host (tests, `canopy trace`).
#pragma once

#include <memory>

#include "accel/structure.h"
#include "gpu/pipeline.h"
#include "trace/tracer.h"

namespace canopy {

class GpuTracer : public Tracer {
public:
    GpuTracer(gpu::Context& ctx, Structure structure);
    // Builds `accel` (not Embree) from the soup first.
    GpuTracer(gpu::Context& ctx, const TriangleSoup& soup, Accel accel, const BuildOptions& options = {});

    std::string name() const override { return accel_name(structure_.accel); }
    // Uploads the rays in chunks that fit the device's limits; trace_ms() is
    // the sum of the kernels' GPU timestamps.
    std::vector<Hit> trace(std::span<const Ray> rays) override;

    // Records the trace kernel for rays [0, count) of `rays` into `hits`.
    void record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count);

    const Structure& structure() const { return structure_; }

private:
    gpu::Context& ctx_;
    Structure structure_;
    std::unique_ptr<gpu::Buffer> nodes_, triangles_;
    std::unique_ptr<gpu::ComputePipeline> pipeline_;
};

}  // namespace canopy
