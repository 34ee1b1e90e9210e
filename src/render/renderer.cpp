#include "render/renderer.h"

#include <bit>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <memory>
#include <numeric>

#include "gpu/embedded_shaders.h"
#include "gpu/pipeline.h"
#include "render/ray_offset.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "util/name_table.h"

namespace canopy {
namespace {

using Kind = CapturedWave::Kind;

gl::CameraParams camera_params(const Camera& cam, int width, int height) {
    const glm::vec3 forward = glm::normalize(cam.forward);
    const glm::vec3 right = glm::normalize(glm::cross(forward, cam.up));
    const glm::vec3 up = glm::cross(right, forward);
    return gl::CameraParams{to_gl(cam.eye), std::tan(0.5f * cam.yfov), to_gl(forward), float(width) / float(height),
                            to_gl(right),   uint32_t(width),             to_gl(up),      uint32_t(height),
                            0,              0,                           0,              0};
}

// The camera's tile of `count` pixels from pixel `first` on (CameraParams).
void set_tile(gl::CameraParams& cam, size_t first, size_t count) {
    cam.first_row = static_cast<uint32_t>(first / cam.width);
    cam.first_col = static_cast<uint32_t>(first % cam.width);
    cam.count = static_cast<uint32_t>(count);
}

// Pixels per tile: as many as the largest per-pixel buffer (the rays, 32
// bytes each) can hold within the device's limits for it
// (Context::max_ray_buffer_bytes) and one dispatch can cover within
// maxComputeWorkGroupCount, at most 2^22.
size_t tile_pixels(const gpu::Context& ctx) {
    const VkPhysicalDeviceLimits& limits = ctx.properties().limits;
    return std::min({size_t(ctx.max_ray_buffer_bytes() / sizeof(gl::GpuRay)),
                     size_t(limits.maxComputeWorkGroupCount[0]) * gl::kGroupSize, size_t(1) << 22});
}

// Workgroups for n invocations (the camera kernel's are kCameraGroupSize wide).
uint32_t groups(size_t n, uint32_t size = gl::kGroupSize) { return static_cast<uint32_t>((n + size - 1) / size); }

gl::RangeParams range_params(uint32_t offset, uint32_t count) {
    gl::RangeParams r{};
    r.offset = offset;
    r.count = count;
    return r;
}

// What the shade kernel reads per triangle (id order), per material and per light.
struct ShadeInputs {
    std::vector<gl::GpuShadeTriangle> triangles;
    std::vector<gl::GpuMaterial> materials;
    std::vector<gl::GpuLight> lights;
};

ShadeInputs shade_inputs(const Scene& scene) {
    ShadeInputs in;
    in.triangles.reserve(scene.soup.size());
    for (size_t i = 0; i < scene.soup.size(); ++i) {
        const Triangle& t = scene.soup.triangles[i];
        glm::vec3 n = glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
        const float len = glm::length(n);
        n = len > 0.0f ? n / len : glm::vec3(0.0f);  // degenerate triangles are never hit
        gl::GpuShadeTriangle s{};
        s.v0 = to_gl(t.v[0]);
        s.v1 = to_gl(t.v[1]);
        s.v2 = to_gl(t.v[2]);
        s.normal = to_gl(n);
        s.material = scene.soup.material[i];
        in.triangles.push_back(s);
    }
    for (const Material& m : scene.materials) in.materials.push_back(gpu_material(m));
    if (in.materials.empty()) in.materials.push_back(gpu_material(Material{}));
    for (const Light& l : scene.lights) in.lights.push_back(gpu_light(l));
    return in;
}

// One trace step of a wave on whichever tracer renders: our structure on the
// GPU, or Embree on the host on the rays downloaded from the same buffer.
class WaveTracer {
public:
    WaveTracer(gpu::Context& ctx, const Scene& scene, const RenderOptions& options) : ctx_(ctx), time_(ctx) {
        if (options.backend.is_embree()) {
            embree_ = std::make_unique<EmbreeTracer>(scene.soup, RTC_BUILD_QUALITY_MEDIUM, options.accuracy.embree_robust());
            build_ms_ = embree_->build_ms();
        } else {
            gpu_ = std::make_unique<GpuTracer>(ctx, scene.soup, *options.backend.structure, options.build, options.accuracy);
            build_ms_ = gpu_->build_ms();
        }
    }
    double build_ms() const { return build_ms_; }
    GpuTracer* gpu() { return gpu_.get(); }
    // The trace pipelines created so far (none for Embree).
    std::vector<std::string> kernels() const { return gpu_ ? gpu_->pipelines(true) : std::vector<std::string>{}; }
    bool gpu_timed() const { return gpu_ && ctx_.has_timestamps(); }
    size_t finished_on_cpu() const { return finished_on_cpu_; }

