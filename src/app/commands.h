// Subcommands of the `canopy` program. Each file parses its options and calls
// the library; no algorithm lives in app/.
#pragma once

#include <CLI/CLI.hpp>

#include "accel/structure.h"
#include "gpu/context.h"
#include "scene/scene.h"
#include "util/json.h"

namespace canopy::app {

// Options every GPU-using subcommand shares.
struct GpuOptions {
    int device = -1;
    bool validate = false;
    void add_to(CLI::App& cmd);
    gpu::ContextOptions context() const { return {device, validate}; }
};

// Which structure traces the rays, and the builders' knobs.
struct StructureOptions {
    std::string accel = "sah";
    float grid_density = GridBuilder::Config{}.density;
    int leaf_size = SahBuilder::Config{}.max_leaf_size;
    void add_to(CLI::App& cmd);
    Accel accel_enum() const { return parse_accel(accel); }
    BuildOptions build() const;
};

// Fails the command (exit 4) when the validation layer reported anything.
int finish(const gpu::Context& ctx);

// load_scene, then each of the scene's warnings on stderr ("warning: ...").
Scene load_scene_and_warn(const std::string& path);


void add_render_command(CLI::App& app);
void add_trace_command(CLI::App& app);
void add_stats_command(CLI::App& app);
void add_bench_command(CLI::App& app);

}  // namespace canopy::app
