// Heat maps of per-pixel numbers (the viewer's "nodes visited per pixel" and
// "triangle tests per pixel", from GpuTracer::trace_counted): each value
// coloured by a perceptual colour map from 0 to a scale maximum.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "accel/ray.h"
#include "render/image_io.h"

namespace canopy {

// The colour map at t in [0, 1] (clamped; NaN counts as 0), sRGB-encoded
// components in [0, 1]: a piecewise-linear approximation of matplotlib's
// viridis (dark blue-violet through teal to yellow), whose luminance rises
// strictly with t. For the legend.
glm::vec3 heat_colour(float t);

// A scale maximum that one outlier cannot wash out: the 99th percentile
// (nearest rank) of `values`, at least 1 (also for no values).
uint32_t heat_scale_max(std::span<const uint32_t> values);

// width x height pixels, row 0 at the top, `values` row-major: pixel i gets
// heat_colour(min(values[i], scale_max) / scale_max), opaque (a scale_max of
// 0 counts as 1). Throws std::invalid_argument unless values.size() ==
// width * height.
Image heat_image(const std::vector<uint32_t>& values, int width, int height, uint32_t scale_max);

// What a heat map shows of per-ray traversal counts.
enum class HeatMetric { Nodes, Triangles };
// counts[i].nodes or .triangles, saturated to 32 bits.
std::vector<uint32_t> heat_values(std::span<const TraversalCounts> counts, HeatMetric metric);

}  // namespace canopy