    // Traces rays [0, n) of `rays` into `hits`; returns the trace time in ms.
    // With `camera` (our structures only), the kernel makes the rays from it
    // (`rays` is not read); `made` says whether it traced them all (not when
    // it left some to the host: the caller then makes the rays and traces
    // them again without `camera`). With `shading` too, it shades their hits
    // into shading->image instead of writing them.
    // `image_width`: GpuTracer::record's (primary rays in pixel order).
    // `still_rays`: GpuTracer::record's (whether some ray does not move along an axis).
    // `order`: GpuTracer::record's (the order the lanes take the rays in; Embree ignores it).
    double trace(const gpu::Buffer& rays, gpu::Buffer& hits, uint32_t n, Query query, uint32_t image_width = 0,
                 bool still_rays = true, const gpu::Buffer* order = nullptr, const gpu::Buffer* camera = nullptr,
                 const HitShading* shading = nullptr, bool* made = nullptr) {
        if (made) *made = false;
        if (n == 0) return 0.0;
        if (embree_) {
            const std::vector<Ray> host_rays = rays.download<Ray>(n);
            hits.upload(embree_->trace(host_rays, query));
            return embree_->trace_ms();
        }
        const auto run = [&](const HitShading* with) {
            ctx_.submit_and_wait([&](VkCommandBuffer cmd) {
                time_.begin(cmd);
                gpu_->record(cmd, rays, hits, n, query, nullptr, with, image_width, still_rays, order, camera);
                time_.end(cmd);
                gpu::stage_barrier(cmd);  // the hits before the shade kernel or the host reads them
            });
            return gpu_timed() ? time_.ms() : 0.0;
        };
        const double ms = run(shading);
        // A kernel that made its rays left some (marked, untraced): there are
        // no rays in `rays` to finish here, the caller makes and traces them.
        if (camera) {
            if (made) *made = gpu_->unfinished() == 0;
            return ms;
        }
        if (gpu_->unfinished() > 0) {
            // The driver cut some rays short: finish them with the CPU reference.
            const std::vector<Ray> host_rays = rays.download<Ray>(n);
            std::vector<Hit> host_hits = hits.download<Hit>(n);
            finished_on_cpu_ += gpu_->finish_on_cpu(host_rays.data(), host_hits.data(), n, query);
            hits.upload(host_hits);
        }
        return ms;
    }

private:
    gpu::Context& ctx_;
    gpu::TimestampPair time_;
    std::unique_ptr<GpuTracer> gpu_;
    std::unique_ptr<EmbreeTracer> embree_;
    double build_ms_ = 0.0;
    size_t finished_on_cpu_ = 0;
};

// Submits `record` bracketed by timestamps; returns its GPU time in ms (0 without timestamps).
template <class F>
double timed_submit(gpu::Context& ctx, const gpu::TimestampPair& time, F&& record) {
    ctx.submit_and_wait([&](VkCommandBuffer cmd) {
        time.begin(cmd);
        record(cmd);
        time.end(cmd);
        gpu::stage_barrier(cmd);  // results before the next kernel or the host reads them
    });
    return ctx.has_timestamps() ? time.ms() : 0.0;
}

// The buffers of one wave: rays, their hits, their paths.
struct WaveBuffers {
    gpu::Buffer rays, hits, paths;
    WaveBuffers(gpu::Context& ctx, size_t n)
        : rays(ctx, n * sizeof(gl::GpuRay), "the ray buffer", gpu::Buffer::Access::Texels),
          hits(ctx, n * sizeof(gl::GpuHit), "the hit buffer"),
          paths(ctx, n * sizeof(gl::GpuPath), "the path buffer") {}
};

}  // namespace

bool sorts_reflections(const RenderOptions& options) {
    return options.reflection_order == ReflectionOrder::Sorted ||
           (options.reflection_order == ReflectionOrder::Auto && !options.backend.is_embree() &&
            options.backend.structure->traits.sorted_reflections);
}

namespace {

constexpr auto kReflectionOrders =
    name_table<ReflectionOrder>(std::pair{ReflectionOrder::Auto, "auto"}, std::pair{ReflectionOrder::Sorted, "sorted"},
                                std::pair{ReflectionOrder::AsShaded, "as-shaded"});
constexpr auto kWaveKinds = name_table<CapturedWave::Kind>(
    std::pair{Kind::Primary, "primary"}, std::pair{Kind::Shadow, "shadow"}, std::pair{Kind::Reflection, "reflection"});

}  // namespace

const char* reflection_order_name(ReflectionOrder order) { return kReflectionOrders.name(order); }

ReflectionOrder parse_reflection_order(const std::string& name) {
    if (const auto o = kReflectionOrders.find(name)) return *o;
    throw InputError("--reflection-order " + name + ": expected " + kReflectionOrders.list());
}

const char* kind_name(CapturedWave::Kind k) { return kWaveKinds.name(k); }

size_t RenderStats::reflection_rays() const {
    return std::accumulate(reflection_by_depth.begin(), reflection_by_depth.end(), size_t(0));
}

namespace {

// The camera kernel's rays for `camera`, tile by tile, brought to the host.
std::vector<Ray> download_camera_rays(gpu::Context& ctx, gpu::ComputePipeline& kernel, const Camera& camera, int width,
                                      int height) {
    const size_t n = size_t(width) * size_t(height);
    const size_t tile = std::min(n, tile_pixels(ctx));
    gpu::Buffer rays(ctx, tile * sizeof(gl::GpuRay), "the ray buffer");
    gpu::Buffer status(ctx, 16, "the camera kernel's status");  // its flag is not needed here
    kernel.bind(gl::kCameraBindingRays, rays);
    kernel.bind(gl::kCameraBindingStatus, status);
    gl::CameraParams cam = camera_params(camera, width, height);
    std::vector<Ray> out(n);
    for (size_t first = 0; first < n; first += tile) {
        set_tile(cam, first, std::min(tile, n - first));
        ctx.submit_and_wait([&](VkCommandBuffer cmd) {
            kernel.dispatch(cmd, &cam, groups(cam.count, gl::kCameraGroupSize));
            gpu::stage_barrier(cmd);  // rays before the host reads them
        });
        rays.download(out.data() + first, cam.count * sizeof(Ray));
    }
    return out;
}

}  // namespace

std::vector<Ray> camera_rays(gpu::Context& ctx, const Camera& camera, int width, int height) {
    gpu::ComputePipeline kernel(ctx, shaders::camera(), 2, sizeof(gl::CameraParams));
    return download_camera_rays(ctx, kernel, camera, width, height);
}

// Everything a render needs that does not depend on the camera or the image
// size: the structure (or Embree's), the scene's shading buffers, the
// pipelines; and the per-tile buffers, kept while the tile size stays.
struct Renderer::Impl {
    gpu::Context& ctx;
    const Scene& scene;
    RenderOptions options;
    Effects fx;
    WaveTracer tracer;
    ShadeInputs inputs;
    bool shade_by_address;
    gpu::Buffer shade_tris, materials, lights;
    bool write_pixels;
    bool resolve_pixels;  // the resolve kernel writes the final pixels (RenderOptions::resolve_writes_pixels)
    bool shade_hits;   // the trace kernel shades the one wave (RenderOptions::shade_in_trace)
    bool makes_rays;   // the trace kernel makes each tile's primary rays (our structures, no capture)
    gpu::ComputePipeline camera;
    gpu::Buffer camera_status;  // non-zero once the camera kernel made a ray that does not move along an axis
    gpu::Buffer camera_buffer;  // the tile's CameraParams: the trace kernel makes its rays from it, the shade kernel their directions
    std::unique_ptr<gpu::ComputePipeline> shade, resolve, finish;
    bool sorting;  // reflection waves traced in a sorted order (sorts_reflections, and the scene has mirrors)
    std::unique_ptr<gpu::ComputePipeline> sort_stages[3];  // sort_rays.comp's keys, scan, scatter
    gpu::Buffer sort_buckets;
    gl::SortParams sort_params{};
    std::vector<gpu::SpecConstant> shade_spec;
    std::string shade_name;  // the shade kernel and its specialisation, as the kernel list shows it
    std::vector<std::string> kernels;
    float origin_scale;

