// Procedural geometry: the built-in scene and the generated test and benchmark
// scenes are made of these.
#pragma once

#include <cstdint>

#include "scene/triangle_soup.h"

namespace canopy {

// A closed UV sphere: `slices` around, `stacks` from pole to pole; faces out.
void add_uv_sphere(TriangleSoup& soup, const glm::vec3& center, float radius, int slices, int stacks, uint32_t material);

// A closed box, its 8 corners given by `transform` applied to the unit cube
// [0,1]^3; 12 triangles facing out (for transforms that keep orientation).
void add_box(TriangleSoup& soup, const glm::mat4& transform, uint32_t material);

// A quad a, b, c, d (in order around it) as two triangles (a, b, c), (a, c, d).
void add_quad(TriangleSoup& soup, const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d,
              uint32_t material);

// `count` triangles with vertices uniform in `bounds`, each vertex within
// `size` of the triangle's first vertex (size <= 0: anywhere in the box).
void add_random_soup(TriangleSoup& soup, const Aabb& bounds, size_t count, float size, uint64_t seed,
                     uint32_t material);

// A height field over [0,1]^2 in x, z (y up) of n x n cells, 2 n^2 triangles,
// with smooth hills: a large closed-form mesh for GPU tests and benchmarks.
void add_terrain(TriangleSoup& soup, int n, uint32_t material);

}  // namespace canopy
