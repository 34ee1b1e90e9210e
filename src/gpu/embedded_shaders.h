// SPIR-V of every kernel, compiled from shaders/ at build time (glslangValidator,
// checked by spirv-val) and embedded, so the program runs from any directory.
// The definitions are generated into the build tree.
#pragma once

#include <cstdint>
#include <span>

namespace canopy::shaders {

std::span<const uint32_t> camera();
std::span<const uint32_t> trace_bvh();
std::span<const uint32_t> trace_grid();
std::span<const uint32_t> shade();
std::span<const uint32_t> resolve();
std::span<const uint32_t> finish_image();
std::span<const uint32_t> sort_rays();
// The scene-reading kernels with the scene's buffers reached by device address
// (for buffers beyond their descriptors' limits; see shaders/layout.h).
std::span<const uint32_t> trace_bvh_by_address();
std::span<const uint32_t> trace_grid_by_address();
std::span<const uint32_t> shade_by_address();
// The trace kernels without `precise` (the Moller-Trumbore modes, which the
// compiler may contract into FMAs; src/accel/accuracy.h).
std::span<const uint32_t> trace_bvh_contracted();
std::span<const uint32_t> trace_grid_contracted();
std::span<const uint32_t> trace_bvh_contracted_by_address();
std::span<const uint32_t> trace_grid_contracted_by_address();
// The BVH kernels' speculative walk (subgroup votes; shaders/traverse_bvh.glsl).
std::span<const uint32_t> trace_bvh_speculative();
std::span<const uint32_t> trace_bvh_by_address_speculative();
std::span<const uint32_t> trace_bvh_contracted_speculative();
std::span<const uint32_t> trace_bvh_contracted_by_address_speculative();

}  // namespace canopy::shaders