    // Per tile size.
    struct TileBuffers {
        size_t tile, shadow_capacity, shade_chunk;
        WaveBuffers waves[2];
        gpu::Buffer accum, image, counters, shadow_rays, shadow_hits, shadow_light, ranges, sort_keys, order;
        TileBuffers(gpu::Context& ctx, const Effects& fx, size_t tile, size_t shadow_capacity, bool sort)
            : tile(tile), shadow_capacity(shadow_capacity),
              shade_chunk(fx.shadows ? std::max<size_t>(1, shadow_capacity / fx.lights) : tile),
              waves{WaveBuffers(ctx, tile), WaveBuffers(ctx, fx.reflections ? tile : 1)},
              accum(ctx, (fx.shadows || fx.reflections ? tile : 1) * sizeof(float) * 4, "the radiance buffer"),
              image(ctx, tile * sizeof(uint32_t), "the image buffer"),
              counters(ctx, sizeof(gl::GpuWaveCounters), "the wave counters"),
              shadow_rays(ctx, shadow_capacity * sizeof(gl::GpuRay), "the shadow ray buffer",
                          gpu::Buffer::Access::Texels),
              shadow_hits(ctx, shadow_capacity * sizeof(gl::GpuHit), "the shadow hit buffer"),
              shadow_light(ctx, shadow_capacity * sizeof(float) * 4, "the shadow contribution buffer"),
              ranges(ctx, (fx.shadows ? tile : 1) * sizeof(gl::GpuShadowRange), "the shadow range buffer"),
              sort_keys(ctx, (sort ? tile : 1) * sizeof(uint32_t) * 2, "the sort key buffer", gpu::Buffer::Access::Texels),
              order(ctx, (sort ? tile : 1) * sizeof(uint32_t), "the ray order buffer", gpu::Buffer::Access::Texels) {}
    };
    std::unique_ptr<TileBuffers> buffers;

    static const Scene& checked(gpu::Context& ctx, const Scene& scene, const RenderOptions& options) {
        // Before the build: the triangles and the structure must fit in device memory.
        check_scene_fits(ctx, scene.soup, options.backend.is_embree() ? nullptr : options.backend.structure,
                         options.build, true);
        return scene;
    }

