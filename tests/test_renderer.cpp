// The wavefront renderer (src/render/renderer.h) on the Vulkan device under the
// validation layer: which rays it traces on purpose-built scenes (counted
// again on the CPU, independently of the kernels), its images against the
// same render traced by Embree, its secondary rays' origins (no self-hits, no
// light leaks under a close occluder, the CPU twin of the GLSL offset bit for
// bit) and its progress reports.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "render/effects.h"
#include "render/ray_offset.h"
#include "render/renderer.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "test_support.h"
#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"

namespace canopy {
namespace {

using Kind = CapturedWave::Kind;

constexpr int kWidth = 160, kHeight = 120;  // the small renders: lavapipe is slow
// Every backend (the registered structures and Embree), and the structures alone.
const std::vector<Backend> kAllAccels = backends();
const std::vector<Backend> kGpuAccels = test::as_backends(structures());

Scene small_scene(const char* name) { return load_gltf(std::filesystem::path(CANOPY_SOURCE_DIR) / "scenes" / name); }

// ---------------------------------------------------------------------------
// The shade kernel's model, written again here from shaders/shading.glsl and
// the formulas documented in effects.h (not by calling effects.cpp), in float.

float max3(const glm::vec3& c) { return std::max(c.x, std::max(c.y, c.z)); }

glm::vec3 schlick(const glm::vec3& f0, float f90, float cos_theta) {
    const float k = 1.0f - std::clamp(cos_theta, 0.0f, 1.0f);
    const float k2 = k * k;
    return f0 + (glm::vec3(f90) - f0) * (k2 * k2 * k);
}

struct ShadeMaterial {
    glm::vec3 diffuse;
    float roughness;
    glm::vec3 f0;
    float f90;
};

// f0 = mix(min(((ior-1)/(ior+1))^2 * specular_color, 1) * specular, base, metallic),
// f90 = mix(specular, 1, metallic), diffuse = base * (1 - metallic).
ShadeMaterial shade_material(const Material& m) {
    const glm::vec3 base(m.base_color);
    const float r = (m.ior - 1.0f) / (m.ior + 1.0f);
    const glm::vec3 dielectric = glm::min(glm::vec3(r * r) * m.specular_color, glm::vec3(1.0f)) * m.specular;
    return ShadeMaterial{base * (1.0f - m.metallic), m.roughness, glm::mix(dielectric, base, m.metallic),
                         m.specular + (1.0f - m.specular) * m.metallic};
}

// The unit geometric normal exactly as the renderer uploads it (shade_inputs).
glm::vec3 geometric_normal(const Triangle& t) {
    const glm::vec3 n = glm::cross(t.v[1] - t.v[0], t.v[2] - t.v[0]);
    const float len = glm::length(n);
    return len > 0.0f ? n / len : glm::vec3(0.0f);
}

// The normal on the side `dir` arrives from, as shade.comp flips it.
glm::vec3 facing(glm::vec3 n, const glm::vec3& dir) {
    if (glm::dot(n, glm::normalize(dir)) > 0.0f) n = -n;
    return n;
}

// glTF 2.0 Appendix B: Lambert plus GGX with height-correlated Smith visibility.
glm::vec3 brdf(const ShadeMaterial& m, const glm::vec3& n, const glm::vec3& v, const glm::vec3& l) {
    constexpr float kPi = 3.14159265358979f;
    const glm::vec3 h = glm::normalize(l + v);
    const float n_l = std::clamp(glm::dot(n, l), 0.0f, 1.0f);
    const float n_v = std::clamp(glm::dot(n, v), 1e-4f, 1.0f);
    const float n_h = std::clamp(glm::dot(n, h), 0.0f, 1.0f);
    const glm::vec3 f = schlick(m.f0, m.f90, glm::dot(v, h));
    const float a = std::max(m.roughness * m.roughness, 1e-3f);
    const float a2 = a * a;
    const float dd = n_h * n_h * (a2 - 1.0f) + 1.0f;
    const float d = a2 / (kPi * dd * dd);
    const float vis = 0.5f / (n_l * std::sqrt(n_v * n_v * (1.0f - a2) + a2) + n_v * std::sqrt(n_l * n_l * (1.0f - a2) + a2));
    return (glm::vec3(1.0f) - f) * m.diffuse / kPi + f * (d * vis);
}

// Whether light `light` gets a shadow ray from p (shading.glsl's light_sample):
// in front of the surface, inside a spot's cone, within range, and a
// contribution of at least kMinLightContribution.
bool light_contributes(const Light& light, const ShadeMaterial& m, const glm::vec3& p, const glm::vec3& n,
                       const glm::vec3& v, const glm::vec3& weight) {
    glm::vec3 l;
    float attenuation = 1.0f;
    if (light.type == Light::Type::Directional) {
        l = -glm::normalize(light.direction);
    } else {
        const glm::vec3 to_light = light.position - p;
        const float dist2 = glm::dot(to_light, to_light);
        const float dist = std::sqrt(dist2);
        if (!(dist > 0.0f)) return false;
        l = to_light / dist;
        if (light.range > 0.0f) {
            if (dist >= light.range) return false;
            const float r = dist / light.range;
            const float r2 = r * r;
            attenuation = std::clamp(1.0f - r2 * r2, 0.0f, 1.0f);
        }
        attenuation /= dist2;
        if (light.type == Light::Type::Spot) {
            const float cd = glm::dot(glm::normalize(light.direction), -l);
            const float cos_outer = std::cos(light.outer_cone), cos_inner = std::cos(light.inner_cone);
            if (cd <= cos_outer) return false;
            const float s = std::clamp((cd - cos_outer) / std::max(cos_inner - cos_outer, 1e-6f), 0.0f, 1.0f);
            attenuation *= s * s;
        }
    }
    const float n_l = glm::dot(n, l);
    if (n_l <= 0.0f) return false;
    const glm::vec3 c = weight * brdf(m, n, v, l) * (light.color * light.intensity) * (attenuation * n_l);
    return max3(c) >= gl::kMinLightContribution;
}

// ---------------------------------------------------------------------------
// Small helpers on a render's statistics.

bool has_kernel(const RenderStats& st, const std::string& part) {
    for (const std::string& k : st.kernels)
        if (k.find(part) != std::string::npos) return true;
    return false;
}

std::string all_kernels(const RenderStats& st) {
    std::string s;
    for (const std::string& k : st.kernels) s += (s.empty() ? "" : ", ") + k;
    return s;
}

// The shade kernel's specialisation, "shade a=1 b=0 ..." as a map.
std::map<std::string, std::string> shade_spec(const RenderStats& st) {
    std::map<std::string, std::string> spec;
    for (const std::string& k : st.kernels) {
        if (k.rfind("shade ", 0) != 0) continue;
        std::istringstream words(k.substr(6));
        for (std::string w; words >> w;) {
            const size_t eq = w.find('=');
            if (eq != std::string::npos) spec[w.substr(0, eq)] = w.substr(eq + 1);
        }
    }
    return spec;
}

size_t all_rays(const RenderStats& st) { return st.primary_rays + st.shadow_rays + st.reflection_rays(); }

// Per pixel, the index of the captured ray of one wave (every pixel has at most one).
std::map<uint32_t, size_t> by_pixel(const CapturedWave& w) {
    std::map<uint32_t, size_t> m;
    for (size_t i = 0; i < w.pixels.size(); ++i) m[w.pixels[i]] = i;
    return m;
}

const CapturedWave* find_wave(const RenderStats& st, Kind kind, int depth) {
    for (const CapturedWave& w : st.captured)
        if (w.kind == kind && w.depth == depth) return &w;
    return nullptr;
}

bool same_bits(const glm::vec3& a, const gl::vec3& b) {
    const float bb[3] = {b.x, b.y, b.z};
    return std::memcmp(&a[0], &bb[0], sizeof(float)) == 0 && std::memcmp(&a[1], &bb[1], sizeof(float)) == 0 &&
           std::memcmp(&a[2], &bb[2], sizeof(float)) == 0;
}

// ---------------------------------------------------------------------------
// Scenes built in code.

Material rough(glm::vec3 color) {
    Material m;
    m.base_color = glm::vec4(color, 1.0f);
    m.roughness = 0.8f;
    return m;
}

Material mirror_material() {
    Material m;
    m.base_color = glm::vec4(0.9f, 0.9f, 0.9f, 1.0f);
    m.metallic = 1.0f;
    m.roughness = 0.0f;
    return m;
}

// From 4 above the origin, looking straight down (`level`: an axis-aligned
// view, whose centre row and column of rays do not move along an axis) or a
// little tilted.
Camera overhead_camera(bool level) {
    Camera cam;
    cam.eye = glm::vec3(0.0f, 4.0f, 0.0f);
    cam.forward = level ? glm::vec3(0, -1, 0) : glm::normalize(glm::vec3(0.1f, -1.0f, 0.05f));
    cam.up = glm::vec3(0.0f, 0.0f, -1.0f);
    cam.yfov = 1.0f;
    return cam;
}

// From (0, 1, 4), looking along -z and a little down.
Camera eye_level_camera() {
    Camera cam;
    cam.eye = glm::vec3(0.0f, 1.0f, 4.0f);
    cam.forward = glm::vec3(0.0f, -0.1f, -1.0f);
    cam.up = glm::vec3(0.0f, 1.0f, 0.0f);
    cam.yfov = 0.9f;
    return cam;
}

Light point_light(const glm::vec3& position, float intensity) {
    Light l;
    l.type = Light::Type::Point;
    l.position = position;
    l.intensity = intensity;
    return l;
}

// Every point of the scene (vertices, lights, camera) mapped p -> s p + t,
// light intensities times s^2 so the image stays the same.
void place(Scene& scene, float s, const glm::vec3& t) {
    for (Triangle& tri : scene.soup.triangles)
        for (glm::vec3& v : tri.v) v = v * s + t;
    for (Light& l : scene.lights) {
        l.position = l.position * s + t;
        l.intensity *= s * s;
    }
    if (scene.camera) scene.camera->eye = scene.camera->eye * s + t;
}

// A floor, a box resting on it, a mirror sphere, a tilted mirror quad behind
// them and a point light above, at scale s and offset t.
Scene self_hit_scene(float s, const glm::vec3& t) {
    Scene scene;
    scene.name = "self-hit scene";
    scene.materials = {rough({0.7f, 0.7f, 0.7f}), rough({0.8f, 0.3f, 0.2f}), mirror_material()};
    using glm::vec3;
    add_quad(scene.soup, vec3(-3, 0, -3), vec3(-3, 0, 3), vec3(3, 0, 3), vec3(3, 0, -3), 0);
    glm::mat4 box = glm::translate(glm::mat4(1.0f), vec3(-1.6f, 0.0f, -0.4f));
    box = glm::rotate(box, 0.4f, vec3(0, 1, 0));
    add_box(scene.soup, glm::scale(box, vec3(0.8f, 1.0f, 0.8f)), 1);
    add_uv_sphere(scene.soup, vec3(0.6f, 0.7f, 0.2f), 0.6f, 32, 16, 2);
    add_quad(scene.soup, vec3(-2.8f, 0.3f, -2.6f), vec3(2.8f, 0.3f, -2.6f), vec3(2.8f, 2.8f, -1.6f),
             vec3(-2.8f, 2.8f, -1.6f), 2);
    scene.lights.push_back(point_light(vec3(0.3f, 4.0f, 1.2f), 30.0f));
    Camera cam;
    cam.eye = vec3(0.8f, 2.3f, 5.5f);
    cam.forward = glm::normalize(vec3(0.0f, 0.6f, -0.5f) - cam.eye);
    const vec3 right = glm::normalize(glm::cross(cam.forward, vec3(0, 1, 0)));
    cam.up = glm::cross(right, cam.forward);
    cam.yfov = 0.9f;
    scene.camera = cam;
    place(scene, s, t);
    return scene;
}

// shadow_gap.gltf's layout in code: a 20x20 floor at y = 0, a 1x1 occluder
// `gap` above it, a point light 5 above; then scaled by s.
Scene gap_scene(float s, float gap) {
    Scene scene;
    scene.name = "gap scene";
    scene.materials = {rough({0.7f, 0.7f, 0.7f}), rough({0.8f, 0.3f, 0.2f})};
    using glm::vec3;
    add_quad(scene.soup, vec3(-10, 0, -10), vec3(-10, 0, 10), vec3(10, 0, 10), vec3(10, 0, -10), 0);
    add_quad(scene.soup, vec3(-0.5f, gap, -0.5f), vec3(-0.5f, gap, 0.5f), vec3(0.5f, gap, 0.5f), vec3(0.5f, gap, -0.5f),
             1);
    scene.lights.push_back(point_light(vec3(0, 5, 0), 25.0f));
    place(scene, s, vec3(0.0f));
    return scene;
}

// ---------------------------------------------------------------------------

class RendererTest : public test::VulkanTest<> {
protected:
    bool shade_in_trace_ = true;  // RenderOptions::shade_in_trace of render_stats()
    bool resolve_writes_pixels_ = true;  // and its resolve_writes_pixels
    ReflectionOrder reflection_order_ = ReflectionOrder::Auto;  // and its reflection_order

