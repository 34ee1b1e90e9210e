#include "scene/scene.h"

#include <cmath>

namespace canopy {

Camera frame_bounds(const Aabb& bounds, float yfov) {
    Camera cam;
    cam.yfov = yfov;
    if (bounds.empty()) return cam;
    const glm::vec3 c = bounds.center();
    const float radius = 0.5f * glm::length(bounds.extent());
    // Seen from the front (+z) and a little above, at the distance where the
    // bounding sphere fits the vertical field of view.
    const glm::vec3 back = glm::normalize(glm::vec3(0.0f, 0.35f, 1.0f));
    const float distance = radius > 0.0f ? radius / std::sin(0.5f * yfov) : 1.0f;
    cam.eye = c + back * distance;
    cam.forward = -back;
    cam.up = glm::normalize(glm::cross(glm::cross(cam.forward, glm::vec3(0, 1, 0)), cam.forward));
    return cam;
}

Scene load_scene(const std::string& path) {
    return path.empty() || path == "builtin" ? builtin_cornell_box() : load_gltf(path);
}

}  // namespace canopy