    Impl(gpu::Context& c, const Scene& s, const RenderOptions& o)
        : ctx(c), scene(checked(c, s, o)), options(o), fx(analyse_effects(s, o.effects)), tracer(c, s, o),
          inputs(shade_inputs(s)),
          // Texels where the device's limit holds them (shaders/layout.h).
          shade_by_address(!c.texels_hold(inputs.triangles.size() * sizeof(gl::GpuShadeTriangle))),
          shade_tris(c, inputs.triangles.size() * sizeof(gl::GpuShadeTriangle), "the shading triangle buffer",
                     shade_by_address ? gpu::Buffer::Access::Address : gpu::Buffer::Access::Texels),
          materials(c, inputs.materials.size() * sizeof(gl::GpuMaterial), "the material buffer",
                    gpu::Buffer::Access::Texels),
          lights(c, std::max<size_t>(inputs.lights.size(), 1) * sizeof(gl::GpuLight), "the light buffer",
                 gpu::Buffer::Access::Texels),
          // One wave is the whole render: shade writes the pixels, no radiance buffer pass.
          write_pixels(!fx.shadows && !fx.reflections),
          resolve_pixels(fx.shadows && !fx.reflections && o.resolve_writes_pixels),
          shade_hits(write_pixels && !fx.lighting && o.shade_in_trace && !o.capture && tracer.gpu()),
          makes_rays(!o.capture && tracer.gpu()),
          camera(c, shaders::camera(), 2, sizeof(gl::CameraParams)),
          camera_status(c, 16, "the camera kernel's status"),
          camera_buffer(c, sizeof(gl::CameraParams), "the camera parameters"),
          sorting(fx.reflections && sorts_reflections(o)),
          sort_buckets(c, (sorting ? gl::kSortBuckets : 1) * sizeof(uint32_t),
                       "the sort bucket buffer"),
          origin_scale(ray_offset_scale(s.soup.bounds().extent())) {
        shade_tris.upload(inputs.triangles);
        materials.upload(inputs.materials);
        lights.upload(inputs.lights);
        shade_spec = {{gl::kSpecLighting, fx.lighting ? 1u : 0u},
                      {gl::kSpecShadows, fx.shadows ? 1u : 0u},
                      {gl::kSpecReflections, fx.reflections ? 1u : 0u},
                      {gl::kSpecMaxDepth, fx.max_depth},
                      {gl::kSpecWritePixels, write_pixels ? 1u : 0u},
                      {gl::kSpecOriginMethod, uint32_t(options.accuracy.origin)},
                      {gl::kSpecOriginEpsilon, std::bit_cast<uint32_t>(options.accuracy.epsilon)}};
        shade_name = std::string(shade_by_address ? "shade_by_address" : "shade") +
                     " lighting=" + std::to_string(fx.lighting) + " shadows=" + std::to_string(fx.shadows) +
                     " reflections=" + std::to_string(fx.reflections) + " max_depth=" + std::to_string(fx.max_depth) +
                     " write_pixels=" + std::to_string(write_pixels) + " origin=" + origin_method_name(options.accuracy.origin);
        kernels = {"camera"};
        // Where the trace kernel shades the one wave, the shade kernel is only
        // the fallback for rays finished on the CPU: created when first needed.
        if (!shade_hits) shade_pipeline();
        if (fx.shadows) kernels.push_back(resolve_pixels ? "resolve write_pixels=1" : "resolve");
        const bool finishes = !write_pixels && !resolve_pixels;
        if (finishes) kernels.push_back("finish_image");
        if (fx.shadows)
            resolve = std::make_unique<gpu::ComputePipeline>(
                ctx, shaders::resolve(), gl::kResolveBindingCount, sizeof(gl::RangeParams),
                std::vector<gpu::SpecConstant>{{gl::kSpecWritePixels, resolve_pixels ? 1u : 0u}});
        if (finishes)
            finish = std::make_unique<gpu::ComputePipeline>(ctx, shaders::finish_image(), gl::kFinishBindingCount,
                                                            sizeof(gl::RangeParams));
        if (sorting) {
            kernels.push_back("sort_rays");
            for (uint32_t stage : {gl::kSortStageKeys, gl::kSortStageScan, gl::kSortStageScatter}) {
                sort_stages[stage] = std::make_unique<gpu::ComputePipeline>(
                    ctx, shaders::sort_rays(), gl::kSortBindingCount, sizeof(gl::SortParams),
                    std::vector<gpu::SpecConstant>{{gl::kSpecSortStage, stage}},
                    1u << gl::kSortBindingRays | 1u << gl::kSortBindingKeyTexels);
                sort_stages[stage]->bind(gl::kSortBindingBuckets, sort_buckets);
            }
            // The cells of the scene's box (the origins of reflection rays lie
            // on its surfaces; one outside goes to a border cell).
            const Aabb box = s.soup.bounds();
            const glm::vec3 ext = glm::max(box.hi - box.lo, glm::vec3(1e-30f));
            const glm::vec3 scale = float(1u << gl::kSortCellBits) / ext;
            sort_params.lo = {box.lo.x, box.lo.y, box.lo.z};
            sort_params.scale = {scale.x, scale.y, scale.z};
        }
    }

