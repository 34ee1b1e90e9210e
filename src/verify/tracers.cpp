#include "verify/tracers.h"

#include "trace/cpu_tracer.h"
#include "trace/embree_tracer.h"
#include "trace/gpu_tracer.h"

namespace canopy::verify {
namespace {

// A CpuTracer that owns the structure it walks.
class OwningCpuTracer : public Tracer {
public:
    OwningCpuTracer(Structure s, const Accuracy& accuracy)
        : structure_(std::move(s)), tracer_(structure_, accuracy) {
        build_ms_ = tracer_.build_ms();
    }
    std::string name() const override { return tracer_.name(); }
    std::vector<Hit> trace(std::span<const Ray> rays, Query query) override {
        std::vector<Hit> hits = tracer_.trace(rays, query);
        trace_ms_ = tracer_.trace_ms();
        return hits;
    }

private:
    Structure structure_;
    CpuTracer tracer_;
};

class CpuFactory : public TracerFactory {
public:
    CpuFactory(const StructureType& type, const Accuracy& accuracy, const Params& build)
        : type_(type), accuracy_(accuracy), build_(build) {}
    std::string name() const override { return type_.name + " (cpu)"; }
    const Accuracy& accuracy() const override { return accuracy_; }
    std::unique_ptr<Tracer> make(const TriangleSoup& soup) override {
        return std::make_unique<OwningCpuTracer>(build_structure(soup, type_, build_), accuracy_);
    }

private:
    const StructureType& type_;
    Accuracy accuracy_;
    Params build_;
};

class GpuFactory : public TracerFactory {
public:
    GpuFactory(gpu::Context& ctx, const StructureType& type, const Accuracy& accuracy, const Params& build)
        : ctx_(ctx), type_(type), accuracy_(accuracy), build_(build) {}
    std::string name() const override { return type_.name + " (gpu)"; }
    const Accuracy& accuracy() const override { return accuracy_; }
    std::unique_ptr<Tracer> make(const TriangleSoup& soup) override {
        return std::make_unique<GpuTracer>(ctx_, soup, type_, build_, accuracy_);
    }

private:
    gpu::Context& ctx_;
    const StructureType& type_;
    Accuracy accuracy_;
    Params build_;
};

class EmbreeFactory : public TracerFactory {
public:
    EmbreeFactory(const Accuracy& accuracy, bool robust) : accuracy_(accuracy), robust_(robust) {}
    std::string name() const override { return robust_ ? "embree (robust)" : "embree (default mode)"; }
    const Accuracy& accuracy() const override { return accuracy_; }
    std::unique_ptr<Tracer> make(const TriangleSoup& soup) override {
        return std::make_unique<EmbreeTracer>(soup, RTC_BUILD_QUALITY_MEDIUM, robust_);
    }

private:
    Accuracy accuracy_;
    bool robust_;
};

}  // namespace

std::unique_ptr<TracerFactory> cpu_tracers(const StructureType& type, const Accuracy& accuracy, const Params& build) {
    return std::make_unique<CpuFactory>(type, accuracy, build);
}
std::unique_ptr<TracerFactory> gpu_tracers(gpu::Context& ctx, const StructureType& type, const Accuracy& accuracy,
                                           const Params& build) {
    return std::make_unique<GpuFactory>(ctx, type, accuracy, build);
}
std::unique_ptr<TracerFactory> embree_tracers(const Accuracy& accuracy, bool robust) {
    return std::make_unique<EmbreeFactory>(accuracy, robust);
}

}  // namespace canopy::verify
