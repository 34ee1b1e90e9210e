#include "gpu/buffer.h"

#include <cstring>
#include <string>

namespace canopy::gpu {
namespace {

struct Allocation {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    uint32_t type = 0;
    VkDeviceSize bytes = 0;
    bool host_visible = false;
};

Allocation allocate(Context& ctx, VkDeviceSize bytes, bool want_host, bool addressable, bool texels,
                    const std::string& what) {
    Allocation a;
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = bytes;
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    if (addressable) info.usage |= VK_BUFFER_USAGE_SHADER_DEVICE_ADDRESS_BIT;
    if (texels) info.usage |= VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(ctx.device(), &info, nullptr, &a.buffer), "vkCreateBuffer");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(ctx.device(), a.buffer, &req);
    const VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    uint32_t type = UINT32_MAX;
    if (want_host) {
        type = ctx.find_memory_type(req.memoryTypeBits, host);
    } else {
        type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | host);
        if (type == UINT32_MAX) type = ctx.find_memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    }
    if (type == UINT32_MAX) type = ctx.find_memory_type(req.memoryTypeBits, 0);
    try {
        ctx.reserve_memory(type, req.size, what);
    } catch (...) {
        vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
        throw;
    }
    VkMemoryAllocateFlagsInfo flags{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_FLAGS_INFO};
    flags.flags = VK_MEMORY_ALLOCATE_DEVICE_ADDRESS_BIT;
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.pNext = addressable ? &flags : nullptr;
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    VkResult r = vkAllocateMemory(ctx.device(), &alloc, nullptr, &a.memory);
    if (r != VK_SUCCESS) {
        vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
        ctx.release_memory(type, req.size);
        if (r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY)
            throw GpuError("out of " + std::string(r == VK_ERROR_OUT_OF_HOST_MEMORY ? "host" : "device") +
                           " memory allocating " + what + " (" + mib_text(req.size) + ")");
        check(r, "vkAllocateMemory");
    }
    a.type = type;
    a.bytes = req.size;
    check(vkBindBufferMemory(ctx.device(), a.buffer, a.memory, 0), "vkBindBufferMemory");
    a.host_visible = ctx.find_memory_type(1u << type, host) != UINT32_MAX;
    return a;
}

void free_allocation(Context& ctx, Allocation& a) {
    vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
    vkFreeMemory(ctx.device(), a.memory, nullptr);
    ctx.release_memory(a.type, a.bytes);
}

}  // namespace

