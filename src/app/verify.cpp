// canopy verify [--accel LIST] [--backend gpu|cpu|both] [--accuracy ...] [--case LIST] [--rays N] [--json FILE]
#include <cstdio>
#include <memory>
#include <sstream>

#include "app/commands.h"
#include "util/output_file.h"
#include "verify/tracers.h"
#include "verify/verify.h"

namespace canopy::app {
namespace {

std::string to_json(const Accuracy& accuracy, const std::vector<verify::SuiteRow>& rows, bool passed) {
    std::ostringstream j;
    j << "{\"accuracy\": " << json_string(accuracy.name()) << ", \"passed\": " << (passed ? "true" : "false")
      << ", \"results\": [";
    for (size_t i = 0; i < rows.size(); ++i) {
        const verify::SuiteRow& r = rows[i];
        j << (i ? ", " : "") << "{\"case\": " << json_string(r.hard_case->id) << ", \"tracer\": " << json_string(r.tracer)
          << ", \"reference\": " << (r.reference ? "true" : "false") << ", \"passed\": " << (r.report.passed ? "true" : "false")
          << ", \"failures\": " << r.report.failures << ", \"checked\": " << r.report.checked
          << ", \"measured\": " << json_string(r.report.measured) << ", \"seconds\": " << r.seconds << "}";
    }
    j << "]}\n";
    return j.str();
}

// Every structure's name, then embree: the default --accel list.
std::vector<std::string> every_backend() {
    std::vector<std::string> names;
    for (const Backend& b : backends()) names.push_back(b.name());
    return names;
}

}  // namespace

void add_verify_command(CLI::App& app) {
    struct Args {
        std::vector<std::string> accels = every_backend();
        std::vector<std::string> cases;
        std::string backend = "gpu", json;
        size_t rays = verify::Options{}.rays;
        uint64_t seed = verify::Options{}.seed;
        bool no_reference = false, list = false;
        StructureOptions structure;
        AccuracyOptions accuracy;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand(
        "verify", "Run the built-in hard cases (shared edges, far-away closed meshes, flat boxes, axis-parallel, NaN and "
                  "inactive rays, self-intersection, leaks, degenerate triangles, huge extents, grid boundaries) on each "
                  "structure; exit 6 if any case fails");
    cmd->add_option("--accel", args->accels,
                    "Structures to verify (comma-separated): " + structure_list() + "; " + kEmbreeName +
                        " adds Embree ROBUST and its default mode as reference rows (shown, not judged)")
        ->delimiter(',')
        ->check(CLI::IsMember(every_backend(), CLI::ignore_case))
        ->capture_default_str();
    cmd->add_option("--backend", args->backend,
                    "Trace our structures on the gpu (Vulkan), on the cpu (the kernels' CPU reference), or both")
        ->check(CLI::IsMember({"gpu", "cpu", "both"}))
        ->capture_default_str();
    cmd->add_option("--case", args->cases, "Run only these cases (comma-separated ids; --list shows them)")->delimiter(',');
    cmd->add_flag("--list", args->list, "List the cases, their criteria, and exit");
    cmd->add_option("--rays", args->rays, "Rays per randomised case")->check(CLI::Range(size_t(100), size_t(100000000)))
        ->capture_default_str();
    cmd->add_option("--seed", args->seed, "Seed of the randomised cases")->capture_default_str();
    cmd->add_flag("--no-reference", args->no_reference, "Leave out the reference rows (Embree)");
    cmd->add_option("--json", args->json, "Also write every result as JSON to this file");
    args->structure.add_to(*cmd, false);
    args->accuracy.add_to(*cmd);
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        if (args->list) {
            for (const verify::HardCase& c : verify::hard_cases())
                std::printf("%-18s %s\n%-18s criterion: %s\n", c.id.c_str(), c.title.c_str(), "", c.criterion.c_str());
            return;
        }
        const Accuracy accuracy = args->accuracy.accuracy();
        if (!args->json.empty()) check_output_path(args->json, "JSON");
        verify::Options options;
        options.rays = args->rays;
        options.seed = args->seed;
        const bool gpu = args->backend != "cpu", cpu = args->backend != "gpu";
        std::unique_ptr<gpu::Context> ctx;
        std::vector<std::unique_ptr<verify::TracerFactory>> owned;
        std::vector<verify::TracerFactory*> tracers, references;
        bool embree = false;
        for (const std::string& name : args->accels) {
            const Backend b = parse_backend(name);
            if (b.is_embree()) {
                embree = true;
                continue;
            }
            const StructureType& a = *b.structure;
            if (gpu) {
                if (!ctx) {
                    ctx = std::make_unique<gpu::Context>(args->gpu.context());
                    std::printf("device: %s\n", ctx->description().c_str());
                }
                owned.push_back(verify::gpu_tracers(*ctx, a, accuracy, args->structure.build()));
                tracers.push_back(owned.back().get());
            }
            if (cpu) {
                owned.push_back(verify::cpu_tracers(a, accuracy, args->structure.build()));
                tracers.push_back(owned.back().get());
            }
        }
        // Embree is the second opinion, shown and not judged: ROBUST and its
        // default mode (ROBUST fails slab-origins and degenerate itself).
        if (embree && !args->no_reference)
            for (bool robust : {true, false}) {
                owned.push_back(verify::embree_tracers(accuracy, robust));
                references.push_back(owned.back().get());
            }
        if (tracers.empty()) throw CLI::ValidationError("--accel", "nothing to verify: name at least one of " + structure_list());
        std::printf("accuracy: %s\n", accuracy.name().c_str());
        const verify::HardCase* current = nullptr;
        size_t failed = 0;
        std::vector<verify::SuiteRow> rows;
        try {
            rows = verify::run_suite(tracers, references, args->cases, options, [&](const verify::SuiteRow& r) {
                if (r.hard_case != current) {
                    current = r.hard_case;
                    std::printf("\n%s: %s\n  criterion: %s\n", r.hard_case->id.c_str(), r.hard_case->title.c_str(),
                                r.hard_case->criterion.c_str());
                }
                const char* verdict = r.report.passed ? "pass" : r.reference ? "fails (reference)" : "FAIL";
                if (!r.report.passed && !r.reference) ++failed;
                std::printf("  %-24s %-17s %s (%.2f s)\n", r.tracer.c_str(), verdict, r.report.measured.c_str(),
                            r.seconds);
                std::fflush(stdout);
            });
        } catch (const std::invalid_argument& e) {
            throw CLI::ValidationError("--case", e.what());
        }
        size_t judged = 0;
        for (const verify::SuiteRow& r : rows) judged += !r.reference;
        std::printf("\n%zu of %zu case runs passed (%s)\n", judged - failed, judged, accuracy.name().c_str());
        if (!args->json.empty()) {
            write_file_atomically(args->json, to_json(accuracy, rows, failed == 0));
            std::printf("wrote %s\n", args->json.c_str());
        }
        if (ctx)
            if (int rc = finish(*ctx)) throw CLI::RuntimeError(rc);
        if (failed > 0) throw CLI::RuntimeError(6);
    });
}

}  // namespace canopy::app
