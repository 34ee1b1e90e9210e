// The wavefront renderer: camera kernel -> ray buffer -> trace (one of our
// structures on the GPU, or Embree on the CPU on the very same rays) -> hit buffer -> shade
// kernel -> image. Later issues add the shadow and reflection waves here.
#pragma once

#include <string>

#include "accel/ray.h"
#include "accel/structure.h"
#include "gpu/context.h"
#include "render/image_io.h"
#include "scene/scene.h"

namespace canopy {

struct RenderOptions {
    int width = 800;
    int height = 600;
    Accel accel = Accel::Sah;  // Embree: traced on the CPU, shaded by the same kernel
    BuildOptions build;
};

struct RenderStats {
    double build_ms = 0.0;    // structure build (our build + flatten, or Embree's commit)
    double trace_ms = 0.0;    // primary trace: GPU timestamps, or Embree's wall clock
    double total_ms = 0.0;    // the whole render(), uploads and downloads included
    size_t primary_rays = 0;
    bool gpu_timed = false;   // trace_ms came from GPU timestamps
    size_t finished_on_cpu = 0;  // rays the driver cut short, traced by the CPU reference instead
};

Image render(gpu::Context& ctx, const Scene& scene, const RenderOptions& options, RenderStats* stats = nullptr);

// The primary rays the camera kernel writes for `camera` at width x height,
// brought back to the host, so tests and benchmarks trace exactly what
// render() traces.
std::vector<Ray> camera_rays(gpu::Context& ctx, const Camera& camera, int width, int height);

}  // namespace canopy
