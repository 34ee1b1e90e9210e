#include "trace/gpu_tracer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "gpu/embedded_shaders.h"

namespace canopy {

void check_scene_fits(gpu::Context& ctx, const TriangleSoup& soup, const StructureType* structure,
                      const Params& params, bool shaded) {
    const VkDeviceSize triangles = soup.size();
    std::string per_triangle;
    VkDeviceSize bytes = 0;
    if (structure) {
        per_triangle = std::to_string(sizeof(gl::GpuTriangle)) + " bytes each to trace";
        bytes += triangles * sizeof(gl::GpuTriangle);
    }
    if (shaded) {
        per_triangle += (structure ? ", " : "") + std::to_string(sizeof(gl::GpuShadeTriangle)) + " bytes each to shade";
        bytes += triangles * sizeof(gl::GpuShadeTriangle);
    }
    std::string what = "the scene's " + std::to_string(triangles) + " triangles (" + per_triangle + ")";
    if (structure && structure->gpu_bytes) {
        const VkDeviceSize own = structure->gpu_bytes(soup, params);
        bytes += own;
        what += " and its " + structure->name + " structure (at least " + gpu::mib_text(own) + ")";
    }
    ctx.check_fits(bytes, what);
}

namespace {

// The structure, built only once the device is known to have room for the
// triangles (the build of a scene that cannot fit would be wasted time).
Structure build_if_it_fits(gpu::Context& ctx, const TriangleSoup& soup, const StructureType& type, const Params& params) {
    check_scene_fits(ctx, soup, &type, params, false);
    return build_structure(soup, type, params);
}

}  // namespace

GpuTracer::GpuTracer(gpu::Context& ctx, const TriangleSoup& soup, const StructureType& type, const Params& params,
                     const Accuracy& accuracy)
    : GpuTracer(ctx, build_if_it_fits(ctx, soup, type, params), accuracy) {}

GpuTracer::GpuTracer(gpu::Context& ctx, Structure structure, const Accuracy& accuracy)
    : ctx_(ctx), structure_(std::move(structure)), accuracy_(accuracy) {
    build_ms_ = structure_.stats.build_ms;
    status_ = std::make_unique<gpu::Buffer>(ctx, 16, "the trace status buffer");
    // As large as the largest block bound to it (the camera's).
    no_work_ = std::make_unique<gpu::Buffer>(ctx, sizeof(gl::CameraParams), "the trace kernels' unused work buffer");
    no_texels_ = std::make_unique<gpu::Buffer>(ctx, 16, "the trace kernels' unused material buffer",
                                               gpu::Buffer::Access::Texels);
    const GpuView& view = structure_.gpu;
    const size_t data_bytes = view.data.size();
    const size_t triangle_bytes = view.triangles.size_bytes();
    // Descriptors where the device's limits hold the buffers, by address
    // otherwise (shaders/scene_buffers.glsl): 16-byte words and the triangles
    // as texel buffers, single words as a storage buffer.
    by_address_ = (view.texels ? !ctx.texels_hold(data_bytes) : ctx.by_address(data_bytes)) || !ctx.texels_hold(triangle_bytes);
    using Access = gpu::Buffer::Access;
    const Access data_access = by_address_ ? Access::Address : view.texels ? Access::Texels : Access::Descriptor;
    const Access triangle_access = by_address_ ? Access::Address : Access::Texels;
    nodes_ = std::make_unique<gpu::Buffer>(ctx, data_bytes, ("the " + structure_.name() + " structure's buffer").c_str(), data_access);
    triangles_ = std::make_unique<gpu::Buffer>(ctx, triangle_bytes, "the triangle buffer", triangle_access);
    nodes_->upload(view.data.data(), data_bytes);
    triangles_->upload(view.triangles.data(), triangle_bytes);
}

void GpuTracer::set_speculative(bool on) {
    if (on == speculate_) return;
    speculate_ = on;
    pipelines_.clear();
}

bool GpuTracer::packed_stack() const {
    for (const auto& [id, value] : structure_.gpu.spec)
        if (id == gl::kSpecPackedStack) return value != 0;
    return false;
}

std::string GpuTracer::kernel_name() const {
    return "trace_" + structure_.type->family + (accuracy_.watertight() ? "" : "_contracted") +
           (by_address_ ? "_by_address" : "");
}

bool GpuTracer::speculates(Query query, Variant variant) const {
    return speculative() && variant != Variant::Counting && query == Query::Any;
}

bool GpuTracer::has_pipeline(Query query, bool counting) const {
    const Variant variant = counting ? Variant::Counting : Variant::Plain;
    for (const auto& [key, p] : pipelines_)
        if (key.variant == variant && key.query == query) return true;
    return false;
}

std::vector<std::string> GpuTracer::pipelines(bool with_kernel) const {
    static const char* const kVariants[4] = {"", " counting", " shade_hits", " camera-rays"};
    std::vector<std::string> names;
    for (const auto& [key, p] : pipelines_) {
        const bool any = key.query == Query::Any;
        const std::string kernel = kernel_name() + (speculates(key.query, key.variant) ? "_speculative " : " ");
        names.push_back((with_kernel ? kernel : "") + (any ? "any-hit" : "closest-hit") + kVariants[int(key.variant)] +
                        (key.still_rays ? " still-rays" : "") + (key.ordered ? " ordered" : ""));
    }
    return names;
}

GpuTracer::PipelineKey GpuTracer::pipeline_key(Variant variant, Query query, bool still_rays, bool ordered) const {
    const bool camera = variant == Variant::Shading || variant == Variant::Camera;
    if (variant == Variant::Shading && query != Query::Closest)
        throw std::logic_error("GpuTracer: the shading kernel traces closest hits and counts no work");
    if (camera && (ordered || query != Query::Closest))
        throw std::logic_error("GpuTracer: a kernel making its rays traces closest hits, in order, uncounted");
    // The kernels that make their rays have no code for still ones (they
    // leave them to the host); a walk with no such code to leave out has
    // the one variant.
    if (camera) still_rays = false;
    if (!structure_.type->traits.still_ray_code) still_rays = true;
    return PipelineKey{variant, query, still_rays, ordered};
}

gpu::ComputePipeline& GpuTracer::pipeline(const PipelineKey& key) {
    std::unique_ptr<gpu::ComputePipeline>& p = pipelines_[key];
    if (!p) {
        const bool counting = key.variant == Variant::Counting, shading = key.variant == Variant::Shading;
        const bool camera = shading || key.variant == Variant::Camera;
        std::vector<gpu::SpecConstant> spec{{gl::kSpecAnyHit, key.query == Query::Any ? 1u : 0u}};
        spec.push_back({gl::kSpecCountWork, counting ? 1u : 0u});
        spec.push_back({gl::kSpecShadeHits, shading ? 1u : 0u});
        spec.push_back({gl::kSpecStillRays, key.still_rays ? 1u : 0u});
        spec.push_back({gl::kSpecRayOrder, key.ordered ? 1u : 0u});
        spec.push_back({gl::kSpecCameraRays, camera ? 1u : 0u});
        for (const auto& [id, value] : structure_.gpu.spec) spec.push_back({id, value});
        spec.push_back({gl::kSpecTriangleTest, uint32_t(accuracy_.triangle)});
        spec.push_back({gl::kSpecBoxTest, uint32_t(accuracy_.box)});
        // The watertight test needs `precise` arithmetic; Moller-Trumbore runs
        // as a compiler likes it (contracted): kernel_name() picks which.
        // Speculative any-hit walks where the device votes in compute shaders,
        // except the counting kernel: measured on lavapipe (dragon, SAH)
        // shadow rays +12% (best of 5 alternating runs), +7-8% since they come
        // in 2x4 pixel blocks (docs/tuning.md).
        // Closest-hit walks do not speculate (shaders/bvh/traverse_bvh.glsl).
        const std::span<const uint32_t> spirv =
            shaders::find(kernel_name() + (speculates(key.query, key.variant) ? "_speculative" : ""));
        // Rays and materials always (tiled to fit, tiny); the scene's buffers
        // unless by address.
        const uint32_t scene_texels =
            (structure_.gpu.texels ? 1u << gl::kTraceBindingNodes : 0u) | 1u << gl::kTraceBindingTriangles;
        const uint32_t texels = 1u << gl::kTraceBindingRays | 1u << gl::kTraceBindingMaterials |
                                1u << gl::kTraceBindingOrder | (by_address_ ? 0u : scene_texels);
        p = std::make_unique<gpu::ComputePipeline>(ctx_, spirv, gl::kTraceBindingCount, sizeof(gl::TraceParams), spec,
                                                   texels);
        // The work buffer is statically used, so it must be bound even where
        // kCountWork folds its one store away: once, to the dummy.
        if (!counting) p->bind(gl::kTraceBindingWork, *no_work_);
        if (!key.ordered) p->bind(gl::kTraceBindingOrder, *no_texels_);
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
    if ((shading || camera) && work)
        throw std::logic_error("GpuTracer::record: the kernels that make or shade their rays count no work");
    if (shading && !(shading->materials && shading->image && camera))
        throw std::logic_error("GpuTracer::record: the shading kernel needs the materials, the image and the camera");
    const Variant variant = shading ? Variant::Shading : work ? Variant::Counting : camera ? Variant::Camera : Variant::Plain;
    gpu::ComputePipeline& kernel = pipeline(pipeline_key(variant, query, still_rays, order != nullptr));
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
    params.header = structure_.gpu.header;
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
