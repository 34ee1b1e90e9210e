#include "trace/gpu_tracer.h"

#include <algorithm>

#include "gpu/embedded_shaders.h"

namespace canopy {

GpuTracer::GpuTracer(gpu::Context& ctx, const TriangleSoup& soup, Accel accel, const BuildOptions& options)
    : GpuTracer(ctx, build_structure(soup, accel, options)) {}

GpuTracer::GpuTracer(gpu::Context& ctx, Structure structure) : ctx_(ctx), structure_(std::move(structure)) {
    build_ms_ = structure_.stats.build_ms;
    status_ = std::make_unique<gpu::Buffer>(ctx, 16, "the trace status buffer");
    if (const FlatBvh* bvh = structure_.bvh()) {
        pipeline_ = std::make_unique<gpu::ComputePipeline>(ctx, shaders::trace_closest(), 5, sizeof(gl::RangeParams));
        nodes_ = std::make_unique<gpu::Buffer>(ctx, bvh->nodes.size() * sizeof(gl::GpuBvhNode), "the BVH node buffer");
        nodes_->upload(bvh->nodes);
        triangles_ = std::make_unique<gpu::Buffer>(ctx, bvh->triangles.size() * sizeof(gl::GpuTriangle),
                                                   "the triangle buffer");
        triangles_->upload(bvh->triangles);
    } else {
        const FlatGrid& grid = *structure_.grid();
        pipeline_ = std::make_unique<gpu::ComputePipeline>(ctx, shaders::trace_grid(), 5, sizeof(gl::RangeParams));
        const size_t data_bytes = grid.data.size() * sizeof(uint32_t);
        nodes_ = std::make_unique<gpu::Buffer>(ctx, sizeof(grid.header) + data_bytes, "the grid buffer");
        nodes_->upload(&grid.header, sizeof(grid.header));
        nodes_->upload(grid.data.data(), data_bytes, sizeof(grid.header));
        triangles_ = std::make_unique<gpu::Buffer>(ctx, grid.triangles.size() * sizeof(gl::GpuTriangle),
                                                   "the triangle buffer");
        triangles_->upload(grid.triangles);
    }
}

void GpuTracer::record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count) {
    pipeline_->bind(gl::kTraceBindingRays, rays);
    pipeline_->bind(gl::kTraceBindingHits, hits);
    pipeline_->bind(gl::kTraceBindingNodes, *nodes_);
    pipeline_->bind(gl::kTraceBindingTriangles, *triangles_);
    pipeline_->bind(gl::kTraceBindingStatus, *status_);
    vkCmdFillBuffer(cmd, status_->handle(), 0, VK_WHOLE_SIZE, 0);
    gpu::stage_barrier(cmd);  // the cleared count before the kernel adds to it
    // Split so no dispatch exceeds the device's workgroup count limit.
    const uint32_t max_groups = ctx_.properties().limits.maxComputeWorkGroupCount[0];
    const uint32_t per_dispatch = static_cast<uint32_t>(std::min<uint64_t>(uint64_t(max_groups) * gl::kGroupSize, 1u << 30));
    for (uint32_t offset = 0; offset < count; offset += per_dispatch) {
        gl::RangeParams range{offset, std::min(per_dispatch, count - offset), 0, 0};
        pipeline_->dispatch(cmd, &range, (range.count + gl::kGroupSize - 1) / gl::kGroupSize);
    }
}

std::vector<Hit> GpuTracer::trace(std::span<const Ray> rays) {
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
        if (unfinished() > 0) finished_on_cpu_ += finish_on_cpu(rays.data() + first, hits.data() + first, n);
    }
    return hits;
}

uint32_t GpuTracer::unfinished() const { return status_->download<uint32_t>(1)[0]; }

size_t GpuTracer::finish_on_cpu(const Ray* rays, Hit* hits, size_t n) const {
    size_t count = 0;
    for (size_t i = 0; i < n; ++i) {
        if (hits[i].triangle != gl::kIncomplete) continue;
        hits[i] = trace_closest_cpu(structure_, rays[i]);
        ++count;
    }
    return count;
}

}  // namespace canopy
