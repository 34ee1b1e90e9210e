// canopy view [SCENE] [--width W] [--height H] [--screenshot FILE.png] [--frames N] [--accel X]
//             [--mode shaded|heat|heat-nodes|heat-triangles|boxes] [--box-depth D] [--panel]
#include <algorithm>
#include <cstdio>
#include <memory>

#include "app/commands.h"
#include "util/output_file.h"
#include "view/viewer.h"

namespace canopy::app {

void add_view_command(CLI::App& app) {
    struct Args {
        std::string scene, screenshot, mode = "shaded";
        ViewOptions view;
        bool panel = false, no_shadows = false, no_reflections = false;
        StructureOptions structure;
        AccuracyOptions accuracy;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand(
        "view", "Open a window on the scene: Tab (or 1-" + std::to_string(std::min<size_t>(backends().size(), 9)) +
                    ") switches the structure (" + structure_list("and") + ", then " + kEmbreeName +
                    "); M the view (shaded, heat maps of the traversal work, the structure's boxes); mouse orbits, "
                    "pans, zooms; WASD flies");
    cmd->add_option("scene", args->scene, "glTF 2.0 file (.gltf or .glb); omitted or 'builtin': the built-in Cornell box");
    args->structure.add_to(*cmd);
    cmd->add_option("--width", args->view.width, "Window width")->check(CLI::Range(16, 8192))->capture_default_str();
    cmd->add_option("--height", args->view.height, "Window height")->check(CLI::Range(16, 8192))->capture_default_str();
    cmd->add_option("--mode", args->mode, "What the window shows: shaded, heat (= heat-nodes), heat-nodes, "
                                          "heat-triangles, boxes")
        ->check(CLI::IsMember({"shaded", "heat", "heat-nodes", "heat-triangles", "boxes"}))
        ->capture_default_str();
    cmd->add_option("--box-depth", args->view.box_depth, "The level of boxes drawn in the boxes view, for a structure whose boxes come in levels (a BVH's depth)")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    cmd->add_option("--frames", args->view.frames, "Close after this many frames (0: when the window is closed)")
        ->check(CLI::Range(0, 1000000))
        ->capture_default_str();
    cmd->add_option("--screenshot", args->screenshot, "Write the last frame to this PNG (with --frames)");
    cmd->add_flag("--panel", args->panel, "Keep the panel in a screenshot (it is always shown interactively)");
    cmd->add_flag("--no-shadows", args->no_shadows, "Light without shadow rays");
    cmd->add_flag("--no-reflections", args->no_reflections, "Trace no reflection rays");
    args->accuracy.add_to(*cmd);
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        ViewOptions& v = args->view;
        v.backend = args->structure.backend();
        v.mode = parse_view_mode(args->mode);
        v.render.build = args->structure.build();
        v.render.accuracy = args->accuracy.accuracy();
        v.render.effects.shadows = !args->no_shadows;
        v.render.effects.reflections = !args->no_reflections;
        v.gpu = args->gpu.context();
        v.screenshot = args->screenshot;
        if (!v.screenshot.empty()) {
            if (v.frames == 0) throw CLI::ValidationError("--screenshot", "needs --frames N (the frame it keeps)");
            check_output_path(v.screenshot, "PNG");
        }
        v.panel = v.screenshot.empty() || args->panel;
        const Scene scene = load_scene_and_warn(args->scene);
        std::printf("scene: %s, %zu triangles\n", scene.name.c_str(), scene.soup.size());
        const size_t messages = run_viewer(scene, v);
        if (messages > 0) {
            std::fprintf(stderr, "canopy: error: %zu validation message(s)\n", messages);
            throw CLI::RuntimeError(4);
        }
    });
}

}  // namespace canopy::app
