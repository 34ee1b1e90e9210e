#include "gpu/pipeline.h"

namespace canopy::gpu {

ComputePipeline::ComputePipeline(Context& ctx, std::span<const uint32_t> spirv, uint32_t buffer_bindings,
                                 uint32_t push_bytes, const std::vector<SpecConstant>& spec, uint32_t texel_bindings)
    : ctx_(&ctx), push_bytes_(push_bytes), texel_bindings_(texel_bindings) {
    VkDevice dev = ctx.device();
    VkShaderModuleCreateInfo sm{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    sm.codeSize = spirv.size_bytes();
    sm.pCode = spirv.data();
    check(vkCreateShaderModule(dev, &sm, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> bindings(buffer_bindings);
    uint32_t texels = 0;
    for (uint32_t i = 0; i < buffer_bindings; ++i) {
        const bool texel = (texel_bindings >> i) & 1u;
        texels += texel;
        bindings[i] = VkDescriptorSetLayoutBinding{
            i, texel ? VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1,
            VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
    }
    VkDescriptorSetLayoutCreateInfo sl{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    sl.bindingCount = buffer_bindings;
    sl.pBindings = bindings.data();
    check(vkCreateDescriptorSetLayout(dev, &sl, nullptr, &set_layout_), "vkCreateDescriptorSetLayout");

    VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes};
    VkPipelineLayoutCreateInfo pl{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    pl.setLayoutCount = 1;
    pl.pSetLayouts = &set_layout_;
    pl.pushConstantRangeCount = push_bytes ? 1 : 0;
    pl.pPushConstantRanges = &range;
    check(vkCreatePipelineLayout(dev, &pl, nullptr, &layout_), "vkCreatePipelineLayout");

    std::vector<VkSpecializationMapEntry> entries;
    std::vector<uint32_t> values;
    for (const SpecConstant& c : spec) {
        entries.push_back({c.id, static_cast<uint32_t>(values.size() * sizeof(uint32_t)), sizeof(uint32_t)});
        values.push_back(c.value);
    }
    VkSpecializationInfo si{static_cast<uint32_t>(entries.size()), entries.data(), values.size() * sizeof(uint32_t),
                            values.data()};
    VkComputePipelineCreateInfo cp{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cp.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    cp.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    cp.stage.module = module_;
    cp.stage.pName = "main";
    cp.stage.pSpecializationInfo = spec.empty() ? nullptr : &si;
    cp.layout = layout_;
    check(vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &cp, nullptr, &pipeline_), "vkCreateComputePipelines");

    std::vector<VkDescriptorPoolSize> sizes;
    if (buffer_bindings > texels) sizes.push_back({VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffer_bindings - texels});
    if (texels > 0) sizes.push_back({VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, texels});
    VkDescriptorPoolCreateInfo dp{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dp.maxSets = 1;
    dp.poolSizeCount = static_cast<uint32_t>(sizes.size());
    dp.pPoolSizes = sizes.data();
    check(vkCreateDescriptorPool(dev, &dp, nullptr, &pool_), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo da{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    da.descriptorPool = pool_;
    da.descriptorSetCount = 1;
    da.pSetLayouts = &set_layout_;
    check(vkAllocateDescriptorSets(dev, &da, &set_), "vkAllocateDescriptorSets");
}

ComputePipeline::~ComputePipeline() {
    if (ctx_->lost()) return;  // the device may still be running it (Context::lost)
    VkDevice dev = ctx_->device();
    vkDestroyDescriptorPool(dev, pool_, nullptr);
    vkDestroyPipeline(dev, pipeline_, nullptr);
    vkDestroyPipelineLayout(dev, layout_, nullptr);
    vkDestroyDescriptorSetLayout(dev, set_layout_, nullptr);
    vkDestroyShaderModule(dev, module_, nullptr);
}

void ComputePipeline::bind(uint32_t binding, const Buffer& buffer) {
    VkDescriptorBufferInfo info{buffer.handle(), 0, VK_WHOLE_SIZE};
    const VkBufferView view = buffer.texel_view();
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = set_;
    w.dstBinding = binding;
    w.descriptorCount = 1;
    if ((texel_bindings_ >> binding) & 1u) {
        if (!view) throw GpuError("ComputePipeline::bind: a texel binding needs a buffer made with Access::Texels");
        w.descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
        w.pTexelBufferView = &view;
    } else {
        w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        w.pBufferInfo = &info;
    }
    vkUpdateDescriptorSets(ctx_->device(), 1, &w, 0, nullptr);
}

void ComputePipeline::dispatch(VkCommandBuffer cmd, const void* push, uint32_t groups) const {
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
    if (push_bytes_) vkCmdPushConstants(cmd, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes_, push);
    vkCmdDispatch(cmd, groups, 1, 1);
}

TimestampPair::TimestampPair(Context& ctx) : ctx_(&ctx) {
    if (!ctx.has_timestamps()) return;
    VkQueryPoolCreateInfo q{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    q.queryType = VK_QUERY_TYPE_TIMESTAMP;
    q.queryCount = 2;
    check(vkCreateQueryPool(ctx.device(), &q, nullptr, &pool_), "vkCreateQueryPool");
}

TimestampPair::~TimestampPair() {
    if (pool_ && !ctx_->lost()) vkDestroyQueryPool(ctx_->device(), pool_, nullptr);
}

void TimestampPair::begin(VkCommandBuffer cmd) const {
    if (!pool_) return;
    vkCmdResetQueryPool(cmd, pool_, 0, 2);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, pool_, 0);
}

void TimestampPair::end(VkCommandBuffer cmd) const {
    if (pool_) vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, pool_, 1);
}

double TimestampPair::ms() const {
    if (!pool_) return -1.0;
    uint64_t t[2] = {0, 0};
    check(vkGetQueryPoolResults(ctx_->device(), pool_, 0, 2, sizeof t, t, sizeof(uint64_t),
                                VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT),
          "vkGetQueryPoolResults");
    return static_cast<double>(t[1] - t[0]) * ctx_->properties().limits.timestampPeriod * 1e-6;
}

}  // namespace canopy::gpu
