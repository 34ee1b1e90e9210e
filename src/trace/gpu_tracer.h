// Any registered structure traced on the GPU by its family's trace kernel
// (trace_<family>, shaders/trace_head.glsl). Every family's kernel has one
// interface (layout.h: rays, hits, structure, triangles; TraceParams with the
// structure's header block; the specialisation constants), so this class
// only picks the SPIR-V variant and uploads the structure's GpuView. The any-hit pipeline is created on
// first use, so a render without shadow rays never compiles it; so are the
// counting pipelines (kSpecCountWork: per-ray traversal work, for heat maps),
// which only trace_counted() and a record() given a work buffer use.
// It runs on ray buffers already on the device (the renderer's waves) or on
// rays from the host (tests, `canopy trace`).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "accel/structure.h"
#include "gpu/pipeline.h"
#include "trace/tracer.h"

namespace canopy {

// Throws GpuError, before any structure is built, when the scene's buffers
// need more device memory than the device has: sizeof(GpuTriangle) per
// triangle and the structure's own buffer (StructureType::gpu_bytes, a lower
// bound) when `structure` traces it (null: Embree does), sizeof(GpuShadeTriangle)
// per triangle when it is `shaded`. The message gives each part and the limit.
void check_scene_fits(gpu::Context& ctx, const TriangleSoup& soup, const StructureType* structure,
                      const Params& params, bool shaded);

// What the closest-hit kernel needs to shade its own hits (kSpecShadeHits in
// shaders/layout.h: the one-wave render of a scene without lights): the
// renderer's materials (GpuMaterial, indexed by the structure's
// GpuTriangle::material) and the image its pixels go to (one uint per ray).
// It makes its rays from a camera (record()'s `camera`).
struct HitShading {
    const gpu::Buffer* materials = nullptr;
    const gpu::Buffer* image = nullptr;
};

class GpuTracer : public Tracer {
    // Of the trace pipelines (pipelines_): Camera is the plain closest-hit
    // kernel making its rays from a camera; Shading makes them so too.
    enum class Variant { Plain = 0, Counting = 1, Shading = 2, Camera = 3 };

public:
    // `accuracy`: the box and triangle tests the kernels are specialised for.
    GpuTracer(gpu::Context& ctx, Structure structure, const Accuracy& accuracy = {});
    // Builds `type` from the soup first.
    GpuTracer(gpu::Context& ctx, const TriangleSoup& soup, const StructureType& type, const Params& params = {},
              const Accuracy& accuracy = {});

    std::string name() const override { return structure_.name(); }
    // Uploads the rays in chunks that fit the device's limits; trace_ms() is
    // the sum of the kernels' GPU timestamps.
    std::vector<Hit> trace(std::span<const Ray> rays, Query query = Query::Closest) override;

    // trace(), and each ray's traversal work in `counts` (one entry per ray,
    // not a sum): interior nodes visited (grid: cells visited) and triangles
    // tested (the structure's work unit: nodes, cells), exactly what the CPU reference (trace_cpu with counts) counts
    // for that ray. Runs the counting kernel (kSpecCountWork); its hits are
    // the plain kernel's. Rays finished on the CPU take their counts from it.
    // `image_width`: as record()'s (an image's primary rays, traced in bands of rows).
    std::vector<Hit> trace_counted(std::span<const Ray> rays, Query query, std::vector<TraversalCounts>& counts,
                                   uint32_t image_width = 0);

    // Traces `rays` `repeats` times from buffers uploaded once (benchmarks):
    // one GPU-timestamped submission per repeat and chunk; returns each
    // repeat's kernel milliseconds, and the hits (of the last repeat, with
    // unfinished rays finished on the CPU) in `hits`. With `counts`, times the
    // counting kernel instead and fills `counts` as trace_counted() does.
    // `image_width`: as record()'s.
    std::vector<double> time_trace(std::span<const Ray> rays, Query query, int repeats, std::vector<Hit>& hits,
                                   std::vector<TraversalCounts>* counts = nullptr, uint32_t image_width = 0);

    // Records the trace kernel for rays [0, count) of `rays` (a buffer made
    // with gpu::Buffer::Access::Texels: the kernel reads its rays as texels)
    // into `hits` (resetting the count of unfinished rays first). With `work` (a gl::uvec2
    // per ray), records the counting kernel, which writes ray i's work there:
    // x = interior nodes (grid: cells) visited, y = triangles tested; those of
    // unfinished rays are partial (finish_on_cpu replaces them).
    // With `shading` (closest hits, no `work`), records the shading kernel,
    // which writes each finished ray's pixel to shading->image instead of its
    // hit: `hits` then gets only the kIncomplete records of unfinished rays,
    // whose pixels (and whose tile's hits) are left to the caller.
    // `image_width` (non-zero): the rays are an image's primary rays in pixel
    // order, that many a row, and the kernel's lanes take them in bands of
    // rows (RangeParams::image_width in shaders/layout.h); the hits are the same.
    // `still_rays` false: the caller knows that no ray there has |dir| below
    // gl::kStillDir on an axis, and the BVH kernels leave out the robust box
    // test's code for such rays (kSpecStillRays in shaders/layout.h).
    // `order` (a texel buffer of `count` ray indices, a permutation): the
    // kernel's lanes take the rays in that order (kSpecRayOrder; the
    // renderer's sorted reflection waves); each hit is still written at its
    // ray's index.
    // `camera` (one gl::CameraParams; closest hits, no `work` or `order`;
    // required with `shading`): the kernel makes its rays instead of reading
    // `rays`, ray i being the primary ray of the camera tile's i-th pixel
    // (kSpecCameraRays). Built without the code for rays that do not move
    // along an axis (`still_rays` is ignored), it leaves such rays
    // unfinished (kIncomplete), untraced; so are the rays the driver cuts
    // short, and with no ray in `rays` the caller must make and trace them.
    void record(VkCommandBuffer cmd, const gpu::Buffer& rays, const gpu::Buffer& hits, uint32_t count,
                Query query = Query::Closest, const gpu::Buffer* work = nullptr, const HitShading* shading = nullptr,
                uint32_t image_width = 0, bool still_rays = true, const gpu::Buffer* order = nullptr,
                const gpu::Buffer* camera = nullptr);

