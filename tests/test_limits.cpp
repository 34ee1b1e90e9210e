// Device limits: buffers beyond maxStorageBufferRange (read as texels, or by
// device address beyond their limit), a 3-million-triangle scene rendered and traced on
// the device like Embree, and scenes or buffers larger than the device allows
// failing with a message that names the limit. Under the validation layer.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#include <sys/resource.h>

#include <glm/glm.hpp>

#include "gpu/buffer.h"
#include "gpu/embedded_shaders.h"
#include "gpu/pipeline.h"
#include "render/renderer.h"
#include "scene/generators.h"
#include "scene/scene.h"
#include "test_support.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"

namespace canopy {
namespace {

class Limits : public test::VulkanTest<> {
protected:
};

// `call` throws GpuError whose message contains every one of `needles`.
template <class F>
void expect_gpu_error(F call, std::initializer_list<std::string> needles) {
    try {
        call();
        ADD_FAILURE() << "no error";
    } catch (const gpu::GpuError& e) {
        const std::string msg = e.what();
        for (const std::string& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << msg << "\nlacks: " << n;
        EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
}

// A terrain seen from above, whole, with a low light so that hills shadow
// each other (shadow rays, any-hit, through the same big buffers).
Scene terrain_scene(int n) {
    Scene s;
    s.name = "terrain " + std::to_string(n);
    add_terrain(s.soup, n, 0);
    s.materials.push_back(Material{});
    Light l;
    l.position = glm::vec3(-1.0f, 0.35f, 0.5f);
    l.intensity = 2.0f;
    s.lights.push_back(l);
    Camera c;
    c.eye = glm::vec3(0.5f, 1.8f, 0.5f);
    c.forward = glm::vec3(0.0f, -1.0f, 0.0f);
    c.up = glm::vec3(0.0f, 0.0f, -1.0f);
    c.yfov = 0.62f;
    s.camera = c;
    return s;
}

double peak_rss_mib() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / 1024.0;
}

TEST_F(Limits, BuffersBeyondEachLimitFailNamingIt) {
    const VkDeviceSize range = ctx_->properties().limits.maxStorageBufferRange;
    expect_gpu_error([&] { gpu::Buffer b(*ctx_, range + 1, "a test buffer"); },
                     {"a test buffer", "maxStorageBufferRange", std::to_string(range)});
    // By address, the same size is fine where the allocation limits allow it.
    if (range + 1 <= ctx_->max_allocation_bytes() && range + 1 <= ctx_->max_buffer_bytes() &&
        range + 1 <= ctx_->device_memory_bytes() / 2) {
        gpu::Buffer b(*ctx_, range + 1, "a big buffer", gpu::Buffer::Access::Address);
        EXPECT_NE(b.address(), 0u);
    }
    // As texels (the trace kernels' scene buffers and rays): past the storage
    // range where the texel limit allows it, never past that limit.
    if (ctx_->texels_hold(range + 1) && range + 1 <= ctx_->max_allocation_bytes() &&
        range + 1 <= ctx_->max_buffer_bytes() && range + 1 <= ctx_->device_memory_bytes() / 2) {
        gpu::Buffer b(*ctx_, range + 1, "a big texel buffer", gpu::Buffer::Access::Texels);
        EXPECT_NE(b.texel_view(), VkBufferView(VK_NULL_HANDLE));
        EXPECT_EQ(b.size() % gpu::Buffer::kTexelBytes, 0u) << "whole texels";
    }
    const VkDeviceSize texels = VkDeviceSize(ctx_->properties().limits.maxTexelBufferElements) * gpu::Buffer::kTexelBytes;
    EXPECT_FALSE(ctx_->texels_hold(texels + 1));
    expect_gpu_error([&] { gpu::Buffer b(*ctx_, texels + 1, "a texel buffer", gpu::Buffer::Access::Texels); },
                     {"a texel buffer", "maxTexelBufferElements", std::to_string(texels)});
    const bool allocation_first = ctx_->max_allocation_bytes() <= ctx_->max_buffer_bytes();
    const VkDeviceSize limit = std::min(ctx_->max_allocation_bytes(), ctx_->max_buffer_bytes());
    expect_gpu_error([&] { gpu::Buffer b(*ctx_, limit + 1, "a huge buffer", gpu::Buffer::Access::Address); },
                     {"a huge buffer", allocation_first ? "maxMemoryAllocationSize" : "maxBufferSize"});
}

// A pipeline's texel binding takes only a buffer made as texels: anything else
// fails with a message rather than a descriptor the validation layer rejects.
TEST_F(Limits, TexelBindingsRefuseStorageBuffers) {
    // The default structure's kernel, whose structure buffer is a texel binding (the BVH's nodes).
    gpu::ComputePipeline kernel(*ctx_, shaders::find("trace_" + default_structure().family), gl::kTraceBindingCount, sizeof(gl::TraceParams), {},
                                1u << gl::kTraceBindingRays | 1u << gl::kTraceBindingNodes |
                                    1u << gl::kTraceBindingTriangles | 1u << gl::kTraceBindingMaterials |
                                    1u << gl::kTraceBindingOrder);
    gpu::Buffer storage(*ctx_, 64, "a storage buffer"), texels(*ctx_, 64, "a texel buffer", gpu::Buffer::Access::Texels);
    EXPECT_EQ(storage.texel_view(), VkBufferView(VK_NULL_HANDLE));
    expect_gpu_error([&] { kernel.bind(gl::kTraceBindingNodes, storage); }, {"texel binding", "Access::Texels"});
    kernel.bind(gl::kTraceBindingNodes, texels);
    kernel.bind(gl::kTraceBindingHits, storage);
    EXPECT_EQ(ctx_->validation_messages(), 0u) << (ctx_->messages().empty() ? "" : ctx_->messages()[0]);
}

// Two buffers of just over half the device's memory: the second does not fit
// beside the first, and says so (it would otherwise fail wherever the driver
// gives out, or not at all on lavapipe, whose heap is host memory).
TEST_F(Limits, BuffersBeyondTheDeviceMemoryFailNamingIt) {
    const VkDeviceSize heap = ctx_->device_memory_bytes();
    const VkDeviceSize half = heap / 2 + 65536;
    if (heap > (VkDeviceSize(8) << 30) || half > ctx_->max_allocation_bytes() || half > ctx_->max_buffer_bytes())
        GTEST_SKIP() << "device memory " << heap << " bytes: too large for this test to fill";
    gpu::Buffer first(*ctx_, half, "the first half", gpu::Buffer::Access::Address);
    expect_gpu_error([&] { gpu::Buffer b(*ctx_, half, "the second half", gpu::Buffer::Access::Address); },
                     {"the second half", "does not fit in the device's memory", "already in use"});
    // Freed memory is counted back: once the first is gone the second fits.
    { gpu::Buffer moved = std::move(first); }
    gpu::Buffer second(*ctx_, half, "the second half", gpu::Buffer::Access::Address);
}

// A scene whose triangles alone need more than the device's memory fails
// before its structure is built, with the sizes in the message.
TEST_F(Limits, SceneLargerThanTheDeviceFailsBeforeTheBuild) {
    const VkDeviceSize heap = ctx_->device_memory_bytes();
    const size_t per_triangle = sizeof(gl::GpuTriangle) + sizeof(gl::GpuShadeTriangle);
    const size_t needed = size_t(heap / per_triangle) + 1;
    if (needed > size_t(40) << 20)
        GTEST_SKIP() << "device memory " << heap << " bytes: a scene that exceeds it is too large for this test";
    const int n = int(std::ceil(std::sqrt(double(needed) / 2.0)));
    Scene scene = terrain_scene(n);
    ASSERT_GE(scene.soup.size(), needed);
    RenderOptions o;
    o.width = 64;
    o.height = 48;
    const auto start = std::chrono::steady_clock::now();
    expect_gpu_error([&] { render(*ctx_, scene, o); },
                     {"the scene's " + std::to_string(scene.soup.size()) + " triangles", "more than the",
                      "the scene is too large for this device"});
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("[ %zu triangles ] refused in %.2f s (device memory %.0f MiB)\n", scene.soup.size(), s,
                double(heap) / 1048576.0);
}

// The pre-build check counts the structure's own buffer beside the triangles:
// on a device (capped) just too small for both, each structure is refused
// before its build, the message naming the structure and its estimate, and
// one byte more lets it through. The estimate is a lower bound: the built
// structure's buffer is at least that large.
TEST_F(Limits, StructureBeyondTheDeviceIsRefusedBeforeItsBuild) {
    Scene scene = terrain_scene(120);
    const Params params;
    for (const StructureType* listed : structures()) {
        const StructureType& type = *listed;
        ASSERT_TRUE(type.gpu_bytes) << type.name << " has no estimate of its buffer";
        const uint64_t own = type.gpu_bytes(scene.soup, params);
        const Structure built = build_structure(scene.soup, type, params);
        EXPECT_GE(built.gpu.data.size(), own) << type.name << ": the estimate is not a lower bound";
        EXPECT_GT(own, 0u) << type.name;
        const VkDeviceSize triangles = scene.soup.size() * (sizeof(gl::GpuTriangle) + sizeof(gl::GpuShadeTriangle));
        ctx_->cap_device_memory(triangles + own - 1);
        expect_gpu_error([&] { check_scene_fits(*ctx_, scene.soup, &type, params, true); },
                         {"the scene's " + std::to_string(scene.soup.size()) + " triangles",
                          "its " + type.name + " structure (at least", "the scene is too large for this device"});
        RenderOptions o;
        o.width = 32;
        o.height = 24;
        o.backend.structure = &type;
        expect_gpu_error([&] { render(*ctx_, scene, o); }, {"its " + type.name + " structure"});
        ctx_->cap_device_memory(triangles + own);
        EXPECT_NO_THROW(check_scene_fits(*ctx_, scene.soup, &type, params, true)) << type.name;
        // Embree traces: only the shading triangles count.
        ctx_->cap_device_memory(scene.soup.size() * sizeof(gl::GpuShadeTriangle));
        EXPECT_NO_THROW(check_scene_fits(*ctx_, scene.soup, nullptr, params, true));
        ctx_->cap_device_memory(0);
    }
}

// 3 million triangles: the triangle buffer (144 MB) and the shading buffer
// (192 MB) exceed lavapipe's 128 MiB storage-buffer range; the trace and
// shade kernels read them as texel buffers (up to 2^27 16-byte texels on
// lavapipe: 2 GiB), past the 128 MiB a storage descriptor would reach, or by
// address where a device's texel limit is lower. The image must match
// Embree's, and the GPU's hits Embree's ray by ray, for each structure.
TEST_F(Limits, ThreeMillionTrianglesRenderAndTraceLikeEmbree) {
    const Scene scene = terrain_scene(1225);
    ASSERT_GE(scene.soup.size(), 3000000u);
    const VkDeviceSize range = ctx_->properties().limits.maxStorageBufferRange;
    const VkDeviceSize triangle_bytes = scene.soup.size() * sizeof(gl::GpuTriangle);
    const bool beyond = triangle_bytes > range;
    if (!beyond) std::printf("note: this device's maxStorageBufferRange holds the whole scene\n");
    // Whether the trace and shade kernels' triangles fit texel buffers (they do on lavapipe).
    const bool texels = ctx_->texels_hold(triangle_bytes);
    const bool shade_texels = ctx_->texels_hold(scene.soup.size() * sizeof(gl::GpuShadeTriangle));

    RenderOptions o;
    o.width = 256;
    o.height = 192;
    RenderStats ours_st, embree_st;
    const Image ours = render(*ctx_, scene, o, &ours_st);
    o.backend = Backend::embree();
    const Image embree = render(*ctx_, scene, o, &embree_st);
    std::string kernels;
    for (const std::string& k : ours_st.kernels) kernels += k + "; ";
    EXPECT_EQ(kernels.find("shade_by_address") == std::string::npos, shade_texels) << kernels;
    EXPECT_EQ(kernels.find("trace_bvh_by_address") == std::string::npos, texels) << kernels;
    EXPECT_GT(ours_st.shadow_rays, o.width * o.height / 4u);
    const size_t differ = test::differing_pixels(ours, embree, 1);
    std::printf("[ 3M terrain %dx%d ] %zu of %zu pixels differ by more than 1/255; kernels: %s\n", o.width, o.height,
                differ, ours.pixels.size(), kernels.c_str());
    EXPECT_LT(double(differ), 0.001 * double(ours.pixels.size()));

    const std::vector<Ray> rays = camera_rays(*ctx_, render_camera(scene), 320, 240);
    EmbreeTracer embree_tracer(scene.soup);
    const std::vector<Hit> reference = embree_tracer.trace(rays);
    // The comparison must reach the far end of the buffers: triangles whose
    // shading record (in id order) lies beyond the storage-buffer range.
    size_t beyond_range = 0;
    for (const Hit& h : reference) beyond_range += is_hit(h) && h.triangle >= range / sizeof(gl::GpuShadeTriangle);
    std::printf("[ 3M terrain ] %zu of %zu camera rays hit a triangle whose shading record lies past %llu bytes\n",
                beyond_range, rays.size(), (unsigned long long)range);
    EXPECT_GT(beyond_range, rays.size() / 20);
    for (const StructureType* type : test::one_per_family()) {
        const char* a = type->name.c_str();
        GpuTracer gpu(*ctx_, scene.soup, *type);
        // By address only where a descriptor cannot hold a buffer: the triangles
        // a texel buffer, the structure's data a texel or a storage buffer.
        const GpuView& view = gpu.structure().gpu;
        const bool data_beyond = view.texels ? !ctx_->texels_hold(view.data.size()) : ctx_->by_address(view.data.size());
        EXPECT_EQ(gpu.by_address(), !texels || data_beyond) << a;
        const std::vector<Hit> hits = gpu.trace(rays);
        const test::Agreement agree = test::compare_hits(rays, reference, hits, 1e-5);
        std::printf("[ 3M terrain, %s ] GPU vs Embree: %s\n", a, agree.summary().c_str());
        EXPECT_GE(agree.hit_miss_agreement(), 0.9999) << a;
        EXPECT_EQ(agree.id_differ_not_tie, 0u) << a;
        EXPECT_EQ(agree.t_differ, 0u) << a;
        EXPECT_GT(agree.hits, rays.size() / 2) << a;
    }
    std::printf("[ 3M terrain ] peak resident memory of this test process: %.0f MiB\n", peak_rss_mib());
}

// The by-address kernels compute exactly what the descriptor kernels do.
TEST_F(Limits, ByAddressRenderEqualsDescriptorRender) {
    gpu::Context forced(gpu::ContextOptions{-1, true, true});
    const Scene scene = builtin_cornell_box();
    RenderOptions o;
    o.width = 200;
    o.height = 150;
    for (const StructureType* type : test::one_per_family()) {
        const char* a = type->name.c_str();
        o.backend = Backend{type};
        RenderStats plain_st, forced_st;
        const Image plain = render(*ctx_, scene, o, &plain_st);
        const Image by_address = render(forced, scene, o, &forced_st);
        EXPECT_EQ(test::differing_pixels(plain, by_address, 0), 0u) << a;
        EXPECT_EQ(plain_st.shadow_rays, forced_st.shadow_rays);
        EXPECT_EQ(plain_st.reflection_rays(), forced_st.reflection_rays());
        std::string kernels;
        for (const std::string& k : forced_st.kernels) kernels += k + "; ";
        EXPECT_NE(kernels.find("_by_address"), std::string::npos) << kernels;
    }
    EXPECT_EQ(forced.validation_messages(), 0u) << (forced.messages().empty() ? "" : forced.messages()[0]);
}

}  // namespace
}  // namespace canopy