    RenderStats render_stats(const Scene& scene, const Backend& accel, int width = kWidth, int height = kHeight,
                             const EffectOptions& effects = {}, bool capture = false, Image* image = nullptr,
                             const Accuracy& accuracy = {}) {
        RenderOptions o;
        o.accuracy = accuracy;
        o.width = width;
        o.height = height;
        o.backend = accel;
        o.effects = effects;
        o.capture = capture;
        o.shade_in_trace = shade_in_trace_;
        o.resolve_writes_pixels = resolve_writes_pixels_;
        o.reflection_order = reflection_order_;
        RenderStats st;
        Image img = render(*ctx_, scene, o, &st);
        EXPECT_EQ(img.pixels.size(), size_t(width) * size_t(height));
        if (image) *image = std::move(img);
        return st;
    }

    // `a` and `b` are the same image, pixel for pixel, and not one colour.
    static void expect_same_varied_image(const Image& a, const Image& b) {
        ASSERT_EQ(a.pixels.size(), b.pixels.size());
        EXPECT_EQ(test::differing_pixels(a, b, 0), 0u);
        size_t varied = 0;
        for (uint32_t p : a.pixels) varied += p != a.pixels[0];
        EXPECT_GT(varied, a.pixels.size() / 10) << "the image should not be one colour";
    }

};

// 1a. No lights, no mirrors: one wave of W*H primary rays and nothing else;
// no shadow or reflection code is even compiled.
TEST_F(RendererTest, NoLightsTracesOnlyPrimaryRays) {
    const Scene scene = small_scene("no_lights.gltf");
    for (const Backend& accel : kAllAccels) {
        SCOPED_TRACE(accel.name());
        const RenderStats st = render_stats(scene, accel);
        const size_t pixels = size_t(kWidth) * kHeight;
        EXPECT_EQ(all_rays(st), pixels);
        EXPECT_EQ(st.primary_rays, pixels);
        EXPECT_EQ(st.shadow_rays, 0u);
        EXPECT_EQ(st.reflection_rays(), 0u);
        EXPECT_EQ(st.waves.size(), 1u);
        EXPECT_FALSE(st.effects.lighting);
        EXPECT_FALSE(st.effects.shadows);
        EXPECT_FALSE(st.effects.reflections);
        EXPECT_FALSE(has_kernel(st, "any-hit")) << all_kernels(st);
        EXPECT_FALSE(has_kernel(st, "resolve")) << all_kernels(st);
        if (!accel.is_embree()) {
            // The trace kernel shades the one wave: no shade kernel is even built.
            EXPECT_TRUE(has_kernel(st, "closest-hit shade_hits")) << all_kernels(st);
            EXPECT_FALSE(has_kernel(st, "shade ")) << all_kernels(st);
        } else {
            const auto spec = shade_spec(st);
            EXPECT_EQ(spec.count("shadows") ? spec.at("shadows") : "?", "0") << all_kernels(st);
            EXPECT_EQ(spec.count("reflections") ? spec.at("reflections") : "?", "0") << all_kernels(st);
        }
        std::printf("[ no_lights %s ] %zu rays; kernels: %s\n", accel.name().c_str(), all_rays(st), all_kernels(st).c_str());
    }
}

// 1a'. The one-wave render (no lights, no reflection rays) on our structures:
// the trace kernel shades its own hits (kSpecShadeHits) and no shade pass
// runs; its pixels are the shade pass's bit for bit (the same headlight
// function on the same vertices, the material from the structure's triangle
// record: step_pyramid has three materials).
TEST_F(RendererTest, OneWaveIsShadedByTheTraceKernelAsByTheShadePass) {
    for (const char* name : {"no_lights.gltf", "step_pyramid.gltf"}) {
        const Scene scene = small_scene(name);
        for (const Backend& accel : kGpuAccels) {
            SCOPED_TRACE(std::string(name) + " " + accel.name().c_str());
            Image fused, separate;
            shade_in_trace_ = true;
            const RenderStats a = render_stats(scene, accel, kWidth, kHeight, {}, false, &fused);
            shade_in_trace_ = false;
            const RenderStats b = render_stats(scene, accel, kWidth, kHeight, {}, false, &separate);
            EXPECT_TRUE(has_kernel(a, "closest-hit shade_hits")) << all_kernels(a);
            EXPECT_FALSE(has_kernel(b, "shade_hits")) << all_kernels(b);
            if (a.gpu_timed) {
                EXPECT_EQ(a.shade_ms, 0.0);  // no shade dispatch at all
                EXPECT_GT(b.shade_ms, 0.0);
            }
            EXPECT_EQ(a.primary_rays, b.primary_rays);
            expect_same_varied_image(fused, separate);
        }
    }
    shade_in_trace_ = true;
}

// The one-wave render of an image larger than one tile (the second starting
// in the middle of a row): each tile's kernel makes the rays of its own
// pixels, and the image is the wavefront render's pixel for pixel. The floor
// fills the bottom rows and the sky the top ones, so a tile tracing another
// tile's rays would show.
TEST_F(RendererTest, OneWaveImageOfSeveralTilesIsTheWavefrontRenders) {
    using glm::vec3;
    Scene scene;
    scene.name = "floor to the horizon";
    scene.materials = {rough({0.7f, 0.6f, 0.5f}), rough({0.2f, 0.4f, 0.8f})};
    add_quad(scene.soup, vec3(-100, 0, -100), vec3(-100, 0, 100), vec3(100, 0, 100), vec3(100, 0, -100), 0);
    add_box(scene.soup, glm::scale(glm::translate(glm::mat4(1.0f), vec3(0.0f, 0.5f, -2.0f)), vec3(0.8f)), 1);
    scene.camera = eye_level_camera();
    Image fused, separate;
    shade_in_trace_ = true;
    const RenderStats a = render_stats(scene, Backend{}, 2100, 2100, {}, false, &fused);
    shade_in_trace_ = false;
    render_stats(scene, Backend{}, 2100, 2100, {}, false, &separate);
    shade_in_trace_ = true;
    EXPECT_TRUE(has_kernel(a, "closest-hit shade_hits")) << all_kernels(a);
    EXPECT_EQ(a.primary_rays, size_t(2100) * 2100);
    EXPECT_GE(a.waves.size(), 2u) << "two tiles, a primary wave each";
    expect_same_varied_image(fused, separate);
    EXPECT_NE(fused.pixels.back(), fused.pixels[0]) << "the floor at the bottom, the sky at the top";
}

// 1a''. The one-wave render's fallback: rays that lavapipe cuts short (its
// loops end after 65,535 iterations per SIMD packet) are finished on the CPU,
// and then their tile is shaded by the shade pass, created for it on the way.
// test::add_loop_limit_obstacles exceeds that limit for every structure (a
// stack of coincident quads alone stopped sufficing for the speculative BVH
// walk, whose packets loop fewer times); the image must still be the
// wavefront render's, pixel for pixel.
TEST_F(RendererTest, OneWaveRaysFinishedOnTheCpuAreShadedByTheShadePass) {
    Scene scene;
    scene.name = "coincident quads and slivers";
    scene.materials = {rough({0.7f, 0.6f, 0.5f}), rough({0.2f, 0.4f, 0.8f})};
    using glm::vec3;
    add_quad(scene.soup, vec3(-3, 0, -3), vec3(-3, 0, 3), vec3(3, 0, 3), vec3(3, 0, -3), 0);
    // Twice the usual stack: at 64 x 48 from eye level few of the grid's packets cross it, and with
    // 20,000 quads their loops ended within the limit but for one ray.
    test::add_loop_limit_obstacles(scene.soup, 1, 40000);
    scene.camera = eye_level_camera();
    for (const Backend& accel : test::as_backends(test::one_per_family())) {
        SCOPED_TRACE(accel.name());
        Image fused, separate;
        shade_in_trace_ = true;
        const RenderStats a = render_stats(scene, accel, 64, 48, {}, false, &fused);
        shade_in_trace_ = false;
        const RenderStats b = render_stats(scene, accel, 64, 48, {}, false, &separate);
        shade_in_trace_ = true;
        std::printf("[ coincident quads %s ] %zu of %zu rays finished on the CPU; kernels: %s\n", accel.name().c_str(),
                    a.finished_on_cpu, a.primary_rays, all_kernels(a).c_str());
        ASSERT_GT(a.finished_on_cpu, 0u) << "the scene should exceed lavapipe's loop limit";
        EXPECT_TRUE(has_kernel(a, "closest-hit shade_hits")) << all_kernels(a);
        EXPECT_TRUE(has_kernel(a, "shade ")) << "the fallback's shade kernel: " << all_kernels(a);
        size_t differ = 0;
        for (size_t i = 0; i < fused.pixels.size(); ++i) differ += fused.pixels[i] != separate.pixels[i];
        EXPECT_EQ(differ, 0u);
    }
    // Lit, the primary rays the trace kernel made and left are made again by
    // the camera kernel, traced from the buffer and finished on the CPU: the
    // image is that of the render whose rays are captured (made by the camera
    // kernel from the start).
    scene.lights.push_back(point_light(vec3(0.5f, 3.0f, 2.0f), 20.0f));
    for (const Backend& accel : test::as_backends(test::one_per_family())) {
        SCOPED_TRACE(std::string("lit ") + accel.name().c_str());
        Image made, captured;
        const RenderStats a = render_stats(scene, accel, 64, 48, {}, false, &made);
        const RenderStats b = render_stats(scene, accel, 64, 48, {}, true, &captured);
        ASSERT_GT(a.finished_on_cpu, 0u) << "the scene should exceed lavapipe's loop limit";
        EXPECT_TRUE(has_kernel(a, "closest-hit camera-rays")) << all_kernels(a);
        if (a.gpu_timed) {
            EXPECT_GT(a.camera_ms, 0.0) << "the camera kernel made the rays left to the host";
        }
        EXPECT_EQ(a.shadow_rays, b.shadow_rays);
        ASSERT_EQ(made.pixels.size(), captured.pixels.size());
        EXPECT_EQ(test::differing_pixels(made, captured, 0), 0u);
    }
}

// 1a''''. The trace kernel makes each tile's primary rays itself (no camera
// kernel runs), shading them too in a one-wave render, and is built without
// the code for rays that do not move along an axis: of an axis-aligned view
// it leaves the centre row's and column's rays to the host, which makes the
// tile's rays with the camera kernel and traces them with the kernel that has
// that code. Tilted, nothing is left. The pixels are those of the same render
// with its rays captured (made by the camera kernel, traced from the buffer)
// either way, lit by a light or by the headlight.
TEST_F(RendererTest, TraceKernelMakesPrimaryRaysAndLeavesStillOnesToTheHost) {
    using glm::vec3;
    for (bool lit : {false, true}) {
        for (bool level : {true, false}) {
            Scene scene;
            scene.name = std::string(level ? "floor seen straight down" : "floor seen at a tilt") +
                         (lit ? ", a lamp" : ", the headlight");
            scene.materials = {rough({0.2f, 0.4f, 0.8f}), rough({0.7f, 0.6f, 0.5f})};
            add_quad(scene.soup, vec3(-3, 0, -3), vec3(-3, 0, 3), vec3(3, 0, 3), vec3(3, 0, -3), 0);
            add_box(scene.soup, glm::scale(glm::translate(glm::mat4(1.0f), vec3(0.7f, 0.0f, 0.3f)), vec3(0.8f)), 1);
            if (lit) scene.lights.push_back(point_light(vec3(-1.0f, 3.0f, 1.0f), 20.0f));
            scene.camera = overhead_camera(level);
            for (const Backend& accel : kGpuAccels) {
                SCOPED_TRACE(scene.name + " " + accel.name().c_str());
                Image made, captured;
                // 33 x 25: a pixel column and row through the image's centre.
                const RenderStats a = render_stats(scene, accel, 33, 25, {}, false, &made);
                const RenderStats b = render_stats(scene, accel, 33, 25, {}, true, &captured);
                std::printf("[ %s %s ] kernels: %s\n", scene.name.c_str(), accel.name().c_str(), all_kernels(a).c_str());
                EXPECT_TRUE(has_kernel(a, lit ? "closest-hit camera-rays" : "closest-hit shade_hits")) << all_kernels(a);
                EXPECT_FALSE(has_kernel(b, "camera-rays") || has_kernel(b, "shade_hits")) << all_kernels(b);
                // A walk with no such code to leave out (the grid's) traces them itself.
                const bool left = level && accel.structure->traits.still_ray_code;
                EXPECT_EQ(has_kernel(a, "closest-hit still-rays"), left) << all_kernels(a);
                if (!lit) {
                    EXPECT_EQ(has_kernel(a, "shade "), left) << "the fallback's shade kernel: " << all_kernels(a);
                }
                if (a.gpu_timed) {
                    EXPECT_EQ(a.camera_ms > 0.0, left) << "the camera kernel ran only for the fallback";
                }
                EXPECT_EQ(a.finished_on_cpu, 0u);
                EXPECT_EQ(a.primary_rays, size_t(33) * 25);
                EXPECT_EQ(a.primary_rays, b.primary_rays);
                EXPECT_EQ(a.shadow_rays, b.shadow_rays);
                EXPECT_EQ(a.waves.size(), b.waves.size());
                ASSERT_EQ(made.pixels.size(), captured.pixels.size());
                EXPECT_EQ(test::differing_pixels(made, captured, 0), 0u);
            }
        }
    }
}

// Rays that do not move along an axis: the BVH kernels carry the robust box
// test's code for them (kSpecStillRays) only where a wave holds one, as its
// producer says: the camera kernel of an axis-aligned view (its centre row
// and column), the shade kernel for the shadow rays of a sun shining straight
// down and the mirror rays off a level floor. Tilted, no wave holds one and
// no kernel has that code. Every captured hit stays the CPU twin's.
TEST_F(RendererTest, RaysThatDoNotMoveAlongAnAxisGetKernelsWithTheirCode) {
    using glm::vec3;
    for (bool level : {true, false}) {
        Scene scene;
        scene.name = level ? "level mirror under a sun" : "tilted mirror under a sun";
        scene.materials = {mirror_material(), rough({0.7f, 0.6f, 0.5f})};
        add_quad(scene.soup, vec3(-3, 0, -3), vec3(-3, 0, 3), vec3(3, 0, 3), vec3(3, 0, -3), 0);
        add_box(scene.soup, glm::scale(glm::translate(glm::mat4(1.0f), vec3(0.7f, 0.0f, 0.3f)), vec3(0.8f)), 1);
        Light sun;
        sun.type = Light::Type::Directional;
        sun.direction = level ? vec3(0, -1, 0) : glm::normalize(vec3(0.1f, -1.0f, 0.2f));
        sun.intensity = 3.0f;
        scene.lights.push_back(sun);
        scene.camera = overhead_camera(level);
        for (const Backend& accel : test::as_backends(test::structures_with(&StructureTraits::still_ray_code))) {
            SCOPED_TRACE(scene.name + " " + accel.name().c_str());
            // 33 x 25: a pixel column and row through the image's centre.
            const RenderStats st = render_stats(scene, accel, 33, 25, {}, true);
            std::printf("[ %s %s ] kernels: %s\n", scene.name.c_str(), accel.name().c_str(), all_kernels(st).c_str());
            EXPECT_EQ(has_kernel(st, "closest-hit still-rays"), level) << all_kernels(st);
            EXPECT_EQ(has_kernel(st, "any-hit still-rays"), level) << all_kernels(st);
            EXPECT_TRUE(has_kernel(st, "any-hit")) << all_kernels(st);
            // Level, every wave holds such rays (the mirror rays too, flagged
            // by the shade kernel): no kernel without their code is built.
            size_t without = 0;
            for (const std::string& k : st.kernels)
                without += k.size() > 4 && k.find("-hit") != std::string::npos && k.find("still-rays") == std::string::npos;
            EXPECT_EQ(without, level ? 0u : 2u) << all_kernels(st);
            const Structure structure = build_structure(scene.soup, *accel.structure);
            CpuTracer cpu(structure);  // (it keeps a reference)
            size_t still = 0, differ = 0, kinds = 0;
            for (const CapturedWave& w : st.captured) {
                const bool any = w.kind == CapturedWave::Kind::Shadow;
                const std::vector<Hit> c = cpu.trace(w.rays, any ? Query::Any : Query::Closest);
                for (size_t i = 0; i < w.rays.size(); ++i) {
                    const Ray& r = w.rays[i];
                    still += gl::still_axis(r.dir);
                    differ += any ? is_hit(c[i]) != is_hit(w.hits[i]) || c[i].triangle != w.hits[i].triangle
                                  : std::memcmp(&c[i], &w.hits[i], sizeof(Hit)) != 0;
                }
                ++kinds;
            }
            EXPECT_EQ(differ, 0u);
            EXPECT_EQ(still > 0, level) << still << " rays that do not move along an axis";
            EXPECT_GE(kinds, 3u) << "primary, shadow and reflection waves";
        }
    }
}

// 1b. Lights that are all behind every visible surface: lighting and shadows
// are on, yet no (pixel, light) pair may get a shadow ray.
TEST_F(RendererTest, LightsBehindTheSurfaceCastNoShadowRays) {
    const Scene scene = small_scene("lights_behind.gltf");
    for (const Backend& accel : kAllAccels) {
        SCOPED_TRACE(accel.name());
        const RenderStats st = render_stats(scene, accel);
        EXPECT_TRUE(st.effects.lighting);
        EXPECT_TRUE(st.effects.shadows);
        EXPECT_EQ(st.effects.lights, 3u);
        EXPECT_EQ(st.shadow_rays, 0u);
        EXPECT_EQ(st.reflection_rays(), 0u);
        // The any-hit pipeline is created on first use only.
        EXPECT_FALSE(has_kernel(st, "any-hit")) << all_kernels(st);
        std::printf("[ lights_behind %s ] %zu primary, %zu shadow rays\n", accel.name().c_str(), st.primary_rays,
                    st.shadow_rays);
    }
}

// 1c. Lit, no mirror: shadow rays (traced any-hit) and no reflection rays.
TEST_F(RendererTest, LitSceneWithoutMirrorsTracesShadowRaysOnly) {
    const Scene scene = small_scene("spot_and_point.gltf");
    for (const Backend& accel : kAllAccels) {
        SCOPED_TRACE(accel.name());
        const RenderStats st = render_stats(scene, accel);
        EXPECT_TRUE(st.effects.shadows);
        EXPECT_FALSE(st.effects.reflections);
        EXPECT_GT(st.shadow_rays, 0u);
        EXPECT_EQ(st.reflection_rays(), 0u);
        EXPECT_TRUE(has_kernel(st, "resolve")) << all_kernels(st);
        if (!accel.is_embree()) {
            EXPECT_TRUE(has_kernel(st, "any-hit")) << all_kernels(st);
        }
        EXPECT_EQ(shade_spec(st)["reflections"], "0") << all_kernels(st);
        std::printf("[ spot_and_point %s ] %zu shadow rays\n", accel.name().c_str(), st.shadow_rays);
    }
}

// 1c'. Lit, no mirror, so one wave: the resolve kernel writes the final
// pixels (RenderOptions::resolve_writes_pixels) and no finish_image pass
// runs; the image is the one the resolve-then-finish passes make, pixel for
// pixel, every pixel written. lights_behind casts no shadow ray at all: its
// chunks are resolved all the same.
TEST_F(RendererTest, ResolveWritesTheLastWavesPixels) {
    for (const char* name : {"spot_and_point.gltf", "lights_behind.gltf"}) {
        const Scene scene = small_scene(name);
        for (const Backend& accel : kAllAccels) {
            SCOPED_TRACE(std::string(name) + " " + accel.name().c_str());
            Image fused, separate;
            resolve_writes_pixels_ = true;
            const RenderStats a = render_stats(scene, accel, kWidth, kHeight, {}, false, &fused);
            resolve_writes_pixels_ = false;
            const RenderStats b = render_stats(scene, accel, kWidth, kHeight, {}, false, &separate);
            resolve_writes_pixels_ = true;
            EXPECT_TRUE(has_kernel(a, "resolve write_pixels=1")) << all_kernels(a);
            EXPECT_FALSE(has_kernel(a, "finish_image")) << all_kernels(a);
            EXPECT_TRUE(has_kernel(b, "finish_image")) << all_kernels(b);
            EXPECT_EQ(a.shadow_rays, b.shadow_rays);
            size_t unwritten = 0;
            for (uint32_t p : fused.pixels) unwritten += (p >> 24) != 255u;
            EXPECT_EQ(unwritten, 0u);
            ASSERT_EQ(fused.pixels.size(), separate.pixels.size());
            EXPECT_EQ(test::differing_pixels(fused, separate, 0), 0u);
        }
    }
}

// 1d. One flat mirror: one reflection ray per pixel that sees the mirror (with
// a path weight of at least kMinPathWeight), counted on the CPU by Embree on
// the camera's own rays; one bounce is all there can be.
TEST_F(RendererTest, OneMirrorReflectionRaysMatchMirrorPixels) {
    const Scene scene = small_scene("one_mirror.gltf");
    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), kWidth, kHeight);
    EmbreeTracer embree(scene.soup);
    const std::vector<Hit> hits = embree.trace(rays);
    size_t mirror_pixels = 0, expected = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        if (!is_hit(hits[i])) continue;
        const Material& m = scene.materials[scene.soup.material[hits[i].triangle]];
        if (!is_mirror(m)) continue;
        ++mirror_pixels;
        const glm::vec3 d = glm::normalize(direction(rays[i]));
        const glm::vec3 n = facing(geometric_normal(scene.soup.triangles[hits[i].triangle]), d);
        const ShadeMaterial sm = shade_material(m);
        expected += max3(schlick(sm.f0, sm.f90, glm::dot(n, -d))) >= gl::kMinPathWeight;
    }
    ASSERT_GT(expected, 0u) << "the camera must see the mirror";
    EXPECT_EQ(expected, mirror_pixels) << "this mirror's reflectance is far above kMinPathWeight";

    for (const Backend& accel : kAllAccels) {
        SCOPED_TRACE(accel.name());
        size_t disagree = 0;  // primary rays where Embree and this structure see different triangles
        if (!accel.is_embree()) {
            GpuTracer gpu(*ctx_, scene.soup, *accel.structure);
            const std::vector<Hit> g = gpu.trace(rays);
            for (size_t i = 0; i < rays.size(); ++i) disagree += g[i].triangle != hits[i].triangle;
        }
        const RenderStats st = render_stats(scene, accel, kWidth, kHeight, {}, true);
        // camera_rays() promises exactly the rays render() traces.
        const CapturedWave* primary = find_wave(st, Kind::Primary, 0);
        ASSERT_NE(primary, nullptr);
        ASSERT_EQ(primary->rays.size(), rays.size());
        EXPECT_EQ(std::memcmp(primary->rays.data(), rays.data(), rays.size() * sizeof(Ray)), 0);

        const size_t got = st.reflection_rays();
        const size_t diff = got > expected ? got - expected : expected - got;
        std::printf("[ one_mirror %s ] reflection rays %zu, CPU count %zu (%zu mirror pixels), "
                    "%zu primary rays where Embree and the GPU tracer disagree\n",
                    accel.name().c_str(), got, expected, mirror_pixels, disagree);
        EXPECT_LE(diff, disagree) << "got " << got << ", expected " << expected;
        EXPECT_EQ(st.effects.max_depth, 1u);
        EXPECT_EQ(st.reflection_by_depth, std::vector<size_t>{got});
        EXPECT_GT(st.shadow_rays, 0u);
    }
}

