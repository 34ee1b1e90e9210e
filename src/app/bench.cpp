// canopy bench [SCENE...] [--accel LIST] [--rays LIST] [--json FILE] [--markdown FILE] [--plot FILE.png] [--quick]
//              [--accuracy fast|robust ...] [--accuracy-sweep] [--one-wave]
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "app/commands.h"
#include "bench/accuracy_sweep.h"
#include "bench/bench.h"
#include "bench/one_wave.h"
#include "util/output_file.h"

namespace canopy {
namespace embedded {
std::string plot_bench_py();  // tools/plot_bench.py, embedded at build time
}

namespace app {
namespace {

namespace fs = std::filesystem;

// Every structure's name, comma-separated: the default --accel list.
std::string join_names() {
    std::string s;
    for (const std::string& n : structure_names()) s += (s.empty() ? "" : ",") + n;
    return s;
}

std::vector<std::string> split_list(const std::string& s) {
    std::vector<std::string> out;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ','))
        if (!item.empty()) out.push_back(item);
    return out;
}

// The shared models beside the project: CANOPY_SHARED_SCENES, ../shared/scenes
// from the current folder, or from the folder above the program's (build/).
std::vector<std::string> default_scenes() {
    std::vector<fs::path> candidates;
    if (const char* env = std::getenv("CANOPY_SHARED_SCENES")) candidates.emplace_back(env);
    candidates.emplace_back(fs::path("..") / "shared" / "scenes");
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) candidates.push_back(exe.parent_path() / ".." / ".." / "shared" / "scenes");
    for (const fs::path& dir : candidates) {
        if (!fs::is_directory(dir, ec)) continue;
        std::vector<std::string> files;
        for (const auto& e : fs::directory_iterator(dir, ec))
            if (e.path().extension() == ".glb") files.push_back(e.path().string());
        std::sort(files.begin(), files.end());
        if (!files.empty()) return files;
    }
    return {};
}

// Runs the embedded plot script on the JSON report (python3 with matplotlib).
void plot(const std::string& json, const std::string& png) {
    char dir_template[] = "/tmp/canopy-plot-XXXXXX";
    if (!::mkdtemp(dir_template)) throw InputError(png + ": cannot make a temporary folder for the plot");
    const fs::path dir = dir_template;
    const fs::path script = dir / "plot_bench.py", data = dir / "bench.json", out = dir / "plot.png";
    write_file_atomically(script.string(), embedded::plot_bench_py());
    write_file_atomically(data.string(), json);
    const std::string cmd = "python3 '" + script.string() + "' '" + data.string() + "' '" + out.string() + "'";
    const int status = std::system(cmd.c_str());
    std::string bytes;
    if (status == 0) {
        std::FILE* f = std::fopen(out.c_str(), "rb");
        if (f) {
            char buf[65536];
            size_t n;
            while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) bytes.append(buf, n);
            std::fclose(f);
        }
    }
    std::error_code ec;
    fs::remove_all(dir, ec);
    if (status != 0 || bytes.empty())
        throw InputError(png + ": the plot failed (python3 " + "with matplotlib, Debian's python3-matplotlib, runs it; "
                         "exit status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
    write_file_atomically(png, bytes);
}

// The largest of `files` (the sweep's default: one real model, the biggest).
std::string largest_file(const std::vector<std::string>& files) {
    std::string best;
    uintmax_t best_size = 0;
    for (const std::string& f : files) {
        std::error_code ec;
        const uintmax_t size = fs::file_size(f, ec);
        if (!ec && (best.empty() || size > best_size)) {
            best = f;
            best_size = size;
        }
    }
    return best.empty() ? files.front() : best;
}

