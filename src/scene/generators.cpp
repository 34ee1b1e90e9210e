#include "scene/generators.h"

#include <cmath>
#include <random>

#include <glm/gtc/constants.hpp>

namespace canopy {

void add_uv_sphere(TriangleSoup& soup, const glm::vec3& center, float radius, int slices, int stacks,
                   uint32_t material) {
    auto point = [&](int i, int j) {
        // j = 0 and j = stacks are the poles, shared exactly by their fans.
        if (j == 0) return center + glm::vec3(0.0f, radius, 0.0f);
        if (j == stacks) return center - glm::vec3(0.0f, radius, 0.0f);
        const float theta = glm::pi<float>() * j / stacks;
        const float phi = 2.0f * glm::pi<float>() * (i % slices) / slices;
        return center + radius * glm::vec3(std::sin(theta) * std::cos(phi), std::cos(theta),
                                           std::sin(theta) * std::sin(phi));
    };
    for (int j = 0; j < stacks; ++j) {
        for (int i = 0; i < slices; ++i) {
            glm::vec3 a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1), d = point(i, j + 1);
            if (j != 0) soup.add(a, b, c, material);
            if (j != stacks - 1) soup.add(a, c, d, material);
        }
    }
}

void add_quad(TriangleSoup& soup, const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d,
              uint32_t material) {
    soup.add(a, b, c, material);
    soup.add(a, c, d, material);
}

void add_box(TriangleSoup& soup, const glm::mat4& m, uint32_t material) {
    auto p = [&](float x, float y, float z) { return glm::vec3(m * glm::vec4(x, y, z, 1.0f)); };
    add_quad(soup, p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0), material);  // z = 0
    add_quad(soup, p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1), material);  // z = 1
    add_quad(soup, p(0, 0, 0), p(0, 0, 1), p(0, 1, 1), p(0, 1, 0), material);  // x = 0
    add_quad(soup, p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1), material);  // x = 1
    add_quad(soup, p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1), material);  // y = 0
    add_quad(soup, p(0, 1, 0), p(0, 1, 1), p(1, 1, 1), p(1, 1, 0), material);  // y = 1
}

void add_random_soup(TriangleSoup& soup, const Aabb& bounds, size_t count, float size, uint64_t seed,
                     uint32_t material) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f), sym(-1.0f, 1.0f);
    const glm::vec3 e = bounds.extent();
    auto inside = [&] { return bounds.lo + glm::vec3(unit(rng), unit(rng), unit(rng)) * e; };
    for (size_t i = 0; i < count; ++i) {
        glm::vec3 a = inside();
        glm::vec3 b = size > 0 ? a + size * glm::vec3(sym(rng), sym(rng), sym(rng)) : inside();
        glm::vec3 c = size > 0 ? a + size * glm::vec3(sym(rng), sym(rng), sym(rng)) : inside();
        soup.add(a, b, c, material);
    }
}

void add_terrain(TriangleSoup& soup, int n, uint32_t material) {
    auto h = [&](int i, int j) {
        const float x = float(i) / n, z = float(j) / n;
        return glm::vec3(x, 0.08f * std::sin(9.0f * x) * std::cos(7.0f * z) + 0.03f * std::sin(31.0f * x * z), z);
    };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) add_quad(soup, h(i, j), h(i, j + 1), h(i + 1, j + 1), h(i + 1, j), material);
}

}  // namespace canopy
