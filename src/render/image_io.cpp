#include "render/image_io.h"

#include <cstring>
#include <stdexcept>

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include "scene/scene.h"
#include "util/input_file.h"
#include "util/output_file.h"

namespace canopy {

void write_png(const std::string& path, const Image& image) {
    std::string png;
    auto append = [](void* context, void* data, int size) {
        static_cast<std::string*>(context)->append(static_cast<const char*>(data), size_t(size));
    };
    if (!stbi_write_png_to_func(append, &png, image.width, image.height, 4, image.pixels.data(), image.width * 4))
        throw std::runtime_error(path + ": cannot encode the PNG");
    write_file_atomically(path, png);
}

Image read_png(const std::string& path) {
    check_input_path(path, "PNG");
    int w = 0, h = 0, n = 0;
    unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 4);
    if (!data) throw InputError(path + ": cannot read the image (" + stbi_failure_reason() + ")");
    Image image{w, h, std::vector<uint32_t>(size_t(w) * h)};
    std::memcpy(image.pixels.data(), data, image.pixels.size() * 4);
    stbi_image_free(data);
    return image;
}

}  // namespace canopy
