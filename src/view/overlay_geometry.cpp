#include "view/overlay_geometry.h"

#include <algorithm>
#include <cmath>

#include "accel/ray.h"

namespace canopy {

PixelProjection::PixelProjection(const Camera& camera, int width, int height)
    : width_(std::max(width, 1)), height_(std::max(height, 1)) {
    // camera_params (render/renderer.cpp), in float, as the kernel receives it.
    const glm::vec3 forward = glm::normalize(camera.forward);
    const glm::vec3 right = glm::normalize(glm::cross(forward, camera.up));
    const glm::vec3 up = glm::cross(right, forward);
    const float tan_half_fov = std::tan(0.5f * camera.yfov);
    const float aspect = float(width_) / float(height_);
    eye_ = glm::dvec3(camera.eye);
    inverse_ = glm::inverse(glm::dmat3(glm::dvec3(forward), glm::dvec3(right), glm::dvec3(up)));
    // The kernel multiplies (2 px / w - 1) by aspect, then by tan_half_fov.
    sx_scale_ = double(aspect) * double(tan_half_fov);
    sy_scale_ = double(tan_half_fov);
}

glm::dvec2 PixelProjection::project_coords(const glm::dvec3& c) const {
    // p - eye = t (forward + sx right + sy up) with t = c.x.
    const double sx = c.y / c.x, sy = c.z / c.x;
    return glm::dvec2((sx / sx_scale_ + 1.0) * 0.5 * width_, (1.0 - sy / sy_scale_) * 0.5 * height_);
}

std::optional<glm::dvec2> PixelProjection::project(const glm::dvec3& p) const {
    const glm::dvec3 c = coords(p);
    if (!(c.x > 0.0)) return std::nullopt;
    return project_coords(c);
}

std::optional<glm::dvec2> project_point(const Camera& camera, int width, int height, const glm::vec3& p) {
    return PixelProjection(camera, width, height).project(glm::dvec3(p));
}

namespace {

// Liang-Barsky: clips p + t (q - p), t in [0, 1], to [0, w] x [0, h].
bool clip_to_rect(glm::dvec2& p, glm::dvec2& q, double w, double h) {
    const glm::dvec2 d = q - p;
    double t0 = 0.0, t1 = 1.0;
    // Each boundary as (-d, p - lo) and (d, hi - p): the part with num / den >= t (den < 0) or <= t (den > 0).
    const double den[4] = {-d.x, d.x, -d.y, d.y};
    const double num[4] = {p.x, w - p.x, p.y, h - p.y};
    for (int i = 0; i < 4; ++i) {
        if (den[i] == 0.0) {
            if (num[i] < 0.0) return false;  // parallel to this side and outside it
            continue;
        }
        const double t = num[i] / den[i];
        if (den[i] < 0.0) {
            t0 = std::max(t0, t);
        } else {
            t1 = std::min(t1, t);
        }
        if (t0 > t1) return false;
    }
    const glm::dvec2 a = p + t0 * d, b = p + t1 * d;
    p = a;
    q = b;
    return true;
}

}  // namespace

std::vector<Segment2> project_boxes(const std::vector<Aabb>& boxes, const Camera& camera, int width, int height,
                                    double near) {
    std::vector<Segment2> out;
    if (width <= 0 || height <= 0) return out;
    if (!(near > 0.0)) {
        Aabb all;
        for (const Aabb& b : boxes) {
            if (!b.empty()) all.grow(b);
        }
        const double diagonal = glm::length(glm::dvec3(all.extent()));
        near = diagonal > 0.0 && std::isfinite(diagonal) ? 1e-4 * diagonal : 1e-6;
    }
    const PixelProjection proj(camera, width, height);
    const double w = width, h = height;
    out.reserve(boxes.size() * 12);
    for (const Aabb& box : boxes) {
        if (box.empty()) continue;
        // The corners in (depth, right, up) coordinates: corner k has bit a set for hi on axis a.
        glm::dvec3 c[8];
        for (int k = 0; k < 8; ++k) {
            const glm::dvec3 p((k & 1) ? box.hi.x : box.lo.x, (k & 2) ? box.hi.y : box.lo.y,
                               (k & 4) ? box.hi.z : box.lo.z);
            c[k] = proj.coords(p);
        }
        for (int k = 0; k < 8; ++k) {
            for (int a = 0; a < 3; ++a) {
                const int bit = 1 << a;
                if (k & bit) continue;  // each edge once, from its lo end
                if (box.lo[a] == box.hi[a]) continue;  // zero length: a flat box's doubled edge
                glm::dvec3 p = c[k], q = c[k | bit];
                // Near clip in depth, before the perspective divide.
                if (p.x < near && q.x < near) continue;
                if (p.x < near) {
                    p = p + (q - p) * ((near - p.x) / (q.x - p.x));
                    p.x = near;
                } else if (q.x < near) {
                    q = q + (p - q) * ((near - q.x) / (p.x - q.x));
                    q.x = near;
                }
                glm::dvec2 a2 = proj.project_coords(p), b2 = proj.project_coords(q);
                if (!std::isfinite(a2.x) || !std::isfinite(a2.y) || !std::isfinite(b2.x) || !std::isfinite(b2.y)) {
                    continue;
                }
                if (!clip_to_rect(a2, b2, w, h)) continue;
                out.push_back(Segment2{glm::vec2(a2), glm::vec2(b2)});
            }
        }
    }
    return out;
}

}  // namespace canopy