Buffer::Buffer(Context& ctx, VkDeviceSize bytes, const char* what, Access access) : ctx_(&ctx) {
    const std::string name = what;
    auto too_big = [&](VkDeviceSize limit, const char* limit_name) {
        throw GpuError(name + " needs " + std::to_string(bytes) + " bytes (" + mib_text(bytes) + "), more than this device's " +
                       limit_name + " of " + std::to_string(limit) + " (" + mib_text(limit) + ")");
    };
    if (access == Access::Descriptor) {
        const VkDeviceSize limit = ctx.properties().limits.maxStorageBufferRange;
        if (bytes > limit) too_big(limit, "maxStorageBufferRange");
    } else {
        if (access == Access::Texels) {
            const VkDeviceSize limit = VkDeviceSize(ctx.properties().limits.maxTexelBufferElements) * kTexelBytes;
            if (bytes > limit) too_big(limit, "maxTexelBufferElements (16-byte texels)");
        }
        if (bytes > ctx.max_allocation_bytes()) too_big(ctx.max_allocation_bytes(), "maxMemoryAllocationSize");
        if (bytes > ctx.max_buffer_bytes()) too_big(ctx.max_buffer_bytes(), "maxBufferSize");
    }
    size_ = bytes < 16 ? 16 : bytes;  // a zero-sized buffer is not allowed
    if (access == Access::Texels) size_ = (size_ + kTexelBytes - 1) / kTexelBytes * kTexelBytes;  // whole texels
    Allocation a = allocate(ctx, size_, false, access == Access::Address, access == Access::Texels, name);
    buffer_ = a.buffer;
    memory_ = a.memory;
    type_ = a.type;
    reserved_ = a.bytes;
    if (a.host_visible) check(vkMapMemory(ctx.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
    if (access == Access::Address) {
        VkBufferDeviceAddressInfo info{VK_STRUCTURE_TYPE_BUFFER_DEVICE_ADDRESS_INFO};
        info.buffer = buffer_;
        address_ = vkGetBufferDeviceAddress(ctx.device(), &info);
    }
    if (access == Access::Texels) {
        VkBufferViewCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
        info.buffer = buffer_;
        info.format = VK_FORMAT_R32G32B32A32_UINT;
        info.range = VK_WHOLE_SIZE;
        const VkResult r = vkCreateBufferView(ctx.device(), &info, nullptr, &view_);
        if (r != VK_SUCCESS) {
            if (mapped_) vkUnmapMemory(ctx.device(), memory_);
            vkDestroyBuffer(ctx.device(), buffer_, nullptr);
            vkFreeMemory(ctx.device(), memory_, nullptr);
            ctx.release_memory(type_, reserved_);
            memory_ = VK_NULL_HANDLE;
            check(r, "vkCreateBufferView");
        }
    }
}

Buffer::Buffer(Buffer&& o) noexcept
    : ctx_(o.ctx_), buffer_(o.buffer_), memory_(o.memory_), size_(o.size_), address_(o.address_), view_(o.view_),
      type_(o.type_), reserved_(o.reserved_), mapped_(o.mapped_) {
    o.buffer_ = VK_NULL_HANDLE;
    o.view_ = VK_NULL_HANDLE;
    o.memory_ = VK_NULL_HANDLE;
    o.mapped_ = nullptr;
}

Buffer::~Buffer() {
    // A lost or hung device may still be reading this memory: leave it to the
    // process's end (see Context::lost()).
    if (memory_ && !ctx_->lost()) {
        if (view_) vkDestroyBufferView(ctx_->device(), view_, nullptr);
        if (mapped_) vkUnmapMemory(ctx_->device(), memory_);
        vkDestroyBuffer(ctx_->device(), buffer_, nullptr);
        vkFreeMemory(ctx_->device(), memory_, nullptr);
        ctx_->release_memory(type_, reserved_);
    }
}

void Buffer::copy(VkBuffer src, VkBuffer dst, VkDeviceSize src_offset, VkDeviceSize dst_offset,
                  VkDeviceSize bytes) const {
    ctx_->submit_and_wait([&](VkCommandBuffer cmd) {
        stage_barrier(cmd);  // earlier kernels' writes before the copy reads them
        VkBufferCopy region{src_offset, dst_offset, bytes};
        vkCmdCopyBuffer(cmd, src, dst, 1, &region);
        stage_barrier(cmd);  // the copy before later kernels or the host read it
    });
}

void Buffer::upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset) {
    if (bytes == 0) return;
    if (offset + bytes > size_) throw GpuError("Buffer::upload past the end of the buffer");
    if (mapped_) {
        std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
        return;
    }
    Allocation staging = allocate(*ctx_, bytes, true, false, false, "a staging buffer");
    void* p = nullptr;
    check(vkMapMemory(ctx_->device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
    std::memcpy(p, data, bytes);
    vkUnmapMemory(ctx_->device(), staging.memory);
    copy(staging.buffer, buffer_, 0, offset, bytes);
    free_allocation(*ctx_, staging);
}

void Buffer::download(void* data, VkDeviceSize bytes, VkDeviceSize offset) const {
    if (bytes == 0) return;
    if (offset + bytes > size_) throw GpuError("Buffer::download past the end of the buffer");
    if (mapped_) {
        std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
        return;
    }
    Allocation staging = allocate(*ctx_, bytes, true, false, false, "a staging buffer");
    copy(buffer_, staging.buffer, offset, 0, bytes);
    void* p = nullptr;
    check(vkMapMemory(ctx_->device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
    std::memcpy(data, p, bytes);
    vkUnmapMemory(ctx_->device(), staging.memory);
    free_allocation(*ctx_, staging);
}

}  // namespace canopy::gpu
