// Scene: what a file or a built-in generator describes, already flattened to
// world space: triangles, materials, punctual lights and an optional camera.
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "scene/triangle_soup.h"

namespace canopy {

// Bad input from outside (a scene file, a ray file): the message names the file
// and the problem, and the programs turn it into a one-line error and exit code 2.
struct InputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// glTF metallic-roughness material, with KHR_materials_specular and
// KHR_materials_ior where present (their defaults otherwise).
struct Material {
    std::string name;
    glm::vec4 base_color{0.8f, 0.8f, 0.8f, 1.0f};  // linear RGBA (glTF baseColorFactor)
    float metallic = 0.0f;
    float roughness = 1.0f;
    glm::vec3 emissive{0.0f};                       // emissiveFactor times KHR_materials_emissive_strength
    float specular = 1.0f;                          // KHR_materials_specular specularFactor
    glm::vec3 specular_color{1.0f};                 // KHR_materials_specular specularColorFactor
    float ior = 1.5f;                               // KHR_materials_ior
};

// A KHR_lights_punctual light placed by its node's world transform.
struct Light {
    enum class Type { Point, Spot, Directional };
    Type type = Type::Point;
    std::string name;
    glm::vec3 position{0.0f};                // world space (point and spot)
    glm::vec3 direction{0.0f, 0.0f, -1.0f};  // unit, the way the light travels (spot and directional): node's -z
    glm::vec3 color{1.0f};                   // linear RGB
    float intensity = 1.0f;                  // candela (point, spot) or lux (directional)
    float range = 0.0f;                      // 0: unlimited
    float inner_cone = 0.0f;                 // radians, spot only: 0 <= inner < outer <= pi/2
    float outer_cone = 0.7853981633974483f;
};

// A pinhole camera in world space. yfov in radians; aspect comes from the image.
struct Camera {
    glm::vec3 eye{0.0f, 0.0f, 1.0f};
    glm::vec3 forward{0.0f, 0.0f, -1.0f};  // unit
    glm::vec3 up{0.0f, 1.0f, 0.0f};        // unit, orthogonal to forward
    float yfov = 0.8f;
};

struct Scene {
    std::string name;                  // file path or built-in name, for messages
    TriangleSoup soup;
    std::vector<Material> materials;   // never empty once loaded (a default is added)
    std::vector<Light> lights;         // KHR_lights_punctual instances, in node order
    std::optional<Camera> camera;      // the first glTF camera, if any
    // What the loader skipped or repaired while the scene stayed usable, one
    // line each naming the file and the object ("... mesh 2 primitive 0: ...");
    // the programs print them to stderr.
    std::vector<std::string> warnings;
    size_t dropped_triangles = 0;      // triangles with a NaN or infinite vertex, left out
};

// A camera looking at the centre of `bounds` from the +z side (slightly above),
// far enough back that the whole box fits in the vertical field of view.
Camera frame_bounds(const Aabb& bounds, float yfov = 0.8f);

// The camera to render with: the scene's own, or one that frames its bounds.
inline Camera render_camera(const Scene& s) { return s.camera ? *s.camera : frame_bounds(s.soup.bounds()); }

// glTF 2.0 (.gltf with external or embedded buffers, or .glb), default scene
// (or scene 0 when none is marked). Every triangle primitive, node transforms
// (matrix or TRS) applied through the whole hierarchy; indexed and non-indexed.
// Throws InputError naming the file for anything missing, malformed, out of
// range or without triangles.
Scene load_gltf(const std::filesystem::path& file);

// The built-in default scene, generated in code: a Cornell box with a mirror
// sphere and a point light.
Scene builtin_cornell_box();

// Loads `path`, or returns the built-in scene when `path` is empty or "builtin".
Scene load_scene(const std::string& path);

}  // namespace canopy
