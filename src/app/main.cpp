// canopy: a ray tracer on Vulkan compute that compares spatial structures
// against Embree. Exit codes: 0 success, 2 bad input or usage, 3 GPU failure,
// 4 validation messages under --validate, 5 a bench kernel's hits differ from Embree's, 6 a verify case failed.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "app/commands.h"
#include "scene/scene.h"
#include "view/viewer.h"

namespace canopy::app {

Scene load_scene_and_warn(const std::string& path) {
    Scene scene = load_scene(path);
    for (const std::string& w : scene.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    return scene;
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
        double& value = knobs[k.name] = k.value;
        CLI::Option* o = cmd.add_option(k.name, value, k.help)->check(CLI::Range(k.min, k.max))->capture_default_str();
        if (k.integer)
            o->check(CLI::Validator(
                [](std::string& text) {
                    double v = 0.0;
                    return CLI::detail::lexical_cast(text, v) && v == std::floor(v) ? std::string()
                                                                                   : text + " is not an integer";
                },
                "INT"));
    }
}

Params StructureOptions::build() const {
    Params p;
    for (const auto& [name, value] : knobs) p.set(name, value);
    return p;
}

void AccuracyOptions::add_to(CLI::App& cmd, bool secondary) {
    cmd.add_option("--accuracy", preset,
                   "Accuracy preset: robust (watertight triangle test, robust box test, Wachter-Binder ray origins) "
                   "or fast (Moller-Trumbore, plain FMA slab test, fixed-epsilon origins); the flags below override it")
        ->check(CLI::IsMember({"fast", "robust"}))
        ->capture_default_str();
    cmd.add_option("--triangle", triangle, "Triangle test: mt (Moller-Trumbore) or watertight (Woop et al. 2013)")
        ->check(CLI::IsMember({"mt", "watertight"}));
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

int main(int argc, char** argv) {
    CLI::App app{"canopy: spatial structures (canopy structures lists them) traced in Vulkan compute shaders, checked against Embree"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "canopy 0.1");
    canopy::app::add_render_command(app);
    canopy::app::add_trace_command(app);
    canopy::app::add_stats_command(app);
    canopy::app::add_bench_command(app);
    canopy::app::add_verify_command(app);
    canopy::app::add_view_command(app);
    canopy::app::add_structures_command(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::RuntimeError& e) {
        return e.get_exit_code();  // a command's own failure, already reported
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return 2;
    } catch (const canopy::InputError& e) {
        std::fprintf(stderr, "canopy: error: %s\n", e.what());
        return 2;
    } catch (const canopy::NoDisplayError& e) {
        std::fprintf(stderr, "canopy: error: %s\n", e.what());
        return 2;
    } catch (const canopy::gpu::NoPresentationError& e) {
        std::fprintf(stderr, "canopy: error: %s\n", e.what());
        return 2;
    } catch (const canopy::gpu::DeviceChoiceError& e) {
        std::fprintf(stderr, "canopy: error: %s\n", e.what());
        return 2;
    } catch (const canopy::gpu::DeviceLostError& e) {
        // The device may still be running our work: no destructor may touch
        // it, so the process ends here, without unwinding further.
        std::fprintf(stderr, "canopy: error: GPU: %s\n", e.what());
        std::fflush(stderr);
        std::fflush(stdout);
        std::_Exit(3);
    } catch (const canopy::gpu::GpuError& e) {
        std::fprintf(stderr, "canopy: error: GPU: %s\n", e.what());
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "canopy: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
