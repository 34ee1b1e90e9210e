// canopy render [SCENE] [--accel NAME] [--width W] [--height H] [--out FILE.png]
//               [--max-depth N] [--no-shadows] [--no-reflections] [--light X,Y,Z[,I]]... [--json FILE] [--save-rays DIR]
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "app/commands.h"
#include "util/output_file.h"
#include "render/renderer.h"
#include "scene/scene.h"
#include "trace/ray_io.h"
#include "trace/tracer.h"

namespace canopy::app {
namespace {

// A progress bar on stderr, drawn only when stderr is a terminal and the
// render has run for half a second (short renders stay quiet).
class ProgressBar {
public:
    ProgressBar() : enabled_(isatty(STDERR_FILENO) == 1), start_(std::chrono::steady_clock::now()) {}
    ~ProgressBar() {
        if (drawn_) std::fprintf(stderr, "\r%60s\r", "");
    }
    void update(double fraction) {
        if (!enabled_ || ms_since(start_) < 500.0) return;
        const int width = 40, filled = int(fraction * width + 0.5);
        std::fprintf(stderr, "\rrendering [%s%s] %3d%%", std::string(size_t(filled), '#').c_str(),
                     std::string(size_t(width - filled), '.').c_str(), int(fraction * 100.0 + 0.5));
        std::fflush(stderr);
        drawn_ = true;
    }

private:
    bool enabled_, drawn_ = false;
    std::chrono::steady_clock::time_point start_;
};

std::string to_json(const std::string& scene, const RenderOptions& o, const RenderStats& st) {
    std::ostringstream j;
    j.precision(9);
    j << "{\"scene\": " << json_string(scene) << ", \"accel\": " << json_string(o.backend.name())
      << ", \"width\": " << o.width << ", \"height\": " << o.height
      << ", \"accuracy\": {\"triangle\": " << json_string(triangle_test_name(o.accuracy.triangle))
      << ", \"box\": " << json_string(box_test_name(o.accuracy.box))
      << ", \"origin\": " << json_string(origin_method_name(o.accuracy.origin)) << ", \"epsilon\": " << o.accuracy.epsilon
      << "}";
    const Effects& fx = st.effects;
    j << ", \"effects\": {\"lighting\": " << (fx.lighting ? "true" : "false") << ", \"shadows\": " << (fx.shadows ? "true" : "false")
      << ", \"reflections\": " << (fx.reflections ? "true" : "false") << ", \"max_depth\": " << fx.max_depth
      << ", \"lights\": " << fx.lights << ", \"mirror_materials\": " << fx.mirror_materials << "}";
    j << ", \"rays\": {\"primary\": " << st.primary_rays << ", \"shadow\": " << st.shadow_rays
      << ", \"reflection\": " << st.reflection_rays() << ", \"reflection_by_depth\": [";
    for (size_t d = 0; d < st.reflection_by_depth.size(); ++d) j << (d ? ", " : "") << st.reflection_by_depth[d];
    j << "]}, \"waves\": [";
    for (size_t i = 0; i < st.waves.size(); ++i) {
        const WaveStats& w = st.waves[i];
        j << (i ? ", " : "") << "{\"kind\": " << json_string(kind_name(w.kind)) << ", \"depth\": " << w.depth
          << ", \"rays\": " << w.rays << ", \"trace_ms\": " << w.trace_ms << "}";
    }
    j << "], \"timings_ms\": {\"build\": " << st.build_ms << ", \"primary\": " << st.primary_ms
      << ", \"shadow\": " << st.shadow_ms << ", \"reflection\": " << st.reflection_ms << ", \"camera\": " << st.camera_ms
      << ", \"shade\": " << st.shade_ms
      << ", \"sort\": " << st.sort_ms
      << ", \"total\": " << st.total_ms << "}, \"gpu_timed\": " << (st.gpu_timed ? "true" : "false")
      << ", \"finished_on_cpu\": " << st.finished_on_cpu << ", \"kernels\": [";
    for (size_t i = 0; i < st.kernels.size(); ++i) j << (i ? ", " : "") << json_string(st.kernels[i]);
    j << "]}\n";
    return j.str();
}

// Each kind (and depth) of captured rays as one ray file and its hit file:
// primary, shadow_d<D>, reflection_d<D>.
void prepare_ray_folder(const std::string& dir) {
    make_output_folder(dir, "ray");
    check_output_path((std::filesystem::path(dir) / "primary.rays").string(), "ray");
}

void save_rays(const std::string& dir, const std::vector<CapturedWave>& waves) {
    std::map<std::string, std::pair<std::vector<Ray>, std::vector<Hit>>> files;
    for (const CapturedWave& w : waves) {
        std::string name = kind_name(w.kind);
        if (w.kind != CapturedWave::Kind::Primary) name += "_d" + std::to_string(w.depth);
        auto& [rays, hits] = files[name];
        rays.insert(rays.end(), w.rays.begin(), w.rays.end());
        hits.insert(hits.end(), w.hits.begin(), w.hits.end());
    }
    for (const auto& [name, data] : files) {
        const std::string base = (std::filesystem::path(dir) / name).string();
        write_rays(base + ".rays", data.first, false);
        write_hits(base + ".hits", data.second, false);
        std::printf("wrote %s.rays and .hits (%zu rays)\n", base.c_str(), data.first.size());
    }
}

// "x,y,z" or "x,y,z,intensity": a white point light (intensity in candela, default 1).
Light parse_light(const std::string& text) {
    std::vector<float> v;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            size_t used = 0;
            v.push_back(std::stof(item, &used));
            if (used != item.size()) throw std::invalid_argument(item);
        } catch (const std::exception&) {
            throw InputError("--light " + text + ": '" + item + "' is not a number");
        }
    }
    if (v.size() != 3 && v.size() != 4) throw InputError("--light " + text + ": expected X,Y,Z or X,Y,Z,INTENSITY");
    for (float f : v)
        if (!std::isfinite(f)) throw InputError("--light " + text + ": components must be finite");
    Light l;
    l.name = "--light " + text;
    l.position = glm::vec3(v[0], v[1], v[2]);
    l.intensity = v.size() == 4 ? v[3] : 1.0f;
    if (l.intensity < 0.0f) throw InputError("--light " + text + ": intensity must be >= 0");
    return l;
}

