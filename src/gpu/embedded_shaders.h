// SPIR-V of every kernel, compiled from shaders/ at build time (glslangValidator,
// checked by spirv-val) and embedded, so the program runs from any directory.
// The definitions, and the table of every kernel by name, are generated into
// the build tree (CMakeLists.txt): the trace kernels are each structure
// family's, trace_<family>, then "_contracted" (without `precise`: the
// Moller-Trumbore modes, src/accel/accuracy.h), then "_by_address" (the
// scene's buffers reached by device address, for buffers beyond their
// descriptors' limits; shaders/layout.h), then the family's own variants
// (the BVH's "_speculative" any-hit walks).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace canopy::shaders {

std::span<const uint32_t> camera();
std::span<const uint32_t> shade();
std::span<const uint32_t> shade_by_address();
std::span<const uint32_t> resolve();
std::span<const uint32_t> finish_image();
std::span<const uint32_t> sort_rays();

struct Embedded {
    const char* name;
    std::span<const uint32_t> (*spirv)();
};
// Every embedded kernel, in the build's order.
const std::vector<Embedded>& embedded();
// The kernel of that name; throws std::logic_error if the build made none.
std::span<const uint32_t> find(const std::string& name);
// The names of a structure family's trace kernels (trace_<family>*).
std::vector<std::string> family_kernels(const std::string& family);

}  // namespace canopy::shaders