// Writes the JSON, markdown and plot that were asked for.
void write_reports(const std::string& json, const std::string& markdown, const std::string& json_path,
                   const std::string& markdown_path, const std::string& plot_path) {
    if (!json_path.empty()) {
        write_file_atomically(json_path, json);
        std::printf("wrote %s\n", json_path.c_str());
    }
    if (!markdown_path.empty()) {
        write_file_atomically(markdown_path, markdown);
        std::printf("wrote %s\n", markdown_path.c_str());
    }
    if (!plot_path.empty()) {
        plot(json, plot_path);
        std::printf("wrote %s\n", plot_path.c_str());
    }
}

// Loads a scene (warnings printed) and prints its line of the report.
Scene load_and_announce(const std::string& path) {
    Scene scene = load_scene_and_warn(path);
    std::printf("scene: %s, %zu triangles\n", scene.name.c_str(), scene.soup.size());
    std::fflush(stdout);
    return scene;
}

// A measurement's line, indented under its scene, shown as it comes.
void log_line(const std::string& line) {
    std::printf("  %s\n", line.c_str());
    std::fflush(stdout);
}

template <class Args>
void run_sweep(gpu::Context& ctx, const std::string& device, const std::vector<std::string>& scenes,
               const BenchOptions& o, const Args& args) {
    SweepOptions so;
    so.bench = o;
    if (args.quick) so.verify_rays = 5000;
    std::vector<AccuracySweep> sweeps;
    for (const std::string& path : scenes) {
        const Scene scene = load_and_announce(path);
        sweeps.push_back(accuracy_sweep(ctx, scene, so, log_line));
    }
    const std::string markdown = sweep_markdown(device, sweeps);
    std::printf("\n%s", markdown.c_str());
    write_reports(sweep_json(device, sweeps), markdown, args.json, args.markdown, args.plot);
    if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
}

template <class Args>
void run_one_wave(gpu::Context& ctx, const std::string& device, const std::vector<std::string>& scenes,
                  const BenchOptions& o, const Args& args) {
    std::vector<OneWaveRow> rows;
    size_t differ = 0;
    for (const std::string& path : scenes) {
        const Scene scene = load_and_announce(path);
        std::string skipped;
        const std::vector<OneWaveRow> r = one_wave_bench(ctx, scene, o, &skipped, log_line);
        if (!skipped.empty()) std::printf("  skipped: %s\n", skipped.c_str());
        for (const OneWaveRow& row : r) differ += !row.same_pixels;
        rows.insert(rows.end(), r.begin(), r.end());
    }
    const std::string markdown = one_wave_markdown(device, rows);
    std::printf("\n%s", markdown.c_str());
    write_reports(one_wave_json(device, rows), markdown, args.json, args.markdown, "");
    if (differ > 0) {
        std::fprintf(stderr, "canopy: error: %zu one-wave render(s) differ from the wavefront render's pixels\n", differ);
        throw CLI::RuntimeError(5);
    }
    if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
}

}  // namespace

