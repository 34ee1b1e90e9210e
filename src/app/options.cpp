// The options several subcommands share (app/commands.h): the device, the
// structure and its knobs (from the registry), the accuracy knobs, and the
// scene loading and exit status every command reports the same way.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "app/commands.h"
#include "scene/scene.h"
#include "util/input_file.h"

namespace canopy::app {


Scene load_scene_and_warn(const std::string& path) {
    Scene scene = load_scene(path);
    for (const std::string& w : scene.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    return scene;
}

void check_scene_path(const std::string& path) {
    if (!path.empty() && path != "builtin") check_input_path(path, "glTF");
}

void GpuOptions::add_to(CLI::App& cmd) {
    cmd.add_option("--device", device, "Vulkan device index (default: discrete, then integrated, then CPU/lavapipe)")
        ->check(CLI::NonNegativeNumber);
    cmd.add_flag("--validate", validate,
                 "Enable VK_LAYER_KHRONOS_validation; any message it reports fails the command (exit 4). "
                 "Also enabled by CANOPY_VALIDATION=1");
}

std::string accel_help() {
    std::string help = "Structure that traces the rays: ";
    for (const StructureType* t : structures()) help += t->name + " (" + t->summary + "), ";
    return help + kEmbreeName + " (Embree 3 on the CPU, same rays; the reference, not a structure)";
}

void StructureOptions::add_to(CLI::App& cmd, bool with_accel) {
    if (with_accel) {
        std::vector<std::string> choices = structure_names();
        choices.push_back(kEmbreeName);
        cmd.add_option("--accel", accel, accel_help())
            ->transform(CLI::IsMember(choices, CLI::ignore_case))
            ->capture_default_str();
    }
    for (const Knob& k : registered_knobs()) {
        if (!k.choices.empty()) {
            std::string& name = choices[k.name] = k.choices[size_t(k.value)];
            cmd.add_option(k.name, name, k.help)->check(CLI::IsMember(k.choices))->capture_default_str();
            continue;
        }
        double& value = knobs[k.name] = k.value;
        CLI::Option* o = cmd.add_option(k.name, value, k.help)->capture_default_str();
        if (!k.integer) {
            o->check(CLI::Range(k.min, k.max));
            continue;
        }
        o->type_name("INT")->check(CLI::Validator(
            [](std::string& text) {
                double v = 0.0;
                return CLI::detail::lexical_cast(text, v) && v == std::floor(v) ? std::string() : text + " is not an integer";
            },
            ""));
        o->check(CLI::Range(int(k.min), int(k.max)));
    }
}

Params StructureOptions::build() const {
    Params p;
    for (const auto& [name, value] : knobs) p.set(name, value);
    for (const Knob& k : registered_knobs()) {
        const auto it = choices.find(k.name);
        if (it == choices.end()) continue;
        const auto at = std::find(k.choices.begin(), k.choices.end(), it->second);
        if (at != k.choices.end()) p.set(k.name, double(at - k.choices.begin()));
    }
    return p;
}

void AccuracyOptions::add_to(CLI::App& cmd, bool secondary) {
    cmd.add_option("--accuracy", preset,
                   "Accuracy preset: robust (watertight triangle test, robust box test, Wachter-Binder ray origins) "
                   "or fast (Moller-Trumbore, plain FMA slab test, fixed-epsilon origins); the flags below override it")
        ->check(CLI::IsMember({"fast", "robust"}))
        ->capture_default_str();
    cmd.add_option("--triangle", triangle,
                   "Triangle test: mt (Moller-Trumbore), watertight (Woop et al. 2013's edge test, t from the "
                   "triangle's plane) or woop (the same edge test, t from the sheared coordinates as published)")
        ->check(CLI::IsMember({"mt", "watertight", "woop"}));
    cmd.add_option("--box", box, "Box test: plain (FMA slabs) or robust (padded, NaN-safe, finite sentinels)")
        ->check(CLI::IsMember({"plain", "robust"}));
    if (!secondary) return;
    cmd.add_option("--origin", origin,
                   "Secondary-ray origins: epsilon (hit point, t from a fixed epsilon) or offset (Wachter-Binder 2019)")
        ->check(CLI::IsMember({"epsilon", "offset"}));
    cmd.add_option("--epsilon", epsilon, "The fixed epsilon of --origin epsilon, in scene units (default 1e-4)")
        ->check(CLI::PositiveNumber);
}

Accuracy AccuracyOptions::accuracy() const {
    try {
        return parse_accuracy(preset, triangle, box, origin, epsilon);
    } catch (const std::invalid_argument& e) {
        throw CLI::ValidationError("--accuracy", e.what());
    }
}

int finish(const gpu::Context& ctx) {
    if (ctx.validation_messages() == 0) return 0;
    std::fprintf(stderr, "canopy: error: %zu validation message(s)\n", ctx.validation_messages());
    return 4;
}

}  // namespace canopy::app
