// canopy trace SCENE --rays FILE --out FILE [--accel sah|embree|cpu] [--text]
#include <cstdio>
#include <memory>

#include "app/commands.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "scene/scene.h"
#include "trace/ray_io.h"

namespace canopy::app {

void add_trace_command(CLI::App& app) {
    struct Args {
        std::string scene, rays, out, accel = "sah";
        bool text = false;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("trace", "Trace a file of rays, write one closest-hit record per ray");
    cmd->add_option("scene", args->scene, "glTF 2.0 file (.gltf or .glb), or 'builtin' for the built-in Cornell box")
        ->required();
    cmd->add_option("--rays", args->rays, "Ray file: 32-byte records ox oy oz dx dy dz tmin tmax (float32, LE)")->required();
    cmd->add_option("--out", args->out, "Hit file: 16-byte records t, triangle_id (uint32), u, v")->required();
    cmd->add_option("--accel", args->accel,
                    "sah (our SAH BVH on the GPU), embree (Embree 3), cpu (CPU reference traversal of our SAH BVH)")
        ->transform(CLI::IsMember({"sah", "embree", "cpu"}, CLI::ignore_case))
        ->capture_default_str();
    cmd->add_flag("--text", args->text, "Read rays and write hits as whitespace-separated text, one record per line");
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        const Scene scene = load_scene(args->scene);
        const std::vector<Ray> rays = read_rays(args->rays, args->text);
        std::vector<Hit> hits;
        std::string timing;
        if (args->accel == "sah") {
            gpu::Context ctx(args->gpu.context());
            std::fprintf(stderr, "device: %s\n", ctx.description().c_str());
            GpuBvhTracer tracer(ctx, scene.soup);
            hits = tracer.trace(rays);
            std::fprintf(stderr, "build: %.2f ms, trace: %.2f ms (GPU timestamps)\n", tracer.build_ms(), tracer.trace_ms());
            if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
        } else if (args->accel == "embree") {
            EmbreeTracer tracer(scene.soup);
            hits = tracer.trace(rays);
            std::fprintf(stderr, "build: %.2f ms, trace: %.2f ms (Embree, all cores)\n", tracer.build_ms(), tracer.trace_ms());
        } else {
            const auto start = std::chrono::steady_clock::now();
            const FlatBvh flat = flatten_child_bounds(SahBuilder::build(scene.soup), scene.soup);
            CpuBvhTracer tracer(flat, ms_since(start));
            hits = tracer.trace(rays);
            std::fprintf(stderr, "build: %.2f ms, trace: %.2f ms (CPU reference, all cores)\n", tracer.build_ms(), tracer.trace_ms());
        }
        write_hits(args->out, hits, args->text);
        size_t hit_count = 0;
        for (const Hit& h : hits) hit_count += is_hit(h);
        std::fprintf(stderr, "%zu rays, %zu hits, wrote %s\n", rays.size(), hit_count, args->out.c_str());
    });
}

}  // namespace canopy::app
