#include "trace/gpu_tracer.h"

#include <algorithm>

#include "gpu/embedded_shaders.h"

namespace canopy {

GpuBvhTracer::GpuBvhTracer(gpu::Context& ctx, const TriangleSoup& soup, const SahBuilder::Config& config)
    : ctx_(ctx), pipeline_(ctx, shaders::trace_closest(), 4, sizeof(gl::RangeParams)) {
    const auto start = std::chrono::steady_clock::now();
    flat_ = flatten_child_bounds(SahBuilder::build(soup, config), soup);
    build_ms_ = ms_since(start);
    nodes_ = std::make_unique<gpu::Buffer>(ctx, flat_.nodes.size() * sizeof(gl::GpuBvhNode), "the BVH node buffer");
    triangles_ = std::make_unique<gpu::Buffer>(ctx, flat_.triangles.size() * sizeof(gl::GpuTriangle),
                                               "the triangle buffer");
    nodes_->upload(flat_.nodes);
    triangles_->upload(flat_.triangles);
}

void GpuBvhTracer::record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count) {
    pipeline_.bind(gl::kTraceBindingRays, rays);
    pipeline_.bind(gl::kTraceBindingHits, hits);
    pipeline_.bind(gl::kTraceBindingNodes, *nodes_);
    pipeline_.bind(gl::kTraceBindingTriangles, *triangles_);
    // Split so no dispatch exceeds the device's workgroup count limit.
    const uint32_t max_groups = ctx_.properties().limits.maxComputeWorkGroupCount[0];
    const uint32_t per_dispatch = std::min<uint64_t>(uint64_t(max_groups) * gl::kGroupSize, 1u << 30);
    for (uint32_t offset = 0; offset < count; offset += per_dispatch) {
        gl::RangeParams range{offset, std::min(per_dispatch, count - offset), 0, 0};
        pipeline_.dispatch(cmd, &range, (range.count + gl::kGroupSize - 1) / gl::kGroupSize);
    }
}

std::vector<Hit> GpuBvhTracer::trace(std::span<const Ray> rays) {
    std::vector<Hit> hits(rays.size());
    const size_t limit = ctx_.properties().limits.maxStorageBufferRange / sizeof(Ray);
    const size_t chunk = std::min<size_t>({rays.size(), limit, size_t(1) << 22});
    trace_ms_ = 0.0;
    if (rays.empty()) return hits;
    gpu::Buffer ray_buf(ctx_, chunk * sizeof(Ray), "the ray buffer");
    gpu::Buffer hit_buf(ctx_, chunk * sizeof(Hit), "the hit buffer");
    gpu::TimestampPair time(ctx_);
    for (size_t first = 0; first < rays.size(); first += chunk) {
        const size_t n = std::min(chunk, rays.size() - first);
        ray_buf.upload(rays.data() + first, n * sizeof(Ray));
        ctx_.submit_and_wait([&](VkCommandBuffer cmd) {
            time.begin(cmd);
            record(cmd, ray_buf, hit_buf, static_cast<uint32_t>(n));
            time.end(cmd);
            gpu::stage_barrier(cmd);  // the hits before the host reads them
        });
        trace_ms_ += time.ms();
        hit_buf.download(hits.data() + first, n * sizeof(Hit));
    }
    return hits;
}

}  // namespace canopy
