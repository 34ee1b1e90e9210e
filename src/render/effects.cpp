#include "render/effects.h"

#include <algorithm>
#include <cmath>

#include "accel/ray.h"

namespace canopy {
namespace {

glm::vec3 reflectance_f0(const Material& m) {
    const float r = (m.ior - 1.0f) / (m.ior + 1.0f);
    const glm::vec3 dielectric = glm::min(glm::vec3(r * r) * m.specular_color, glm::vec3(1.0f)) * m.specular;
    return glm::mix(dielectric, glm::vec3(m.base_color), m.metallic);
}

float max3(const glm::vec3& c) { return std::max(c.x, std::max(c.y, c.z)); }

// Whether every triangle with a mirror material lies in one plane (within a
// relative tolerance of the scene's size). Degenerate triangles are ignored:
// they are never hit.
bool mirrors_coplanar(const Scene& scene, const std::vector<bool>& mirror) {
    const Aabb box = scene.soup.bounds();
    const float scale = std::max(glm::length(box.hi - box.lo), 1e-30f);
    bool have_plane = false;
    glm::dvec3 n0(0.0);
    double d0 = 0.0;
    for (size_t i = 0; i < scene.soup.size(); ++i) {
        if (!mirror[scene.soup.material[i]]) continue;
        const Triangle& t = scene.soup.triangles[i];
        const glm::dvec3 a(t.v[0]), b(t.v[1]), c(t.v[2]);
        const glm::dvec3 cr = glm::cross(b - a, c - a);
        const double len = glm::length(cr);
        if (!(len > 0.0)) continue;
        if (!have_plane) {
            n0 = cr / len;
            d0 = glm::dot(n0, a);
            have_plane = true;
            continue;
        }
        for (const glm::dvec3& p : {a, b, c})
            if (std::fabs(glm::dot(n0, p) - d0) > 1e-6 * scale) return false;
    }
    return true;
}

}  // namespace

bool is_mirror(const Material& m) {
    return m.roughness <= gl::kMirrorMaxRoughness && max3(reflectance_f0(m)) >= gl::kMirrorMinReflectance;
}

Effects analyse_effects(const Scene& scene, const EffectOptions& options) {
    Effects e;
    e.lights = scene.lights.size();
    std::vector<bool> mirror(scene.materials.size());
    for (size_t i = 0; i < scene.materials.size(); ++i) {
        mirror[i] = is_mirror(scene.materials[i]);
        e.mirror_materials += mirror[i];
    }
    e.lighting = e.lights > 0;
    e.shadows = e.lighting && options.shadows;
    bool mirror_used = false;
    for (uint32_t m : scene.soup.material) mirror_used = mirror_used || (m < mirror.size() && mirror[m]);
    e.reflections = options.reflections && options.max_depth > 0 && mirror_used;
    if (e.reflections) e.max_depth = mirrors_coplanar(scene, mirror) ? 1u : uint32_t(options.max_depth);
    return e;
}

std::string Effects::describe() const {
    std::string s;
    const std::string n = std::to_string(lights) + (lights == 1 ? " light" : " lights");
    if (shadows) s += "shadows (" + n + ")";
    else if (lighting) s += n + " without shadows";
    if (reflections) s += std::string(s.empty() ? "" : ", ") + "reflections (depth " + std::to_string(max_depth) + ")";
    return s.empty() ? "primary rays only (no lights: a headlight; no mirrors)" : s;
}

gl::GpuMaterial gpu_material(const Material& m) {
    const glm::vec3 base(m.base_color);
    const glm::vec3 diffuse = base * (1.0f - m.metallic);
    const glm::vec3 f0 = reflectance_f0(m);
    const float f90 = m.specular + (1.0f - m.specular) * m.metallic;
    const bool mirror = is_mirror(m);
    const glm::vec3 albedo = mirror ? diffuse : diffuse + f0;
    return gl::GpuMaterial{{diffuse.r, diffuse.g, diffuse.b, m.roughness},
                           {m.emissive.r, m.emissive.g, m.emissive.b, mirror ? 1.0f : 0.0f},
                           {f0.r, f0.g, f0.b, f90},
                           {albedo.r, albedo.g, albedo.b, 0.0f}};
}

gl::GpuLight gpu_light(const Light& l) {
    gl::GpuLight g{};
    g.position = to_gl(l.position);
    g.type = l.type == Light::Type::Point ? gl::kLightPoint
             : l.type == Light::Type::Spot ? gl::kLightSpot
                                            : gl::kLightDirectional;
    g.direction = to_gl(glm::normalize(l.direction));
    g.range = l.range;
    g.radiance = to_gl(l.color * l.intensity);
    g.cos_outer = std::cos(l.outer_cone);
    g.cos_inner = std::cos(l.inner_cone);
    return g;
}

}  // namespace canopy
