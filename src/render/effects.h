// What a scene calls for: analysed once before rendering, it decides which
// pipelines exist (specialisation constants of shaders/shade.comp) and which
// waves run. A scene without lights gets no shadow code and no shadow rays; one
// without mirrors no reflection code and no reflection rays.
#pragma once

#include <cstdint>
#include <string>

#include "layout.h"
#include "scene/scene.h"

namespace canopy {

struct EffectOptions {
    bool shadows = true;      // trace shadow rays to the scene's lights (when it has any)
    bool reflections = true;  // trace mirror reflections (when it has mirrors)
    int max_depth = 5;        // reflection bounces at most (--max-depth)
};

struct Effects {
    bool lighting = false;      // lit by the scene's lights (it has some); else by a headlight
    bool shadows = false;       // lighting, and shadow rays enabled
    bool reflections = false;   // mirrors present, enabled, max_depth > 0
    uint32_t max_depth = 0;     // deepest reflection wave that can have rays
    size_t lights = 0;
    size_t mirror_materials = 0;
    // One line for the program's output, e.g. "shadows (2 lights), reflections (depth 5)".
    std::string describe() const;
};

// Mirror test (thresholds in layout.h): roughness <= kMirrorMaxRoughness and
// largest normal-incidence reflectance >= kMirrorMinReflectance.
bool is_mirror(const Material& m);

// The deepest useful bounce is options.max_depth, except that when every
// mirror triangle lies in one plane a reflected ray can never meet a mirror
// again, so one bounce is all there can be.
Effects analyse_effects(const Scene& scene, const EffectOptions& options);

// The shade kernel's view of a material and of a light (layout.h).
// f0 = mix(min(((ior-1)/(ior+1))^2 * specular_color, 1) * specular, base, metallic),
// f90 = mix(specular, 1, metallic), diffuse = base * (1 - metallic).
gl::GpuMaterial gpu_material(const Material& m);
gl::GpuLight gpu_light(const Light& l);

}  // namespace canopy