// 1e. Two facing mirrors: every allowed depth is reached, each wave no larger
// than the one before (a ray spawns at most one); off means off.
TEST_F(RendererTest, FacingMirrorsReachEveryDepth) {
    const Scene scene = small_scene("facing_mirrors.gltf");
    for (int max_depth : {3, 6}) {
        for (const Backend& accel : kAllAccels) {
            if (max_depth == 6 && !accel.is_embree() && accel.structure != &default_structure()) continue;  // time
            SCOPED_TRACE(accel.name() + " max_depth " + std::to_string(max_depth));
            EffectOptions fx;
            fx.max_depth = max_depth;
            const RenderStats st = render_stats(scene, accel, kWidth, kHeight, fx);
            EXPECT_EQ(st.effects.max_depth, uint32_t(max_depth));
            EXPECT_EQ(shade_spec(st)["max_depth"], std::to_string(max_depth)) << all_kernels(st);
            ASSERT_EQ(st.reflection_by_depth.size(), size_t(max_depth));
            std::string counts;
            for (size_t d = 0; d < st.reflection_by_depth.size(); ++d) {
                counts += ' ';
                counts += std::to_string(st.reflection_by_depth[d]);
                EXPECT_GT(st.reflection_by_depth[d], 0u) << "depth " << d + 1;
                if (d > 0) {
                    EXPECT_LE(st.reflection_by_depth[d], st.reflection_by_depth[d - 1]) << "depth " << d + 1;
                }
            }
            std::printf("[ facing_mirrors %s max_depth %d ] reflection rays by depth:%s\n", accel.name().c_str(),
                        max_depth, counts.c_str());
        }
    }
    EffectOptions off;
    off.reflections = false;
    const RenderStats st = render_stats(scene, Backend{}, kWidth, kHeight, off);
    EXPECT_FALSE(st.effects.reflections);
    EXPECT_EQ(st.reflection_rays(), 0u);
    EXPECT_TRUE(st.reflection_by_depth.empty());
    EXPECT_EQ(shade_spec(st)["reflections"], "0") << all_kernels(st);
    EXPECT_GT(st.shadow_rays, 0u);
}