// The structures whose reflection waves `auto` sorts (their traits).
std::string sorted_by_default() {
    std::string names;
    for (const StructureType* t : structures())
        if (t->traits.sorted_reflections) names += (names.empty() ? "" : ", ") + t->name;
    return names.empty() ? "none" : names;
}

}  // namespace

void add_render_command(CLI::App& app) {
    struct Args {
        std::string scene, out = "canopy.png", json, save_rays;
        std::vector<std::string> lights;
        bool no_shadows = false, no_reflections = false;
        std::string reflection_order = "auto";
        RenderOptions render;
        StructureOptions structure;
        AccuracyOptions accuracy;
        GpuOptions gpu;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("render", "Render a scene (glTF, or the built-in Cornell box) to a PNG");
    cmd->add_option("scene", args->scene,
                    "glTF 2.0 file (.gltf or .glb); omitted or 'builtin': the built-in Cornell box");
    args->structure.add_to(*cmd);
    cmd->add_option("--width", args->render.width, "Image width in pixels")->check(CLI::Range(1, 16384))->capture_default_str();
    cmd->add_option("--height", args->render.height, "Image height in pixels")->check(CLI::Range(1, 16384))->capture_default_str();
    cmd->add_option("--out", args->out, "Output PNG file")->capture_default_str();
    cmd->add_option("--max-depth", args->render.effects.max_depth, "Most mirror bounces per path (0: no reflections)")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    cmd->add_flag("--no-shadows", args->no_shadows, "Light without shadow rays (every light reaches every surface)");
    cmd->add_flag("--no-reflections", args->no_reflections, "Trace no reflection rays (mirrors shade as their surface)");
    cmd->add_option("--reflection-order", args->reflection_order,
                    "Trace each reflection wave's rays in the order the shade kernel wrote them (as-shaded) or in an "
                    "order sorted on the device by direction and origin (sorted); auto: sorted for " + sorted_by_default())
        ->capture_default_str();
    cmd->add_option("--light", args->lights,
                    "Add a white point light at X,Y,Z (world space) of intensity I candela (default 1); repeatable")
        ->take_all();
    cmd->add_option("--json", args->json, "Also write ray counts per kind, waves and timings as JSON to this file");
    cmd->add_option("--save-rays", args->save_rays,
                    "Write every wave's rays and hits to this directory (ray and hit files of `canopy trace`)");
    args->accuracy.add_to(*cmd);
    args->gpu.add_to(*cmd);
    cmd->callback([args] {
        RenderOptions& ro = args->render;
        ro.backend = args->structure.backend();
        ro.accuracy = args->accuracy.accuracy();
        ro.build = args->structure.build();
        ro.effects.shadows = !args->no_shadows;
        ro.effects.reflections = !args->no_reflections;
        ro.reflection_order = parse_reflection_order(args->reflection_order);
        ro.capture = !args->save_rays.empty();
        // The scene and every output are checked before the render (and before
        // the ray folder is made), and each output is replaced whole or not at all.
        check_scene_path(args->scene);
        check_output_path(args->out, "PNG");
        if (!args->json.empty()) check_output_path(args->json, "JSON");
        if (!args->save_rays.empty()) prepare_ray_folder(args->save_rays);
        Scene scene = load_scene_and_warn(args->scene);
        for (const std::string& l : args->lights) scene.lights.push_back(parse_light(l));
        gpu::Context ctx(args->gpu.context());
        std::printf("device: %s\n", ctx.description().c_str());
        std::printf("scene: %s, %zu triangles, %zu lights\n", scene.name.c_str(), scene.soup.size(), scene.lights.size());
        RenderStats st;
        Image image;
        {
            ProgressBar bar;
            ro.progress = [&bar](double f) { bar.update(f); };
            image = render(ctx, scene, ro, &st);
        }
        write_png(args->out, image);
        const std::string accel_text = ro.backend.name();
        const char* accel = accel_text.c_str();
        const char* clock = st.gpu_timed ? "GPU timestamps" : ro.backend.is_embree() ? "CPU wall clock, all cores" : "host clock";
        std::printf("effects: %s\n", st.effects.describe().c_str());
        std::printf("accuracy: %s\n", ro.accuracy.name().c_str());
        std::printf("kernels:");
        for (size_t i = 0; i < st.kernels.size(); ++i) std::printf("%s %s", i ? "," : "", st.kernels[i].c_str());
        std::printf("\n");
        std::printf("build: %.2f ms (%s)\n", st.build_ms, accel);
        auto rate = [](size_t rays, double ms) { return ms > 0 ? rays / (ms * 1e3) : 0.0; };
        std::printf("primary rays: %zu, %.2f ms, %.3f Mrays/s (%s, %s)\n", st.primary_rays, st.primary_ms,
                    rate(st.primary_rays, st.primary_ms), accel, clock);
        if (st.effects.shadows)
            std::printf("shadow rays: %zu, %.2f ms, %.3f Mrays/s (any hit)\n", st.shadow_rays, st.shadow_ms,
                        rate(st.shadow_rays, st.shadow_ms));
        if (st.effects.reflections) {
            std::printf("reflection rays: %zu, %.2f ms, %.3f Mrays/s; by depth:", st.reflection_rays(), st.reflection_ms,
                        rate(st.reflection_rays(), st.reflection_ms));
            for (size_t d = 0; d < st.reflection_by_depth.size(); ++d)
                std::printf(" %zu", st.reflection_by_depth[d]);
            std::printf("\n");
        }
        std::printf("waves:");
        for (const WaveStats& w : st.waves)
            std::printf(" %s%s %zu (%.2f ms)", kind_name(w.kind),
                        w.kind == CapturedWave::Kind::Primary ? "" : ("@" + std::to_string(w.depth)).c_str(), w.rays,
                        w.trace_ms);
        // The trace kernel makes the primary rays; the camera kernel runs
        // where rays are wanted on the host or a tile left some.
        if (st.camera_ms > 0) std::printf("\ncamera kernel: %.2f ms;", st.camera_ms);
        else std::printf("\nprimary rays made by the trace kernel;");
        std::printf(" shading kernels: %.2f ms", st.shade_ms);
        if (st.sort_ms > 0) std::printf("; reflection reordering: %.2f ms", st.sort_ms);
        std::printf("; total: %.2f ms\n", st.total_ms);
        if (st.finished_on_cpu > 0)
            std::printf("note: %zu rays exceeded the driver's loop budget and were traced by the CPU reference\n",
                        st.finished_on_cpu);
        std::printf("wrote %s (%dx%d)\n", args->out.c_str(), image.width, image.height);
        if (!args->json.empty()) {
            write_file_atomically(args->json, to_json(scene.name, ro, st));
            std::printf("wrote %s\n", args->json.c_str());
        }
        if (!args->save_rays.empty()) save_rays(args->save_rays, st.captured);
        if (int rc = finish(ctx)) throw CLI::RuntimeError(rc);
    });
}

}  // namespace canopy::app
