// canopy structures [--json FILE]: the registry (accel/registry.h), so a user
// can ask what there is to compare: each structure's name (its --accel
// spelling), summary, knobs with their defaults, the unit of work its heat
// maps count, and its trace kernels.
#include <cstdio>
#include <sstream>

#include "app/commands.h"
#include "gpu/embedded_shaders.h"
#include "util/output_file.h"

namespace canopy::app {
namespace {

std::string registry_json() {
    std::ostringstream j;
    j << "{\"structures\": [";
    bool first = true;
    for (const StructureType* t : structures()) {
        j << (first ? "" : ",") << "\n  {\"name\": " << json_string(t->name) << ", \"summary\": " << json_string(t->summary)
          << ", \"knobs\": [";
        for (size_t i = 0; i < t->knobs.size(); ++i) {
            const Knob& k = t->knobs[i];
            j << (i ? ", " : "") << "{\"name\": " << json_string(k.name) << ", \"default\": " << knob_value_text(k.value)
              << ", \"min\": " << knob_value_text(k.min) << ", \"max\": " << knob_value_text(k.max)
              << ", \"integer\": " << (k.integer ? "true" : "false") << ", \"help\": " << json_string(k.help);
            if (!k.choices.empty()) {
                // A choice knob: its names, the default and bounds above being indices into them.
                j << ", \"choices\": [";
                for (size_t c = 0; c < k.choices.size(); ++c) j << (c ? ", " : "") << json_string(k.choices[c]);
                j << "]";
            }
            j << "}";
        }
        j << "], \"work_unit\": " << json_string(t->work_unit) << ", \"family\": " << json_string(t->family)
          << ", \"colour\": " << json_string(t->colour)
          << ", \"kernels\": [";
        const std::vector<std::string> kernels = shaders::family_kernels(t->family);
        for (size_t i = 0; i < kernels.size(); ++i) j << (i ? ", " : "") << json_string(kernels[i]);
        j << "]}";
        first = false;
    }
    j << "\n], \"reference\": " << json_string(kEmbreeName) << "}\n";
    return j.str();
}

void print_registry() {
    for (const StructureType* t : structures()) {
        std::printf("%s: %s\n", t->name.c_str(), t->summary.c_str());
        for (const Knob& k : t->knobs) {
            if (!k.choices.empty()) {
                std::printf("  %s (default %s): %s\n", k.name.c_str(), knob_value_text(k, k.value).c_str(), k.help.c_str());
                continue;
            }
            std::printf("  %s (default %s, %s..%s): %s\n", k.name.c_str(), knob_value_text(k.value).c_str(),
                        knob_value_text(k.min).c_str(), knob_value_text(k.max).c_str(), k.help.c_str());
        }
        std::printf("  work unit: %s\n  kernels:", t->work_unit.c_str());
        for (const std::string& k : shaders::family_kernels(t->family)) std::printf(" %s", k.c_str());
        std::printf("\n");
    }
    std::printf("%s: the reference backend (Embree 3 on the CPU), beside every structure; not a structure\n", kEmbreeName);
}

}  // namespace

void add_structures_command(CLI::App& app) {
    auto json = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand(
        "structures", "List the structures there are to compare: names (--accel), summaries, knobs, work units, kernels");
    cmd->add_option("--json", *json, "Also write the list as JSON to this file");
    cmd->callback([json] {
        if (!json->empty()) check_output_path(*json, "JSON");
        print_registry();
        if (!json->empty()) {
            write_file_atomically(*json, registry_json());
            std::printf("wrote %s\n", json->c_str());
        }
    });
}

}  // namespace canopy::app