// The key shaders/sort_rays.comp orders a reflection wave by, recomputed
// here from its definition in layout.h (SortParams): the direction's octant,
// then the Morton code of the origin's cell among 2^kSortCellBits per axis of
// the scene's box.
uint32_t reflection_sort_key(const Ray& r, const Aabb& box) {
    const glm::vec3 ext = glm::max(box.hi - box.lo, glm::vec3(1e-30f));
    const glm::vec3 scale = float(1u << gl::kSortCellBits) / ext;
    const glm::vec3 o = origin(r), d = direction(r);
    uint32_t key = 0;
    for (int a = 0; a < 3; ++a) {
        const float f = (o[a] - box.lo[a]) * scale[a];
        const uint32_t c = f >= 0.0f ? uint32_t(std::min(f, float((1u << gl::kSortCellBits) - 1u))) : 0u;
        for (uint32_t b = 0; b < gl::kSortCellBits; ++b) key |= ((c >> b) & 1u) << (3u * b + uint32_t(a));
    }
    const uint32_t octant = (d.x > 0.0f ? 4u : 0u) | (d.y > 0.0f ? 2u : 0u) | (d.z > 0.0f ? 1u : 0u);
    return octant << (3u * gl::kSortCellBits) | key;
}

// 1e'. Sorted reflection waves (sort_rays.comp, kSpecRayOrder): the trace
// kernel takes each wave's rays in key order, a permutation of the wave;
// every pixel's ray and hit are the same, bit for bit, and so is the image.
// The BVHs and Embree (which ignores the order) take the sorted order here
// too (auto picks it for the grid only).
TEST_F(RendererTest, SortedReflectionWavesKeepEveryRayWithItsPixel) {
    std::vector<std::pair<std::string, Scene>> scenes;
    scenes.emplace_back("facing_mirrors", small_scene("facing_mirrors.gltf"));
    scenes.emplace_back("builtin", builtin_cornell_box());
    EffectOptions fx;
    fx.max_depth = 3;
    for (const auto& [name, scene] : scenes) {
        for (const Backend& accel : kAllAccels) {
            SCOPED_TRACE(name + " " + accel.name().c_str());
            Image sorted_image, shaded_image;
            reflection_order_ = ReflectionOrder::Sorted;
            const RenderStats a = render_stats(scene, accel, kWidth, kHeight, fx, true, &sorted_image);
            reflection_order_ = ReflectionOrder::AsShaded;
            const RenderStats b = render_stats(scene, accel, kWidth, kHeight, fx, true, &shaded_image);
            reflection_order_ = ReflectionOrder::Auto;
            EXPECT_TRUE(has_kernel(a, "sort_rays")) << all_kernels(a);
            EXPECT_FALSE(has_kernel(b, "sort_rays")) << all_kernels(b);
            if (!accel.is_embree()) {
                EXPECT_TRUE(has_kernel(a, "closest-hit ordered") || has_kernel(a, "closest-hit still-rays ordered"))
                    << all_kernels(a);
                EXPECT_FALSE(has_kernel(b, "ordered")) << all_kernels(b);
            }
            if (a.gpu_timed) {
                EXPECT_GT(a.sort_ms, 0.0);
            }
            EXPECT_EQ(b.sort_ms, 0.0);
            EXPECT_EQ(sorted_image.pixels, shaded_image.pixels);
            EXPECT_EQ(a.reflection_by_depth, b.reflection_by_depth);
            EXPECT_EQ(a.shadow_rays, b.shadow_rays);
            ASSERT_GT(a.reflection_rays(), 0u);
            size_t unsorted_waves = 0;
            for (int depth = 1; depth <= int(fx.max_depth); ++depth) {
                SCOPED_TRACE("depth " + std::to_string(depth));
                const CapturedWave* ws = find_wave(a, Kind::Reflection, depth);
                const CapturedWave* wb = find_wave(b, Kind::Reflection, depth);
                ASSERT_EQ(ws == nullptr, wb == nullptr);
                if (!ws) continue;
                ASSERT_EQ(ws->rays.size(), wb->rays.size());
                EXPECT_TRUE(wb->order.empty());
                // Every pixel's ray and hit, bit for bit (the shade kernel's
                // atomics may order the two renders' waves differently).
                const std::map<uint32_t, size_t> pa = by_pixel(*ws), pb = by_pixel(*wb);
                ASSERT_EQ(pa.size(), ws->rays.size()) << "a pixel has two rays in one wave";
                size_t mismatched = 0;
                for (const auto& [pixel, i] : pa) {
                    const auto it = pb.find(pixel);
                    if (it == pb.end()) {
                        ++mismatched;
                        continue;
                    }
                    const size_t j = it->second;
                    mismatched += std::memcmp(&ws->rays[i], &wb->rays[j], sizeof(Ray)) != 0 ||
                                  std::memcmp(&ws->hits[i], &wb->hits[j], sizeof(Hit)) != 0;
                }
                EXPECT_EQ(mismatched, 0u);
                // The order: a permutation of the wave, in key order (ties in
                // any order); the shade kernel's own order is not.
                ASSERT_EQ(ws->order.size(), ws->rays.size());
                std::vector<bool> seen(ws->rays.size(), false);
                size_t repeated = 0, descents = 0, shaded_descents = 0;
                for (size_t k = 0; k < ws->order.size(); ++k) {
                    const uint32_t r = ws->order[k];
                    ASSERT_LT(r, ws->rays.size());
                    repeated += seen[r];
                    seen[r] = true;
                    if (k > 0) {
                        descents += reflection_sort_key(ws->rays[r], scene.soup.bounds()) <
                                    reflection_sort_key(ws->rays[ws->order[k - 1]], scene.soup.bounds());
                        shaded_descents += reflection_sort_key(wb->rays[k], scene.soup.bounds()) <
                                           reflection_sort_key(wb->rays[k - 1], scene.soup.bounds());
                    }
                }
                EXPECT_EQ(repeated, 0u);
                EXPECT_EQ(descents, 0u);
                unsorted_waves += shaded_descents > 0;
                std::printf("[ %s %s depth %d ] %zu reflection rays; %zu key descents as shaded\n", name.c_str(),
                            accel.name().c_str(), depth, ws->rays.size(), shaded_descents);
            }
            EXPECT_GT(unsorted_waves, 0u) << "the shade kernel's order was sorted already: this test shows nothing";
        }
    }
// Auto: the structures whose traits say so (the grid).
    RenderOptions o;
    for (const Backend& accel : kAllAccels) {
        o.backend = accel;
        EXPECT_EQ(sorts_reflections(o), !accel.is_embree() && accel.structure->traits.sorted_reflections) << accel.name();
    }
    o.reflection_order = ReflectionOrder::AsShaded;
    EXPECT_FALSE(sorts_reflections(o));
    EXPECT_EQ(parse_reflection_order("as-shaded"), ReflectionOrder::AsShaded);
    EXPECT_THROW(parse_reflection_order("Sorted"), InputError);
}

