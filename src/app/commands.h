// Subcommands of the `canopy` program. Each file parses its options and calls
// the library; no algorithm lives in app/.
#pragma once

#include <CLI/CLI.hpp>

#include "gpu/context.h"

namespace canopy::app {

// Options every GPU-using subcommand shares.
struct GpuOptions {
    int device = -1;
    bool validate = false;
    void add_to(CLI::App& cmd);
    gpu::ContextOptions context() const { return {device, validate}; }
};

// Fails the command (exit 4) when the validation layer reported anything.
int finish(const gpu::Context& ctx);

void add_render_command(CLI::App& app);
void add_trace_command(CLI::App& app);

}  // namespace canopy::app
