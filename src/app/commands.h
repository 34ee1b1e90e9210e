// Subcommands of the `canopy` program. Each file parses its options and calls
// the library; no algorithm lives in app/.
#pragma once

#include <CLI/CLI.hpp>

#include "accel/accuracy.h"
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
    int lbvh_sah_top = LbvhBuilder::Config{}.sah_top_cluster;
    float traversal_cost = SahBuilder::Config{}.traversal_cost;
    // Without `with_accel` only the builders' knobs (the command has its own --accel list).
    void add_to(CLI::App& cmd, bool with_accel = true);
    Accel accel_enum() const { return parse_accel(accel); }
    BuildOptions build() const;
};

// The accuracy knobs (accel/accuracy.h): a preset, then each knob given.
struct AccuracyOptions {
    std::string preset = "robust";
    std::string triangle, box, origin;
    float epsilon = 0.0f;
    // `secondary`: the command spawns secondary rays, so --origin and --epsilon apply.
    void add_to(CLI::App& cmd, bool secondary = true);
    Accuracy accuracy() const;
};

// Fails the command (exit 4) when the validation layer reported anything.
int finish(const gpu::Context& ctx);

// load_scene, then each of the scene's warnings on stderr ("warning: ...").
Scene load_scene_and_warn(const std::string& path);


void add_render_command(CLI::App& app);
void add_trace_command(CLI::App& app);
void add_stats_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_verify_command(CLI::App& app);
void add_view_command(CLI::App& app);

}  // namespace canopy::app
