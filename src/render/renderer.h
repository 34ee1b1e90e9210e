// The wavefront renderer (Whitted-style): camera kernel -> ray buffer -> trace
// (one of our structures on the GPU, or Embree on the CPU on the very same
// rays) -> hit buffer -> shade kernel, which adds emission, ambient or headlight
// and writes the next rays, compacted: shadow rays (traced any-hit, then
// resolve.comp adds the contributions of those that reach their light) and
// reflection rays, the next wave. The image is rendered in tiles that fit the
// device's buffer and dispatch limits.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "accel/accuracy.h"
#include "accel/ray.h"
#include "accel/structure.h"
#include "trace/backend.h"
#include "gpu/context.h"
#include "render/effects.h"
#include "render/image_io.h"
#include "scene/scene.h"

namespace canopy {

// The rays of one wave (or one batch of shadow rays) and their hits, kept
// when RenderOptions::capture is set: tests and benchmarks trace exactly what
// a render traces.
struct CapturedWave {
    enum class Kind { Primary, Shadow, Reflection };
    Kind kind = Kind::Primary;
    int depth = 0;                   // reflection depth; a shadow batch has its wave's depth
    std::vector<Ray> rays;
    std::vector<Hit> hits;           // closest hits (any-hit results for shadow rays)
    std::vector<uint32_t> pixels;    // per ray: its pixel (row-major image index)
    std::vector<uint32_t> parents;   // per ray: the triangle it leaves (kNoHit for primary rays)
    std::vector<uint32_t> order;     // a sorted reflection wave: the order the trace kernel took its rays in
};

const char* kind_name(CapturedWave::Kind k);

enum class ReflectionOrder { Auto, Sorted, AsShaded };

struct RenderOptions {
    int width = 800;
    int height = 600;
    Backend backend;  // Embree: traced on the CPU, shaded by the same kernels
    Params build;     // the structures' knobs
    EffectOptions effects;
    // The trace kernels' box and triangle tests and the shade kernel's
    // secondary-ray origins (Embree: ROBUST or not, accel/accuracy.h).
    Accuracy accuracy;
    bool capture = false;      // keep every wave's rays and hits (RenderStats::captured)
    // A one-wave render without lights (headlight), on our structures: the
    // trace kernel shades its hits itself (kSpecShadeHits) instead of a shade
    // pass reading rays and hits back. Same pixels either way (tests compare).
    // Not with `capture`: that kernel writes no hits to keep.
    bool shade_in_trace = true;
    // A render with shadow rays and no reflection waves: the resolve kernel
    // writes each pixel's final colour (kSpecWritePixels), so no finish_image
    // pass runs. Same pixels either way (tests compare).
    bool resolve_writes_pixels = true;
    // Each reflection wave's rays taken by the trace kernel in an order sorted
    // on the device (shaders/sort_rays.comp: by the direction's octant, then
    // the origin's cell), so the lanes of a SIMD packet trace similar rays;
    // the rays stay where they are, and each hit is written at its ray's
    // index. Auto: for the structures whose traits ask for it
    // (StructureTraits::sorted_reflections: where it measured faster,
    // docs/tuning.md). Same rays, hits and pixels either way (tests compare).
    ReflectionOrder reflection_order = ReflectionOrder::Auto;
    // Called after each wave with the fraction of the render done.
    std::function<void(double)> progress;
};

struct WaveStats {
    CapturedWave::Kind kind = CapturedWave::Kind::Primary;
    int depth = 0;
    size_t rays = 0;
    double trace_ms = 0.0;    // GPU timestamps (our structures) or wall clock (Embree)
};

struct RenderStats {
    Effects effects;
    double build_ms = 0.0;     // structure build (our build + flatten, or Embree's commit)
    double primary_ms = 0.0;   // trace time per kind, summed over tiles (primary: with its shading where shade_in_trace)
    double shadow_ms = 0.0;
    double reflection_ms = 0.0;
    double camera_ms = 0.0;    // the camera kernel (GPU timestamps)
    double shade_ms = 0.0;     // shade, resolve and finish kernels (GPU timestamps)
    double sort_ms = 0.0;      // the reflection waves' reordering (sort_rays.comp; GPU timestamps)
    double total_ms = 0.0;     // the whole render(), uploads and downloads included
    size_t primary_rays = 0;
    size_t shadow_rays = 0;
    std::vector<size_t> reflection_by_depth;  // [d - 1]: rays of reflection depth d
    size_t reflection_rays() const;
    std::vector<WaveStats> waves;             // in the order they ran
    bool gpu_timed = false;    // trace times came from GPU timestamps
    size_t finished_on_cpu = 0;  // rays the driver cut short, traced by the CPU reference instead
    std::vector<CapturedWave> captured;       // with RenderOptions::capture
    // The compute pipelines the render created, with their specialisation,
    // e.g. "trace_bvh any-hit", "shade lighting=1 shadows=1 reflections=0 max_depth=0 write_pixels=0".
    std::vector<std::string> kernels;
};

class GpuTracer;

// A renderer kept between images (canopy view): the structure is built and
// the pipelines made once, for the scene and options given; each render()
// then draws one camera at one size (options.width and height are not used).
class Renderer {
public:
    Renderer(gpu::Context& ctx, const Scene& scene, const RenderOptions& options);
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;
    Image render(const Camera& camera, int width, int height, RenderStats* stats = nullptr);
    // The primary rays render() traces for that camera and size (camera_rays
    // below, with this renderer's camera pipeline instead of a new one).
    std::vector<Ray> camera_rays(const Camera& camera, int width, int height);
    double build_ms() const;
    // Our structure's tracer (null for Embree).
    GpuTracer* gpu_tracer();
    const Effects& effects() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// One image of the scene's camera (render_camera) at options.width x height.
// Whether a render with these options reorders its reflection waves.
bool sorts_reflections(const RenderOptions& options);
// "auto", "sorted", "as-shaded"; parse_reflection_order throws InputError on anything else.
const char* reflection_order_name(ReflectionOrder order);
ReflectionOrder parse_reflection_order(const std::string& name);

Image render(gpu::Context& ctx, const Scene& scene, const RenderOptions& options, RenderStats* stats = nullptr);

// The primary rays the camera kernel writes for `camera` at width x height,
// brought back to the host, so tests and benchmarks trace exactly what
// render() traces.
std::vector<Ray> camera_rays(gpu::Context& ctx, const Camera& camera, int width, int height);

}  // namespace canopy
