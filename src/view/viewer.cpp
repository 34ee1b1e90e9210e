#include "view/viewer.h"

#define GLFW_INCLUDE_NONE
#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_vulkan.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <stdexcept>

#include "gpu/buffer.h"
#include "gpu/handle.h"
#include "util/name_table.h"
#include "render/image_io.h"
#include "trace/gpu_tracer.h"
#include "view/camera_control.h"
#include "view/heatmap.h"
#include "view/overlay_geometry.h"

namespace canopy {

namespace {

constexpr auto kViewModes =
    name_table<ViewMode>(std::pair{ViewMode::Shaded, "shaded"}, std::pair{ViewMode::HeatNodes, "heat-nodes"},
                         std::pair{ViewMode::HeatTriangles, "heat-triangles"}, std::pair{ViewMode::Boxes, "boxes"});

}  // namespace

const char* view_mode_name(ViewMode m) { return kViewModes.name(m); }

ViewMode parse_view_mode(const std::string& s) {
    if (s == "heat") return ViewMode::HeatNodes;
    if (const auto m = kViewModes.find(s)) return *m;
    throw std::invalid_argument("unknown view mode '" + s + "' (shaded, heat, heat-nodes, heat-triangles, boxes)");
}

namespace {

using gpu::check;

std::string g_glfw_error;  // the last GLFW error, for the messages
void on_glfw_error(int, const char* text) { g_glfw_error = text ? text : "?"; }

// GLFW initialised for the viewer's lifetime.
struct Glfw {
    Glfw() {
        glfwSetErrorCallback(on_glfw_error);
        if (!glfwInit())
            throw NoDisplayError("canopy view needs a display and found none (" + g_glfw_error +
                                 "); `canopy render` writes images without one");
        if (!glfwVulkanSupported()) {
            glfwTerminate();
            throw NoDisplayError("canopy view: GLFW finds no Vulkan loader that can present to this display");
        }
    }
    ~Glfw() { glfwTerminate(); }
};

// Tab's cycle and the number keys: every registered structure, then Embree.
const std::vector<Backend>& cycle() {
    static const std::vector<Backend> list = backends();
    return list;
}

// The swapchain and everything sized by it: image views, ImGui's render pass
// framebuffers.
struct Swapchain {
    Swapchain() = default;
    Swapchain(const Swapchain&) = delete;
    Swapchain& operator=(const Swapchain&) = delete;
    ~Swapchain() { destroy(); }

    VkDevice device = VK_NULL_HANDLE;
    VkSwapchainKHR handle = VK_NULL_HANDLE;
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkExtent2D extent{};
    std::vector<VkImage> images;
    std::vector<VkImageView> views;
    std::vector<VkFramebuffer> framebuffers;

    void destroy() {
        for (VkFramebuffer f : framebuffers) vkDestroyFramebuffer(device, f, nullptr);
        for (VkImageView v : views) vkDestroyImageView(device, v, nullptr);
        framebuffers.clear();
        views.clear();
        images.clear();
        if (handle) vkDestroySwapchainKHR(device, handle, nullptr);
        handle = VK_NULL_HANDLE;
    }
};

// The surface format: 8-bit UNORM (the renderer's pixels are already sRGB
// encoded, so an _SRGB swapchain would encode them twice).
VkSurfaceFormatKHR pick_format(VkPhysicalDevice pd, VkSurfaceKHR surface) {
    uint32_t n = 0;
    vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &n, nullptr);
    std::vector<VkSurfaceFormatKHR> formats(n);
    vkGetPhysicalDeviceSurfaceFormatsKHR(pd, surface, &n, formats.data());
    for (VkFormat want : {VK_FORMAT_B8G8R8A8_UNORM, VK_FORMAT_R8G8B8A8_UNORM})
        for (const VkSurfaceFormatKHR& f : formats)
            if (f.format == want) return f;
    throw gpu::NoPresentationError("the window's surface offers no 8-bit UNORM format (B8G8R8A8 or R8G8B8A8)");
}

class Viewer {
public:
    Viewer(const Scene& scene, const ViewOptions& options) : scene_(scene), options_(options) {}
    // The device idle and ImGui shut down; every handle then frees itself, in
    // the reverse order of the members below (the frame's image before its
    // memory, everything before the context, the context before the window).
    ~Viewer();
    void run();
    size_t validation_messages_ = 0;

private:
    const Scene& scene_;
    ViewOptions options_;
    Glfw glfw_;
    struct DestroyWindow {
        void operator()(GLFWwindow* w) const { glfwDestroyWindow(w); }
    };
    std::unique_ptr<GLFWwindow, DestroyWindow> window_;
    std::unique_ptr<gpu::Context> ctx_;
    Swapchain swap_;
    gpu::DeviceHandle<VkRenderPass, vkDestroyRenderPass> render_pass_;
    gpu::DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool> imgui_pool_;
    bool imgui_ = false;  // ImGui's context and backends are up
    gpu::DeviceHandle<VkCommandPool, vkDestroyCommandPool> pool_;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;  // freed with pool_
    gpu::DeviceHandle<VkSemaphore, vkDestroySemaphore> acquired_, rendered_;
    gpu::DeviceHandle<VkFence, vkDestroyFence> fence_;
    // The frame, uploaded: a staging buffer and an RGBA8 image to blit from.
    std::unique_ptr<gpu::Buffer> staging_;
    gpu::DeviceHandle<VkDeviceMemory, vkFreeMemory> frame_memory_;
    gpu::DeviceHandle<VkImage, vkDestroyImage> frame_image_;
    int frame_w_ = 0, frame_h_ = 0;

