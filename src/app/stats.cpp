// canopy stats SCENE [--accel ...] [--json FILE]: what each structure costs to
// build and hold, and how good it is, beside Embree's builds in the same run.
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include "app/commands.h"
#include "util/output_file.h"
#include "scene/scene.h"
#include "trace/embree_bvh.h"

namespace canopy::app {
namespace {

std::string to_json(const std::string& scene, size_t triangles, const std::vector<StructureStats>& rows) {
    std::ostringstream o;
    o.precision(9);
    o << "{\"scene\": " << json_string(scene) << ", \"triangles\": " << triangles << ", \"structures\": [";
    for (size_t i = 0; i < rows.size(); ++i) {
        const StructureStats& s = rows[i];
        o << (i ? ", " : "") << "{\"name\": " << json_string(s.name) << ", \"build_ms\": " << s.build_ms;
        if (s.sah_cost) o << ", \"sah_cost\": " << *s.sah_cost;
        o << ", \"bytes\": " << s.bytes << ", \"nodes\": " << s.nodes << ", \"leaves\": " << s.leaves
          << ", \"max_depth\": " << s.max_depth << ", \"mean_leaf_triangles\": " << s.mean_leaf_tris
          << ", \"references\": " << s.references << "}";
    }
    o << "]}\n";
    return o.str();
}

// The best of `repeat` builds of each row, the rows built in turn (one build
// of each, then the next round): the machine is shared and its speed drifts
// over seconds, so each row's fastest build comes from the same stretch of
// time as the others', and their ratios are of one run; the minimum is the
// figure least disturbed by others.
std::vector<StructureStats> best_of_interleaved(int repeat, const std::vector<std::function<StructureStats()>>& builds) {
    std::vector<StructureStats> best;
    for (const auto& build : builds) best.push_back(build());
    for (int i = 1; i < repeat; ++i) {
        for (size_t k = 0; k < builds.size(); ++k) {
            StructureStats s = builds[k]();
            if (s.build_ms < best[k].build_ms) best[k] = std::move(s);
        }
    }
    return best;
}

}  // namespace

void add_stats_command(CLI::App& app) {
    struct Args {
        std::string scene, json;
        bool only = false;
        int repeat = 3;
        StructureOptions structure;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand(
        "stats", "Build every structure and print its build time, size, depth, leaves and SAH cost beside Embree's");
    cmd->add_option("scene", args->scene, "glTF 2.0 file (.gltf or .glb), or 'builtin'")->required();
    CLI::Option* accel = nullptr;
    args->structure.add_to(*cmd);
    accel = cmd->get_option("--accel");
    accel->default_str("all");
    accel->description("Only this structure (" + structure_list() + ") beside Embree's rows; " + kEmbreeName +
                       ": only Embree's rows. Default: all");
    cmd->add_option("--json", args->json, "Also write the table as JSON to this file");
    cmd->add_option("--repeat", args->repeat, "Builds per structure; the fastest is reported")
        ->check(CLI::Range(1, 100))
        ->capture_default_str();
    cmd->callback([args, accel] {
        if (!args->json.empty()) check_output_path(args->json, "JSON");
        const Scene scene = load_scene_and_warn(args->scene);
        const TriangleSoup& soup = scene.soup;
        const Params options = args->structure.build();
        std::vector<const StructureType*> ours = structures();
        if (accel->count() > 0) {
            const Backend b = args->structure.backend();
            ours = b.is_embree() ? std::vector<const StructureType*>{} : std::vector<const StructureType*>{b.structure};
        }
        std::vector<std::function<StructureStats()>> builds;
        for (const StructureType* t : ours) builds.push_back([&, t] { return build_structure(soup, *t, options).stats; });
        for (auto [q, name] : {std::pair{RTC_BUILD_QUALITY_LOW, "embree-low"}, std::pair{RTC_BUILD_QUALITY_MEDIUM, "embree-medium"},
                               std::pair{RTC_BUILD_QUALITY_HIGH, "embree-high"}})
            builds.push_back([&, q, name] { return embree_scene_stats(soup, q, name); });
        builds.push_back([&] { return embree_bvh2_stats(soup, RTC_BUILD_QUALITY_MEDIUM, options.integer("--leaf-size")); });
        const std::vector<StructureStats> rows = best_of_interleaved(args->repeat, builds);
        const StructureStats* medium = nullptr;
        const StructureStats* bvh2 = nullptr;
        for (const StructureStats& s : rows) {
            if (s.name == "embree-medium") medium = &s;
            if (s.name == "embree-bvh2") bvh2 = &s;
        }

        std::printf("scene: %s, %zu triangles; builds on all cores, best of %d\n", scene.name.c_str(), soup.size(),
                    args->repeat);
        std::printf("%-14s %10s %8s %10s %10s %6s %9s %10s %12s %9s %9s\n", "structure", "build ms", "vs emb-M",
                    "nodes", "leaves", "depth", "tris/leaf", "refs", "GPU bytes", "SAH cost", "vs bvh2");
        for (const StructureStats& s : rows) {
            char sah[32] = "-", sah_ratio[32] = "-", build_ratio[32] = "-";
            if (s.sah_cost) std::snprintf(sah, sizeof sah, "%.3f", *s.sah_cost);
            if (s.sah_cost && bvh2 && bvh2->sah_cost && *bvh2->sah_cost > 0)
                std::snprintf(sah_ratio, sizeof sah_ratio, "%.4f", *s.sah_cost / *bvh2->sah_cost);
            if (medium && medium->build_ms > 0)
                std::snprintf(build_ratio, sizeof build_ratio, "%.2f", s.build_ms / medium->build_ms);
            const bool embree = s.name.rfind("embree", 0) == 0;
            std::printf("%-14s %10.2f %8s %10zu %10zu %6d %9.2f %10zu %12s %9s %9s\n", s.name.c_str(), s.build_ms,
                        build_ratio, s.nodes, s.leaves, s.max_depth, s.mean_leaf_tris, s.references,
                        embree ? "-" : std::to_string(s.bytes).c_str(), sah, sah_ratio);
        }
        for (const StructureType* t : ours)  // what 'nodes' means where it is not a tree's nodes
            if (t->work_unit != "nodes")
                std::printf("%s: 'nodes' are %s, 'leaves' non-empty %s; ", t->name.c_str(), t->work_unit.c_str(),
                            t->work_unit.c_str());
        std::printf("'vs emb-M' is build time over Embree MEDIUM's; "
                    "'vs bvh2' is SAH cost over Embree's binary BVH's (rtcBuildBVH, MEDIUM)\n");
        if (!args->json.empty()) {
            write_file_atomically(args->json, to_json(scene.name, soup.size(), rows));
            std::printf("wrote %s\n", args->json.c_str());
        }
    });
}

}  // namespace canopy::app
