// A compute pipeline from embedded SPIR-V: one descriptor set of storage
// buffers (or, for the bindings in `texel_bindings`, uniform texel buffers),
// push constants, and named specialisation constants.
#pragma once

#include <span>
#include <utility>
#include <vector>

#include "gpu/buffer.h"

namespace canopy::gpu {

struct SpecConstant {
    uint32_t id;
    uint32_t value;
};

class ComputePipeline {
public:
    ComputePipeline(Context& ctx, std::span<const uint32_t> spirv, uint32_t buffer_bindings, uint32_t push_bytes,
                    const std::vector<SpecConstant>& spec = {}, uint32_t texel_bindings = 0);
    ~ComputePipeline();
    ComputePipeline(const ComputePipeline&) = delete;
    ComputePipeline& operator=(const ComputePipeline&) = delete;

    // Points `binding` at `buffer` (at its texel view for a texel binding);
    // call before recording a dispatch that uses it.
    void bind(uint32_t binding, const Buffer& buffer);
    // Records the pipeline, its set, the push constants and a 1D dispatch.
    void dispatch(VkCommandBuffer cmd, const void* push, uint32_t groups) const;

private:
    Context* ctx_;
    uint32_t push_bytes_;
    uint32_t texel_bindings_;  // bit b: binding b is a uniform texel buffer
    VkShaderModule module_ = VK_NULL_HANDLE;
    VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
};

// Two GPU timestamps around a span of commands; ms() after the submission.
class TimestampPair {
public:
    explicit TimestampPair(Context& ctx);
    ~TimestampPair();
    TimestampPair(const TimestampPair&) = delete;
    TimestampPair& operator=(const TimestampPair&) = delete;
    void begin(VkCommandBuffer cmd) const;
    void end(VkCommandBuffer cmd) const;
    double ms() const;  // negative when the queue has no timestamps

private:
    Context* ctx_;
    VkQueryPool pool_ = VK_NULL_HANDLE;
};

}  // namespace canopy::gpu