    // State.
    CameraController camera_;
    Backend accel_;
    ViewMode mode_ = ViewMode::Shaded;
    int box_depth_ = 3;
    bool panel_ = true;
    bool shadows_ = true, reflections_ = true;
    int accuracy_ = 1;  // the panel's preset: 0 fast, 1 robust
    float scale_ = 1.0f;
    std::map<std::string, std::unique_ptr<Renderer>> renderers_;
    Image image_;                  // the last frame traced
    std::string drawn_key_;        // what image_ shows (camera generation, size, structure, mode, ...)
    bool drawn_full_ = false;      // image_ is at full resolution
    uint64_t moved_at_frame_ = 0;  // the last frame the camera moved in
    uint64_t frame_ = 0;
    double last_ms_ = 0.0;         // the last trace's time
    RenderStats last_stats_;
    uint32_t heat_max_ = 1;
    std::string notice_;           // one line for the panel (Embree has no heat map, ...)
    std::string last_logged_;      // the structure and mode of the last frame logged
    Effects scene_effects_;        // what the scene calls for with the command's effects on
    std::vector<Segment2> segments_;
    size_t boxes_left_out_ = 0;
    double drag_x_ = 0, drag_y_ = 0;
    bool dragging_ = false;

    void open_window();
    void create_swapchain();
    void init_imgui();
    void handle_input(double seconds);
    void key(int key, int action);
    Renderer& renderer(const Backend& accel);
    void draw_frame(bool full);
    void draw_panel();
    void present();
    void upload_frame();
    Image read_swapchain(uint32_t index);
    std::string renderer_key(const Backend& a) const;
    RenderOptions render_options(const Backend& a) const;
};

std::string Viewer::renderer_key(const Backend& a) const {
    return a.name() + (shadows_ ? " s" : " -") + (reflections_ ? "r" : "-") + (accuracy_ ? " robust" : " fast");
}

RenderOptions Viewer::render_options(const Backend& a) const {
    RenderOptions o = options_.render;
    o.backend = a;
    o.effects.shadows = options_.render.effects.shadows && shadows_;
    o.effects.reflections = options_.render.effects.reflections && reflections_;
    // The panel's preset: fast, or robust (the command's own knobs, unless
    // they were the fast preset).
    if (!accuracy_) o.accuracy = Accuracy::fast();
    else if (o.accuracy == Accuracy::fast()) o.accuracy = Accuracy::robust();
    o.capture = false;
    o.progress = {};
    return o;
}

Renderer& Viewer::renderer(const Backend& accel) {
    const std::string key = renderer_key(accel);
    auto it = renderers_.find(key);
    if (it != renderers_.end()) return *it->second;
    const auto start = std::chrono::steady_clock::now();
    auto r = std::make_unique<Renderer>(*ctx_, scene_, render_options(accel));
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    std::printf("built %s in %.1f ms (structure %.1f ms)\n", key.c_str(), ms, r->build_ms());
    std::fflush(stdout);
    return *renderers_.emplace(key, std::move(r)).first->second;
}

void Viewer::open_window() {
    glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
    glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
    window_.reset(glfwCreateWindow(options_.width, options_.height, "canopy", nullptr, nullptr));
    if (!window_) throw NoDisplayError("canopy view: cannot open a window (" + g_glfw_error + ")");
    glfwSetWindowUserPointer(window_.get(), this);
    uint32_t n = 0;
    const char** exts = glfwGetRequiredInstanceExtensions(&n);
    gpu::ContextOptions co = options_.gpu;
    for (uint32_t i = 0; i < n; ++i) co.instance_extensions.emplace_back(exts[i]);
    GLFWwindow* w = window_.get();
    co.make_surface = [w](VkInstance instance) {
        VkSurfaceKHR surface = VK_NULL_HANDLE;
        if (glfwCreateWindowSurface(instance, w, nullptr, &surface) != VK_SUCCESS)
            throw gpu::NoPresentationError("canopy view: cannot make a Vulkan surface for the window (" + g_glfw_error + ")");
        return surface;
    };
    ctx_ = std::make_unique<gpu::Context>(co);
    std::printf("device: %s\n", ctx_->description().c_str());
    VkDevice dev = ctx_->device();
    VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool.queueFamilyIndex = ctx_->queue_family();
    check(vkCreateCommandPool(dev, &pool, nullptr, pool_.make(dev)), "vkCreateCommandPool");
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = pool_.get();
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    check(vkAllocateCommandBuffers(dev, &alloc, &cmd_), "vkAllocateCommandBuffers");
    VkSemaphoreCreateInfo sem{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
    check(vkCreateSemaphore(dev, &sem, nullptr, acquired_.make(dev)), "vkCreateSemaphore");
    check(vkCreateSemaphore(dev, &sem, nullptr, rendered_.make(dev)), "vkCreateSemaphore");
    VkFenceCreateInfo fence{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    fence.flags = VK_FENCE_CREATE_SIGNALED_BIT;
    check(vkCreateFence(dev, &fence, nullptr, fence_.make(dev)), "vkCreateFence");
}

void Viewer::create_swapchain() {
    VkDevice dev = ctx_->device();
    VkPhysicalDevice pd = ctx_->physical_device();
    VkSurfaceKHR surface = ctx_->surface();
    VkSurfaceCapabilitiesKHR caps;
    check(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(pd, surface, &caps), "vkGetPhysicalDeviceSurfaceCapabilitiesKHR");
    const VkImageUsageFlags usage =
        VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    if ((caps.supportedUsageFlags & usage) != usage)
        throw gpu::NoPresentationError("the window's swapchain images cannot be blitted to and read back "
                                       "(no TRANSFER_DST/TRANSFER_SRC usage)");
    const VkSurfaceFormatKHR format = pick_format(pd, surface);
    int fw = 0, fh = 0;
    glfwGetFramebufferSize(window_.get(), &fw, &fh);
    VkExtent2D extent = caps.currentExtent;
    if (extent.width == UINT32_MAX) extent = {uint32_t(std::max(fw, 1)), uint32_t(std::max(fh, 1))};
    extent.width = std::clamp(extent.width, caps.minImageExtent.width, caps.maxImageExtent.width);
    extent.height = std::clamp(extent.height, caps.minImageExtent.height, caps.maxImageExtent.height);
    uint32_t count = std::max(caps.minImageCount + 1, 2u);
    if (caps.maxImageCount > 0) count = std::min(count, caps.maxImageCount);

    VkSwapchainCreateInfoKHR info{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
    info.surface = surface;
    info.minImageCount = count;
    info.imageFormat = format.format;
    info.imageColorSpace = format.colorSpace;
    info.imageExtent = extent;
    info.imageArrayLayers = 1;
    info.imageUsage = usage;
    info.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.preTransform = caps.currentTransform;
    info.compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
    if (!(caps.supportedCompositeAlpha & VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR))
        info.compositeAlpha = VK_COMPOSITE_ALPHA_INHERIT_BIT_KHR;
    info.presentMode = VK_PRESENT_MODE_FIFO_KHR;  // always supported
    info.clipped = VK_TRUE;
    info.oldSwapchain = swap_.handle;
    VkSwapchainKHR handle = VK_NULL_HANDLE;
    check(vkCreateSwapchainKHR(dev, &info, nullptr, &handle), "vkCreateSwapchainKHR");
    swap_.destroy();
    swap_.device = dev;
    swap_.handle = handle;
    swap_.format = format.format;
    swap_.extent = extent;
    uint32_t n = 0;
    vkGetSwapchainImagesKHR(dev, handle, &n, nullptr);
    swap_.images.resize(n);
    vkGetSwapchainImagesKHR(dev, handle, &n, swap_.images.data());

    if (!render_pass_) {
        VkAttachmentDescription color{};
        color.format = format.format;
        color.samples = VK_SAMPLE_COUNT_1_BIT;
        color.loadOp = VK_ATTACHMENT_LOAD_OP_LOAD;  // the frame blitted before
        color.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
        color.stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
        color.stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
        color.initialLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        color.finalLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
        VkAttachmentReference ref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
        VkSubpassDescription sub{};
        sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
        sub.colorAttachmentCount = 1;
        sub.pColorAttachments = &ref;
        VkSubpassDependency deps[2]{};
        deps[0].srcSubpass = VK_SUBPASS_EXTERNAL;
        deps[0].dstSubpass = 0;
        deps[0].srcStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT;
        deps[0].srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        deps[0].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[0].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_READ_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        deps[1].srcSubpass = 0;
        deps[1].dstSubpass = VK_SUBPASS_EXTERNAL;
        deps[1].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
        deps[1].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        deps[1].dstStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT;
        deps[1].dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
        VkRenderPassCreateInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
        rp.attachmentCount = 1;
        rp.pAttachments = &color;
        rp.subpassCount = 1;
        rp.pSubpasses = &sub;
        rp.dependencyCount = 2;
        rp.pDependencies = deps;
        check(vkCreateRenderPass(dev, &rp, nullptr, render_pass_.make(dev)), "vkCreateRenderPass");
    }
    for (VkImage image : swap_.images) {
        VkImageViewCreateInfo v{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
        v.image = image;
        v.viewType = VK_IMAGE_VIEW_TYPE_2D;
        v.format = format.format;
        v.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        VkImageView view = VK_NULL_HANDLE;
        check(vkCreateImageView(dev, &v, nullptr, &view), "vkCreateImageView");
        swap_.views.push_back(view);
        VkFramebufferCreateInfo f{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
        f.renderPass = render_pass_.get();
        f.attachmentCount = 1;
        f.pAttachments = &view;
        f.width = extent.width;
        f.height = extent.height;
        f.layers = 1;
        VkFramebuffer fb = VK_NULL_HANDLE;
        check(vkCreateFramebuffer(dev, &f, nullptr, &fb), "vkCreateFramebuffer");
        swap_.framebuffers.push_back(fb);
    }
    drawn_key_.clear();
}

void check_imgui(VkResult r) {
    if (r != VK_SUCCESS) throw gpu::GpuError(std::string("Dear ImGui's Vulkan backend: ") + std::to_string(int(r)));
}

void Viewer::init_imgui() {
    VkDescriptorPoolSize sizes[] = {{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 16}};
    VkDescriptorPoolCreateInfo p{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    p.flags = VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT;
    p.maxSets = 16;
    p.poolSizeCount = 1;
    p.pPoolSizes = sizes;
    check(vkCreateDescriptorPool(ctx_->device(), &p, nullptr, imgui_pool_.make(ctx_->device())), "vkCreateDescriptorPool");
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini left in the current folder
    ImGui::StyleColorsDark();
    ImGui_ImplGlfw_InitForVulkan(window_.get(), true);
    ImGui_ImplVulkan_InitInfo info{};
    info.Instance = ctx_->instance();
    info.PhysicalDevice = ctx_->physical_device();
    info.Device = ctx_->device();
    info.QueueFamily = ctx_->queue_family();
    info.Queue = ctx_->queue();
    info.DescriptorPool = imgui_pool_.get();
    info.MinImageCount = 2;
    info.ImageCount = uint32_t(swap_.images.size());
    info.MSAASamples = VK_SAMPLE_COUNT_1_BIT;
    info.CheckVkResultFn = check_imgui;
    ImGui_ImplVulkan_Init(&info, render_pass_.get());
    imgui_ = true;
    ctx_->submit_and_wait([](VkCommandBuffer cmd) { ImGui_ImplVulkan_CreateFontsTexture(cmd); });
    ImGui_ImplVulkan_DestroyFontUploadObjects();
}

void Viewer::key(int key, int action) {
    if (action != GLFW_PRESS) return;
    const Backend before = accel_;
    const ViewMode mode_before = mode_;
    switch (key) {
        case GLFW_KEY_TAB: {
            size_t i = 0;
            while (cycle()[i] != accel_) ++i;
            accel_ = cycle()[(i + 1) % cycle().size()];
            break;
        }
        case GLFW_KEY_M: mode_ = ViewMode((int(mode_) + 1) % 4); break;
        case GLFW_KEY_LEFT_BRACKET: box_depth_ = std::max(0, box_depth_ - 1); break;
        case GLFW_KEY_RIGHT_BRACKET: ++box_depth_; break;
        case GLFW_KEY_R: camera_.reset(render_camera(scene_)); break;
        case GLFW_KEY_F: camera_.frame(scene_.soup.bounds()); break;
        case GLFW_KEY_U: panel_ = !panel_; break;
        case GLFW_KEY_ESCAPE: glfwSetWindowShouldClose(window_.get(), GLFW_TRUE); break;
        default:  // 1-9: the cycle's first nine
            if (key >= GLFW_KEY_1 && key <= GLFW_KEY_9 && size_t(key - GLFW_KEY_1) < cycle().size())
                accel_ = cycle()[size_t(key - GLFW_KEY_1)];
            break;
    }
    if (accel_ != before) std::printf("structure: %s -> %s\n", before.name().c_str(), accel_.name().c_str());
    if (mode_ != mode_before) std::printf("mode: %s -> %s\n", view_mode_name(mode_before), view_mode_name(mode_));
    std::fflush(stdout);
}

void Viewer::handle_input(double seconds) {
    const ImGuiIO& io = ImGui::GetIO();
    double x = 0, y = 0;
    glfwGetCursorPos(window_.get(), &x, &y);
    const bool left = glfwGetMouseButton(window_.get(), GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
    const bool right = glfwGetMouseButton(window_.get(), GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS ||
                       glfwGetMouseButton(window_.get(), GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS;
    if ((left || right) && !io.WantCaptureMouse) {
        if (dragging_) {
            const double dx = x - drag_x_, dy = y - drag_y_;
            if (left) camera_.orbit(dx, dy);
            else camera_.pan(dx, dy, int(swap_.extent.height));
        }
        dragging_ = true;
    } else {
        dragging_ = false;
    }
    drag_x_ = x;
    drag_y_ = y;
    if (!io.WantCaptureMouse && io.MouseWheel != 0.0f) camera_.zoom(io.MouseWheel);
    if (!io.WantCaptureKeyboard) {
        auto held = [&](int k) { return glfwGetKey(window_.get(), k) == GLFW_PRESS ? 1.0 : 0.0; };
        const double f = held(GLFW_KEY_W) - held(GLFW_KEY_S), r = held(GLFW_KEY_D) - held(GLFW_KEY_A),
                     u = held(GLFW_KEY_E) - held(GLFW_KEY_Q);
        if (f != 0 || r != 0 || u != 0) camera_.fly(f, r, u, seconds);
    }
}

void Viewer::draw_frame(bool full) {
    const int w = std::max(1, int(std::lround(double(swap_.extent.width) * (full ? scale_ : scale_ * options_.moving_scale))));
    const int h = std::max(1, int(std::lround(double(swap_.extent.height) * (full ? scale_ : scale_ * options_.moving_scale))));
    const Camera cam = camera_.camera();
    Renderer& r = renderer(accel_);
    notice_.clear();
    const bool heat = mode_ == ViewMode::HeatNodes || mode_ == ViewMode::HeatTriangles;
    const auto start = std::chrono::steady_clock::now();
    if (heat && r.gpu_tracer()) {
        // The primary rays' work, counted by the trace kernel itself.
        const std::vector<Ray> rays = r.camera_rays(cam, w, h);
        std::vector<TraversalCounts> counts;
        r.gpu_tracer()->trace_counted(rays, Query::Closest, counts, uint32_t(w));
        const std::vector<uint32_t> values =
            heat_values(counts, mode_ == ViewMode::HeatNodes ? HeatMetric::Nodes : HeatMetric::Triangles);
        heat_max_ = heat_scale_max(values);
        image_ = heat_image(values, w, h, heat_max_);
        last_stats_ = RenderStats{};
        last_stats_.primary_rays = rays.size();
        last_stats_.primary_ms = r.gpu_tracer()->trace_ms();
    } else {
        if (heat) notice_ = "Embree exposes no traversal counts: its shaded image instead";
        image_ = r.render(cam, w, h, &last_stats_);
    }
    last_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const std::string what = accel_.name() + " " + view_mode_name(mode_);
    if (what != last_logged_) {  // the first frame of each structure and mode: what a switch costs
        std::printf("first %s frame: %dx%d in %.1f ms\n", what.c_str(), w, h, last_ms_);
        std::fflush(stdout);
        last_logged_ = what;
    }
    segments_.clear();
    boxes_left_out_ = 0;
    if (mode_ == ViewMode::Boxes && r.gpu_tracer()) {
        const Structure& s = r.gpu_tracer()->structure();
        // One level of the structure's boxes: the slider's, for a structure
        // whose boxes come in levels.
        const int levels = s.type->overlay_levels(s);
        box_depth_ = std::min(box_depth_, std::max(0, levels - 1));
        const std::vector<Aabb> boxes = s.type->overlay_boxes(s, box_depth_, 20000, &boxes_left_out_);
        segments_ = project_boxes(boxes, cam, int(swap_.extent.width), int(swap_.extent.height));
    } else if (mode_ == ViewMode::Boxes) {
        notice_ = "Embree's structure is not ours to draw";
    }
    upload_frame();
}

// The frame into the staging buffer and the RGBA8 image the blit reads.
void Viewer::upload_frame() {
    VkDevice dev = ctx_->device();
    if (frame_w_ != image_.width || frame_h_ != image_.height || !frame_image_) {
        vkDeviceWaitIdle(dev);
        frame_image_.reset();
        frame_memory_.reset();
        VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
        info.imageType = VK_IMAGE_TYPE_2D;
        info.format = VK_FORMAT_R8G8B8A8_UNORM;
        info.extent = {uint32_t(image_.width), uint32_t(image_.height), 1};
        info.mipLevels = 1;
        info.arrayLayers = 1;
        info.samples = VK_SAMPLE_COUNT_1_BIT;
        info.tiling = VK_IMAGE_TILING_OPTIMAL;
        info.usage = VK_IMAGE_USAGE_TRANSFER_DST_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
        info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        check(vkCreateImage(dev, &info, nullptr, frame_image_.make(dev)), "vkCreateImage");
        VkMemoryRequirements req;
        vkGetImageMemoryRequirements(dev, frame_image_.get(), &req);
        VkMemoryAllocateInfo a{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        a.allocationSize = req.size;
        a.memoryTypeIndex = ctx_->find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
        if (a.memoryTypeIndex == UINT32_MAX) a.memoryTypeIndex = ctx_->find_memory_type(req.memoryTypeBits, 0);
        check(vkAllocateMemory(dev, &a, nullptr, frame_memory_.make(dev)), "vkAllocateMemory");
        check(vkBindImageMemory(dev, frame_image_.get(), frame_memory_.get(), 0), "vkBindImageMemory");
        staging_ = std::make_unique<gpu::Buffer>(*ctx_, VkDeviceSize(image_.pixels.size()) * 4, "the frame's staging buffer");
        frame_w_ = image_.width;
        frame_h_ = image_.height;
    }
    staging_->upload(image_.pixels.data(), image_.pixels.size() * 4);
}

void barrier(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to, VkAccessFlags src_access,
             VkAccessFlags dst_access, VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage) {
    VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
    b.oldLayout = from;
    b.newLayout = to;
    b.srcAccessMask = src_access;
    b.dstAccessMask = dst_access;
    b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.image = image;
    b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

void Viewer::draw_panel() {
    if (mode_ == ViewMode::Boxes) {
        ImDrawList* dl = ImGui::GetBackgroundDrawList();
        for (const Segment2& s : segments_)
            dl->AddLine(ImVec2(s.a.x, s.a.y), ImVec2(s.b.x, s.b.y), IM_COL32(80, 255, 120, 200), 1.0f);
    }
    const bool heat = (mode_ == ViewMode::HeatNodes || mode_ == ViewMode::HeatTriangles) && notice_.empty();
    if (heat) {  // the colour scale
        ImGui::SetNextWindowPos(ImVec2(10.0f, float(swap_.extent.height) - 70.0f), ImGuiCond_Always);
        ImGui::SetNextWindowBgAlpha(0.7f);
        ImGui::Begin("scale", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize |
                                           ImGuiWindowFlags_NoInputs | ImGuiWindowFlags_NoSavedSettings);
        const std::string unit =
            mode_ == ViewMode::HeatNodes ? (accel_.is_embree() ? "nodes" : accel_.structure->work_unit) + " visited" : "triangle tests";
        ImGui::Text("%s per pixel: 0 .. %u", unit.c_str(), heat_max_);
        const ImVec2 p = ImGui::GetCursorScreenPos();
        ImDrawList* dl = ImGui::GetWindowDrawList();
        constexpr int kSteps = 64;
        const float width = 256.0f, height = 14.0f;
        for (int i = 0; i < kSteps; ++i) {
            const glm::vec3 c = heat_colour((float(i) + 0.5f) / kSteps);
            dl->AddRectFilled(ImVec2(p.x + width * i / kSteps, p.y), ImVec2(p.x + width * (i + 1) / kSteps, p.y + height),
                              IM_COL32(int(c.r * 255.0f), int(c.g * 255.0f), int(c.b * 255.0f), 255));
        }
        ImGui::Dummy(ImVec2(width, height));
        ImGui::End();
    }
    if (!panel_) return;
    ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
    ImGui::Begin("canopy", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
    Renderer& r = renderer(accel_);
    ImGui::Text("structure: %s  (Tab, 1-%zu)", accel_.name().c_str(), std::min<size_t>(cycle().size(), 9));
    if (const GpuTracer* g = r.gpu_tracer()) {
        const StructureStats& st = g->structure().stats;
        ImGui::Text("build %.1f ms, %.1f MiB on the GPU", st.build_ms, double(st.bytes) / (1024.0 * 1024.0));
        if (st.sah_cost) ImGui::Text("SAH cost %.2f, %zu nodes, depth %d", *st.sah_cost, st.nodes, st.max_depth);
        else ImGui::Text("%zu %s, %zu non-empty, %.1f triangles each", st.nodes, g->structure().type->work_unit.c_str(),
                         st.leaves, st.mean_leaf_tris);
    } else {
        ImGui::Text("Embree build %.1f ms (on the CPU, all cores)", r.build_ms());
    }
    const size_t rays = last_stats_.primary_rays + last_stats_.shadow_rays + last_stats_.reflection_rays();
    ImGui::Text("last frame: %dx%d, %.1f ms, %.2f Mrays/s", image_.width, image_.height, last_ms_,
                last_ms_ > 0 ? double(rays) / (last_ms_ * 1e3) : 0.0);
    ImGui::Text("rays: %zu primary, %zu shadow, %zu reflection", last_stats_.primary_rays, last_stats_.shadow_rays,
                last_stats_.reflection_rays());
    int mode = int(mode_);
    ImGui::Combo("view (M)", &mode, "shaded\0heat: nodes/cells\0heat: triangle tests\0boxes\0");
    mode_ = ViewMode(mode);
    if (mode_ == ViewMode::Boxes && r.gpu_tracer() && r.gpu_tracer()->structure().type->traits.depth_slider) {
        const Structure& s = r.gpu_tracer()->structure();
        ImGui::SliderInt("box depth ([ ])", &box_depth_, 0, std::max(0, s.type->overlay_levels(s) - 1));
    }
    if (boxes_left_out_) ImGui::Text("%zu more non-empty cells not drawn", boxes_left_out_);
    // Controls for the effects the scene has (analysed once, with every effect on).
    if (scene_effects_.shadows) ImGui::Checkbox("shadows", &shadows_);
    if (scene_effects_.reflections) ImGui::Checkbox("reflections", &reflections_);
    ImGui::Combo("accuracy", &accuracy_, "fast\0robust\0");
    ImGui::SliderFloat("resolution", &scale_, 0.1f, 1.0f, "%.2f");
    if (!notice_.empty()) ImGui::TextColored(ImVec4(1.0f, 0.8f, 0.3f, 1.0f), "%s", notice_.c_str());
    ImGui::End();
}

Image Viewer::read_swapchain(uint32_t index) {
    const uint32_t w = swap_.extent.width, h = swap_.extent.height;
    gpu::Buffer out(*ctx_, VkDeviceSize(w) * h * 4, "the screenshot buffer");
    ctx_->submit_and_wait([&](VkCommandBuffer cmd) {
        barrier(cmd, swap_.images[index], VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, 0,
                VK_ACCESS_TRANSFER_READ_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
        VkBufferImageCopy c{};
        c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        c.imageExtent = {w, h, 1};
        vkCmdCopyImageToBuffer(cmd, swap_.images[index], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, out.handle(), 1, &c);
        barrier(cmd, swap_.images[index], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                VK_ACCESS_TRANSFER_READ_BIT, 0, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT);
        gpu::stage_barrier(cmd);
    });
    Image im{int(w), int(h), out.download<uint32_t>(size_t(w) * h)};
    if (swap_.format == VK_FORMAT_B8G8R8A8_UNORM)  // bytes B, G, R, A: swap R and B
        for (uint32_t& p : im.pixels) p = (p & 0xFF00FF00u) | ((p & 0xFFu) << 16) | ((p >> 16) & 0xFFu);
    for (uint32_t& p : im.pixels) p |= 0xFF000000u;
    return im;
}

void Viewer::present() {
    VkDevice dev = ctx_->device();
    const VkFence fence = fence_.get();
    const VkSemaphore acquired = acquired_.get(), rendered = rendered_.get();
    check(vkWaitForFences(dev, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    uint32_t index = 0;
    VkResult acq = vkAcquireNextImageKHR(dev, swap_.handle, UINT64_MAX, acquired, VK_NULL_HANDLE, &index);
    if (acq == VK_ERROR_OUT_OF_DATE_KHR) {
        vkDeviceWaitIdle(dev);
        create_swapchain();
        return;
    }
    if (acq != VK_SUBOPTIMAL_KHR) check(acq, "vkAcquireNextImageKHR");
    check(vkResetFences(dev, 1, &fence), "vkResetFences");
    check(vkResetCommandBuffer(cmd_, 0), "vkResetCommandBuffer");
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(cmd_, &begin), "vkBeginCommandBuffer");
    // The frame: staging buffer -> RGBA8 image -> blit (scaled, nearest) to the swapchain image.
    barrier(cmd_, frame_image_.get(), VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
            VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkBufferImageCopy c{};
    c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    c.imageExtent = {uint32_t(frame_w_), uint32_t(frame_h_), 1};
    vkCmdCopyBufferToImage(cmd_, staging_->handle(), frame_image_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &c);
    barrier(cmd_, frame_image_.get(), VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
            VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_TRANSFER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
            VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkImage target = swap_.images[index];
    barrier(cmd_, target, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
            VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkImageBlit blit{};
    blit.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.srcOffsets[1] = {frame_w_, frame_h_, 1};
    blit.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.dstOffsets[1] = {int32_t(swap_.extent.width), int32_t(swap_.extent.height), 1};
    vkCmdBlitImage(cmd_, frame_image_.get(), VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                   1, &blit, VK_FILTER_NEAREST);
    barrier(cmd_, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
            VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_COLOR_ATTACHMENT_READ_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
            VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT);
    // Dear ImGui over it.
    VkRenderPassBeginInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rp.renderPass = render_pass_.get();
    rp.framebuffer = swap_.framebuffers[index];
    rp.renderArea.extent = swap_.extent;
    vkCmdBeginRenderPass(cmd_, &rp, VK_SUBPASS_CONTENTS_INLINE);
    ImGui_ImplVulkan_RenderDrawData(ImGui::GetDrawData(), cmd_);
    vkCmdEndRenderPass(cmd_);
    barrier(cmd_, target, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
            VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT, 0, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
            VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT);
    check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer");
    const VkPipelineStageFlags wait = VK_PIPELINE_STAGE_TRANSFER_BIT;
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.waitSemaphoreCount = 1;
    submit.pWaitSemaphores = &acquired;
    submit.pWaitDstStageMask = &wait;
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &cmd_;
    submit.signalSemaphoreCount = 1;
    submit.pSignalSemaphores = &rendered;
    check(vkQueueSubmit(ctx_->queue(), 1, &submit, fence), "vkQueueSubmit");
    const bool last = options_.frames > 0 && frame_ + 1 >= uint64_t(options_.frames);
    if (last && !options_.screenshot.empty()) {
        // The screenshot: the finished image, before it goes to the display.
        check(vkWaitForFences(dev, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    }
    VkPresentInfoKHR p{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
    p.waitSemaphoreCount = 1;
    p.pWaitSemaphores = &rendered;
    p.swapchainCount = 1;
    p.pSwapchains = &swap_.handle;
    p.pImageIndices = &index;
    if (last && !options_.screenshot.empty()) {
        // Read it back first (the present would hand it to the display).
        vkQueueWaitIdle(ctx_->queue());
        // The image is in PRESENT_SRC layout after the render pass's last barrier.
        const Image shot = read_swapchain(index);
        write_png(options_.screenshot, shot);
        std::printf("wrote %s (%dx%d)\n", options_.screenshot.c_str(), shot.width, shot.height);
    }
    const VkResult pr = vkQueuePresentKHR(ctx_->queue(), &p);
    if (pr == VK_ERROR_OUT_OF_DATE_KHR || pr == VK_SUBOPTIMAL_KHR) {
        vkDeviceWaitIdle(dev);
        create_swapchain();
    } else {
        check(pr, "vkQueuePresentKHR");
    }
}

Viewer::~Viewer() {
    if (ctx_) vkDeviceWaitIdle(ctx_->device());
    if (imgui_) {
        ImGui_ImplVulkan_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
    }
}

void Viewer::run() {
    accel_ = options_.backend;
    mode_ = options_.mode;
    box_depth_ = options_.box_depth;
    accuracy_ = options_.render.accuracy == Accuracy::fast() ? 0 : 1;
    scene_effects_ = analyse_effects(scene_, options_.render.effects);
    // In a screenshot the panel only when asked for; interactively by default.
    panel_ = options_.panel;
    camera_ = CameraController(scene_.soup.bounds());
    camera_.reset(render_camera(scene_));
    open_window();
    create_swapchain();
    init_imgui();
    glfwSetKeyCallback(window_.get(), [](GLFWwindow* w, int key, int scancode, int action, int mods) {
        ImGui_ImplGlfw_KeyCallback(w, key, scancode, action, mods);
        static_cast<Viewer*>(glfwGetWindowUserPointer(w))->key(key, action);
    });
    std::printf("structure: %s, mode: %s\n", accel_.name().c_str(), view_mode_name(mode_));
    std::fflush(stdout);
    auto last = std::chrono::steady_clock::now();
    uint64_t seen_generation = ~uint64_t(0);
    while (!glfwWindowShouldClose(window_.get())) {
        if (options_.frames > 0 && frame_ >= uint64_t(options_.frames)) break;
        glfwPollEvents();
        int fw = 0, fh = 0;
        glfwGetFramebufferSize(window_.get(), &fw, &fh);
        if (fw == 0 || fh == 0) {  // minimised: nothing to draw into
            glfwWaitEventsTimeout(0.1);
            continue;
        }
        const auto now = std::chrono::steady_clock::now();
        const double seconds = std::chrono::duration<double>(now - last).count();
        last = now;
        ImGui_ImplVulkan_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        handle_input(seconds);
        if (camera_.changed_since(seen_generation)) {
            if (seen_generation != ~uint64_t(0)) moved_at_frame_ = frame_;
            seen_generation = camera_.generation();
        }
        // Low resolution while the camera moves, full once it has rested a frame.
        const bool moving = frame_ > 0 && moved_at_frame_ + 1 >= frame_ && moved_at_frame_ > 0;
        const std::string key = std::to_string(camera_.generation()) + "|" + std::to_string(swap_.extent.width) + "x" +
                                std::to_string(swap_.extent.height) + "|" + renderer_key(accel_) + "|" +
                                view_mode_name(mode_) + "|" + std::to_string(box_depth_) + "|" + std::to_string(scale_);
        if (key != drawn_key_ || (!moving && !drawn_full_)) {
            draw_frame(!moving);
            drawn_key_ = key;
            drawn_full_ = !moving;
        }
        draw_panel();
        ImGui::Render();
        present();
        ++frame_;
        if (key == drawn_key_ && drawn_full_ && options_.frames == 0) glfwWaitEventsTimeout(0.05);  // idle: no busy loop
    }
    validation_messages_ = ctx_->validation_messages();
}

}  // namespace

size_t run_viewer(const Scene& scene, const ViewOptions& options) {
    Viewer v(scene, options);
    v.run();
    return v.validation_messages_;
}

}  // namespace canopy
