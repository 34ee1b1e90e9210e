#include "view/heatmap.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace canopy {
namespace {

// Viridis sampled at t = 0, 0.1, ..., 1 (sRGB, 0-255): linear between these
// eleven knots stays within a few 8-bit steps of the full map, and as each
// knot is lighter than the one before, luminance rises strictly along it.
constexpr int kKnots = 11;
constexpr uint8_t kViridis[kKnots][3] = {
    {0x44, 0x01, 0x54}, {0x48, 0x24, 0x75}, {0x41, 0x44, 0x87}, {0x35, 0x5F, 0x8D}, {0x2A, 0x78, 0x8E}, {0x21, 0x91, 0x8C},
    {0x22, 0xA8, 0x84}, {0x44, 0xBF, 0x70}, {0x7A, 0xD1, 0x51}, {0xBD, 0xDF, 0x26}, {0xFD, 0xE7, 0x25}};

glm::vec3 knot(int k) { return glm::vec3(kViridis[k][0], kViridis[k][1], kViridis[k][2]) / 255.0f; }

uint32_t to_byte(float c) { return uint32_t(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f)); }

}  // namespace

glm::vec3 heat_colour(float t) {
    if (!(t > 0.0f)) return knot(0);  // NaN too
    if (t >= 1.0f) return knot(kKnots - 1);
    const float x = t * float(kKnots - 1);
    const int k = std::min(int(x), kKnots - 2);
    return glm::mix(knot(k), knot(k + 1), x - float(k));
}

uint32_t heat_scale_max(std::span<const uint32_t> values) {
    if (values.empty()) return 1;
    std::vector<uint32_t> v(values.begin(), values.end());
    // Nearest rank: the smallest value with at least 99% of them at or below it.
    const size_t rank = (v.size() * 99 + 99) / 100;  // ceil(0.99 n), at least 1
    std::nth_element(v.begin(), v.begin() + ptrdiff_t(rank - 1), v.end());
    return std::max<uint32_t>(v[rank - 1], 1);
}

Image heat_image(const std::vector<uint32_t>& values, int width, int height, uint32_t scale_max) {
    if (width < 0 || height < 0 || values.size() != size_t(width) * size_t(height))
        throw std::invalid_argument("heat_image: " + std::to_string(values.size()) + " values for " +
                                    std::to_string(width) + " x " + std::to_string(height) + " pixels");
    const uint32_t scale = std::max<uint32_t>(scale_max, 1);
    // One colour per value up to the scale (clamped above), looked up, not
    // recomputed per pixel; a scale too large for a table is computed directly.
    constexpr uint32_t kMaxTable = 1u << 16;
    std::vector<uint32_t> table;
    auto colour = [&](uint32_t value) {
        const glm::vec3 c = heat_colour(float(double(std::min(value, scale)) / double(scale)));
        return to_byte(c.r) | to_byte(c.g) << 8 | to_byte(c.b) << 16 | 0xFFu << 24;
    };
    if (scale < kMaxTable) {
        table.resize(size_t(scale) + 1);
        for (uint32_t v = 0; v <= scale; ++v) table[v] = colour(v);
    }
    Image image;
    image.width = width;
    image.height = height;
    image.pixels.resize(values.size());
    for (size_t i = 0; i < values.size(); ++i)
        image.pixels[i] = table.empty() ? colour(values[i]) : table[std::min(values[i], scale)];
    return image;
}

std::vector<uint32_t> heat_values(std::span<const TraversalCounts> counts, HeatMetric metric) {
    std::vector<uint32_t> v(counts.size());
    for (size_t i = 0; i < counts.size(); ++i) {
        const uint64_t n = metric == HeatMetric::Nodes ? counts[i].nodes : counts[i].triangles;
        v[i] = uint32_t(std::min<uint64_t>(n, UINT32_MAX));
    }
    return v;
}

}  // namespace canopy
