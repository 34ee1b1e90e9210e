// A storage buffer that frees itself. Device-local memory is preferred; where
// that memory is also host-visible (lavapipe, integrated GPUs) it is mapped and
// read or written in place, otherwise upload/download go through a staging copy.
//
// A buffer is bound to a kernel through a storage-buffer descriptor (then it
// may hold at most maxStorageBufferRange bytes), as a uniform texel buffer of
// 16-byte RGBA32UI texels (at most maxTexelBufferElements of them: the trace
// kernels read the scene this way, see shaders/scene_buffers.glsl), or by its
// device address (then only the device's largest allocation and buffer sizes
// bound it; see RangeParams in shaders/layout.h).
#pragma once

#include <cstddef>
#include <vector>

#include "gpu/context.h"

namespace canopy::gpu {

class Buffer {
public:
    enum class Access { Descriptor, Texels, Address };
    static constexpr VkDeviceSize kTexelBytes = 16;  // one RGBA32UI texel of Access::Texels
    // Throws GpuError naming the buffer (`what`) and the limit when `bytes`
    // exceeds what `access` allows (maxStorageBufferRange for a descriptor;
    // maxTexelBufferElements 16-byte texels for texels; maxMemoryAllocationSize
    // or maxBufferSize by address, and for texels too), when the device's
    // memory heap cannot hold it beside the buffers already made, or when the
    // device is out of memory.
    Buffer(Context& ctx, VkDeviceSize bytes, const char* what, Access access = Access::Descriptor);
    ~Buffer();
    Buffer(Buffer&& other) noexcept;
    Buffer& operator=(Buffer&&) = delete;
    Buffer(const Buffer&) = delete;

    VkBuffer handle() const { return buffer_; }
    VkDeviceSize size() const { return size_; }
    // The device address (Access::Address buffers only).
    VkDeviceAddress address() const { return address_; }
    // The RGBA32UI view of the whole buffer (Access::Texels buffers only, else
    // VK_NULL_HANDLE).
    VkBufferView texel_view() const { return view_; }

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
    VkDeviceAddress address_ = 0;
    VkBufferView view_ = VK_NULL_HANDLE;
    uint32_t type_ = 0;           // memory type, and the bytes reserved in its heap (Context::reserve_memory)
    VkDeviceSize reserved_ = 0;
    void* mapped_ = nullptr;
};

}  // namespace canopy::gpu