    // The order in which the trace kernel takes the `count` rays of `wave`,
    // into the tile's order buffer (sort_rays.comp; tile_buffers() binds it).
    double sort_wave(const gpu::TimestampPair& time, WaveBuffers& wave, uint32_t count) {
        for (auto& stage : sort_stages) stage->bind(gl::kSortBindingRays, wave.rays);
        gl::SortParams params = sort_params;
        params.count = count;
        return timed_submit(ctx, time, [&](VkCommandBuffer cmd) {
            vkCmdFillBuffer(cmd, sort_buckets.handle(), 0, VK_WHOLE_SIZE, 0);
            gpu::stage_barrier(cmd);  // the zeroed bucket counts before the keys stage counts into them
            sort_stages[gl::kSortStageKeys]->dispatch(cmd, &params, groups(count, gl::kSortGroupSize));
            gpu::stage_barrier(cmd);  // every ray's bucket and rank before the scan sums the counts
            sort_stages[gl::kSortStageScan]->dispatch(cmd, &params, 1);
            gpu::stage_barrier(cmd);  // each bucket's first slot before the scatter places the rays
            sort_stages[gl::kSortStageScatter]->dispatch(cmd, &params, groups(count, gl::kSortGroupSize));
        });
    }

    // The shade kernel, created (and bound to the buffers that exist) on first use.
    gpu::ComputePipeline& shade_pipeline() {
        if (!shade) {
            const uint32_t texels = 1u << gl::kShadeBindingMaterials | 1u << gl::kShadeBindingLights |
                                    (shade_by_address ? 0u : 1u << gl::kShadeBindingTriangles);
            shade = std::make_unique<gpu::ComputePipeline>(
                ctx, shade_by_address ? shaders::shade_by_address() : shaders::shade(), gl::kShadeBindingCount,
                sizeof(gl::RangeParams), shade_spec, texels);
            kernels.insert(kernels.begin() + 1, shade_name);
            if (buffers) bind_shade(*buffers);
        }
        return *shade;
    }

    void bind_shade(TileBuffers& b) {
        if (!shade_by_address) shade->bind(gl::kShadeBindingTriangles, shade_tris);
        shade->bind(gl::kShadeBindingMaterials, materials);
        shade->bind(gl::kShadeBindingLights, lights);
        shade->bind(gl::kShadeBindingCamera, camera_buffer);
        shade->bind(gl::kShadeBindingAccum, b.accum);
        shade->bind(gl::kShadeBindingShadowRays, b.shadow_rays);
        shade->bind(gl::kShadeBindingShadowLight, b.shadow_light);
        shade->bind(gl::kShadeBindingShadowRanges, b.ranges);
        shade->bind(gl::kShadeBindingCounters, b.counters);
        shade->bind(gl::kShadeBindingImage, b.image);
    }

    // The per-tile buffers for an image of n pixels, bound to the kernels.
    TileBuffers& tile_buffers(size_t n) {
        // One tile of the image at a time, so an image of any size fits the
        // device's buffer limit. Two sets of wave buffers: the wave being
        // shaded and the reflection wave it writes. Shadow rays: at most one
        // per light per wave ray; a shade dispatch covers as many wave rays as
        // the shadow buffers can take.
        const size_t tile = std::min(n, tile_pixels(ctx));
        const size_t ray_limit = std::min<size_t>(ctx.max_ray_buffer_bytes() / sizeof(gl::GpuRay), size_t(1) << 22);
        const size_t shadow_capacity = fx.shadows ? std::min(tile * fx.lights, ray_limit) : 1;
        if (buffers && buffers->tile == tile) return *buffers;
        buffers.reset();
        buffers = std::make_unique<TileBuffers>(ctx, fx, tile, shadow_capacity, sorting);
        TileBuffers& b = *buffers;
        if (shade) bind_shade(b);
        if (resolve) {
            resolve->bind(gl::kResolveBindingRanges, b.ranges);
            resolve->bind(gl::kResolveBindingOcclusion, b.shadow_hits);
            resolve->bind(gl::kResolveBindingLight, b.shadow_light);
            resolve->bind(gl::kResolveBindingAccum, b.accum);
            resolve->bind(gl::kResolveBindingImage, b.image);
        }
        if (finish) {
            finish->bind(gl::kFinishBindingAccum, b.accum);
            finish->bind(gl::kFinishBindingImage, b.image);
        }
        if (sorting)
            for (auto& stage : sort_stages) {
                stage->bind(gl::kSortBindingKeys, b.sort_keys);
                stage->bind(gl::kSortBindingKeyTexels, b.sort_keys);
                stage->bind(gl::kSortBindingOrder, b.order);
            }
        return b;
    }

    Image render(const Camera& view, int width, int height, RenderStats* stats);

