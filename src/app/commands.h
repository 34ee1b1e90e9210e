// Subcommands of the `canopy` program. Each file parses its options and calls
// the library; no algorithm lives in app/.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "accel/accuracy.h"
#include "accel/structure.h"
#include "trace/backend.h"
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

// Which structure traces the rays, and every registered structure's knobs
// (accel/registry.h), each an option with its default, range and help.
struct StructureOptions {
    std::string accel = default_structure().name;
    std::map<std::string, double> knobs;  // by option name, as given (the defaults otherwise)
    std::map<std::string, std::string> choices;  // choice knobs' names, as given (the defaults otherwise)
    // Without `with_accel` only the knobs (the command has its own --accel list).
    void add_to(CLI::App& cmd, bool with_accel = true);
    Backend backend() const { return parse_backend(accel); }
    Params build() const;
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

// "--accel" choices for a help text: "sah (binned SAH BVH ...), ..., embree (...)".
std::string accel_help();
// Fails the command (exit 4) when the validation layer reported anything.
int finish(const gpu::Context& ctx);

// load_scene, then each of the scene's warnings on stderr ("warning: ...").
Scene load_scene_and_warn(const std::string& path);
// Throws InputError unless `path` is the built-in scene or a file canopy can
// read (check_input_path): for commands that check their scene before work
// that comes ahead of loading it.
void check_scene_path(const std::string& path);


void add_render_command(CLI::App& app);
void add_trace_command(CLI::App& app);
void add_stats_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_verify_command(CLI::App& app);
void add_view_command(CLI::App& app);
void add_structures_command(CLI::App& app);

}  // namespace canopy::app
