// libFuzzer target for the glTF scene loader, canopy::load_gltf.
//
// The input is the file itself. It is written to a private scratch directory
// as in.gltf and loaded (binary mode when it starts with the glTF magic, JSON
// otherwise); an input without the magic is then also renamed to in.glb and
// loaded again, which must be refused. Bad input may only throw InputError;
// a scene that loads must keep the promises of scene.h (checked below).
//
// Buffer URIs in the JSON resolve relative to the scratch directory, so an
// input can name in.gltf itself, or, through "../" or an absolute path, any
// readable file on the machine: the loader only reads them.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz_common.h"
#include "scene/scene.h"

namespace {

using canopy::fuzz::bug;

bool finite3(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool unit(const glm::vec3& v) { return std::fabs(glm::length(v) - 1.0f) < 1e-3f; }

// What scene.h promises of a loaded scene.
void check_scene(const canopy::Scene& s) {
    if (s.soup.triangles.empty()) bug("load_gltf", "returned a scene without triangles");
    if (s.soup.material.size() != s.soup.triangles.size()) bug("load_gltf", "soup.material and soup.triangles differ in size");
    if (s.materials.empty()) bug("load_gltf", "returned a scene without materials");
    for (size_t i = 0; i < s.soup.size(); ++i) {
        if (s.soup.material[i] >= s.materials.size())
            bug("load_gltf", "triangle " + std::to_string(i) + " has material " + std::to_string(s.soup.material[i]) +
                                 " of " + std::to_string(s.materials.size()));
        for (const glm::vec3& v : s.soup.triangles[i].v)
            if (!finite3(v)) bug("load_gltf", "triangle " + std::to_string(i) + " has a non-finite vertex");
    }
    // The loader refuses non-finite material factors; they must stay finite as floats too.
    for (size_t i = 0; i < s.materials.size(); ++i) {
        const canopy::Material& m = s.materials[i];
        const glm::vec4& b = m.base_color;
        if (!std::isfinite(b.x) || !std::isfinite(b.y) || !std::isfinite(b.z) || !std::isfinite(b.w) ||
            !std::isfinite(m.metallic) || !std::isfinite(m.roughness) || !finite3(m.emissive) ||
            !std::isfinite(m.specular) || !finite3(m.specular_color) || !std::isfinite(m.ior))
            bug("load_gltf", "material " + std::to_string(i) + " has a non-finite member");
    }
    for (size_t i = 0; i < s.lights.size(); ++i) {
        const canopy::Light& l = s.lights[i];
        const std::string where = "light " + std::to_string(i);
        if (!finite3(l.position) || !finite3(l.color) || !std::isfinite(l.intensity) || !std::isfinite(l.range))
            bug("load_gltf", where + " has a non-finite member");
        if (l.intensity < 0 || l.range < 0 || l.color.x < 0 || l.color.y < 0 || l.color.z < 0)
            bug("load_gltf", where + " has a negative intensity, range or colour");
        if (l.type != canopy::Light::Type::Point && !unit(l.direction)) bug("load_gltf", where + " direction is not unit");
        if (l.type == canopy::Light::Type::Spot &&
            !(l.inner_cone >= 0.0f && l.inner_cone < l.outer_cone && l.outer_cone <= 1.5707964f))
            bug("load_gltf", where + " cone angles break 0 <= inner < outer <= pi/2");
    }
    if (s.camera) {
        const canopy::Camera& c = *s.camera;
        if (!finite3(c.eye) || !unit(c.forward) || !unit(c.up) || std::fabs(glm::dot(c.forward, c.up)) > 1e-3f)
            bug("load_gltf", "camera is not finite, or forward/up are not orthonormal");
        if (!(c.yfov > 0.0f && c.yfov < 3.1415927f)) bug("load_gltf", "camera yfov out of (0, pi)");
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::filesystem::path& dir = canopy::fuzz::scratch_dir();
    const std::filesystem::path gltf = dir / "in.gltf";
    canopy::fuzz::write_file(gltf, data, size);
    canopy::Scene scene;
    if (canopy::fuzz::expect_ok_or_input_error("load_gltf(.gltf)", gltf.string(),
                                               [&] { scene = canopy::load_gltf(gltf); }))
        check_scene(scene);

    const bool magic = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
    if (!magic) {  // binary by extension, without the magic: refused
        const std::filesystem::path glb = dir / "in.glb";
        std::filesystem::rename(gltf, glb);
        if (canopy::fuzz::expect_ok_or_input_error("load_gltf(.glb)", glb.string(), [&] { canopy::load_gltf(glb); }))
            bug("load_gltf(.glb)", "loaded a .glb without the binary glTF magic");
        std::filesystem::remove(glb);
    } else {
        std::filesystem::remove(gltf);
    }
    return 0;
}
