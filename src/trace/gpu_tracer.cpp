#include "trace/gpu_tracer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "gpu/embedded_shaders.h"

namespace canopy {

void check_triangles_fit(gpu::Context& ctx, size_t triangles, bool traced, bool shaded) {
    std::string per_triangle;
    VkDeviceSize bytes = 0;
    if (traced) {
        per_triangle = std::to_string(sizeof(gl::GpuTriangle)) + " bytes each to trace";
        bytes += sizeof(gl::GpuTriangle);
    }
    if (shaded) {
        per_triangle += (traced ? ", " : "") + std::to_string(sizeof(gl::GpuShadeTriangle)) + " bytes each to shade";
        bytes += sizeof(gl::GpuShadeTriangle);
    }
    ctx.check_fits(VkDeviceSize(triangles) * bytes,
                   "the scene's " + std::to_string(triangles) + " triangles (" + per_triangle + ")");
}

namespace {

// The structure, built only once the device is known to have room for the
// triangles (the build of a scene that cannot fit would be wasted time).
Structure build_if_it_fits(gpu::Context& ctx, const TriangleSoup& soup, Accel accel, const BuildOptions& options) {
    check_triangles_fit(ctx, soup.size(), true, false);
    return build_structure(soup, accel, options);
}

}  // namespace

GpuTracer::GpuTracer(gpu::Context& ctx, const TriangleSoup& soup, Accel accel, const BuildOptions& options,
                     const Accuracy& accuracy)
    : GpuTracer(ctx, build_if_it_fits(ctx, soup, accel, options), accuracy) {}

GpuTracer::GpuTracer(gpu::Context& ctx, Structure structure, const Accuracy& accuracy)
    : ctx_(ctx), structure_(std::move(structure)), accuracy_(accuracy) {
    build_ms_ = structure_.stats.build_ms;
    status_ = std::make_unique<gpu::Buffer>(ctx, 16, "the trace status buffer");
    // As large as the largest block bound to it (the camera's).
    no_work_ = std::make_unique<gpu::Buffer>(ctx, sizeof(gl::CameraParams), "the trace kernels' unused work buffer");
    no_texels_ = std::make_unique<gpu::Buffer>(ctx, 16, "the trace kernels' unused material buffer",
                                               gpu::Buffer::Access::Texels);
    const FlatBvh* bvh = structure_.bvh();
    const FlatGrid* grid = structure_.grid();
    const size_t grid_data_bytes = grid ? grid->data.size() * sizeof(uint32_t) : 0;
    const size_t node_bytes = bvh ? bvh->nodes.size() * sizeof(gl::GpuBvhNode) : grid_data_bytes;
    const size_t triangle_bytes = (bvh ? bvh->triangles.size() : grid->triangles.size()) * sizeof(gl::GpuTriangle);
    // Descriptors where the device's limits hold the buffers, by address
    // otherwise (shaders/scene_buffers.glsl): BVH nodes and triangles as texel
    // buffers, the grid's data (single words) as a storage buffer.
    by_address_ = (bvh ? !ctx.texels_hold(node_bytes) : ctx.by_address(node_bytes)) || !ctx.texels_hold(triangle_bytes);
    if (bvh) {  // the packed stack where every reference fits it (layout.h)
        const size_t index_limit = size_t(1) << (32 - gl::kPackedCountBits);
        uint32_t max_count = 0;
        for (const gl::GpuBvhNode& n : bvh->nodes) max_count = std::max({max_count, n.left_count, n.right_count});
        packed_stack_ = bvh->nodes.size() < index_limit && bvh->triangles.size() < index_limit &&
                        max_count < (1u << gl::kPackedCountBits);
    }
    using Access = gpu::Buffer::Access;
    const Access node_access = by_address_ ? Access::Address : bvh ? Access::Texels : Access::Descriptor;
    const Access triangle_access = by_address_ ? Access::Address : Access::Texels;
    nodes_ = std::make_unique<gpu::Buffer>(ctx, node_bytes, bvh ? "the BVH node buffer" : "the grid buffer", node_access);
    triangles_ = std::make_unique<gpu::Buffer>(ctx, triangle_bytes, "the triangle buffer", triangle_access);
    if (bvh) {
        nodes_->upload(bvh->nodes);
        triangles_->upload(bvh->triangles);
    } else {
        nodes_->upload(grid->data.data(), grid_data_bytes);
        triangles_->upload(grid->triangles);
    }
}

void GpuTracer::set_speculative(bool on) {
    if (on == speculate_) return;
    speculate_ = on;
    for (auto& by_query : pipelines_)
        for (auto& by_still : by_query)
            for (auto& by_order : by_still)
                for (auto& p : by_order) p.reset();
}

std::string GpuTracer::kernel_name() const {
    return std::string(structure_.bvh() ? "trace_bvh" : "trace_grid") + (accuracy_.watertight() ? "" : "_contracted") +
           (by_address_ ? "_by_address" : "");
}

bool GpuTracer::speculates(Query query, Variant variant) const {
    return speculative() && variant != Variant::Counting && query == Query::Any;
}

std::vector<std::string> GpuTracer::pipelines(bool with_kernel) const {
    static const char* const kVariants[4] = {"", " counting", " shade_hits", " camera-rays"};
    std::vector<std::string> names;
    for (int v = 0; v < 4; ++v)
        for (int q = 0; q < 2; ++q)
            for (int still = 0; still < 2; ++still)
                for (int ordered = 0; ordered < 2; ++ordered) {
                    if (!pipelines_[v][q][still][ordered]) continue;
                    const std::string kernel =
                        kernel_name() + (speculates(q ? Query::Any : Query::Closest, Variant(v)) ? "_speculative " : " ");
                    names.push_back((with_kernel ? kernel : "") + (q ? "any-hit" : "closest-hit") + kVariants[v] +
                                    (still ? " still-rays" : "") + (ordered ? " ordered" : ""));
                }
    return names;
}

gpu::ComputePipeline& GpuTracer::pipeline(Query query, Variant variant, bool still_rays, bool ordered) {
    // The grid's walk has no code for such rays to leave out: one variant.
    if (!structure_.bvh()) still_rays = true;
    std::unique_ptr<gpu::ComputePipeline>& p =
        pipelines_[int(variant)][query == Query::Any ? 1 : 0][still_rays ? 1 : 0][ordered ? 1 : 0];
    if (!p) {
        const bool counting = variant == Variant::Counting, shading = variant == Variant::Shading;
        const bool camera = shading || variant == Variant::Camera;
        std::vector<gpu::SpecConstant> spec{{gl::kSpecAnyHit, query == Query::Any ? 1u : 0u}};
        spec.push_back({gl::kSpecCountWork, counting ? 1u : 0u});
        spec.push_back({gl::kSpecShadeHits, shading ? 1u : 0u});
        spec.push_back({gl::kSpecStillRays, still_rays ? 1u : 0u});
        spec.push_back({gl::kSpecRayOrder, ordered ? 1u : 0u});
        spec.push_back({gl::kSpecCameraRays, camera ? 1u : 0u});
        // Packed wherever it fits: measured on lavapipe (dragon, fastest of 8
        // alternating runs) -7% primary, -8% random, -6% LBVH primary; any-hit
        // shadow rays +3-4% while storage-buffer loads were the cost, -3% (4
        // alternating runs, medians) since the scene is read as texels.
        if (structure_.bvh()) spec.push_back({gl::kSpecPackedStack, packed_stack_ ? 1u : 0u});
        spec.push_back({gl::kSpecTriangleTest, uint32_t(accuracy_.triangle)});
        spec.push_back({gl::kSpecBoxTest, uint32_t(accuracy_.box)});
        // The watertight test needs `precise` arithmetic; Moller-Trumbore runs
        // as a compiler likes it (contracted).
        using Kernel = std::span<const uint32_t> (*)();
        static constexpr Kernel kGrid[2][2] = {  // [contracted][by address]
            {shaders::trace_grid, shaders::trace_grid_by_address},
            {shaders::trace_grid_contracted, shaders::trace_grid_contracted_by_address}};
        static constexpr Kernel kBvh[2][2][2] = {  // [speculative][contracted][by address]
            {{shaders::trace_bvh, shaders::trace_bvh_by_address},
             {shaders::trace_bvh_contracted, shaders::trace_bvh_contracted_by_address}},
            {{shaders::trace_bvh_speculative, shaders::trace_bvh_by_address_speculative},
             {shaders::trace_bvh_contracted_speculative, shaders::trace_bvh_contracted_by_address_speculative}}};
        const int contracted = accuracy_.watertight() ? 0 : 1, address = by_address_ ? 1 : 0;
        // Speculative any-hit walks where the device votes in compute shaders,
        // except the counting kernel: measured on lavapipe (dragon, SAH)
        // shadow rays +12% (best of 5 alternating runs), +7-8% since they come
        // in 2x4 pixel blocks (README's tuning table).
        // Closest-hit walks do not speculate (shaders/traverse_bvh.glsl).
        const bool speculate = speculates(query, variant);
        const std::span<const uint32_t> spirv = structure_.bvh() ? kBvh[speculate ? 1 : 0][contracted][address]()
                                                                 : kGrid[contracted][address]();
        // Rays and materials always (tiled to fit, tiny); the scene's buffers
        // unless by address.
        const uint32_t scene_texels = (structure_.bvh() ? 1u << gl::kTraceBindingNodes : 0u) | 1u << gl::kTraceBindingTriangles;
        const uint32_t texels = 1u << gl::kTraceBindingRays | 1u << gl::kTraceBindingMaterials |
                                1u << gl::kTraceBindingOrder | (by_address_ ? 0u : scene_texels);
        p = std::make_unique<gpu::ComputePipeline>(ctx_, spirv, gl::kTraceBindingCount, sizeof(gl::TraceParams), spec,
                                                   texels);
        // The work buffer is statically used, so it must be bound even where
        // kCountWork folds its one store away: once, to the dummy.
        if (!counting) p->bind(gl::kTraceBindingWork, *no_work_);
        if (!ordered) p->bind(gl::kTraceBindingOrder, *no_texels_);
        if (!shading) {  // and the shading buffers, where kShadeHits folds their use away
            p->bind(gl::kTraceBindingMaterials, *no_texels_);
            p->bind(gl::kTraceBindingImage, *no_work_);
        }
        if (!camera) p->bind(gl::kTraceBindingCamera, *no_work_);
    }
    return *p;
}

void GpuTracer::record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count,
                       Query query, const gpu::Buffer* work, const HitShading* shading, uint32_t image_width,
                       bool still_rays, const gpu::Buffer* order, const gpu::Buffer* camera) {
    if (shading && (work || query != Query::Closest))
        throw std::logic_error("GpuTracer::record: the shading kernel traces closest hits and counts no work");
    if (shading && !(shading->materials && shading->image && camera))
        throw std::logic_error("GpuTracer::record: the shading kernel needs the materials, the image and the camera");
    if (camera && (work || order || query != Query::Closest))
        throw std::logic_error("GpuTracer::record: a kernel making its rays traces closest hits, in order, uncounted");
    const Variant variant = shading ? Variant::Shading : work ? Variant::Counting : camera ? Variant::Camera : Variant::Plain;
    // The kernels that make their rays have no code for still ones (they leave them).
    gpu::ComputePipeline& kernel = pipeline(query, variant, camera ? false : still_rays, order != nullptr);
    kernel.bind(gl::kTraceBindingRays, rays);
    if (order) kernel.bind(gl::kTraceBindingOrder, *order);
    if (work) kernel.bind(gl::kTraceBindingWork, *work);
    if (shading) {
        kernel.bind(gl::kTraceBindingMaterials, *shading->materials);
        kernel.bind(gl::kTraceBindingImage, *shading->image);
    }
    if (camera) kernel.bind(gl::kTraceBindingCamera, *camera);
    kernel.bind(gl::kTraceBindingHits, hits);
    if (!by_address_) {
        kernel.bind(gl::kTraceBindingNodes, *nodes_);
        kernel.bind(gl::kTraceBindingTriangles, *triangles_);
    }
    kernel.bind(gl::kTraceBindingStatus, *status_);
    vkCmdFillBuffer(cmd, status_->handle(), 0, VK_WHOLE_SIZE, 0);
    gpu::stage_barrier(cmd);  // the cleared count before the kernel adds to it
    // Split so no dispatch exceeds the device's workgroup count limit.
    const uint32_t max_groups = ctx_.properties().limits.maxComputeWorkGroupCount[0];
    const uint32_t per_dispatch = static_cast<uint32_t>(std::min<uint64_t>(uint64_t(max_groups) * gl::kGroupSize, 1u << 30));
    gl::TraceParams params{};
    if (const FlatGrid* grid = structure_.grid()) params.grid = grid->header;
    gl::RangeParams& range = params.range;
    if (by_address_) {
        range.nodes = gl::address(nodes_->address());
        range.triangles = gl::address(triangles_->address());
    }
    range.image_width = image_width;
    for (uint32_t offset = 0; offset < count; offset += per_dispatch) {
        range.offset = offset;
        range.count = std::min(per_dispatch, count - offset);
        kernel.dispatch(cmd, &params, (range.count + gl::kGroupSize - 1) / gl::kGroupSize);
    }
}

