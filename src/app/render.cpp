// canopy render [SCENE] [--accel sah|lbvh|grid|embree] [--width W] [--height H] [--out FILE.png]
#include <cstdio>

#include "app/commands.h"
#include "render/renderer.h"
#include "scene/scene.h"

namespace canopy::app {

void add_render_command(CLI::App& app) {
    struct Args {
        std::string scene, out = "canopy.png";
        RenderOptions render;
        StructureOptions structure;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("render", "Render a scene (glTF, or the built-in Cornell box) to a PNG");
    cmd->add_option("scene", args->scene,
                    "glTF 2.0 file (.gltf or .glb); omitted or 'builtin': the built-in Cornell box");
    args->structure.add_to(*cmd);
    cmd->add_option("--width", args->render.width, "Image width in pixels")->check(CLI::Range(1, 16384))->capture_default_str();
    cmd->add_option("--height", args->render.height, "Image height in pixels")->check(CLI::Range(1, 16384))->capture_default_str();
    cmd->add_option("--out", args->out, "Output PNG file")->capture_default_str();
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        args->render.accel = args->structure.accel_enum();
        args->render.build = args->structure.build();
        const Scene scene = load_scene(args->scene);
        gpu::Context ctx(args->gpu.context());
        std::printf("device: %s\n", ctx.description().c_str());
        std::printf("scene: %s, %zu triangles\n", scene.name.c_str(), scene.soup.size());
        RenderStats st;
        const Image image = render(ctx, scene, args->render, &st);
        write_png(args->out, image);
        const char* accel = accel_name(args->render.accel);
        const bool embree = args->render.accel == Accel::Embree;
        std::printf("build: %.2f ms (%s)\n", st.build_ms, accel);
        std::printf("trace: %.2f ms (%s, %s)\n", st.trace_ms, accel,
                    st.gpu_timed ? "GPU timestamps" : embree ? "CPU wall clock, all cores" : "host clock");
        std::printf("total: %.2f ms\n", st.total_ms);
        if (st.finished_on_cpu > 0)
            std::printf("note: %zu rays exceeded the driver's loop budget and were traced by the CPU reference\n",
                        st.finished_on_cpu);
        std::printf("primary rays: %zu, %.3f Mrays/s (%s)\n", st.primary_rays,
                    st.trace_ms > 0 ? st.primary_rays / (st.trace_ms * 1e3) : 0.0, accel);
        std::printf("wrote %s (%dx%d)\n", args->out.c_str(), image.width, image.height);
        if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
    });
}

}  // namespace canopy::app
