// A Vulkan object of a device, destroyed with it when its owner goes: the
// RAII wrapper for the handles that have no class of their own (the viewer's
// render pass, pools, semaphores, fence, image and its memory).
#pragma once

#include <vulkan/vulkan.h>

namespace canopy::gpu {

template <class H, void (*Destroy)(VkDevice, H, const VkAllocationCallbacks*)>
class DeviceHandle {
public:
    DeviceHandle() = default;
    ~DeviceHandle() { reset(); }
    DeviceHandle(const DeviceHandle&) = delete;
    DeviceHandle& operator=(const DeviceHandle&) = delete;

    H get() const { return handle_; }
    explicit operator bool() const { return handle_ != VK_NULL_HANDLE; }
    // Destroys what it holds.
    void reset() {
        if (handle_ != VK_NULL_HANDLE) Destroy(device_, handle_, nullptr);
        handle_ = VK_NULL_HANDLE;
    }
    // For a vkCreate* or vkAllocate* call: destroys what it holds, then
    // takes the new handle of `device` written through the pointer.
    H* make(VkDevice device) {
        reset();
        device_ = device;
        return &handle_;
    }

private:
    VkDevice device_ = VK_NULL_HANDLE;
    H handle_ = VK_NULL_HANDLE;
};

}  // namespace canopy::gpu
