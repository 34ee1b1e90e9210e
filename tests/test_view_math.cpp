// The viewer's window-free maths (src/view): the orbit camera controller
// gives back any camera it is reset to and frames a box as frame_bounds does,
// its moves keep what they promise to keep; projected overlay boxes land where
// the camera kernel's rays go (the kernel's formula is written out here, from
// shaders/camera.comp and camera_params), edges crossing behind the eye are
// clipped rather than wrapped; the BVH boxes at a depth are the canonical
// tree's nodes at that depth and the grid cells are its non-empty cells.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include <glm/glm.hpp>

#include "scene/generators.h"
#include "scene/scene.h"
#include "view/camera_control.h"
#include "view/overlay_geometry.h"

namespace canopy {
namespace {

// --- The camera kernel, written out (shaders/camera.comp, camera_params). ---

struct KernelCamera {
    glm::vec3 eye, forward, right, up;
    float tan_half_fov, aspect;
    int width, height;
};

KernelCamera kernel_camera(const Camera& cam, int width, int height) {
    KernelCamera k;
    k.eye = cam.eye;
    k.forward = glm::normalize(cam.forward);
    k.right = glm::normalize(glm::cross(k.forward, cam.up));
    k.up = glm::cross(k.right, k.forward);
    k.tan_half_fov = std::tan(0.5f * cam.yfov);
    k.aspect = float(width) / float(height);
    k.width = width;
    k.height = height;
    return k;
}

// The kernel's ray direction for pixel (x, y), in float as the kernel computes it.
glm::vec3 kernel_dir(const KernelCamera& k, int x, int y) {
    const float sx = (2.0f * (float(x) + 0.5f) / float(k.width) - 1.0f) * k.aspect * k.tan_half_fov;
    const float sy = (1.0f - 2.0f * (float(y) + 0.5f) / float(k.height)) * k.tan_half_fov;
    return glm::normalize(k.forward + sx * k.right + sy * k.up);
}

// The same formula at a continuous pixel position (px, py), in double.
glm::dvec3 kernel_dir_at(const KernelCamera& k, double px, double py) {
    const double sx = (2.0 * px / k.width - 1.0) * double(k.aspect) * double(k.tan_half_fov);
    const double sy = (1.0 - 2.0 * py / k.height) * double(k.tan_half_fov);
    return glm::normalize(glm::dvec3(k.forward) + sx * glm::dvec3(k.right) + sy * glm::dvec3(k.up));
}

// The test's own inverse of that formula, through dot products with the
// (orthonormal to float precision) basis; nullopt behind the eye.
std::optional<glm::dvec2> test_project(const KernelCamera& k, const glm::dvec3& p) {
    const glm::dvec3 v = p - glm::dvec3(k.eye);
    const double z = glm::dot(v, glm::dvec3(k.forward));
    if (!(z > 0.0)) return std::nullopt;
    const double sx = glm::dot(v, glm::dvec3(k.right)) / z, sy = glm::dot(v, glm::dvec3(k.up)) / z;
    return glm::dvec2((sx / (double(k.aspect) * k.tan_half_fov) + 1.0) * 0.5 * k.width,
                      (1.0 - sy / double(k.tan_half_fov)) * 0.5 * k.height);
}

// --- Random cameras and boxes. ---

glm::dvec3 random_unit(std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    for (;;) {
        const glm::dvec3 v(n(rng), n(rng), n(rng));
        const double l = glm::length(v);
        if (l > 1e-3) return v / l;
    }
}

double uniform(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

// Any eye, any unit forward, any unit up orthogonal to it (so any roll).
Camera random_camera(std::mt19937_64& rng, double eye_range = 10.0) {
    Camera c;
    c.eye = glm::vec3(uniform(rng, -eye_range, eye_range), uniform(rng, -eye_range, eye_range),
                      uniform(rng, -eye_range, eye_range));
    const glm::dvec3 f = random_unit(rng);
    glm::dvec3 u;
    do {
        const glm::dvec3 v = random_unit(rng);
        u = v - f * glm::dot(v, f);
    } while (glm::length(u) < 1e-2);
    c.forward = glm::vec3(f);
    c.up = glm::vec3(glm::normalize(u));
    c.yfov = float(uniform(rng, 0.2, 2.2));
    return c;
}

Aabb random_box(std::mt19937_64& rng, double scale) {
    Aabb b;
    const glm::dvec3 c(uniform(rng, -scale, scale), uniform(rng, -scale, scale), uniform(rng, -scale, scale));
    const glm::dvec3 h(uniform(rng, 0.01, 1.0) * scale, uniform(rng, 0.01, 1.0) * scale, uniform(rng, 0.01, 1.0) * scale);
    b.lo = glm::vec3(c - h);
    b.hi = glm::vec3(c + h);
    return b;
}

const Aabb kUnitScene{glm::vec3(-1.0f), glm::vec3(1.0f)};

double max_diff(const glm::vec3& a, const glm::vec3& b) {
    const glm::vec3 d = glm::abs(a - b);
    return std::max({d.x, d.y, d.z});
}

// --- The camera controller. ---

TEST(CameraController, ResetGivesBackArbitraryCameras) {
    std::mt19937_64 rng(11);
    std::vector<Camera> cams;
    for (int i = 0; i < 3000; ++i) cams.push_back(random_camera(rng));
    // Straight down and straight up, with ups all around, and a roll of exactly 180 degrees.
    for (int i = 0; i < 16; ++i) {
        const float a = float(i) * 0.3926990817f;
        cams.push_back(Camera{{1.0f, 5.0f, -2.0f}, {0.0f, -1.0f, 0.0f}, {std::cos(a), 0.0f, std::sin(a)}, 0.7f});
        cams.push_back(Camera{{-3.0f, -5.0f, 2.0f}, {0.0f, 1.0f, 0.0f}, {std::sin(a), 0.0f, std::cos(a)}, 1.1f});
    }
    const size_t vertical_end = cams.size();
    cams.push_back(Camera{{0.0f, 0.0f, 4.0f}, {0.0f, 0.0f, -1.0f}, {0.0f, -1.0f, 0.0f}, 0.8f});
    cams.push_back(Camera{});  // the defaults
    for (size_t i = 0; i < cams.size(); ++i) {
        const Camera& in = cams[i];
        CameraController ctl(kUnitScene);
        ctl.reset(in);
        const Camera out = ctl.camera();
        const double scale = 1.0 + glm::length(glm::dvec3(in.eye));
        ASSERT_LE(max_diff(out.eye, in.eye), 3e-7 * scale) << "eye " << in.eye.x << " " << in.eye.y << " " << in.eye.z;
        ASSERT_LE(max_diff(out.forward, in.forward), 1e-6);
        ASSERT_LE(max_diff(out.up, in.up), 1e-6);
        ASSERT_EQ(out.yfov, in.yfov);
        // The target is on the view ray, ahead of the eye.
        const OrbitState& s = ctl.state();
        const glm::dvec3 to_target = s.target - glm::dvec3(in.eye);
        ASSERT_NEAR(glm::dot(to_target, glm::dvec3(in.forward)), s.distance, 1e-6 * scale);
        ASSERT_GE(s.distance, 0.25 * ctl.scene_radius() * (1.0 - 1e-12));
        // A vertical view has no roll: its yaw turns the image instead.
        if (i >= 3000 && i < vertical_end) {
            ASSERT_NEAR(s.roll, 0.0, 1e-6) << "camera " << i;
        }
    }
    // Level cameras (up: the world's y made orthogonal to forward) have no roll either.
    for (int i = 0; i < 500; ++i) {
        Camera in = random_camera(rng);
        in.up = glm::normalize(glm::cross(glm::cross(in.forward, glm::vec3(0, 1, 0)), in.forward));
        CameraController ctl(kUnitScene);
        ctl.reset(in);
        ASSERT_NEAR(ctl.state().roll, 0.0, 1e-5);
        ASSERT_LE(max_diff(ctl.camera().up, in.up), 1e-6);
    }
}

TEST(CameraController, ResetPutsTheTargetAtTheSceneCentresDepth) {
    const Aabb scene{glm::vec3(2.0f, -1.0f, -7.0f), glm::vec3(6.0f, 3.0f, -3.0f)};  // centre (4, 1, -5)
    CameraController ctl(scene);
    const glm::vec3 eye(0.0f, 1.0f, 5.0f);
    const glm::vec3 forward = glm::normalize(glm::vec3(0.2f, 0.0f, -1.0f));
    ctl.reset(Camera{eye, forward, {0.0f, 1.0f, 0.0f}, 0.8f});
    const double expected = glm::dot(glm::dvec3(scene.center() - eye), glm::dvec3(forward));
    EXPECT_NEAR(ctl.state().distance, expected, 1e-5);
    // Looking away from the scene: the target a quarter of its radius ahead.
    ctl.reset(Camera{eye, -forward, {0.0f, 1.0f, 0.0f}, 0.8f});
    EXPECT_NEAR(ctl.state().distance, 0.25 * ctl.scene_radius(), 1e-9);
}

TEST(CameraController, ResetOfANonOrthogonalUpGivesTheRenderersRays) {
    std::mt19937_64 rng(12);
    for (int i = 0; i < 500; ++i) {
        Camera in = random_camera(rng);
        // up tilted toward forward and scaled: the renderer orthonormalises it.
        in.up = 2.5f * glm::normalize(in.up + float(uniform(rng, -0.8, 0.8)) * in.forward);
        in.forward *= float(uniform(rng, 0.5, 3.0));
        CameraController ctl(kUnitScene);
        ctl.reset(in);
        const Camera out = ctl.camera();
        EXPECT_NEAR(glm::length(out.forward), 1.0f, 1e-6f);
        EXPECT_NEAR(glm::length(out.up), 1.0f, 1e-6f);
        EXPECT_NEAR(glm::dot(out.up, out.forward), 0.0f, 1e-6f);
        const KernelCamera a = kernel_camera(in, 64, 48), b = kernel_camera(out, 64, 48);
        for (int y : {0, 23, 47}) {
            for (int x : {0, 31, 63}) ASSERT_LE(max_diff(kernel_dir(a, x, y), kernel_dir(b, x, y)), 2e-6);
        }
    }
}

TEST(CameraController, ResetIgnoresACameraWithoutAForward) {
    CameraController ctl(kUnitScene);
    const uint64_t gen = ctl.generation();
    const Camera before = ctl.camera();
    ctl.reset(Camera{{0.0f, 0.0f, 3.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, 0.8f});
    EXPECT_EQ(ctl.generation(), gen);
    EXPECT_EQ(ctl.camera().eye, before.eye);
    // An up parallel to forward: forward and eye kept, some unit up orthogonal to it.
    ctl.reset(Camera{{0.0f, 0.0f, 3.0f}, {1.0f, 0.0f, 0.0f}, {2.0f, 0.0f, 0.0f}, 0.8f});
    const Camera c = ctl.camera();
    EXPECT_LE(max_diff(c.eye, {0.0f, 0.0f, 3.0f}), 1e-6);
    EXPECT_LE(max_diff(c.forward, {1.0f, 0.0f, 0.0f}), 1e-6);
    EXPECT_NEAR(glm::length(c.up), 1.0f, 1e-6f);
    EXPECT_NEAR(glm::dot(c.up, c.forward), 0.0f, 1e-6f);
}

TEST(CameraController, FrameMatchesFrameBounds) {
    std::mt19937_64 rng(13);
    for (int i = 0; i < 2000; ++i) {
        const double scale = std::pow(10.0, uniform(rng, -3.0, 3.0));
        const Aabb box = random_box(rng, scale);
        const float yfov = float(uniform(rng, 0.2, 2.5));
        CameraController ctl(kUnitScene);
        ctl.set_yfov(yfov);
        ctl.frame(box);
        const Camera got = ctl.camera(), want = frame_bounds(box, yfov);
        const double size = glm::length(glm::dvec3(want.eye)) + glm::length(glm::dvec3(want.eye - box.center()));
        ASSERT_LE(max_diff(got.eye, want.eye), 1e-6 * size);
        ASSERT_LE(max_diff(got.forward, want.forward), 1e-6);
        ASSERT_LE(max_diff(got.up, want.up), 1e-6);
        ASSERT_EQ(got.yfov, want.yfov);
        // The target is the box's centre.
        ASSERT_LE(glm::length(ctl.state().target - glm::dvec3(box.center())), 1e-6 * size);
    }
    // The constructor frames the scene; an empty box and a point as frame_bounds does.
    const Aabb scene{glm::vec3(-3.0f, 0.0f, 1.0f), glm::vec3(5.0f, 2.0f, 9.0f)};
    const Aabb point{glm::vec3(1.0f, 2.0f, 3.0f), glm::vec3(1.0f, 2.0f, 3.0f)};
    for (const Aabb& box : {scene, Aabb{}, point}) {
        CameraController ctl(box);
        const Camera got = ctl.camera(), want = frame_bounds(box);
        EXPECT_LE(max_diff(got.eye, want.eye), 1e-5);
        EXPECT_LE(max_diff(got.forward, want.forward), 1e-6);
        EXPECT_LE(max_diff(got.up, want.up), 1e-6);
        EXPECT_EQ(got.yfov, want.yfov);
    }
}

TEST(CameraController, OrbitKeepsTargetAndDistance) {
    std::mt19937_64 rng(14);
    for (int i = 0; i < 300; ++i) {
        CameraController ctl(kUnitScene);
        ctl.reset(random_camera(rng, 3.0));
        for (int step = 0; step < 20; ++step) {
            const OrbitState before = ctl.state();
            const double dx = uniform(rng, -300.0, 300.0), dy = uniform(rng, -300.0, 300.0);
            ctl.orbit(dx, dy);
            const OrbitState& s = ctl.state();
            const Camera c = ctl.camera();
            ASSERT_EQ(s.target, before.target);
            ASSERT_EQ(s.distance, before.distance);
            ASSERT_EQ(s.roll, before.roll);
            // From the Camera itself: the eye at the same distance from the target, looking at it.
            const glm::dvec3 to_target = s.target - glm::dvec3(c.eye);
            const double scale = 1.0 + glm::length(s.target) + s.distance;
            ASSERT_NEAR(glm::length(to_target), s.distance, 1e-6 * scale);
            ASSERT_LE(glm::length(glm::normalize(to_target) - glm::dvec3(c.forward)), 1e-5 * scale / s.distance);
            ASSERT_NEAR(glm::length(c.up), 1.0f, 1e-6f);
            ASSERT_NEAR(glm::dot(c.up, c.forward), 0.0f, 1e-6f);
            ASSERT_LE(std::abs(s.pitch), std::max(ctl.settings().pitch_limit, std::abs(before.pitch)));
            // A horizontal drag keeps the eye's height over the target.
            ctl.orbit(dx, 0.0);
            ASSERT_NEAR(ctl.camera().eye.y, c.eye.y, 1e-5 * scale);
        }
    }
}

TEST(CameraController, OrbitTurnsTheWayTheDragGoes) {
    CameraController ctl(kUnitScene);
    const Camera c0 = ctl.camera();
    const glm::vec3 right = glm::normalize(glm::cross(c0.forward, c0.up));
    ctl.orbit(20.0, 0.0);  // drag right: the scene turns right, the eye moves left
    EXPECT_LT(glm::dot(ctl.camera().eye - c0.eye, right), 0.0f);
    EXPECT_NEAR(ctl.state().yaw, -20.0 * ctl.settings().orbit_radians_per_pixel, 1e-12);
    CameraController down(kUnitScene);
    down.orbit(0.0, 20.0);  // drag down: the eye rises
    EXPECT_GT(down.camera().eye.y, c0.eye.y);
    EXPECT_NEAR(down.state().pitch - ctl.state().pitch, 20.0 * ctl.settings().orbit_radians_per_pixel, 1e-12);
}

TEST(CameraController, PitchIsClampedShortOfThePoles) {
    CameraController ctl(kUnitScene);
    const double lim = ctl.settings().pitch_limit;
    ASSERT_LT(lim, M_PI / 2);
    for (double dy : {1e6, -1e6, 3e3, -7e2}) {
        ctl.orbit(0.0, dy);
        ASSERT_LE(std::abs(ctl.state().pitch), lim);
        const Camera c = ctl.camera();
        EXPECT_NEAR(glm::length(c.up), 1.0f, 1e-6f);
        EXPECT_NEAR(glm::dot(c.up, c.forward), 0.0f, 1e-6f);
        // The view is never vertical: right = cross(forward, up) and the world's y stay apart.
        EXPECT_LT(std::abs(c.forward.y), std::sin(lim) + 1e-6);
        EXPECT_GT(glm::length(glm::cross(c.forward, glm::vec3(0, 1, 0))), 0.9f * std::cos(lim));
    }
    ctl.orbit(0.0, 1e6);
    EXPECT_DOUBLE_EQ(ctl.state().pitch, lim);
    EXPECT_LT(ctl.camera().forward.y, 0.0f);  // eye above, looking down
    ctl.orbit(0.0, -1e6);
    EXPECT_DOUBLE_EQ(ctl.state().pitch, -lim);
    // A camera reset to look straight down stays there until dragged back, without a jump.
    ctl.reset(Camera{{0.0f, 4.0f, 0.0f}, {0.0f, -1.0f, 0.0f}, {0.0f, 0.0f, -1.0f}, 0.8f});
    EXPECT_DOUBLE_EQ(ctl.state().pitch, M_PI / 2);
    const uint64_t gen = ctl.generation();
    ctl.orbit(0.0, 50.0);  // further over the pole: nothing moves
    EXPECT_DOUBLE_EQ(ctl.state().pitch, M_PI / 2);
    EXPECT_EQ(ctl.generation(), gen);
    ctl.orbit(0.0, -10.0);
    EXPECT_NEAR(ctl.state().pitch, M_PI / 2 - 10.0 * ctl.settings().orbit_radians_per_pixel, 1e-12);
}

TEST(CameraController, PanKeepsOrientationAndThePointUnderTheCursor) {
    std::mt19937_64 rng(15);
    for (int i = 0; i < 500; ++i) {
        CameraController ctl(kUnitScene);
        ctl.reset(random_camera(rng, 3.0));
        const int width = 320 + int(rng() % 400), height = 200 + int(rng() % 300);
        const Camera before = ctl.camera();
        const KernelCamera kb = kernel_camera(before, width, height);
        // The point at the target's depth under a pixel.
        const int x = int(rng() % width), y = int(rng() % height);
        const glm::dvec3 dir(kernel_dir(kb, x, y));
        const double depth = ctl.state().distance;
        const glm::dvec3 p = glm::dvec3(before.eye) + dir * (depth / glm::dot(dir, glm::dvec3(kb.forward)));
        const double dx = uniform(rng, -200.0, 200.0), dy = uniform(rng, -200.0, 200.0);
        const glm::dvec3 offset = glm::dvec3(before.eye) - ctl.state().target;
        ctl.pan(dx, dy, height);
        const Camera after = ctl.camera();
        ASSERT_EQ(after.forward, before.forward);
        ASSERT_EQ(after.up, before.up);
        ASSERT_EQ(after.yfov, before.yfov);
        const double scale = 1.0 + glm::length(glm::dvec3(after.eye));
        ASSERT_LE(glm::length(glm::dvec3(after.eye) - ctl.state().target - offset), 1e-5 * scale);
        const std::optional<glm::dvec2> q = test_project(kernel_camera(after, width, height), p);
        ASSERT_TRUE(q.has_value());
        ASSERT_NEAR(q->x, x + 0.5 + dx, 0.01) << "camera " << i;
        ASSERT_NEAR(q->y, y + 0.5 + dy, 0.01) << "camera " << i;
    }
}

TEST(CameraController, ZoomKeepsDirectionAndIsBoundedBelow) {
    std::mt19937_64 rng(16);
    CameraController ctl(kUnitScene);
    ctl.reset(random_camera(rng, 3.0));
    const OrbitState s0 = ctl.state();
    const Camera c0 = ctl.camera();
    ctl.zoom(3.0);
    const Camera c1 = ctl.camera();
    EXPECT_EQ(c1.forward, c0.forward);
    EXPECT_EQ(c1.up, c0.up);
    EXPECT_EQ(ctl.state().target, s0.target);
    EXPECT_NEAR(ctl.state().distance, s0.distance * std::pow(ctl.settings().zoom_factor_per_step, 3.0), 1e-12);
    EXPECT_LT(ctl.state().distance, s0.distance);  // positive steps zoom in
    // The eye moved along the view ray through the target.
    const glm::dvec3 moved = glm::dvec3(c1.eye) - glm::dvec3(c0.eye);
    EXPECT_LE(glm::length(glm::cross(moved, glm::dvec3(c0.forward))), 1e-5 * (1.0 + glm::length(moved)));
    EXPECT_GT(glm::dot(moved, glm::dvec3(c0.forward)), 0.0);
    ctl.zoom(-5.0);
    EXPECT_GT(ctl.state().distance, s0.distance);
    ctl.zoom(1e4);
    EXPECT_DOUBLE_EQ(ctl.state().distance, ctl.min_distance());
    EXPECT_GT(ctl.min_distance(), 0.0);
    const uint64_t gen = ctl.generation();
    ctl.zoom(1.0);  // at the bound: nothing changes, no re-render
    EXPECT_EQ(ctl.generation(), gen);
    ctl.zoom(-1e5);
    EXPECT_TRUE(std::isfinite(ctl.camera().eye.x));
    EXPECT_DOUBLE_EQ(ctl.state().distance, ctl.max_distance());
}

TEST(CameraController, FlyMovesEyeAndTargetTogetherAtSceneSpeed) {
    std::mt19937_64 rng(17);
    const Camera start = random_camera(rng, 3.0);
    for (double scene_scale : {1.0, 10.0, 0.01}) {
        const Aabb scene{glm::vec3(-float(scene_scale)), glm::vec3(float(scene_scale))};
        CameraController ctl(scene);
        ctl.reset(start);
        const double speed = ctl.fly_speed();
        EXPECT_NEAR(speed, ctl.settings().fly_speed * std::sqrt(3.0) * scene_scale, 1e-6 * scene_scale);
        struct Key { double f, r, u; glm::dvec3 expected_dir; };
        const OrbitBasis b = orbit_basis(ctl.state());
        const Key keys[] = {{1, 0, 0, b.forward}, {-1, 0, 0, -b.forward}, {0, 1, 0, b.right},
                            {0, 0, 1, {0, 1, 0}}, {1, 1, 0, glm::normalize(b.forward + b.right)}};
        for (const Key& k : keys) {
            const Camera c0 = ctl.camera();
            const glm::dvec3 t0 = ctl.state().target;
            ctl.fly(k.f, k.r, k.u, 0.25);
            const Camera c1 = ctl.camera();
            const glm::dvec3 dt = ctl.state().target - t0;
            const glm::dvec3 de = glm::dvec3(c1.eye) - glm::dvec3(c0.eye);
            const double tol = 1e-5 * (1.0 + glm::length(glm::dvec3(c0.eye)));
            ASSERT_LE(glm::length(de - dt), tol);
            ASSERT_LE(glm::length(dt - k.expected_dir * (0.25 * speed)), 1e-9 * (1.0 + glm::length(t0)));
            ASSERT_EQ(c1.forward, c0.forward);
            ASSERT_EQ(c1.up, c0.up);
        }
    }
}

TEST(CameraController, GenerationCountsChanges) {
    CameraController ctl(kUnitScene);
    uint64_t gen = ctl.generation();
    auto expect_change = [&](bool changed) {
        EXPECT_EQ(ctl.changed_since(gen), changed);
        EXPECT_EQ(ctl.generation() != gen, changed);
        gen = ctl.generation();
    };
    ctl.orbit(0.0, 0.0);
    expect_change(false);
    ctl.orbit(3.0, 0.0);
    expect_change(true);
    ctl.pan(0.0, 0.0, 480);
    expect_change(false);
    ctl.pan(4.0, -2.0, 480);
    expect_change(true);
    ctl.zoom(0.0);
    expect_change(false);
    ctl.zoom(1.0);
    expect_change(true);
    ctl.fly(0.0, 0.0, 0.0, 1.0);
    expect_change(false);
    ctl.fly(1.0, 0.0, 0.0, 0.1);
    expect_change(true);
    ctl.set_yfov(ctl.state().yfov);
    expect_change(false);
    ctl.set_yfov(1.0);
    expect_change(true);
    ctl.frame(kUnitScene);
    expect_change(true);
    ctl.frame(kUnitScene);
    expect_change(false);
    ctl.reset(Camera{{0.0f, 0.0f, 9.0f}, {0.0f, 0.0f, -1.0f}, {0.0f, 1.0f, 0.0f}, 0.5f});
    expect_change(true);
}

// --- Projection. ---

TEST(Projection, TheTestsInverseInvertsTheKernelFormula) {
    // Checks the test's own projection before the tests below lean on it.
    std::mt19937_64 rng(20);
    for (int i = 0; i < 200; ++i) {
        const Camera cam = random_camera(rng);
        const int w = 64 + int(rng() % 1900), h = 64 + int(rng() % 1000);
        const KernelCamera k = kernel_camera(cam, w, h);
        for (int j = 0; j < 20; ++j) {
            const int x = int(rng() % w), y = int(rng() % h);
            const glm::dvec3 p = glm::dvec3(k.eye) + glm::dvec3(kernel_dir(k, x, y)) * uniform(rng, 0.1, 100.0);
            const std::optional<glm::dvec2> q = test_project(k, p);
            ASSERT_TRUE(q.has_value());
            ASSERT_NEAR(q->x, x + 0.5, 0.01);
            ASSERT_NEAR(q->y, y + 0.5, 0.01);
        }
    }
}

TEST(Projection, APointOnAPixelsRayProjectsToThatPixelsCentre) {
    std::mt19937_64 rng(21);
    for (int i = 0; i < 300; ++i) {
        const Camera cam = random_camera(rng);
        const int w = 16 + int(rng() % 2000), h = 16 + int(rng() % 1200);
        const KernelCamera k = kernel_camera(cam, w, h);
        for (int j = 0; j < 10; ++j) {
            const int x = int(rng() % w), y = int(rng() % h);
            const glm::vec3 dir = kernel_dir(k, x, y);
            const double t = uniform(rng, 0.5, 50.0);
            const glm::vec3 p = cam.eye + dir * float(t);
            // project_point itself.
            const std::optional<glm::dvec2> q = project_point(cam, w, h, p);
            ASSERT_TRUE(q.has_value());
            ASSERT_NEAR(q->x, x + 0.5, 0.01);
            ASSERT_NEAR(q->y, y + 0.5, 0.01);
            // A small box with a corner there (on the far side, so its edges stay
            // in front of the eye): some segment ends at that pixel's centre.
            const float e = float(t) * 1e-3f;
            const glm::vec3 away = glm::sign(glm::vec3(dir)) * e;
            Aabb box;
            box.grow(p);
            box.grow(p + glm::vec3(away.x, 0, 0));
            box.grow(p + glm::vec3(0, away.y, 0));
            box.grow(p + glm::vec3(0, 0, away.z));
            const std::vector<Segment2> segs = project_boxes({box}, cam, w, h);
            double best = 1e30;
            for (const Segment2& s : segs) {
                best = std::min({best, double(glm::length(s.a - glm::vec2(x + 0.5f, y + 0.5f))),
                                 double(glm::length(s.b - glm::vec2(x + 0.5f, y + 0.5f)))});
            }
            ASSERT_LT(best, 0.01) << "camera " << i << " pixel " << x << " " << y;
        }
        // Behind the eye: no projection.
        EXPECT_FALSE(project_point(cam, w, h, cam.eye - cam.forward).has_value());
    }
}

// The closest approach of the ray eye + s dir (s > 0, dir unit) to the segment
// [a, b]: the distance over s (an angle) and the closest point's depth s.
struct Approach {
    double angle, depth;
};

Approach ray_segment(const glm::dvec3& eye, const glm::dvec3& dir, const glm::dvec3& a, const glm::dvec3& b) {
    // Minimise |eye + s dir - (a + u (b - a))| over s, u in [0, 1]: a
    // dense search over u refined by golden sections, s from the projection.
    const glm::dvec3 e = b - a;
    auto dist = [&](double u) {
        const glm::dvec3 p = a + u * e - eye;
        const double s = glm::dot(p, dir);
        return std::make_pair(glm::length(p - s * dir) / std::max(s, 1e-300), s);
    };
    double best_u = 0.0, best = dist(0.0).first;
    for (int i = 1; i <= 256; ++i) {
        const double u = i / 256.0;
        const double d = dist(u).first;
        if (d < best) best = d, best_u = u;
    }
    double lo = std::max(0.0, best_u - 1.0 / 256), hi = std::min(1.0, best_u + 1.0 / 256);
    for (int it = 0; it < 100; ++it) {
        const double m1 = lo + (hi - lo) * 0.382, m2 = lo + (hi - lo) * 0.618;
        if (dist(m1).first < dist(m2).first) hi = m2; else lo = m1;
    }
    const auto [angle, s] = dist(0.5 * (lo + hi));
    return {angle, s};
}

// For boxes straddling and enclosing the eye: every drawn point lies, to 0.01
// px, on the image of a part of an edge in front of the eye (the kernel's ray
// through it passes that edge at a positive depth), inside the image; and
// every point of an edge in front of the eye that lands inside the image is
// drawn. An edge projected through the eye (wrapped) fails the first; one
// dropped instead of clipped fails the second.
TEST(Projection, EdgesBehindTheEyeAreClippedNotWrapped) {
    std::mt19937_64 rng(22);
    int straddling = 0, crossing_segments = 0;
    for (int i = 0; i < 150; ++i) {
        const Camera cam = random_camera(rng, 2.0);
        const int w = 100 + int(rng() % 300), h = 80 + int(rng() % 200);
        const KernelCamera k = kernel_camera(cam, w, h);
        // A box about the eye (enclosing it, or beside it and cut by the eye's plane).
        const glm::dvec3 eye(cam.eye);
        const glm::dvec3 c = eye + random_unit(rng) * uniform(rng, 0.0, 2.0);
        const glm::dvec3 half(uniform(rng, 0.5, 3.0), uniform(rng, 0.5, 3.0), uniform(rng, 0.5, 3.0));
        const Aabb box{glm::vec3(c - half), glm::vec3(c + half)};
        const double near = 1e-3;
        const std::vector<Segment2> segs = project_boxes({box}, cam, w, h, near);

        glm::dvec3 corner[8];
        bool front = false, behind = false;
        for (int n = 0; n < 8; ++n) {
            corner[n] = glm::dvec3((n & 1) ? box.hi.x : box.lo.x, (n & 2) ? box.hi.y : box.lo.y,
                                   (n & 4) ? box.hi.z : box.lo.z);
            const double z = glm::dot(corner[n] - eye, glm::dvec3(k.forward));
            front |= z > near;
            behind |= z < 0.0;
        }
        straddling += front && behind;
        std::vector<std::pair<int, int>> edges;
        for (int n = 0; n < 8; ++n) {
            for (int a = 0; a < 3; ++a) {
                if (!(n & (1 << a))) edges.emplace_back(n, n | (1 << a));
            }
        }
        // One pixel's angle at the image centre (smaller off-axis: the bound is
        // 0.01 px at the centre, looser toward the corners).
        const double pixel_angle = 2.0 * k.tan_half_fov / h;
        for (const Segment2& s : segs) {
            for (const glm::vec2& p : {s.a, s.b}) {
                ASSERT_GE(p.x, -1e-3f);
                ASSERT_LE(p.x, w + 1e-3f);
                ASSERT_GE(p.y, -1e-3f);
                ASSERT_LE(p.y, h + 1e-3f);
            }
            for (int j = 0; j <= 8; ++j) {
                const glm::dvec2 q = glm::mix(glm::dvec2(s.a), glm::dvec2(s.b), j / 8.0);
                const glm::dvec3 dir = kernel_dir_at(k, q.x, q.y);
                double best = 1e30, depth = 0.0;
                for (auto [n0, n1] : edges) {
                    const Approach ap = ray_segment(eye, dir, corner[n0], corner[n1]);
                    if (ap.depth > 0.0 && ap.angle < best) best = ap.angle, depth = ap.depth;
                }
                ASSERT_LT(best, 0.01 * pixel_angle) << "camera " << i << " point " << q.x << " " << q.y;
                ASSERT_GT(depth * glm::dot(dir, glm::dvec3(k.forward)), 0.5 * near);
            }
        }
        // Coverage: points along each edge in front of the eye, inside the image, are drawn.
        for (auto [n0, n1] : edges) {
            const double z0 = glm::dot(corner[n0] - eye, glm::dvec3(k.forward));
            const double z1 = glm::dot(corner[n1] - eye, glm::dvec3(k.forward));
            crossing_segments += (z0 > near) != (z1 > near);
            for (int j = 0; j <= 64; ++j) {
                const glm::dvec3 p = glm::mix(corner[n0], corner[n1], j / 64.0);
                if (glm::dot(p - eye, glm::dvec3(k.forward)) < 2.0 * near) continue;
                const std::optional<glm::dvec2> q = test_project(k, p);
                if (!q || q->x < 0.5 || q->y < 0.5 || q->x > w - 0.5 || q->y > h - 0.5) continue;
                double best = 1e30;
                for (const Segment2& s : segs) {
                    const glm::dvec2 a(s.a), b(s.b), d = b - a;
                    const double len2 = glm::dot(d, d);
                    const double u = len2 > 0.0 ? std::clamp(glm::dot(*q - a, d) / len2, 0.0, 1.0) : 0.0;
                    best = std::min(best, glm::length(*q - (a + u * d)));
                }
                ASSERT_LT(best, 0.01) << "camera " << i << " edge point " << q->x << " " << q->y;
            }
        }
    }
    // The cases the test is about did occur.
    EXPECT_GT(straddling, 50);
    EXPECT_GT(crossing_segments, 100);
}

TEST(Projection, InvisibleBoxesGiveNothing) {
    const Camera cam{{0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -1.0f}, {0.0f, 1.0f, 0.0f}, 0.8f};
    const Aabb behind{glm::vec3(-1.0f, -1.0f, 1.0f), glm::vec3(1.0f, 1.0f, 3.0f)};
    const Aabb beside{glm::vec3(50.0f, -1.0f, -3.0f), glm::vec3(52.0f, 1.0f, -1.0f)};
    const Aabb above{glm::vec3(-1.0f, 40.0f, -30.0f), glm::vec3(1.0f, 41.0f, -1.0f)};
    EXPECT_TRUE(project_boxes({behind, beside, above, Aabb{}}, cam, 200, 100).empty());
    const Aabb ahead{glm::vec3(-1.0f, -1.0f, -6.0f), glm::vec3(1.0f, 1.0f, -4.0f)};
    const std::vector<Segment2> segs = project_boxes({behind, ahead, beside}, cam, 200, 100);
    EXPECT_EQ(segs.size(), 12u);  // the box ahead, whole: all 12 edges inside the image
    // A flat box: 8 edges, its 4 of zero length left out.
    const Aabb flat{glm::vec3(-1.0f, -1.0f, -5.0f), glm::vec3(1.0f, 1.0f, -5.0f)};
    EXPECT_EQ(project_boxes({flat}, cam, 200, 100).size(), 8u);
}

}  // namespace
}  // namespace canopy
