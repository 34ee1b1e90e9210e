#include "view/camera_control.h"

#include <algorithm>
#include <cmath>

namespace canopy {

namespace {

bool same_camera(const Camera& a, const Camera& b) {
    return a.eye == b.eye && a.forward == b.forward && a.up == b.up && a.yfov == b.yfov;
}

bool finite(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// The zero-roll up and right of yaw, pitch (camera_control.h).
void level_basis(double yaw, double pitch, glm::dvec3& up0, glm::dvec3& right0) {
    const double sy = std::sin(yaw), cy = std::cos(yaw), sp = std::sin(pitch), cp = std::cos(pitch);
    up0 = glm::dvec3(-sp * sy, cp, -sp * cy);
    right0 = glm::dvec3(cy, 0.0, -sy);  // cross(forward, up0)
}

}  // namespace

OrbitBasis orbit_basis(const OrbitState& s) {
    const double sy = std::sin(s.yaw), cy = std::cos(s.yaw), sp = std::sin(s.pitch), cp = std::cos(s.pitch);
    OrbitBasis b;
    b.back = glm::dvec3(cp * sy, sp, cp * cy);
    b.forward = -b.back;
    glm::dvec3 up0, right0;
    level_basis(s.yaw, s.pitch, up0, right0);
    const double sr = std::sin(s.roll), cr = std::cos(s.roll);
    b.up = cr * up0 + sr * right0;
    // cross(forward, right0) = -up0, so cross(forward, up) = cos(roll) right0 - sin(roll) up0.
    b.right = cr * right0 - sr * up0;
    return b;
}

CameraController::CameraController(const Aabb& scene_bounds, const Settings& settings) : settings_(settings) {
    set_scene_bounds(scene_bounds);
    frame(scene_bounds);
    generation_ = 0;
}

template <class F>
void CameraController::change(F&& f) {
    const Camera before = camera();
    f();
    if (!same_camera(before, camera())) ++generation_;
}

Camera CameraController::camera() const {
    const OrbitBasis b = orbit_basis(state_);
    Camera c;
    c.eye = glm::vec3(state_.target + state_.distance * b.back);
    c.forward = glm::vec3(b.forward);
    c.up = glm::vec3(b.up);
    c.yfov = static_cast<float>(state_.yfov);
    return c;
}

void CameraController::set_scene_bounds(const Aabb& bounds) {
    if (bounds.empty()) {
        scene_center_ = glm::dvec3(0.0);
        scene_radius_ = 1.0;
        return;
    }
    scene_center_ = glm::dvec3(bounds.center());
    const double r = 0.5 * glm::length(glm::dvec3(bounds.extent()));
    scene_radius_ = r > 0.0 && std::isfinite(r) ? r : 1.0;
}

void CameraController::orbit(double dx, double dy) {
    change([&] {
        state_.yaw -= dx * settings_.orbit_radians_per_pixel;
        // Keep yaw in (-pi, pi] so it never loses precision after many turns.
        state_.yaw = std::remainder(state_.yaw, 2.0 * M_PI);
        const double lim = settings_.pitch_limit;
        const double p = state_.pitch;
        state_.pitch = std::clamp(p + dy * settings_.orbit_radians_per_pixel, std::min(-lim, p), std::max(lim, p));
    });
}

void CameraController::pan(double dx, double dy, int viewport_height) {
    if (viewport_height <= 0) return;
    change([&] {
        const OrbitBasis b = orbit_basis(state_);
        // World size of one pixel at the target's depth: the image height spans
        // 2 distance tan(yfov / 2) there (and a pixel is square: the renderer's
        // aspect is width / height).
        const double pixel = 2.0 * state_.distance * std::tan(0.5 * state_.yfov) / viewport_height;
        // The scene follows the cursor: the camera moves the other way. Pixel y
        // grows downward, the camera's up upward.
        state_.target += pixel * (-dx * b.right + dy * b.up);
    });
}

void CameraController::zoom(double steps) {
    change([&] {
        const double d = state_.distance * std::pow(settings_.zoom_factor_per_step, steps);
        // Bounds that the current distance (from reset or set_state) may lie beyond.
        const double lo = std::min(min_distance(), state_.distance);
        const double hi = std::max(max_distance(), state_.distance);
        if (!std::isnan(d)) state_.distance = std::clamp(d, lo, hi);  // an overflow to inf or 0 clamps
    });
}

void CameraController::fly(double forward, double right, double up, double seconds) {
    change([&] {
        const OrbitBasis b = orbit_basis(state_);
        glm::dvec3 move = forward * b.forward + right * b.right + up * glm::dvec3(0.0, 1.0, 0.0);
        const double len = glm::length(move);
        if (!(len > 0.0) || !std::isfinite(len)) return;
        if (len > 1.0) move /= len;
        state_.target += move * (fly_speed() * seconds);
    });
}

void CameraController::reset(const Camera& cam) {
    const glm::dvec3 eye(cam.eye);
    glm::dvec3 f(cam.forward);
    const double flen = glm::length(f);
    if (!(flen > 0.0) || !finite(f) || !finite(eye)) return;
    f /= flen;
    change([&] {
        // The renderer's basis (camera_params): right = cross(forward, up), up = cross(right, forward).
        glm::dvec3 r = glm::cross(f, glm::dvec3(cam.up));
        const double rlen = glm::length(r);
        const bool has_up = rlen > 1e-12 && std::isfinite(rlen);
        glm::dvec3 u(0.0);
        if (has_up) {
            r /= rlen;
            u = glm::cross(r, f);
        }
        const glm::dvec3 back = -f;
        const double horizontal = std::sqrt(back.x * back.x + back.z * back.z);
        OrbitState s = state_;
        s.pitch = std::atan2(back.y, horizontal);
        if (horizontal > 1e-12) {
            s.yaw = std::atan2(back.x, back.z);
        } else if (has_up) {
            // Straight up or down: the yaw whose level up is this up (up0 = (-sp sy, 0, -sp cy)).
            const double sp = back.y > 0.0 ? 1.0 : -1.0;
            s.yaw = std::atan2(-sp * u.x, -sp * u.z);
        } else {
            s.yaw = 0.0;
        }
        s.roll = 0.0;
        if (has_up) {
            glm::dvec3 up0, right0;
            level_basis(s.yaw, s.pitch, up0, right0);
            s.roll = std::atan2(glm::dot(u, right0), glm::dot(u, up0));
        }
        double d = glm::dot(scene_center_ - eye, f);
        if (!std::isfinite(d)) d = scene_radius_;
        d = std::max({d, 0.25 * scene_radius_, min_distance()});
        s.distance = d;
        // Chosen so that target + distance * back gives the eye back.
        s.target = eye + d * f;
        s.yfov = cam.yfov;
        state_ = s;
    });
}

void CameraController::frame(const Aabb& box) {
    change([&] {
        OrbitState s = state_;
        s.roll = 0.0;
        if (box.empty()) {
            // frame_bounds' default camera: eye (0, 0, 1) looking along -z.
            s.target = glm::dvec3(0.0);
            s.yaw = 0.0;
            s.pitch = 0.0;
            s.distance = 1.0;
        } else {
            // As frame_bounds: the direction (0, 0.35, 1), the bounding sphere's
            // radius (computed in float, as there) over sin(yfov / 2).
            const float radius = 0.5f * glm::length(box.extent());
            s.target = glm::dvec3(box.center());
            s.yaw = 0.0;
            s.pitch = std::atan2(0.35, 1.0);
            s.distance = radius > 0.0f ? double(radius) / std::sin(0.5 * s.yfov) : 1.0;
        }
        state_ = s;
    });
}

void CameraController::set_yfov(double yfov) {
    if (!(yfov > 0.0) || !(yfov < M_PI)) return;
    change([&] { state_.yfov = yfov; });
}

void CameraController::set_state(const OrbitState& s) {
    change([&] { state_ = s; });
}

}  // namespace canopy