// 1f. The shadow-ray count, recomputed on the CPU from the captured primary
// hits with shading.glsl's conditions (front side, cone, range, contribution).
TEST_F(RendererTest, ShadowRayCountMatchesTheLightConditions) {
    const Scene scene = small_scene("spot_and_point.gltf");
    ASSERT_EQ(scene.lights.size(), 3u);
    const RenderStats st = render_stats(scene, Backend{}, kWidth, kHeight, {}, true);
    const CapturedWave* primary = find_wave(st, Kind::Primary, 0);
    ASSERT_NE(primary, nullptr);
    std::vector<int> expected_at(size_t(kWidth) * kHeight, 0), got_at(expected_at.size(), 0);
    size_t expected = 0;
    std::vector<size_t> per_light(scene.lights.size(), 0);
    for (size_t i = 0; i < primary->rays.size(); ++i) {
        const Hit& h = primary->hits[i];
        if (!is_hit(h)) continue;
        const Triangle& t = scene.soup.triangles[h.triangle];
        const glm::vec3 d = glm::normalize(direction(primary->rays[i]));
        const glm::vec3 n = facing(geometric_normal(t), d);
        const glm::vec3 p = hit_point(t.v[0], t.v[1], t.v[2], h.u, h.v);
        const ShadeMaterial m = shade_material(scene.materials[scene.soup.material[h.triangle]]);
        for (size_t k = 0; k < scene.lights.size(); ++k) {
            if (!light_contributes(scene.lights[k], m, p, n, -d, glm::vec3(1.0f))) continue;
            ++expected;
            ++per_light[k];
            ++expected_at[primary->pixels[i]];
        }
    }
    size_t got = 0;
    for (const CapturedWave& w : st.captured) {
        if (w.kind != Kind::Shadow || w.depth != 0) continue;
        got += w.rays.size();
        for (uint32_t p : w.pixels) ++got_at[p];
    }
    size_t pixels_differ = 0;
    for (size_t i = 0; i < got_at.size(); ++i) pixels_differ += got_at[i] != expected_at[i];
    const size_t diff = got > expected ? got - expected : expected - got;
    std::printf("[ spot_and_point shadow rays ] render %zu (stats %zu), CPU %zu (per light %zu %zu %zu), "
                "difference %zu, pixels whose count differs %zu\n",
                got, st.shadow_rays, expected, per_light[0], per_light[1], per_light[2], diff, pixels_differ);
    EXPECT_EQ(got, st.shadow_rays);
    for (size_t k = 0; k < per_light.size(); ++k) EXPECT_GT(per_light[k], 0u) << "light " << k << " lights nothing";
    EXPECT_LE(double(diff), 1e-3 * double(expected));
}

