// A storage buffer that frees itself. Device-local memory is preferred; where
// that memory is also host-visible (lavapipe, integrated GPUs) it is mapped and
// read or written in place, otherwise upload/download go through a staging copy.
#pragma once

#include <cstddef>
#include <vector>

#include "gpu/context.h"

namespace canopy::gpu {

class Buffer {
public:
    // Throws GpuError when `bytes` exceeds the device's maxStorageBufferRange;
    // `what` names the buffer in that message.
    Buffer(Context& ctx, VkDeviceSize bytes, const char* what);
    ~Buffer();
    Buffer(Buffer&& other) noexcept;
    Buffer& operator=(Buffer&&) = delete;
    Buffer(const Buffer&) = delete;

    VkBuffer handle() const { return buffer_; }
    VkDeviceSize size() const { return size_; }

    void upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset = 0);
    void download(void* data, VkDeviceSize bytes, VkDeviceSize offset = 0) const;

    template <class T, class A>
    void upload(const std::vector<T, A>& v) { upload(v.data(), v.size() * sizeof(T)); }
    template <class T>
    std::vector<T> download(size_t count) const {
        std::vector<T> v(count);
        download(v.data(), count * sizeof(T));
        return v;
    }

private:
    void copy(VkBuffer src, VkBuffer dst, VkDeviceSize src_offset, VkDeviceSize dst_offset, VkDeviceSize bytes) const;

    Context* ctx_;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    VkDeviceSize size_ = 0;
    void* mapped_ = nullptr;
};

}  // namespace canopy::gpu
