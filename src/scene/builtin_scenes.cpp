// The built-in default scene: needs no file, so `canopy render` works anywhere.
#include <glm/gtc/matrix_transform.hpp>

#include "scene/generators.h"
#include "scene/scene.h"

namespace canopy {

// A Cornell box of unit size (x right, y up, open towards +z where the camera
// is): red left wall, green right wall, white floor, ceiling and back wall, a
// tall rotated white block, a mirror sphere, an emissive ceiling panel and a
// point light under it.
Scene builtin_cornell_box() {
    Scene s;
    s.name = "built-in Cornell box";
    auto material = [&](const char* name, glm::vec3 color, float metallic, float roughness, glm::vec3 emissive) {
        s.materials.push_back(Material{name, glm::vec4(color, 1.0f), metallic, roughness, emissive});
        return static_cast<uint32_t>(s.materials.size() - 1);
    };
    const uint32_t white = material("white", {0.73f, 0.73f, 0.73f}, 0.0f, 1.0f, {0, 0, 0});
    const uint32_t red = material("red", {0.65f, 0.05f, 0.05f}, 0.0f, 1.0f, {0, 0, 0});
    const uint32_t green = material("green", {0.12f, 0.45f, 0.15f}, 0.0f, 1.0f, {0, 0, 0});
    const uint32_t mirror = material("mirror", {0.95f, 0.95f, 0.95f}, 1.0f, 0.0f, {0, 0, 0});
    const uint32_t lamp = material("lamp", {0.78f, 0.78f, 0.78f}, 0.0f, 1.0f, {1.0f, 0.9f, 0.7f});

    TriangleSoup& t = s.soup;
    using glm::vec3;
    add_quad(t, vec3(0, 0, 0), vec3(1, 0, 0), vec3(1, 0, 1), vec3(0, 0, 1), white);  // floor
    add_quad(t, vec3(0, 1, 0), vec3(0, 1, 1), vec3(1, 1, 1), vec3(1, 1, 0), white);  // ceiling
    add_quad(t, vec3(0, 0, 0), vec3(0, 1, 0), vec3(1, 1, 0), vec3(1, 0, 0), white);  // back wall
    add_quad(t, vec3(0, 0, 0), vec3(0, 0, 1), vec3(0, 1, 1), vec3(0, 1, 0), red);    // left wall
    add_quad(t, vec3(1, 0, 0), vec3(1, 1, 0), vec3(1, 1, 1), vec3(1, 0, 1), green);  // right wall
    // The lamp panel hangs just below the ceiling, so it never shares its plane.
    add_quad(t, vec3(0.4f, 0.998f, 0.55f), vec3(0.4f, 0.998f, 0.75f), vec3(0.6f, 0.998f, 0.75f),
             vec3(0.6f, 0.998f, 0.55f), lamp);
    glm::mat4 block = glm::translate(glm::mat4(1.0f), vec3(0.22f, 0.0f, 0.30f));
    block = glm::rotate(block, glm::radians(18.0f), vec3(0, 1, 0));
    block = glm::scale(block, vec3(0.28f, 0.6f, 0.28f));
    add_box(t, block, white);
    add_uv_sphere(t, vec3(0.70f, 0.20f, 0.62f), 0.20f, 48, 24, mirror);

    // The lamp's light: a point light just below the panel (the panel itself
    // only glows; the point light casts the shadows).
    Light lamp_light;
    lamp_light.name = "lamp";
    lamp_light.position = vec3(0.5f, 0.96f, 0.65f);
    lamp_light.color = vec3(1.0f, 0.92f, 0.8f);
    lamp_light.intensity = 0.8f;
    s.lights.push_back(lamp_light);

    Camera cam;
    cam.eye = vec3(0.5f, 0.5f, 2.05f);
    cam.forward = vec3(0, 0, -1);
    cam.up = vec3(0, 1, 0);
    cam.yfov = glm::radians(40.0f);
    s.camera = cam;
    return s;
}

}  // namespace canopy
