// What the desktop viewer draws over the image: acceleration-structure boxes
// (the BVH's nodes at one depth, the grid's non-empty cells) as 2D line
// segments in pixel coordinates. Pure maths: no window, no Vulkan.
//
// Pixel coordinates are the camera kernel's (shaders/camera.comp): x to the
// right, y down, (0, 0) the top-left corner of the image, pixel (x, y) covering
// [x, x + 1) x [y, y + 1), its ray through (x + 0.5, y + 0.5).
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "scene/scene.h"

namespace canopy {

struct Segment2 {
    glm::vec2 a, b;  // pixel coordinates
};

// The inverse of the camera kernel: the basis and scale camera_params
// (render/renderer.cpp) computes in float, then, in double, the exact inverse
// of the kernel's map from pixel to ray direction
//   dir = forward + sx right + sy up,
//   sx = (2 px / width - 1) aspect tan_half_fov, sy = (1 - 2 py / height) tan_half_fov,
// for a continuous pixel position (px, py).
class PixelProjection {
public:
    PixelProjection(const Camera& camera, int width, int height);

    // The coefficient of `forward` in p - eye written in the kernel's (nearly
    // orthonormal) basis: the distance along the view direction. > 0: in front.
    double depth(const glm::dvec3& p) const { return coords(p).x; }
    // (px, py) of a point in front of the eye (depth > 0); nullopt otherwise.
    std::optional<glm::dvec2> project(const glm::dvec3& p) const;
    // The same for a point already written in (depth, right, up) coordinates.
    glm::dvec2 project_coords(const glm::dvec3& c) const;
    // p - eye in (depth, right, up) coordinates.
    glm::dvec3 coords(const glm::dvec3& p) const { return inverse_ * (p - eye_); }

    int width() const { return width_; }
    int height() const { return height_; }

private:
    glm::dvec3 eye_;
    glm::dmat3 inverse_;  // of the matrix with columns forward, right, up
    double sx_scale_, sy_scale_;  // aspect tan_half_fov, tan_half_fov
    int width_, height_;
};

// Shorthand for PixelProjection(camera, width, height).project(p).
std::optional<glm::dvec2> project_point(const Camera& camera, int width, int height, const glm::vec3& p);

// The 12 edges of each box as seen by `camera` at width x height: each edge is
// clipped to depth >= near (so a part behind the eye is cut off, never
// projected through it), projected, and clipped to the image rectangle
// [0, width] x [0, height] (Liang-Barsky); what is left of nothing is dropped.
// near <= 0 chooses 1e-4 of the diagonal of the boxes' union (1e-6 if that is
// 0). Empty boxes, and the zero-length edges of flat ones, give nothing.
std::vector<Segment2> project_boxes(const std::vector<Aabb>& boxes, const Camera& camera, int width, int height,
                                    double near = 0.0);

}  // namespace canopy
