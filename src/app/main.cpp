// canopy: a ray tracer on Vulkan compute that compares spatial structures
// against Embree. Exit codes: 0 success, 2 bad input or usage, 3 GPU failure,
// 4 validation messages under --validate, 5 a bench kernel's hits differ from Embree's, 6 a verify case failed.
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "app/commands.h"
#include "view/viewer.h"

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
