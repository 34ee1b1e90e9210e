// canopy bench --one-wave: what a render costs beyond its primary rays when
// the scene calls for nothing else (no lights, no mirrors: one wave of primary
// rays is the whole render). For each such scene and each of our structures,
// two renderers of the same image are timed in alternation, repeat by repeat:
// - "render": the one-wave render as `canopy render` runs it, one trace
//   kernel that makes its pixel's primary ray, traces it and shades its hit
//   (RenderOptions::shade_in_trace, kSpecShadeHits): no ray or hit buffer;
// - "wavefront": the closest-hit kernel making and tracing the same rays and
//   writing their hits (kSpecCameraRays), as every render with more than one
//   wave traces its primary rays, then the shade pass.
// "Primary rays alone" is the wavefront renderer's primary wave: the same
// rays made and traced by the same walk, without any shading (where a tile
// left rays to the host, its camera kernel and second trace are in both).
// Every time is GPU timestamps; a ratio is the median of the per-repeat
// ratios (each from one pair of renders, so the machine's drift falls on
// both). The two renderers' pixels are compared too.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "bench/bench.h"

namespace canopy {

struct OneWaveRow {
    std::string scene, accel;
    size_t triangles = 0, pixels = 0;
    Timing alone;          // the wavefront renderer's primary wave (camera kernel, if any, + trace)
    Timing render;         // the shading trace (+ camera kernel and trace, where a tile left rays to the host)
    Timing wavefront;      // primary wave + shade pass
    double render_ratio = 0.0, wavefront_ratio = 0.0;  // over `alone`, medians of the per-repeat ratios
    bool same_pixels = true;                            // render's image equals wavefront's
};

// The scene's rows (none, with the reason in `skipped`, when it has lights or
// mirrors). Repeats: options.repeats pairs after one untimed pair.
std::vector<OneWaveRow> one_wave_bench(gpu::Context& ctx, const Scene& scene, const BenchOptions& options,
                                       std::string* skipped = nullptr,
                                       const std::function<void(const std::string&)>& log = {});

std::string one_wave_json(const std::string& device, const std::vector<OneWaveRow>& rows);
std::string one_wave_markdown(const std::string& device, const std::vector<OneWaveRow>& rows);

}  // namespace canopy
