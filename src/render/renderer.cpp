#include "render/renderer.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "gpu/embedded_shaders.h"
#include "gpu/pipeline.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"

namespace canopy {
namespace {

gl::CameraParams camera_params(const Camera& cam, int width, int height) {
    const glm::vec3 forward = glm::normalize(cam.forward);
    const glm::vec3 right = glm::normalize(glm::cross(forward, cam.up));
    const glm::vec3 up = glm::cross(right, forward);
    return gl::CameraParams{to_gl(cam.eye), std::tan(0.5f * cam.yfov), to_gl(forward), float(width) / float(height),
                            to_gl(right),   uint32_t(width),             to_gl(up),      uint32_t(height),
                            0,              0,                           0,              0};
}

// Pixels per tile: as many as the largest per-pixel buffer (the rays, 32
// bytes each) can hold within the device's maxStorageBufferRange and one
// dispatch can cover within maxComputeWorkGroupCount, at most 2^22.
size_t tile_pixels(const gpu::Context& ctx) {
    const VkPhysicalDeviceLimits& limits = ctx.properties().limits;
    return std::min({size_t(limits.maxStorageBufferRange / sizeof(gl::GpuRay)),
                     size_t(limits.maxComputeWorkGroupCount[0]) * gl::kGroupSize, size_t(1) << 22});
}

// What the shade kernel reads per triangle (id order) and per material.
struct ShadeInputs {
    std::vector<gl::GpuShadeTriangle> triangles;
    std::vector<gl::GpuMaterial> materials;
};

ShadeInputs shade_inputs(const Scene& scene) {
    ShadeInputs in;
    in.triangles.reserve(scene.soup.size());
    for (size_t i = 0; i < scene.soup.size(); ++i) {
        const Triangle& t = scene.soup.triangles[i];
        glm::vec3 n = glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
        const float len = glm::length(n);
        n = len > 0.0f ? n / len : glm::vec3(0.0f);  // degenerate triangles are never hit
        in.triangles.push_back(gl::GpuShadeTriangle{to_gl(n), scene.soup.material[i]});
    }
    for (const Material& m : scene.materials)
        in.materials.push_back(gl::GpuMaterial{{m.base_color.r, m.base_color.g, m.base_color.b, m.base_color.a},
                                               {m.emissive.r, m.emissive.g, m.emissive.b, 0.0f}});
    if (in.materials.empty()) in.materials.push_back(gl::GpuMaterial{{0.8f, 0.8f, 0.8f, 1.0f}, {0, 0, 0, 0}});
    return in;
}

uint32_t groups(size_t n) { return static_cast<uint32_t>((n + gl::kGroupSize - 1) / gl::kGroupSize); }

}  // namespace

std::vector<Ray> camera_rays(gpu::Context& ctx, const Camera& camera, int width, int height) {
    const size_t n = size_t(width) * size_t(height);
    const size_t tile = std::min(n, tile_pixels(ctx));
    gpu::Buffer rays(ctx, tile * sizeof(gl::GpuRay), "the ray buffer");
    gpu::ComputePipeline kernel(ctx, shaders::camera(), 1, sizeof(gl::CameraParams));
    kernel.bind(gl::kCameraBindingRays, rays);
    gl::CameraParams cam = camera_params(camera, width, height);
    std::vector<Ray> out(n);
    for (size_t first = 0; first < n; first += tile) {
        cam.first_pixel = static_cast<uint32_t>(first);
        cam.count = static_cast<uint32_t>(std::min(tile, n - first));
        ctx.submit_and_wait([&](VkCommandBuffer cmd) {
            kernel.dispatch(cmd, &cam, groups(cam.count));
            gpu::stage_barrier(cmd);  // rays before the host reads them
        });
        rays.download(out.data() + first, cam.count * sizeof(Ray));
    }
    return out;
}

Image render(gpu::Context& ctx, const Scene& scene, const RenderOptions& options, RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    RenderStats st;
    const size_t n = size_t(options.width) * size_t(options.height);
    st.primary_rays = n;

    std::unique_ptr<GpuTracer> gpu_tracer;
    std::unique_ptr<EmbreeTracer> embree;
    if (options.accel == Accel::Embree) {
        embree = std::make_unique<EmbreeTracer>(scene.soup);
        st.build_ms = embree->build_ms();
    } else {
        gpu_tracer = std::make_unique<GpuTracer>(ctx, scene.soup, options.accel, options.build);
        st.build_ms = gpu_tracer->build_ms();
    }

    const ShadeInputs inputs = shade_inputs(scene);
    gpu::Buffer shade_tris(ctx, inputs.triangles.size() * sizeof(gl::GpuShadeTriangle), "the shading buffer");
    gpu::Buffer materials(ctx, inputs.materials.size() * sizeof(gl::GpuMaterial), "the material buffer");
    shade_tris.upload(inputs.triangles);
    materials.upload(inputs.materials);
    // One tile of the wave at a time, so an image of any size fits the
    // device's buffer limit.
    const size_t tile = std::min(n, tile_pixels(ctx));
    gpu::Buffer rays(ctx, tile * sizeof(gl::GpuRay), "the ray buffer");
    gpu::Buffer hits(ctx, tile * sizeof(gl::GpuHit), "the hit buffer");
    gpu::Buffer image(ctx, tile * sizeof(uint32_t), "the image buffer");

    gpu::ComputePipeline camera(ctx, shaders::camera(), 1, sizeof(gl::CameraParams));
    camera.bind(gl::kCameraBindingRays, rays);
    gpu::ComputePipeline shade(ctx, shaders::shade(), 5, sizeof(gl::RangeParams));
    shade.bind(gl::kShadeBindingRays, rays);
    shade.bind(gl::kShadeBindingHits, hits);
    shade.bind(gl::kShadeBindingTriangles, shade_tris);
    shade.bind(gl::kShadeBindingMaterials, materials);
    shade.bind(gl::kShadeBindingImage, image);

    gl::CameraParams cam = camera_params(render_camera(scene), options.width, options.height);
    Image out{options.width, options.height, std::vector<uint32_t>(n)};
    gpu::TimestampPair time(ctx);
    st.gpu_timed = gpu_tracer && ctx.has_timestamps();
    for (size_t first = 0; first < n; first += tile) {
        const uint32_t count = static_cast<uint32_t>(std::min(tile, n - first));
        cam.first_pixel = static_cast<uint32_t>(first);
        cam.count = count;
        const gl::RangeParams range{0, count, 0, 0};
        auto record_shade = [&](VkCommandBuffer cmd) {
            shade.dispatch(cmd, &range, groups(count));
            gpu::stage_barrier(cmd);  // the image before the host reads it
        };
        if (gpu_tracer) {
            ctx.submit_and_wait([&](VkCommandBuffer cmd) {
                camera.dispatch(cmd, &cam, groups(count));
                gpu::stage_barrier(cmd);  // rays before the trace kernel reads them
                time.begin(cmd);
                gpu_tracer->record(cmd, rays, hits, count);
                time.end(cmd);
                gpu::stage_barrier(cmd);  // hits before the shade kernel reads them
                record_shade(cmd);
            });
            st.trace_ms += st.gpu_timed ? time.ms() : 0.0;
            if (gpu_tracer->unfinished() > 0) {
                // The driver cut some rays short: finish them on the CPU and shade again.
                const std::vector<Ray> host_rays = rays.download<Ray>(count);
                std::vector<Hit> host_hits = hits.download<Hit>(count);
                st.finished_on_cpu += gpu_tracer->finish_on_cpu(host_rays.data(), host_hits.data(), count);
                hits.upload(host_hits);
                ctx.submit_and_wait(record_shade);
            }
        } else {
            // The same camera kernel writes the rays; Embree traces exactly those.
            ctx.submit_and_wait([&](VkCommandBuffer cmd) {
                camera.dispatch(cmd, &cam, groups(count));
                gpu::stage_barrier(cmd);  // rays before the host reads them
            });
            const std::vector<Ray> host_rays = rays.download<Ray>(count);
            const std::vector<Hit> host_hits = embree->trace(host_rays);
            st.trace_ms += embree->trace_ms();
            hits.upload(host_hits);
            ctx.submit_and_wait(record_shade);
        }
        image.download(out.pixels.data() + first, count * sizeof(uint32_t));
    }
    st.total_ms = ms_since(start);
    if (stats) *stats = st;
    return out;
}

}  // namespace canopy