// 2a. The built-in scene: our SAH BVH and Embree give the same image.
TEST_F(RendererTest, DefaultSceneImageMatchesEmbree) {
    const Scene scene = builtin_cornell_box();
    Image ours, embree;
    const RenderStats a = render_stats(scene, Backend{}, 800, 600, {}, false, &ours);
    const RenderStats b = render_stats(scene, Backend::embree(), 800, 600, {}, false, &embree);
    const size_t differ = test::differing_pixels(ours, embree, 1);
    std::printf("[ builtin 800x600 ] %zu of %zu pixels differ by more than 1; rays sah %zu/%zu/%zu, "
                "embree %zu/%zu/%zu (primary/shadow/reflection)\n",
                differ, ours.pixels.size(), a.primary_rays, a.shadow_rays, a.reflection_rays(), b.primary_rays,
                b.shadow_rays, b.reflection_rays());
    EXPECT_LT(differ * 1000, ours.pixels.size());
    EXPECT_GT(a.shadow_rays, 0u);
    EXPECT_GT(a.reflection_rays(), 0u);
}

// 2b. The same on a real model with smooth materials.
TEST_F(RendererTest, SharedModelImageMatchesEmbree) {
    const std::filesystem::path file = test::shared_scenes() / "toy_car.glb";
    if (!std::filesystem::exists(file)) GTEST_SKIP() << file << " is absent (shared scenes not installed)";
    const Scene scene = load_gltf(file);
    Image ours, embree;
    const RenderStats a = render_stats(scene, Backend{}, 400, 300, {}, false, &ours);
    const RenderStats b = render_stats(scene, Backend::embree(), 400, 300, {}, false, &embree);
    const size_t differ = test::differing_pixels(ours, embree, 1);
    std::printf("[ toy_car 400x300 ] %zu of %zu pixels differ by more than 1; rays sah %zu/%zu/%zu, "
                "embree %zu/%zu/%zu (primary/shadow/reflection)\n",
                differ, ours.pixels.size(), a.primary_rays, a.shadow_rays, a.reflection_rays(), b.primary_rays,
                b.shadow_rays, b.reflection_rays());
    EXPECT_LT(differ * 1000, ours.pixels.size());
    EXPECT_GT(a.reflection_rays(), 0u) << "toy_car should have mirrors";
}

