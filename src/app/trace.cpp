// canopy trace SCENE --rays FILE --out FILE [--accel NAME] [--cpu] [--any-hit] [--repeat N] [--text]
//              [--accuracy fast|robust] [--triangle mt|watertight] [--box plain|robust]
#include <algorithm>
#include <cstdio>
#include <memory>

#include "app/commands.h"
#include "util/input_file.h"
#include "util/output_file.h"
#include "scene/scene.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"
#include "trace/ray_io.h"

namespace canopy::app {

void add_trace_command(CLI::App& app) {
    struct Args {
        std::string scene, rays, out;
        bool text = false, cpu = false, any_hit = false;
        int repeat = 1;
        StructureOptions structure;
        AccuracyOptions accuracy;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("trace", "Trace a file of rays, write one closest-hit record per ray");
    cmd->add_option("scene", args->scene, "glTF 2.0 file (.gltf or .glb), or 'builtin' for the built-in Cornell box")
        ->required();
    cmd->add_option("--rays", args->rays, "Ray file: 32-byte records ox oy oz dx dy dz tmin tmax (float32, LE)")->required();
    cmd->add_option("--out", args->out, "Hit file: 16-byte records t, triangle_id (uint32), u, v")->required();
    args->structure.add_to(*cmd);
    cmd->add_flag("--cpu", args->cpu,
                  "Trace with the CPU reference traversal of the structure (the kernel's algorithm, in C++) "
                  "instead of the GPU");
    cmd->add_flag("--any-hit", args->any_hit,
                  "Shadow-ray query: stop at the first hit found (rtcOccluded1 for Embree, whose records of occluded "
                  "rays carry t = tmin and triangle 0); a record is a hit or a miss, not the closest hit");
    cmd->add_option("--repeat", args->repeat, "Trace the rays N times and print the median (and fastest) trace time")
        ->check(CLI::Range(1, 1000))
        ->capture_default_str();
    cmd->add_flag("--text", args->text, "Read rays and write hits as whitespace-separated text, one record per line");
    args->accuracy.add_to(*cmd, false);
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        const Backend backend = args->structure.backend();
        const Accuracy accuracy = args->accuracy.accuracy();
        if (args->cpu && backend.is_embree()) throw CLI::ValidationError("--cpu", "traces our own structures, not Embree");
        const Query query = args->any_hit ? Query::Any : Query::Closest;
        check_scene_path(args->scene);
        check_input_path(args->rays, "ray");
        check_output_path(args->out, "hit");
        const Scene scene = load_scene_and_warn(args->scene);
        const std::vector<Ray> rays = read_rays(args->rays, args->text);
        std::vector<Hit> hits;
        // Traces `repeat` times; the printed time is the median (and the fastest) of them.
        auto run = [&](Tracer& tracer, const char* clock) {
            std::vector<double> ms;
            for (int i = 0; i < args->repeat; ++i) {
                hits = tracer.trace(rays, query);
                ms.push_back(tracer.trace_ms());
            }
            std::sort(ms.begin(), ms.end());
            std::fprintf(stderr, "build: %.2f ms, trace: %.2f ms (%s, %s", tracer.build_ms(), ms[ms.size() / 2],
                         tracer.name().c_str(), clock);
            if (args->repeat > 1) std::fprintf(stderr, "; median of %d, fastest %.2f ms", args->repeat, ms[0]);
            std::fprintf(stderr, ")\n");
        };
        if (backend.is_embree()) {
            EmbreeTracer tracer(scene.soup, RTC_BUILD_QUALITY_MEDIUM, accuracy.embree_robust());
            run(tracer, "all cores");
        } else if (args->cpu) {
            const Structure structure = build_structure(scene.soup, *backend.structure, args->structure.build());
            CpuTracer tracer(structure, accuracy);
            run(tracer, "CPU reference, all cores");
        } else {
            gpu::Context ctx(args->gpu.context());
            std::fprintf(stderr, "device: %s\n", ctx.description().c_str());
            GpuTracer tracer(ctx, scene.soup, *backend.structure, args->structure.build(), accuracy);
            run(tracer, "GPU timestamps");
            if (tracer.finished_on_cpu() > 0)
                std::fprintf(stderr, "note: %zu rays exceeded the driver's loop budget and were traced by the CPU reference\n",
                             tracer.finished_on_cpu());
            if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
        }
        write_hits(args->out, hits, args->text);
        size_t hit_count = 0;
        for (const Hit& h : hits) hit_count += is_hit(h);
        std::fprintf(stderr, "%zu rays, %zu hits, wrote %s\n", rays.size(), hit_count, args->out.c_str());
    });
}

}  // namespace canopy::app
