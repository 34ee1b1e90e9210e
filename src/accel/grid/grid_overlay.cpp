#include "accel/grid/grid_overlay.h"

#include "accel/ray.h"

namespace canopy {

std::vector<Aabb> grid_cells(const FlatGrid& grid, size_t limit, size_t* left_out) {
    std::vector<Aabb> out;
    const gl::GpuGridHeader& h = grid.header;
    const glm::ivec3 res(int(h.res_x), int(h.res_y), int(h.res_z));
    const size_t cells = size_t(h.cell_count);
    size_t skipped = 0;
    if (grid.data.size() < cells + 1 || cells != size_t(res.x) * size_t(res.y) * size_t(res.z)) {
        if (left_out) *left_out = 0;
        return out;
    }
    const glm::vec3 lo = to_glm(h.lo), hi = to_glm(h.hi), size = to_glm(h.cell_size);
    // The builder's cell planes (grid_builder.cpp): lo + i * cell_size, hi for the last.
    auto plane = [&](int a, int i) { return i == res[a] ? hi[a] : lo[a] + float(i) * size[a]; };
    size_t c = 0;
    for (int z = 0; z < res.z; ++z) {
        for (int y = 0; y < res.y; ++y) {
            for (int x = 0; x < res.x; ++x, ++c) {
                if (grid.data[c + 1] <= grid.data[c]) continue;
                if (out.size() >= limit) {
                    ++skipped;
                    continue;
                }
                const glm::ivec3 i(x, y, z);
                Aabb b;
                for (int a = 0; a < 3; ++a) {
                    b.lo[a] = plane(a, i[a]);
                    b.hi[a] = plane(a, i[a] + 1);
                }
                out.push_back(b);
            }
        }
    }
    if (left_out) *left_out = skipped;
    return out;
}

}  // namespace canopy
