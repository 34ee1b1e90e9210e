// The desktop viewer's camera: an orbit state (target, yaw, pitch, roll,
// distance, vertical field of view) that mouse drags, the scroll wheel and the
// fly keys change, and that produces the renderer's Camera (scene/scene.h).
// Pure maths: no window, no Vulkan.
//
// Conventions (world up is +y, as in frame_bounds):
//  - back = (cos(pitch) sin(yaw), sin(pitch), cos(pitch) cos(yaw)) points from
//    the target to the eye; eye = target + distance * back, forward = -back.
//    yaw = 0, pitch = 0: the eye on the target's +z side, looking along -z.
//    pitch > 0: the eye above the target, looking down.
//  - Without roll, up = (-sin(pitch) sin(yaw), cos(pitch), -sin(pitch) cos(yaw))
//    (the world's +y made orthogonal to forward) and right = cross(forward, up),
//    the renderer's right (camera_params in render/renderer.cpp). roll turns up
//    toward right: up = cos(roll) up0 + sin(roll) right0. Only reset() of a
//    camera that has a roll sets it; orbit, pan, zoom and fly keep it, frame()
//    clears it.
//  - Mouse deltas are in pixels, x to the right, y down (window convention);
//    dragging "grabs" the scene: a drag to the right turns the scene to the
//    right (the eye moves left, yaw decreases), a drag down tips its top
//    toward the viewer (the eye rises, pitch increases).
//  - The state is kept in double, so reset() followed by camera() gives back
//    the camera to float precision.
#pragma once

#include <cstdint>

#include <glm/glm.hpp>

#include "scene/scene.h"

namespace canopy {

struct OrbitState {
    glm::dvec3 target{0.0, 0.0, 0.0};
    double yaw = 0.0;       // radians about +y
    double pitch = 0.0;     // radians; orbit() keeps it within +-Settings::pitch_limit
    double roll = 0.0;      // radians about the view direction
    double distance = 1.0;  // eye to target, > 0
    double yfov = 0.8;      // vertical field of view, radians
};

class CameraController {
public:
    struct Settings {
        double orbit_radians_per_pixel = 0.005;
        // orbit() clamps pitch to +-pitch_limit (89 degrees), short of the pole
        // where the orbit about +y degenerates into a spin about the view axis.
        double pitch_limit = 1.5533430342749532;
        double zoom_factor_per_step = 0.9;    // zoom(n): distance *= factor^n (n > 0 zooms in)
        double min_distance_fraction = 1e-3;  // zoom's lower bound: this times the scene radius
        double max_distance_fraction = 1e6;   // and its upper bound (keeps the eye finite)
        double fly_speed = 1.0;               // scene radii per second
    };

    // `scene_bounds` sets the scale of zoom's bounds, the fly speed and the
    // target distance reset() chooses (empty: a scene of radius 1 at the origin).
    // The initial view is frame(scene_bounds) with the default fov.
    explicit CameraController(const Aabb& scene_bounds = Aabb{}) : CameraController(scene_bounds, Settings{}) {}
    CameraController(const Aabb& scene_bounds, const Settings& settings);

    // The renderer's camera: eye, unit forward, unit up orthogonal to forward, yfov.
    Camera camera() const;
    const OrbitState& state() const { return state_; }
    const Settings& settings() const { return settings_; }
    // Bumped by every call that changed camera(); a call that leaves it as it
    // was (a zero drag, a zoom at its bound) leaves the generation alone.
    uint64_t generation() const { return generation_; }
    bool changed_since(uint64_t generation) const { return generation_ != generation; }

    // Turns the eye about the target (yaw about world +y, pitch about the
    // camera's right): the target and the distance stay. Pitch is clamped to
    // +-pitch_limit; one reset() put beyond it may stay there but not go further.
    void orbit(double dx_pixels, double dy_pixels);
    // Moves target and eye in the view plane by the pixel delta, so that a
    // point at the target's depth follows the cursor exactly. viewport_height
    // in pixels (the renderer's pixels: the fov spans the image height).
    void pan(double dx_pixels, double dy_pixels, int viewport_height);
    // distance *= zoom_factor_per_step^steps, within [min, max]_distance():
    // the eye moves along the view direction, target and orientation stay.
    void zoom(double steps);
    // Moves eye and target together: `forward` along the view direction,
    // `right` along the camera's right, `up` along world +y; each in [-1, 1]
    // (key held: 1), the sum cut to unit length, at fly_speed scene radii per
    // second for `seconds`.
    void fly(double forward, double right, double up, double seconds);

    // Takes `camera` (a glTF camera): camera() then gives back its eye,
    // forward and up (forward normalised and up made orthogonal to it, as the
    // renderer does) and its yfov. The target is put on the view ray at the
    // depth of the scene's centre, at least a quarter of the scene radius
    // ahead. A camera without a usable forward is ignored; one whose up is
    // parallel to forward gets roll 0.
    void reset(const Camera& camera);
    // Looks at the centre of `box` from frame_bounds' direction (from +z,
    // slightly above), roll 0, at the distance where its bounding sphere fits
    // the vertical fov: camera() equals frame_bounds(box, yfov) to float
    // precision (an empty box: frame_bounds' default camera).
    void frame(const Aabb& box);

    void set_yfov(double yfov);
    void set_state(const OrbitState& state);
    void set_scene_bounds(const Aabb& bounds);

    double scene_radius() const { return scene_radius_; }
    double min_distance() const { return settings_.min_distance_fraction * scene_radius_; }
    double max_distance() const { return settings_.max_distance_fraction * scene_radius_; }
    double fly_speed() const { return settings_.fly_speed * scene_radius_; }  // world units per second

private:
    template <class F>
    void change(F&& f);

    Settings settings_;
    OrbitState state_;
    glm::dvec3 scene_center_{0.0};
    double scene_radius_ = 1.0;
    uint64_t generation_ = 0;
};

// The orientation of an orbit state, in double (the basis camera() rounds).
struct OrbitBasis {
    glm::dvec3 forward, right, up, back;
};
OrbitBasis orbit_basis(const OrbitState& s);

}  // namespace canopy
