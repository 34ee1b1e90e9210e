// A built structure, whichever it is: its own flattened form (only its folder
// reads that), the buffers and header its trace kernels bind, and its
// statistics. build_structure() is the one way to make one.
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include "accel/registry.h"
#include "layout.h"

namespace canopy {

// What the trace kernels read of a structure (shaders/layout.h): its buffer
// (kTraceBindingNodes), the triangles in the order its references use
// (kTraceBindingTriangles), the header block at the end of the push
// constants, and its own specialisation constants.
struct GpuView {
    std::span<const std::byte> data;
    // The buffer's words are 16 bytes and read as RGBA32UI texels; otherwise
    // single uints read from a storage buffer (scene_buffers.glsl says why).
    bool texels = true;
    std::span<const gl::GpuTriangle> triangles;
    gl::StructureHeader header{};
    std::vector<std::pair<uint32_t, uint32_t>> spec;  // (constant id, value)
};

struct Structure {
    const StructureType* type = nullptr;
    GpuView gpu;
    StructureStats stats;

    const std::string& name() const { return type->name; }
    // The structure's own form (FlatBvh, FlatGrid, ...), for its folder's
    // code: nullptr when it is of another type.
    template <class T>
    const T* get() const {
        return flat_type_ && *flat_type_ == typeid(T) ? static_cast<const T*>(flat_.get()) : nullptr;
    }
    // Its folder's build: keeps `flat`, and returns it to fill the view from.
    template <class T>
    T& hold(T flat) {
        auto p = std::make_shared<T>(std::move(flat));
        flat_ = p;
        flat_type_ = &typeid(T);
        return *p;
    }

private:
    std::shared_ptr<void> flat_;
    const std::type_info* flat_type_ = nullptr;
};

// Builds `type` from the soup with `params` (every knob, the defaults unless
// set). Zero-area triangles (collinear or repeated vertices) are left out: no
// ray can hit one, though a float triangle test can (structure.cpp);
// stats.build_ms covers everything from the soup to the GPU layout.
Structure build_structure(const TriangleSoup& soup, const StructureType& type, const Params& params = {});
Structure build_structure(const TriangleSoup& soup, const std::string& name, const Params& params = {});

// The CPU reference traversal of whichever structure it is.
Hit trace_cpu(const Structure& s, const Ray& ray, Query query = Query::Closest, TraversalCounts* counts = nullptr,
              const Accuracy& accuracy = {});

}  // namespace canopy
