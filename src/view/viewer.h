// canopy view: a GLFW window on a Vulkan swapchain. The frame is the
// renderer's own image (the same wave renderer as `canopy render`, so a
// screenshot equals the headless render of that camera and size), or a heat
// map of the traversal work the trace kernel counts per pixel, copied into a
// staging image and blitted to the swapchain; Dear ImGui draws the panel, the
// heat map's colour scale and the structure's boxes or cells over it.
//
// Keys: Tab cycles the registered structures, then Embree, 1-9 pick one
// (each built once, then cached); M cycles the modes (shaded, heat of nodes/cells
// visited, heat of triangle tests, boxes); [ and ] change the box depth;
// mouse: left drag orbits, right (or middle) drag pans, wheel zooms; WASD
// (and Q/E down/up) fly; R resets to the glTF camera, F frames the scene;
// U hides the panel; Escape quits. While the camera moves the frame is
// traced at a lower resolution, and refined once it stops.
#pragma once

#include <string>

#include "accel/structure.h"
#include "render/renderer.h"
#include "scene/scene.h"

namespace canopy {

// No window can be opened (no display, or GLFW cannot use Vulkan): the
// programs say so in one line and exit with code 2.
struct NoDisplayError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

enum class ViewMode { Shaded, HeatNodes, HeatTriangles, Boxes };
const char* view_mode_name(ViewMode m);       // "shaded", "heat-nodes", "heat-triangles", "boxes"
ViewMode parse_view_mode(const std::string& s);  // also "heat" = heat-nodes; throws std::invalid_argument

struct ViewOptions {
    int width = 960, height = 720;    // the window's size
    Backend backend;
    ViewMode mode = ViewMode::Shaded;
    RenderOptions render;             // effects, accuracy, builders' knobs (width/height unused)
    int box_depth = 3;                // the level of boxes drawn in the boxes mode, for a structure with levels
    int frames = 0;                   // stop after this many frames (0: when the window closes)
    std::string screenshot;           // write the last frame here (PNG)
    bool panel = true;                // the ImGui panel (hidden in screenshots unless asked for)
    float moving_scale = 0.34f;       // resolution, relative, while the camera moves
    gpu::ContextOptions gpu;
};

// Opens the window and runs until it closes, Escape, or `frames` frames.
// Prints each change of structure or mode on stdout. Returns the number of
// validation messages (with the validation layer on). Throws NoDisplayError,
// gpu::NoPresentationError, or the renderer's errors.
size_t run_viewer(const Scene& scene, const ViewOptions& options);

}  // namespace canopy
