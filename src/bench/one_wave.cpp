#include "bench/one_wave.h"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "render/effects.h"
#include "render/renderer.h"
#include "util/json.h"

namespace canopy {
std::vector<OneWaveRow> one_wave_bench(gpu::Context& ctx, const Scene& scene, const BenchOptions& options,
                                       std::string* skipped, const std::function<void(const std::string&)>& log) {
    std::vector<OneWaveRow> rows;
    const Effects fx = analyse_effects(scene, EffectOptions{});
    if (fx.lighting || fx.reflections) {
        if (skipped) *skipped = "it calls for more than one wave (" + fx.describe() + ")";
        return rows;
    }
    const Camera camera = render_camera(scene);
    for (const StructureType* type : options.accels) {
        RenderOptions fused, wavefront;
        fused.backend = wavefront.backend = Backend{type};
        fused.build = wavefront.build = options.build;
        fused.accuracy = wavefront.accuracy = options.accuracy;
        wavefront.shade_in_trace = false;
        Renderer a(ctx, scene, fused), b(ctx, scene, wavefront);
        OneWaveRow row;
        row.scene = scene.name;
        row.accel = type->name;
        row.triangles = scene.soup.size();
        row.pixels = size_t(options.width) * size_t(options.height);
        {  // untimed: the first frames, and the pixel comparison
            const Image ia = a.render(camera, options.width, options.height);
            const Image ib = b.render(camera, options.width, options.height);
            row.same_pixels = ia.pixels == ib.pixels;
        }
        std::vector<double> alone, render, wave, render_ratio, wave_ratio;
        for (int r = 0; r < std::max(options.repeats, 1); ++r) {
            RenderStats sa, sb;
            a.render(camera, options.width, options.height, &sa);
            b.render(camera, options.width, options.height, &sb);
            const double t_alone = sb.camera_ms + sb.primary_ms;
            const double t_render = sa.camera_ms + sa.primary_ms + sa.shade_ms;  // shade_ms 0 unless a fallback ran
            const double t_wave = sb.camera_ms + sb.primary_ms + sb.shade_ms;
            alone.push_back(t_alone);
            render.push_back(t_render);
            wave.push_back(t_wave);
            if (t_alone > 0.0) {
                render_ratio.push_back(t_render / t_alone);
                wave_ratio.push_back(t_wave / t_alone);
            }
        }
        row.alone = summarize(alone);
        row.render = summarize(render);
        row.wavefront = summarize(wave);
        row.render_ratio = median(render_ratio);
        row.wavefront_ratio = median(wave_ratio);
        if (log) {
            char line[256];
            std::snprintf(line, sizeof line,
                          "%s: primary alone %.2f ms, render %.2f ms (%.3f), wavefront %.2f ms (%.3f)%s", row.accel.c_str(),
                          row.alone.median_ms, row.render.median_ms, row.render_ratio, row.wavefront.median_ms,
                          row.wavefront_ratio, row.same_pixels ? "" : ", PIXELS DIFFER");
            log(line);
        }
        rows.push_back(std::move(row));
    }
    return rows;
}

std::string one_wave_json(const std::string& device, const std::vector<OneWaveRow>& rows) {
    std::ostringstream o;
    o << "{\"device\": " << json_string(device) << ", \"one_wave\": [";
    for (size_t i = 0; i < rows.size(); ++i) {
        const OneWaveRow& r = rows[i];
        o << (i ? ", " : "") << "{\"scene\": " << json_string(r.scene) << ", \"accel\": " << json_string(r.accel)
          << ", \"triangles\": " << r.triangles << ", \"pixels\": " << r.pixels
          << ", \"primary_alone_ms\": " << r.alone.median_ms << ", \"render_ms\": " << r.render.median_ms
          << ", \"wavefront_ms\": " << r.wavefront.median_ms << ", \"render_ratio\": " << r.render_ratio
          << ", \"wavefront_ratio\": " << r.wavefront_ratio << ", \"same_pixels\": " << (r.same_pixels ? "true" : "false")
          << "}";
    }
    o << "]}\n";
    return o.str();
}

std::string one_wave_markdown(const std::string& device, const std::vector<OneWaveRow>& rows) {
    std::ostringstream m;
    m << "Device: " << device << ". One-wave renders (no lights, no mirrors): GPU milliseconds, medians of the "
         "repeats; ratios over the primary rays alone (the trace kernel making and tracing them, writing their hits), "
         "medians of the per-repeat ratios. The render is one kernel that makes, traces and shades its rays; the "
         "wavefront render traces them so, then runs the shade pass.\n\n";
    m << "| scene | triangles | pixels | structure | primary alone ms | render ms | render / alone | wavefront ms | "
         "wavefront / alone | same pixels |\n";
    m << "|---|---:|---:|---|---:|---:|---:|---:|---:|---|\n";
    char buf[512];
    for (const OneWaveRow& r : rows) {
        const std::string name = r.scene.substr(r.scene.find_last_of('/') + 1);
        std::snprintf(buf, sizeof buf, "| %s | %zu | %zu | %s | %.2f | %.2f | %.3f | %.2f | %.3f | %s |\n", name.c_str(),
                      r.triangles, r.pixels, r.accel.c_str(), r.alone.median_ms, r.render.median_ms, r.render_ratio,
                      r.wavefront.median_ms, r.wavefront_ratio, r.same_pixels ? "yes" : "**no**");
        m << buf;
    }
    return m.str();
}

}  // namespace canopy