std::vector<Hit> GpuTracer::trace(std::span<const Ray> rays, Query query) {
    std::vector<Hit> hits;
    const std::vector<double> ms = time_trace(rays, query, 1, hits);
    trace_ms_ = ms.empty() ? 0.0 : ms[0];
    return hits;
}

std::vector<Hit> GpuTracer::trace_counted(std::span<const Ray> rays, Query query,
                                          std::vector<TraversalCounts>& counts, uint32_t image_width) {
    std::vector<Hit> hits;
    const std::vector<double> ms = time_trace(rays, query, 1, hits, &counts, image_width);
    trace_ms_ = ms.empty() ? 0.0 : ms[0];
    return hits;
}

std::vector<double> GpuTracer::time_trace(std::span<const Ray> rays, Query query, int repeats,
                                          std::vector<Hit>& hits, std::vector<TraversalCounts>* counts,
                                          uint32_t image_width) {
    hits.assign(rays.size(), Hit{});
    if (counts) counts->assign(rays.size(), TraversalCounts{});
    std::vector<double> ms(size_t(std::max(repeats, 1)), 0.0);
    if (rays.empty()) return ms;
    const size_t limit = ctx_.max_ray_buffer_bytes() / sizeof(Ray);
    const size_t chunk = std::min<size_t>({rays.size(), limit, size_t(1) << 22});
    gpu::Buffer ray_buf(ctx_, chunk * sizeof(Ray), "the ray buffer", gpu::Buffer::Access::Texels);
    // Whether any ray does not move along an axis: the kernels without the
    // code for such rays trace the others (kSpecStillRays, shaders/layout.h).
    const bool still_rays = std::any_of(rays.begin(), rays.end(), [](const Ray& r) { return gl::still_axis(r.dir); });
    gpu::Buffer hit_buf(ctx_, chunk * sizeof(Hit), "the hit buffer");
    std::unique_ptr<gpu::Buffer> work_buf;
    std::vector<gl::uvec2> work;
    if (counts) {
        work_buf = std::make_unique<gpu::Buffer>(ctx_, chunk * sizeof(gl::uvec2), "the work count buffer");
        work.resize(chunk);
    }
    gpu::TimestampPair time(ctx_);
    for (size_t first = 0; first < rays.size(); first += chunk) {
        const size_t n = std::min(chunk, rays.size() - first);
        ray_buf.upload(rays.data() + first, n * sizeof(Ray));
        for (double& m : ms) {
            ctx_.submit_and_wait([&](VkCommandBuffer cmd) {
                time.begin(cmd);
                record(cmd, ray_buf, hit_buf, static_cast<uint32_t>(n), query, work_buf.get(), nullptr, image_width,
                       still_rays);
                time.end(cmd);
                gpu::stage_barrier(cmd);  // the hits before the host reads them
            });
            m += time.ms();
        }
        hit_buf.download(hits.data() + first, n * sizeof(Hit));
        TraversalCounts* chunk_counts = nullptr;
        if (counts) {
            work_buf->download(work.data(), n * sizeof(gl::uvec2));
            chunk_counts = counts->data() + first;
            for (size_t i = 0; i < n; ++i) chunk_counts[i] = TraversalCounts{work[i].x, work[i].y};
        }
        if (unfinished() > 0)
            finished_on_cpu_ += finish_on_cpu(rays.data() + first, hits.data() + first, n, query, chunk_counts);
    }
    return ms;
}

uint32_t GpuTracer::unfinished() const { return status_->download<uint32_t>(1)[0]; }

size_t GpuTracer::finish_on_cpu(const Ray* rays, Hit* hits, size_t n, Query query, TraversalCounts* counts) const {
    size_t count = 0;
    for (size_t i = 0; i < n; ++i) {
        if (hits[i].triangle != gl::kIncomplete) continue;
        if (counts) counts[i] = TraversalCounts{};  // the kernel's counts stopped where it did
        hits[i] = trace_cpu(structure_, rays[i], query, counts ? &counts[i] : nullptr, accuracy_);
        ++count;
    }
    return count;
}

}  // namespace canopy