// 2c. A real model without lights or mirrors (one wave, shaded in the trace
// kernel on our structures, by the shade pass on Embree's hits).
TEST_F(RendererTest, SharedModelOneWaveImageMatchesEmbree) {
    const std::filesystem::path file = test::shared_scenes() / "stanford_bunny.glb";
    if (!std::filesystem::exists(file)) GTEST_SKIP() << file << " is absent (shared scenes not installed)";
    const Scene scene = load_gltf(file);
    Image embree;
    const RenderStats e = render_stats(scene, Backend::embree(), 400, 300, {}, false, &embree);
    ASSERT_EQ(e.waves.size(), 1u) << "the bunny should have no lights and no mirrors";
    for (const Backend& accel : kGpuAccels) {
        SCOPED_TRACE(accel.name());
        Image ours;
        const RenderStats a = render_stats(scene, accel, 400, 300, {}, false, &ours);
        EXPECT_TRUE(has_kernel(a, "shade_hits")) << all_kernels(a);
        const size_t differ = test::differing_pixels(ours, embree, 1);
        std::printf("[ stanford_bunny 400x300 one wave, %s ] %zu of %zu pixels differ from Embree's by more than 1\n",
                    accel.name().c_str(), differ, ours.pixels.size());
        EXPECT_LT(differ * 1000, ours.pixels.size());
    }
}

// 3. No secondary ray's closest hit is the triangle it leaves, at any scale or
// far from the origin, for every structure (and Embree) on the render's own rays.
TEST_F(RendererTest, SecondaryRaysNeverHitTheirOwnTriangle) {
    struct Case {
        float scale;
        glm::vec3 offset;
    };
    const Case cases[] = {{1e-3f, glm::vec3(0.0f)}, {1.0f, glm::vec3(0.0f)}, {1e3f, glm::vec3(0.0f)},
                          {1e5f, glm::vec3(0.0f)},  {1.0f, glm::vec3(1e4f, -2e4f, 3e4f)}};
    for (const Case& c : cases) {
        const Scene scene = self_hit_scene(c.scale, c.offset);
        EmbreeTracer embree(scene.soup);
        for (const Backend& accel : kGpuAccels) {
            char what[160];
            std::snprintf(what, sizeof what, "scale %g offset (%g, %g, %g) %s", c.scale, c.offset.x, c.offset.y,
                          c.offset.z, accel.name().c_str());
            SCOPED_TRACE(what);
            const RenderStats st = render_stats(scene, accel, kWidth, kHeight, {}, true);
            std::vector<Ray> rays;
            std::vector<uint32_t> parents;
            std::vector<Kind> kinds;
            size_t shadow = 0, reflection = 0;
            for (const CapturedWave& w : st.captured) {
                if (w.kind == Kind::Primary) continue;
                (w.kind == Kind::Shadow ? shadow : reflection) += w.rays.size();
                rays.insert(rays.end(), w.rays.begin(), w.rays.end());
                parents.insert(parents.end(), w.parents.begin(), w.parents.end());
                kinds.insert(kinds.end(), w.rays.size(), w.kind);
            }
            EXPECT_GT(shadow, 0u);
            EXPECT_GT(reflection, 0u);
            GpuTracer gpu(*ctx_, scene.soup, *accel.structure);
            const std::vector<Hit> e = embree.trace(rays), g = gpu.trace(rays);
            size_t self_embree = 0, self_gpu = 0, self_gpu_shadow = 0, no_parent = 0;
            std::string first;
            for (size_t i = 0; i < rays.size(); ++i) {
                no_parent += parents[i] >= scene.soup.size();
                self_embree += e[i].triangle == parents[i];
                if (g[i].triangle != parents[i]) continue;
                ++self_gpu;
                self_gpu_shadow += kinds[i] == Kind::Shadow;
                if (first.empty()) {
                    char s[256];
                    std::snprintf(s, sizeof s, "first: %s ray from (%.9g %.9g %.9g) hits its triangle %u at t %g",
                                  kind_name(kinds[i]), rays[i].origin.x, rays[i].origin.y, rays[i].origin.z,
                                  parents[i], g[i].t);
                    first = s;
                }
            }
            std::printf("[ self-hits, %s ] %zu shadow + %zu reflection rays: %zu self-hits (Embree), %zu (%s, %zu of "
                        "them shadow rays)\n",
                        what, shadow, reflection, self_embree, self_gpu, accel.name().c_str(), self_gpu_shadow);
            EXPECT_EQ(no_parent, 0u) << "every secondary ray leaves a triangle";
            EXPECT_EQ(self_embree, 0u);
            EXPECT_EQ(self_gpu, 0u) << first;
        }
    }
}

// Shadow rays from floor points (y = 0, normal +y) towards `light`, as the
// shade kernel writes them: from offset_ray(p, n, the scene's size), t in [0, 1).
std::vector<Ray> floor_shadow_rays(const std::vector<glm::vec2>& xz, const glm::vec3& light, float scale) {
    std::vector<Ray> rays;
    for (const glm::vec2& q : xz) {
        const glm::vec3 o = offset_ray(glm::vec3(q.x, 0.0f, q.y), glm::vec3(0.0f, 1.0f, 0.0f), scale);
        rays.push_back(make_ray(o, light - o, 0.0f, 1.0f));
    }
    return rays;
}

