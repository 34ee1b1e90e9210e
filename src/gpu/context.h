// The Vulkan context: instance, one physical device, one compute queue, and
// the validation layer when asked for. Headless: no window system is touched.
#pragma once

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

// Throws GpuError naming the call when `result` is not VK_SUCCESS.
void check(VkResult result, const char* call);

struct ContextOptions {
    int device = -1;          // index into list_devices(); -1 picks discrete > integrated > CPU
    // Khronos validation layer; every warning or error it reports is counted
    // (and printed). Also switched on by the environment CANOPY_VALIDATION=1.
    bool validation = false;
};

struct DeviceInfo {
    std::string name;
    std::string type;         // "discrete", "integrated", "virtual", "cpu", "other"
    uint32_t api_version = 0;
    bool usable = false;      // Vulkan 1.2+ with a compute queue
};

class Context {
public:
    explicit Context(const ContextOptions& options = {});
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    VkDevice device() const { return device_; }
    VkPhysicalDevice physical_device() const { return physical_; }
    const VkPhysicalDeviceProperties& properties() const { return properties_; }
    // "llvmpipe (LLVM 15.0.6, 256 bits) (cpu, Vulkan 1.3.230)"
    std::string description() const;
    bool validation_enabled() const { return validation_; }
    // Validation warnings and errors seen so far.
    size_t validation_messages() const { return messages_.size(); }
    const std::vector<std::string>& messages() const { return messages_; }
    bool has_timestamps() const { return timestamp_bits_ > 0; }

    uint32_t find_memory_type(uint32_t type_bits, VkMemoryPropertyFlags flags) const;
    // Records commands into a fresh command buffer, submits, and waits.
    void submit_and_wait(const std::function<void(VkCommandBuffer)>& record);

    static std::vector<DeviceInfo> list_devices();

private:
    static VKAPI_ATTR VkBool32 VKAPI_CALL on_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                     VkDebugUtilsMessageTypeFlagsEXT types,
                                                     const VkDebugUtilsMessengerCallbackDataEXT* data, void* self);
    VkInstance instance_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties properties_{};
    VkPhysicalDeviceMemoryProperties memory_{};
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queue_family_ = 0;
    uint32_t timestamp_bits_ = 0;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    bool validation_ = false;
    std::vector<std::string> messages_;
};

// A full memory dependency between the kernels and copies of one command
// buffer: every compute or transfer write before it is visible to every
// compute, transfer or host read after it. The wavefront's stages are few and
// large, so one broad barrier between them costs nothing measurable.
void stage_barrier(VkCommandBuffer cmd);

}  // namespace canopy::gpu