    // Rays the last recorded trace could not finish (written as kIncomplete):
    // lavapipe ends all loops of a packet of 8 rays after 65,535 iterations.
    uint32_t unfinished() const;
    // Replaces every kIncomplete hit in hits[0, n) by the CPU reference's
    // answer for the same ray (the kernel's own algorithm); returns how many.
    // With `counts` (n entries), those rays' counts become the CPU's too.
    size_t finish_on_cpu(const Ray* rays, Hit* hits, size_t n, Query query = Query::Closest,
                         TraversalCounts* counts = nullptr) const;
    // Rays that trace() had to finish on the CPU, summed over its calls.
    size_t finished_on_cpu() const { return finished_on_cpu_; }

    const Structure& structure() const { return structure_; }
    const Accuracy& accuracy() const { return accuracy_; }
    // Whether the structure's buffers exceed what a descriptor holds (texel
    // buffers for 16-byte words and the triangles, a storage buffer for
    // single words: GpuView::texels), so the kernel reaches them by device
    // address (shaders/layout.h), and its name: trace_<family>, then
    // "_contracted" for the Moller-Trumbore test (the variant without
    // `precise`), then "_by_address", then "_speculative" for the any-hit
    // pipelines where speculative() (see pipelines()).
    bool by_address() const { return by_address_; }
    // Whether the kernels' stack entries are packed into one uint (the
    // structure's build decided it: kSpecPackedStack in shaders/layout.h).
    bool packed_stack() const;
    std::string kernel_name() const;
    // Whether the any-hit kernels (not the counting ones) of a family with
    // speculative walks (StructureTraits::speculative_any_hit) traverse
    // speculatively (the *_speculative SPIR-V; closest-hit walks never do):
    // by default wherever the device has subgroup votes in compute shaders.
    // set_speculative(false) makes them walk as the CPU twin does (A/B
    // measurements and tests); the pipelines are created again on their next
    // use. The hits are the same either way.
    bool speculative() const {
        return speculate_ && structure_.type->traits.speculative_any_hit && ctx_.compute_votes();
    }
    void set_speculative(bool on);
    // Whether the pipeline for `query` has been created (by a trace of that kind),
    // the plain one or (`counting`) the one that counts work, with or without
    // the code for rays that do not move along an axis.
    bool has_pipeline(Query query, bool counting = false) const;
    // The pipelines created so far, in words: "closest-hit", "any-hit",
    // "closest-hit shade_hits" (record() with `shading`), "closest-hit
    // camera-rays" (with `camera` alone), "... counting", each
    // followed by " still-rays" where it has the code for rays that do not
    // move along an axis (always for a structure whose walk has no such code
    // to leave out: StructureTraits::still_ray_code)
    // and by " ordered" where its lanes take the rays in a given order;
    // `with_kernel`: each after its SPIR-V's name, e.g.
    // "trace_bvh_speculative any-hit" (what a render lists as its kernels).
    std::vector<std::string> pipelines(bool with_kernel = false) const;

private:
    // A trace pipeline: which kernel variant, for which query, with the code
    // for rays that do not move along an axis or without, and whether its
    // lanes take the rays in a given order. Ordered as the names list them.
    struct PipelineKey {
        Variant variant;
        Query query;
        bool still_rays;
        bool ordered;
        auto operator<=>(const PipelineKey&) const = default;
    };
    // The one statement of which combinations exist: the pipeline that
    // serves a request (a structure without still-ray code always gets the
    // one variant it has), or std::logic_error for a combination no kernel
    // supports.
    PipelineKey pipeline_key(Variant variant, Query query, bool still_rays, bool ordered) const;
    bool speculates(Query query, Variant variant) const;
    gpu::Context& ctx_;
    Structure structure_;
    Accuracy accuracy_;
    std::unique_ptr<gpu::Buffer> nodes_, triangles_, status_;
    // Bound where a kernel's specialisation never touches a binding (the plain
    // kernels' work, the non-shading kernels' shading buffers; no_texels_ for
    // the materials, a texel binding).
    std::unique_ptr<gpu::Buffer> no_work_, no_texels_;
    size_t finished_on_cpu_ = 0;
    bool by_address_ = false;
    bool speculate_ = true;
    gpu::ComputePipeline& pipeline(const PipelineKey& key);
    std::map<PipelineKey, std::unique_ptr<gpu::ComputePipeline>> pipelines_;
};

}  // namespace canopy
