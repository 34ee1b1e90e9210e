#include "gpu/buffer.h"

#include <cstring>
#include <string>

namespace canopy::gpu {
namespace {

struct Allocation {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    bool host_visible = false;
};

Allocation allocate(Context& ctx, VkDeviceSize bytes, bool want_host) {
    Allocation a;
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = bytes;
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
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
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = type;
    VkResult r = vkAllocateMemory(ctx.device(), &alloc, nullptr, &a.memory);
    if (r != VK_SUCCESS) {
        vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
        check(r, "vkAllocateMemory");
    }
    check(vkBindBufferMemory(ctx.device(), a.buffer, a.memory, 0), "vkBindBufferMemory");
    a.host_visible = ctx.find_memory_type(1u << type, host) != UINT32_MAX;
    return a;
}

}  // namespace

Buffer::Buffer(Context& ctx, VkDeviceSize bytes, const char* what) : ctx_(&ctx) {
    const VkDeviceSize limit = ctx.properties().limits.maxStorageBufferRange;
    if (bytes > limit)
        throw GpuError(std::string(what) + " needs " + std::to_string(bytes) + " bytes, more than this device's " +
                       "maxStorageBufferRange of " + std::to_string(limit));
    size_ = bytes < 16 ? 16 : bytes;  // a zero-sized buffer is not allowed
    Allocation a = allocate(ctx, size_, false);
    buffer_ = a.buffer;
    memory_ = a.memory;
    if (a.host_visible) check(vkMapMemory(ctx.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
}

Buffer::Buffer(Buffer&& o) noexcept
    : ctx_(o.ctx_), buffer_(o.buffer_), memory_(o.memory_), size_(o.size_), mapped_(o.mapped_) {
    o.buffer_ = VK_NULL_HANDLE;
    o.memory_ = VK_NULL_HANDLE;
    o.mapped_ = nullptr;
}

Buffer::~Buffer() {
    if (memory_) {
        if (mapped_) vkUnmapMemory(ctx_->device(), memory_);
        vkDestroyBuffer(ctx_->device(), buffer_, nullptr);
        vkFreeMemory(ctx_->device(), memory_, nullptr);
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
    Allocation staging = allocate(*ctx_, bytes, true);
    void* p = nullptr;
    check(vkMapMemory(ctx_->device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
    std::memcpy(p, data, bytes);
    vkUnmapMemory(ctx_->device(), staging.memory);
    copy(staging.buffer, buffer_, 0, offset, bytes);
    vkDestroyBuffer(ctx_->device(), staging.buffer, nullptr);
    vkFreeMemory(ctx_->device(), staging.memory, nullptr);
}

void Buffer::download(void* data, VkDeviceSize bytes, VkDeviceSize offset) const {
    if (bytes == 0) return;
    if (offset + bytes > size_) throw GpuError("Buffer::download past the end of the buffer");
    if (mapped_) {
        std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
        return;
    }
    Allocation staging = allocate(*ctx_, bytes, true);
    copy(buffer_, staging.buffer, offset, 0, bytes);
    void* p = nullptr;
    check(vkMapMemory(ctx_->device(), staging.memory, 0, VK_WHOLE_SIZE, 0, &p), "vkMapMemory");
    std::memcpy(data, p, bytes);
    vkUnmapMemory(ctx_->device(), staging.memory);
    vkDestroyBuffer(ctx_->device(), staging.buffer, nullptr);
    vkFreeMemory(ctx_->device(), staging.memory, nullptr);
}

}  // namespace canopy::gpu