    // render()'s passes, in the order the GPU runs them (their definitions say what each does).
    struct Frame;
    void render_tile(Frame& f);
    bool make_primary_rays(Frame& f, double& made_ms);
    void camera_pass(Frame& f);
    void trace_wave(Frame& f, WaveBuffers& w, uint32_t depth, bool primary_made, double made_ms);
    std::vector<Hit> capture_wave(Frame& f, WaveBuffers& w, uint32_t depth);
    void shade_wave(Frame& f, WaveBuffers& w, WaveBuffers& next, uint32_t depth, const std::vector<Hit>& wave_hits);
    void shadow_pass(Frame& f, const gl::RangeParams& params, uint32_t depth, const std::vector<Hit>& wave_hits);
    void next_wave(Frame& f, WaveBuffers& next);
    void finish_pass(Frame& f);
    void tile_done(Frame& f);
};

Renderer::Renderer(gpu::Context& ctx, const Scene& scene, const RenderOptions& options)
    : impl_(std::make_unique<Impl>(ctx, scene, options)) {}
Renderer::~Renderer() = default;

Image Renderer::render(const Camera& camera, int width, int height, RenderStats* stats) {
    return impl_->render(camera, width, height, stats);
}
std::vector<Ray> Renderer::camera_rays(const Camera& camera, int width, int height) {
    // (render() binds the camera kernel's ray buffer again before each tile.)
    return download_camera_rays(impl_->ctx, impl_->camera, camera, width, height);
}
double Renderer::build_ms() const { return impl_->tracer.build_ms(); }
GpuTracer* Renderer::gpu_tracer() { return impl_->tracer.gpu(); }
const Effects& Renderer::effects() const { return impl_->fx; }

Image render(gpu::Context& ctx, const Scene& scene, const RenderOptions& options, RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    Renderer r(ctx, scene, options);
    Image image = r.render(render_camera(scene), options.width, options.height, stats);
    if (stats) stats->total_ms = ms_since(start);
    return image;
}

// One render's state as its passes share it: the image, the statistics, the
// tile being rendered and its current wave.
struct Renderer::Impl::Frame {
    TileBuffers& b;
    int width;
    gl::CameraParams cam;
    Image out;
    RenderStats st;
    gpu::TimestampPair time;
    std::vector<uint32_t> triangle_at;  // capture: per tile pixel, the triangle its current wave ray hit
    size_t tiles = 0;
    // The tile.
    size_t first = 0, index = 0;
    uint32_t count = 0;
    // The wave: its rays, whether one of them does not move along an axis,
    // whether b.order holds the order the trace kernel takes them in.
    uint32_t wave_rays = 0;
    bool wave_still = false, wave_sorted = false;
    Frame(gpu::Context& ctx, TileBuffers& b, int width, int height, const gl::CameraParams& cam)
        : b(b), width(width), cam(cam), out{width, height, std::vector<uint32_t>(size_t(width) * size_t(height))},
          time(ctx) {}
};

// The passes of a tile, in the order the GPU runs them. Each submission ends
// before the next is recorded (timed_submit waits), so a pass's barriers are
// only those inside its own submission, written beside the work they order.

// 1. The trace kernel makes the tile's primary rays itself (kCameraRays,
// shaders/layout.h): no camera kernel, no ray buffer; where it also shades
// them (one wave: kShadeHits), the tile is done. Returns whether it made them
// all; where it leaves rays to the host (cut short by the driver, or not
// moving along an axis) the tile's rays are made and traced again, and the
// time it took stays in the primary wave's (`made_ms`).
bool Renderer::Impl::make_primary_rays(Frame& f, double& made_ms) {
    if (!makes_rays) return false;
    const HitShading shading{&materials, &f.b.image};
    bool made = false;
    made_ms = tracer.trace(f.b.waves[0].rays, f.b.waves[0].hits, f.count, Query::Closest, uint32_t(f.width), false,
                           nullptr, &camera_buffer, shade_hits ? &shading : nullptr, &made);
    if (made && shade_hits) {
        f.st.primary_ms += made_ms;
        f.st.primary_rays += f.count;
        f.st.waves.push_back(WaveStats{Kind::Primary, 0, f.count, made_ms});
    }
    return made;
}

// 2. Otherwise the camera kernel writes them, and says whether one does not
// move along an axis: only then do the trace kernels need their code for it
// (kSpecStillRays in shaders/layout.h).
void Renderer::Impl::camera_pass(Frame& f) {
    camera.bind(gl::kCameraBindingRays, f.b.waves[0].rays);
    camera.bind(gl::kCameraBindingStatus, camera_status);
    f.st.camera_ms += timed_submit(ctx, f.time, [&](VkCommandBuffer cmd) {
        vkCmdFillBuffer(cmd, camera_status.handle(), 0, VK_WHOLE_SIZE, 0);
        gpu::stage_barrier(cmd);  // the cleared flag before the kernel sets it
        camera.dispatch(cmd, &f.cam, groups(f.count, gl::kCameraGroupSize));
    });
    f.wave_still = camera_status.download<uint32_t>(1)[0] != 0;
}

// 3. The wave's closest hits (unless the trace kernel already found them in
// pass 1), counted by kind and depth.
void Renderer::Impl::trace_wave(Frame& f, WaveBuffers& w, uint32_t depth, bool primary_made, double made_ms) {
    const Kind kind = depth == 0 ? Kind::Primary : Kind::Reflection;
    // Primary rays: in pixel order, traced in bands of rows.
    const uint32_t image_width = depth == 0 ? uint32_t(f.width) : 0u;
    double trace_ms = depth == 0 ? made_ms : 0.0;  // the rays the trace kernel made, or tried to
    if (depth > 0 || !primary_made)
        trace_ms += tracer.trace(w.rays, w.hits, f.wave_rays, Query::Closest, image_width, f.wave_still,
                                 f.wave_sorted ? &f.b.order : nullptr);
    (depth == 0 ? f.st.primary_ms : f.st.reflection_ms) += trace_ms;
    if (depth == 0) f.st.primary_rays += f.wave_rays;
    else f.st.reflection_by_depth[depth - 1] += f.wave_rays;
    f.st.waves.push_back(WaveStats{kind, int(depth), f.wave_rays, trace_ms});
}

// The wave kept for --save-rays and the tests (RenderOptions::capture): its
// rays, hits, pixels and the triangles they leave; returns its hits.
std::vector<Hit> Renderer::Impl::capture_wave(Frame& f, WaveBuffers& w, uint32_t depth) {
    const Kind kind = depth == 0 ? Kind::Primary : Kind::Reflection;
    const uint32_t n = f.wave_rays;
    CapturedWave c{kind, int(depth), w.rays.download<Ray>(n), w.hits.download<Hit>(n), {}, {}, {}};
    if (f.wave_sorted) c.order = f.b.order.download<uint32_t>(n);
    std::vector<uint32_t> local(n);
    if (depth == 0) std::iota(local.begin(), local.end(), 0u);
    else {
        const std::vector<gl::GpuPath> paths = w.paths.download<gl::GpuPath>(n);
        for (uint32_t i = 0; i < n; ++i) local[i] = paths[i].pixel;
    }
    for (uint32_t i = 0; i < n; ++i) {
        c.pixels.push_back(uint32_t(f.first) + local[i]);
        c.parents.push_back(f.triangle_at[local[i]]);
    }
    for (uint32_t i = 0; i < n; ++i) f.triangle_at[local[i]] = c.hits[i].triangle;
    std::vector<Hit> hits = c.hits;
    f.st.captured.push_back(std::move(c));
    return hits;
}

// 4. The shade kernel on the wave, in chunks the shadow buffers can take:
// each chunk's shadow rays traced (any hit) and resolved (pass 5) before the
// next chunk reuses their buffers; it writes the next wave's reflection rays.
void Renderer::Impl::shade_wave(Frame& f, WaveBuffers& w, WaveBuffers& next, uint32_t depth,
                                const std::vector<Hit>& wave_hits) {
    gpu::ComputePipeline& shade = shade_pipeline();
    shade.bind(gl::kShadeBindingRays, w.rays);
    shade.bind(gl::kShadeBindingHits, w.hits);
    shade.bind(gl::kShadeBindingPaths, w.paths);
    shade.bind(gl::kShadeBindingNextRays, next.rays);
    shade.bind(gl::kShadeBindingNextPaths, next.paths);
    const uint32_t chunk = uint32_t(f.b.shade_chunk);
    for (uint32_t offset = 0; offset < f.wave_rays; offset += chunk) {
        gl::RangeParams params = range_params(offset, std::min<uint32_t>(chunk, f.wave_rays - offset));
        params.depth = depth;
        params.image_width = depth == 0 ? uint32_t(f.width) : 0u;  // primary rays: in the trace kernel's order (ray_order.glsl)
        params.lights = static_cast<uint32_t>(fx.lights);
        params.capacity = static_cast<uint32_t>(f.b.shadow_capacity);
        params.origin_scale = origin_scale;
        if (shade_by_address) params.shade_triangles = gl::address(shade_tris.address());
        f.st.shade_ms += timed_submit(ctx, f.time, [&](VkCommandBuffer cmd) {
            // All counters at a wave's first dispatch, the shadow ones at each.
            vkCmdFillBuffer(cmd, f.b.counters.handle(), 0,
                            offset == 0 ? sizeof(gl::GpuWaveCounters) : offsetof(gl::GpuWaveCounters, reflection), 0);
            gpu::stage_barrier(cmd);  // the cleared counters before the kernel bumps them
            shade.dispatch(cmd, &params, groups(params.count));
        });
        if (fx.shadows) shadow_pass(f, params, depth, wave_hits);
    }
}

// 5. A shade chunk's shadow rays, traced for any hit, and the resolve kernel
// adding the unoccluded lights (or, where no reflection wave follows, writing
// the final pixels).
void Renderer::Impl::shadow_pass(Frame& f, const gl::RangeParams& params, uint32_t depth,
                                 const std::vector<Hit>& wave_hits) {
    const gl::GpuWaveCounters made = f.b.counters.download<gl::GpuWaveCounters>(1)[0];
    const uint32_t shadows = made.shadow;
    // With no shadow ray there is nothing to resolve, but where the resolve
    // kernel writes the pixels it must still run.
    if (shadows == 0 && !resolve_pixels) return;
    if (shadows > 0) {
        const double shadow_ms = tracer.trace(f.b.shadow_rays, f.b.shadow_hits, shadows, Query::Any, 0, made.shadow_still != 0);
        f.st.shadow_ms += shadow_ms;
        f.st.shadow_rays += shadows;
        f.st.waves.push_back(WaveStats{Kind::Shadow, int(depth), shadows, shadow_ms});
        if (options.capture) {
            CapturedWave c{Kind::Shadow, int(depth), f.b.shadow_rays.download<Ray>(shadows),
                           f.b.shadow_hits.download<Hit>(shadows), std::vector<uint32_t>(shadows),
                           std::vector<uint32_t>(shadows)};
            const std::vector<gl::GpuShadowRange> rs =
                f.b.ranges.download<gl::GpuShadowRange>(params.offset + params.count);
            for (uint32_t i = params.offset; i < params.offset + params.count; ++i)
                for (uint32_t j = rs[i].first; j < rs[i].first + rs[i].count; ++j) {
                    c.pixels[j] = uint32_t(f.first) + rs[i].pixel;
                    c.parents[j] = wave_hits[i].triangle;
                }
            f.st.captured.push_back(std::move(c));
        }
    }
    f.st.shade_ms += timed_submit(ctx, f.time, [&](VkCommandBuffer cmd) {
        resolve->dispatch(cmd, &params, groups(params.count));
    });
}

// 6. The next wave: the reflection rays the shade kernel wrote, sorted on the
// device where the structure sorts them (sort_wave).
void Renderer::Impl::next_wave(Frame& f, WaveBuffers& next) {
    if (!fx.reflections) {
        f.wave_rays = 0;
        return;
    }
    const gl::GpuWaveCounters made = f.b.counters.download<gl::GpuWaveCounters>(1)[0];
    f.wave_rays = made.reflection;
    f.wave_still = made.reflection_still != 0;
    f.wave_sorted = sorting && f.wave_rays > 0;
    if (f.wave_sorted) f.st.sort_ms += sort_wave(f.time, next, f.wave_rays);
}

// 7. Linear radiance to sRGB pixels, where neither the shade nor the resolve
// kernel wrote them.
void Renderer::Impl::finish_pass(Frame& f) {
    if (!finish) return;
    const gl::RangeParams params = range_params(0, f.count);
    f.st.shade_ms += timed_submit(ctx, f.time, [&](VkCommandBuffer cmd) { finish->dispatch(cmd, &params, groups(f.count)); });
}

// The tile's pixels to the image on the host, and the progress.
void Renderer::Impl::tile_done(Frame& f) {
    f.b.image.download(f.out.pixels.data() + f.first, f.count * sizeof(uint32_t));
    if (options.progress) options.progress(double(f.index + 1) / double(f.tiles));
}

void Renderer::Impl::render_tile(Frame& f) {
    set_tile(f.cam, f.first, f.count);
    // The camera for the tile: the shade kernel makes the primary rays'
    // directions from it, and so may the trace kernel the rays.
    camera_buffer.upload(&f.cam, sizeof f.cam);
    double made_ms = 0.0;
    const bool primary_made = make_primary_rays(f, made_ms);
    if (primary_made && shade_hits) return tile_done(f);
    f.wave_still = false;
    if (!primary_made) camera_pass(f);
    if (options.capture) f.triangle_at.assign(f.count, gl::kNoHit);
    f.wave_rays = f.count;
    f.wave_sorted = false;
    for (uint32_t depth = 0, cur = 0; f.wave_rays > 0; ++depth, cur ^= 1u) {
        WaveBuffers& w = f.b.waves[cur];
        WaveBuffers& next = f.b.waves[cur ^ 1u];
        trace_wave(f, w, depth, primary_made, made_ms);
        const std::vector<Hit> wave_hits = options.capture ? capture_wave(f, w, depth) : std::vector<Hit>{};
        shade_wave(f, w, next, depth, wave_hits);
        next_wave(f, next);
        if (options.progress)
            options.progress((double(f.index) + double(depth + 1) / double(fx.max_depth + 1)) / double(f.tiles));
    }
    finish_pass(f);
    tile_done(f);
}

Image Renderer::Impl::render(const Camera& view, int width, int height, RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    const size_t n = size_t(width) * size_t(height);
    Frame f(ctx, tile_buffers(n), width, height, camera_params(view, width, height));
    f.st.effects = fx;
    f.st.build_ms = tracer.build_ms();
    f.st.gpu_timed = tracer.gpu_timed();
    f.st.reflection_by_depth.assign(fx.max_depth, 0);
    const size_t finished_before = tracer.finished_on_cpu();
    const size_t tile = f.b.tile;
    f.tiles = (n + tile - 1) / tile;
    for (f.first = 0; f.first < n; f.first += tile) {
        f.index = f.first / tile;
        f.count = static_cast<uint32_t>(std::min(tile, n - f.first));
        render_tile(f);
    }
    f.st.finished_on_cpu = tracer.finished_on_cpu() - finished_before;
    f.st.kernels = kernels;  // after the waves: the shade kernel may have been created on the way
    for (std::string& k : tracer.kernels()) f.st.kernels.push_back(std::move(k));
    f.st.total_ms = ms_since(start);
    if (stats) *stats = std::move(f.st);
    return std::move(f.out);
}

}  // namespace canopy
