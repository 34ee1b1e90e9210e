// Images in and out: 8-bit sRGB RGBA, row 0 at the top.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace canopy {

struct Image {
    int width = 0, height = 0;
    std::vector<uint32_t> pixels;  // 0xAABBGGRR, i.e. bytes R, G, B, A in memory
};

// Replaces `path` whole or not at all (write_file_atomically); throws
// InputError naming the file when it cannot be written.
void write_png(const std::string& path, const Image& image);
// Throws InputError naming the file when it cannot be read.
Image read_png(const std::string& path);

}  // namespace canopy
