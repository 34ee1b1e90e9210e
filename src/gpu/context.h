// The Vulkan context: instance, one physical device, one compute queue, and
// the validation layer when asked for. Headless unless a window's surface is
// asked for (ContextOptions::make_surface, canopy view).
#pragma once

#include <algorithm>

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <vulkan/vulkan.h>

namespace canopy::gpu {

struct GpuError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// A --device choice that names no usable device: the user's mistake, not the GPU's.
struct DeviceChoiceError : GpuError {
    using GpuError::GpuError;
};

// The device stopped answering: a submission did not finish within the
// timeout (CANOPY_GPU_TIMEOUT_S, default 300 s), or the driver reported
// VK_ERROR_DEVICE_LOST. Nothing of the device may be destroyed afterwards (it
// may still be running): the programs report it and end the process at once.
struct DeviceLostError : GpuError {
    using GpuError::GpuError;
};

// Throws GpuError naming the call when `result` is not VK_SUCCESS
// (DeviceLostError for VK_ERROR_DEVICE_LOST).
void check(VkResult result, const char* call);

// "12.5 MiB": a size in the messages about device memory.
std::string mib_text(VkDeviceSize bytes);

struct ContextOptions {
    int device = -1;          // index into list_devices(); -1 picks discrete > integrated > CPU
    // Khronos validation layer; every warning or error it reports is counted
    // (and printed). Also switched on by the environment CANOPY_VALIDATION=1.
    bool validation = false;
    // Reach the scene's buffers by device address even where they fit a
    // descriptor (tests of the by-address kernels; see shaders/layout.h).
    bool force_by_address = false;
    // Presentation (canopy view): the instance extensions the window system
    // needs, and a callback that makes the window's surface once the instance
    // exists. The device is then one that can present to that surface from a
    // queue family that also computes and draws, with VK_KHR_swapchain;
    // otherwise NoPresentationError.
    std::vector<std::string> instance_extensions;
    std::function<VkSurfaceKHR(VkInstance)> make_surface;
};

// No device can present to the window's surface.
struct NoPresentationError : GpuError {
    using GpuError::GpuError;
};

struct DeviceInfo {
    std::string name;
    std::string type;         // "discrete", "integrated", "virtual", "cpu", "other"
    uint32_t api_version = 0;
    bool usable = false;      // Vulkan 1.2+ with a compute queue and buffer device addresses
};

class Context {
public:
    explicit Context(const ContextOptions& options = {});
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    VkInstance instance() const { return instance_; }
    VkDevice device() const { return device_; }
    VkQueue queue() const { return queue_; }
    uint32_t queue_family() const { return queue_family_; }
    // The window's surface (ContextOptions::make_surface), else null.
    VkSurfaceKHR surface() const { return surface_; }
    VkPhysicalDevice physical_device() const { return physical_; }
    const VkPhysicalDeviceProperties& properties() const { return properties_; }
    // "llvmpipe (LLVM 15.0.6, 256 bits) (cpu, Vulkan 1.3.230)"
    std::string description() const;
    bool validation_enabled() const { return validation_; }
    // Validation warnings and errors seen so far.
    size_t validation_messages() const { return messages_.size(); }
    const std::vector<std::string>& messages() const { return messages_; }
    bool has_timestamps() const { return timestamp_bits_ > 0; }
    // Whether compute shaders have subgroup votes (subgroupAll: the BVH
    // kernels' speculative traversal, shaders/traverse_bvh.glsl).
    bool compute_votes() const { return compute_votes_; }
    // Whether a scene buffer of `bytes` goes by device address: it exceeds
    // maxStorageBufferRange, or ContextOptions::force_by_address.
    bool by_address(VkDeviceSize bytes) const {
        return force_by_address_ || bytes > properties_.limits.maxStorageBufferRange;
    }
    // Whether a scene buffer of `bytes` can be read as a uniform texel buffer
    // of 16-byte RGBA32UI texels (gpu::Buffer::Access::Texels; the context
    // refuses a device without them, which Vulkan requires): the texels are at
    // most maxTexelBufferElements, and ContextOptions::force_by_address is off.
    bool texels_hold(VkDeviceSize bytes) const {
        return !force_by_address_ && (bytes + 15) / 16 <= VkDeviceSize(properties_.limits.maxTexelBufferElements);
    }
    // The most bytes a buffer of rays may hold: the trace kernels read it as
    // texels (RGBA32UI), the camera and shade kernels write it as a storage
    // buffer, so both limits bound it.
    VkDeviceSize max_ray_buffer_bytes() const {
        return std::min<VkDeviceSize>(properties_.limits.maxStorageBufferRange,
                                      VkDeviceSize(properties_.limits.maxTexelBufferElements) * 16);
    }
    // The largest single allocation and buffer the device allows.
    VkDeviceSize max_allocation_bytes() const { return max_allocation_; }
    VkDeviceSize max_buffer_bytes() const { return max_buffer_; }
    // Size of the device-local memory heap (the largest, where there are several),
    // or the cap, if lower.
    VkDeviceSize device_memory_bytes() const;
    // Caps device_memory_bytes(), and with it check_fits, at `bytes` (0: no
    // cap): a test plays a device smaller than this one with it.
    void cap_device_memory(VkDeviceSize bytes) { memory_cap_ = bytes; }
    // Bookkeeping of the bytes each memory heap holds for this context's buffers:
    // reserve_memory throws GpuError naming `what` when the heap of memory type
    // `type` cannot hold `bytes` more, so that a scene larger than the device
    // fails with that message rather than wherever the driver gives out.
    void reserve_memory(uint32_t type, VkDeviceSize bytes, const std::string& what);
    void release_memory(uint32_t type, VkDeviceSize bytes);
    // Throws GpuError when `bytes` (at least what `what` needs) exceed the
    // device-local heap: called before a structure is built, so that a scene
    // too large for the device fails at once.
    void check_fits(VkDeviceSize bytes, const std::string& what) const;
    // True once any device was lost (see DeviceLostError): then nothing is freed.
    bool lost() const;

    uint32_t find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags flags) const;
    // Records commands into a fresh command buffer, submits, and waits.
    void submit_and_wait(const std::function<void(VkCommandBuffer)>& record);

    static std::vector<DeviceInfo> list_devices();

private:
    static VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                     VkDebugUtilsMessageTypeFlagsEXT types,
                                                     const VkDebugUtilsMessengerCallbackDataEXT* data, void* self);
    VkInstance instance_ = VK_NULL_HANDLE;
    VkSurfaceKHR surface_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties properties_{};
    std::string driver_;  // VkPhysicalDeviceDriverProperties' name and info
    VkPhysicalDeviceMemoryProperties memory_{};
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queue_family_ = 0;
    uint32_t timestamp_bits_ = 0;
    VkDeviceSize max_allocation_ = 0, max_buffer_ = 0;
    std::vector<VkDeviceSize> heap_used_;
    VkDeviceSize memory_cap_ = 0;
    double timeout_s_ = 300.0;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    bool validation_ = false;
    bool force_by_address_ = false;
    bool compute_votes_ = false;
    std::vector<std::string> messages_;
};

// A full memory dependency between the kernels and copies of one command
// buffer: every compute or transfer write before it is visible to every
// compute, transfer or host read after it. The wavefront's stages are few and
// large, so one broad barrier between them costs nothing measurable.
void stage_barrier(VkCommandBuffer cmd);

}  // namespace canopy::gpu