// 4. Floor points under an occluder just above the floor are in shadow (the
// origin offset stays below the gap), points well outside its shadow are lit,
// for every structure and for Embree, at several gaps and scales. The floor
// is 20 occluder sizes wide, so the gaps are 5e-4 and 5e-5 of the scene's
// size: above the offset's floor of 2^-16 (1.5e-5) of it near zero
// (ray_offset.glsl). A gap of 1e-4 occluder sizes (5e-6 of the scene) leaks,
// at every scale alike: the limit of the offset method, recorded in the notes.
TEST_F(RendererTest, ShadowUnderACloseOccluder) {
    struct Case {
        std::string name;
        Scene scene;
        float s;
    };
    std::vector<Case> cases;
    cases.push_back({"shadow_gap.gltf", small_scene("shadow_gap.gltf"), 1.0f});
    for (float s : {1.0f, 1e-3f, 1e5f})
        for (float gap : {1e-2f, 1e-3f}) {
            char name[80];
            std::snprintf(name, sizeof name, "scale %g gap %g (of the occluder's size)", s, gap);
            cases.push_back({name, gap_scene(s, gap), s});
        }
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        ASSERT_EQ(c.scene.lights.size(), 1u);
        const glm::vec3 light = c.scene.lights[0].position;
        const float scale = ray_offset_scale(c.scene.soup.bounds().extent());
        std::vector<glm::vec2> under, outside;
        for (int i = 0; i <= 10; ++i)
            for (int j = 0; j <= 10; ++j) under.push_back(c.s * glm::vec2(-0.45f + 0.09f * i, -0.45f + 0.09f * j));
        for (int i = 0; i <= 12; ++i)
            for (int j = 0; j <= 12; ++j) {
                const glm::vec2 q(-9.0f + 1.5f * i, -9.0f + 1.5f * j);
                if (std::max(std::fabs(q.x), std::fabs(q.y)) >= 1.0f) outside.push_back(c.s * q);
            }
        const std::vector<Ray> in_shadow = floor_shadow_rays(under, light, scale),
                               lit = floor_shadow_rays(outside, light, scale);
        auto check = [&](const char* tracer, const std::vector<Hit>& a, const std::vector<Hit>& b) {
            size_t leaks = 0, false_shadow = 0;
            std::string occluder;  // what the first wrongly occluded ray hit (Embree's record names nothing)
            for (const Hit& h : a) leaks += !is_hit(h);
            for (size_t i = 0; i < b.size(); ++i) {
                if (!is_hit(b[i])) continue;
                if (false_shadow++ == 0)
                    occluder = "first: ray from (" + std::to_string(lit[i].origin.x) + ", " +
                               std::to_string(lit[i].origin.y) + ", " + std::to_string(lit[i].origin.z) +
                               ") occluded by triangle " + std::to_string(b[i].triangle) + " at t " +
                               std::to_string(b[i].t) + " (triangles 0, 1: the floor it leaves)";
            }
            std::printf("[ %s, %s ] %zu of %zu shadowed rays reach the light, %zu of %zu lit rays occluded\n",
                        c.name.c_str(), tracer, leaks, a.size(), false_shadow, b.size());
            EXPECT_EQ(leaks, 0u) << tracer << ": first origin y " << in_shadow[0].origin.y << ", occluder y "
                                 << c.scene.soup.triangles[2].v[0].y;
            EXPECT_EQ(false_shadow, 0u) << tracer << ": " << occluder;
        };
        EmbreeTracer embree(c.scene.soup);
        check("embree", embree.trace(in_shadow, Query::Any), embree.trace(lit, Query::Any));
        for (const Backend& accel : kGpuAccels) {
            GpuTracer gpu(*ctx_, c.scene.soup, *accel.structure);
            check(accel.name().c_str(), gpu.trace(in_shadow, Query::Any), gpu.trace(lit, Query::Any));
        }
    }
}

// 5. The CPU twin of the origin offset (ray_offset.h) is the GLSL's bit for
// bit: every secondary ray's origin recomputed from its parent's hit, in
// both origin methods (Wachter-Binder: t from 0; fixed epsilon: the hit point
// itself, t from epsilon / |dir|, a point light's shadow ray ending as much
// before it; length() is not exactly rounded in GLSL, so those within 4 ulp).
TEST_F(RendererTest, SecondaryOriginsMatchTheCpuTwinBitForBit) {
    Scene one_mirror = small_scene("one_mirror.gltf");
    Scene builtin = builtin_cornell_box();
    Accuracy epsilon = Accuracy::robust();
    epsilon.origin = OriginMethod::Epsilon;
    epsilon.epsilon = 1e-3f;
    for (const Accuracy& accuracy : {Accuracy::robust(), epsilon})
    for (const Scene* scene : {&one_mirror, &builtin}) {
        SCOPED_TRACE(scene->name + " " + accuracy.name());
        const RenderStats st = render_stats(*scene, Backend{}, 320, 240, {}, true, nullptr, accuracy);
        const float scale = ray_offset_scale(scene->soup.bounds().extent());
        // The origin a ray spawned by wave ray `i` of `w` must have.
        auto expected_origin = [&](const CapturedWave& w, size_t i) {
            const Hit& h = w.hits[i];
            const Triangle& t = scene->soup.triangles[h.triangle];
            const glm::vec3 n = facing(geometric_normal(t), direction(w.rays[i]));
            return spawn_origin(hit_point(t.v[0], t.v[1], t.v[2], h.u, h.v), n, scale, accuracy);
        };
        size_t bad_interval = 0;
        auto near = [](float a, float b) { return std::fabs(a - b) <= 4.0f * std::numeric_limits<float>::epsilon() * std::fabs(b); };
        size_t compared[2][2] = {}, mismatched[2][2] = {};  // [shadow, reflection][depth 0, deeper]
        std::string first;
        for (const CapturedWave& w : st.captured) {
            if (w.kind == Kind::Primary) continue;
            // The parent wave: the same depth for shadow rays, the one before for reflections.
            const int parent_depth = w.kind == Kind::Shadow ? w.depth : w.depth - 1;
            const CapturedWave* parent =
                find_wave(st, parent_depth == 0 ? Kind::Primary : Kind::Reflection, parent_depth);
            ASSERT_NE(parent, nullptr);
            const std::map<uint32_t, size_t> at = by_pixel(*parent);
            const int k = w.kind == Kind::Shadow ? 0 : 1, deep = parent_depth > 0;
            for (size_t j = 0; j < w.rays.size(); ++j) {
                const auto it = at.find(w.pixels[j]);
                ASSERT_NE(it, at.end()) << "no parent ray at pixel " << w.pixels[j];
                ASSERT_EQ(parent->hits[it->second].triangle, w.parents[j]);
                const glm::vec3 o = expected_origin(*parent, it->second);
                const float tmin = spawn_tmin(direction(w.rays[j]), accuracy);
                bad_interval += accuracy.origin == OriginMethod::Offset ? w.rays[j].tmin != 0.0f : !near(w.rays[j].tmin, tmin);
                if (w.kind == Kind::Shadow && w.rays[j].tmax <= 1.0f)  // to a point light: ends epsilon before it
                    bad_interval += !near(w.rays[j].tmax, 1.0f - tmin);
                ++compared[k][deep];
                if (!same_bits(o, w.rays[j].origin)) {
                    ++mismatched[k][deep];
                    if (first.empty()) {
                        char s[256];
                        std::snprintf(s, sizeof s, "%s ray at pixel %u: GPU (%.9g %.9g %.9g), CPU (%.9g %.9g %.9g)",
                                      kind_name(w.kind), w.pixels[j], w.rays[j].origin.x, w.rays[j].origin.y,
                                      w.rays[j].origin.z, o.x, o.y, o.z);
                        first = s;
                    }
                }
            }
        }
        std::printf("[ origins, %s ] compared: shadow %zu at depth 0 + %zu deeper, reflection %zu at depth 1 + %zu "
                    "deeper; mismatched %zu + %zu, %zu + %zu\n",
                    scene->name.c_str(), compared[0][0], compared[0][1], compared[1][0], compared[1][1],
                    mismatched[0][0], mismatched[0][1], mismatched[1][0], mismatched[1][1]);
        EXPECT_GT(compared[0][0], 0u);
        EXPECT_GT(compared[1][0], 0u);
        EXPECT_EQ(mismatched[0][0] + mismatched[0][1] + mismatched[1][0] + mismatched[1][1], 0u) << first;
        EXPECT_EQ(bad_interval, 0u);
    }
}

// 6. Progress goes from 0 to exactly 1 and never backwards, with one wave or
// several.
TEST_F(RendererTest, ProgressIsMonotonicAndEndsAtOne) {
    struct Case {
        const char* file;
        int max_depth;
    };
    for (const Case c : {Case{"no_lights.gltf", 5}, Case{"facing_mirrors.gltf", 4}, Case{"one_mirror.gltf", 5}}) {
        SCOPED_TRACE(c.file);
        const Scene scene = small_scene(c.file);
        std::vector<double> seen;
        RenderOptions o;
        o.width = kWidth;
        o.height = kHeight;
        o.effects.max_depth = c.max_depth;
        o.progress = [&](double f) { seen.push_back(f); };
        RenderStats st;
        render(*ctx_, scene, o, &st);
        std::string list;
        for (double f : seen) {
            list += ' ';
            list += std::to_string(f);
        }
        std::printf("[ progress %s ] %zu waves, reports:%s\n", c.file, st.waves.size(), list.c_str());
        ASSERT_FALSE(seen.empty());
        for (size_t i = 0; i < seen.size(); ++i) {
            EXPECT_GE(seen[i], 0.0) << list;
            EXPECT_LE(seen[i], 1.0) << list;
            if (i > 0) {
                EXPECT_GE(seen[i], seen[i - 1]) << list;
            }
        }
        EXPECT_EQ(seen.back(), 1.0) << list;
    }
}

}  // namespace
}  // namespace canopy
