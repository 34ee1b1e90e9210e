// The SAH BVH traced by shaders/trace_closest.comp: builds on the CPU,
// flattens, uploads, and runs the kernel on ray buffers already on the device
// (the renderer's waves) or on rays from the host (tests, `canopy trace`).
#pragma once

#include <memory>

#include "accel/flatten.h"
#include "accel/sah_builder.h"
#include "gpu/pipeline.h"
#include "trace/tracer.h"

namespace canopy {

class GpuBvhTracer : public Tracer {
public:
    GpuBvhTracer(gpu::Context& ctx, const TriangleSoup& soup, const SahBuilder::Config& config = {});

    std::string name() const override { return "sah"; }
    // Uploads the rays in chunks that fit the device's buffer limit; trace_ms()
    // is the sum of the kernels' GPU timestamps.
    std::vector<Hit> trace(std::span<const Ray> rays) override;

    // Records the trace kernel for rays [0, count) of `rays` into `hits`.
    void record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count);

    const FlatBvh& flat() const { return flat_; }

private:
    gpu::Context& ctx_;
    FlatBvh flat_;
    std::unique_ptr<gpu::Buffer> nodes_, triangles_;
    gpu::ComputePipeline pipeline_;
};

}  // namespace canopy