void add_bench_command(CLI::App& app) {
    struct Args {
        std::vector<std::string> scenes;
        std::string accels = join_names(), rays = "primary,shadow,reflection,random";
        std::string json, markdown, plot;
        bool quick = false, sweep = false, one_wave = false;
        int repeat = 0, width = 0, height = 0;
        StructureOptions structure;
        AccuracyOptions accuracy;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand(
        "bench", "Rays per second per structure and ray kind, beside Embree on the same rays (GPU timestamps)");
    cmd->add_option("scene", args->scenes,
                    "glTF files, or 'builtin'; default: the models in ../shared/scenes, else the built-in scene");
    cmd->add_option("--accel", args->accels, "Comma-separated structures of ours: " + structure_list("and"))->capture_default_str();
    cmd->add_option("--rays", args->rays, "Comma-separated ray kinds: primary, shadow, reflection, random")
        ->capture_default_str();
    cmd->add_option("--json", args->json, "Write the results as JSON to this file");
    cmd->add_option("--markdown", args->markdown, "Write the results as a markdown table to this file");
    cmd->add_option("--plot", args->plot, "Write a PNG plot of the results (python3-matplotlib)");
    cmd->add_flag("--quick", args->quick, "Smaller ray sets and 3 repeats (under a minute on 2 cores with lavapipe)");
    cmd->add_option("--repeat", args->repeat, "Timed repeats of every trace (default 5; --quick 3)")->check(CLI::Range(1, 100));
    cmd->add_option("--width", args->width, "Render width for the ray sets (default 800; --quick 512)")
        ->check(CLI::Range(16, 8192));
    cmd->add_option("--height", args->height, "Render height (default 600; --quick 384)")->check(CLI::Range(16, 8192));
    args->structure.add_to(*cmd, false);
    args->accuracy.add_to(*cmd);
    cmd->add_flag("--accuracy-sweep", args->sweep,
                  "Instead: each structure in each accuracy mode (fast, each robust knob alone, robust) on the same "
                  "rays, beside its misses, self-hits and leaks in verify's cases, and Embree default vs ROBUST; "
                  "default scene: the largest shared model");
    cmd->add_flag("--one-wave", args->one_wave,
                  "Instead: scenes without lights or mirrors rendered as canopy render does (the trace kernel shading "
                  "its hits) and as a wavefront render (trace, then shade), against their primary rays alone; "
                  "15 repeats unless --repeat")
        ->excludes("--accuracy-sweep")
        ->excludes("--plot");
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        BenchOptions o = args->quick ? quick_bench_options() : BenchOptions{};
        if (args->one_wave) o.repeats = args->quick ? 5 : 15;  // a few percent to resolve: more pairs
        if (args->repeat) o.repeats = args->repeat;
        if (args->width) o.width = args->width;
        if (args->height) o.height = args->height;
        o.build = args->structure.build();
        o.accuracy = args->accuracy.accuracy();
        o.accels.clear();
        for (const std::string& a : split_list(args->accels)) {
            const Backend b = parse_backend(a);
            if (b.is_embree())
                throw InputError("--accel embree: Embree is measured in every run; list only " + structure_list());
            o.accels.push_back(b.structure);
        }
        o.kinds.clear();
        for (const std::string& k : split_list(args->rays)) o.kinds.push_back(parse_ray_kind(k));
        if (o.kinds.empty()) throw InputError("--rays: no ray kind given");
        for (const std::string* out : {&args->json, &args->markdown, &args->plot})
            if (!out->empty()) check_output_path(*out, "report");

        std::vector<std::string> scenes = args->scenes;
        if (scenes.empty()) scenes = default_scenes();
        if (scenes.empty()) {
            std::printf("no ../shared/scenes folder: benchmarking the built-in scene\n");
            scenes.push_back("builtin");
        }
        for (const std::string& path : scenes) check_scene_path(path);
        gpu::Context ctx(args->gpu.context());
        const std::string device = ctx.description();
        std::printf("device: %s\n", device.c_str());
        if (args->one_wave) {
            run_one_wave(ctx, device, scenes, o, *args);
            return;
        }
        if (args->sweep) {
            if (args->scenes.empty() && scenes.size() > 1) scenes = {largest_file(scenes)};
            run_sweep(ctx, device, scenes, o, *args);
            return;
        }
        std::vector<SceneBench> results;
        size_t wrong = 0;
        for (const std::string& path : scenes) {
            const Scene scene = load_and_announce(path);
            results.push_back(bench_scene(ctx, scene, o, log_line));
            for (const BenchRow& r : results.back().rows) wrong += !r.valid || !r.sorted_valid;
        }
        write_reports(bench_json(device, results), bench_markdown(device, results), args->json, args->markdown,
                      args->plot);
        if (wrong > 0) {
            std::fprintf(stderr, "canopy: error: %zu kernel result(s) differ from Embree's beyond the tolerance\n", wrong);
            throw CLI::RuntimeError(5);
        }
        if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
    });
}

}  // namespace app
}  // namespace canopy
