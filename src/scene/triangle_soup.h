// World-space triangles: the one input every builder and tracer takes.
//
// Triangle ids are defined here, once: a triangle's id is its index in
// TriangleSoup::triangles. Loaders fill the soup in this order (see scene.h):
// a depth-first walk of the scene's nodes (children in listed order), each
// mesh's primitives in order, each primitive's triangles in index order.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace canopy {

struct Aabb {
    glm::vec3 lo{1e30f};
    glm::vec3 hi{-1e30f};

    void grow(const glm::vec3& p) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
    void grow(const Aabb& b) { lo = glm::min(lo, b.lo); hi = glm::max(hi, b.hi); }
    bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
    glm::vec3 extent() const { return empty() ? glm::vec3(0.0f) : hi - lo; }
    glm::vec3 center() const { return 0.5f * (lo + hi); }
    // Surface area; 0 for an empty box, so empty children never attract rays in SAH.
    float area() const {
        glm::vec3 e = extent();
        return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
    int longest_axis() const {
        glm::vec3 e = extent();
        return (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
    }
};

struct Triangle {
    glm::vec3 v[3];

    Aabb bounds() const {
        Aabb b;
        b.grow(v[0]); b.grow(v[1]); b.grow(v[2]);
        return b;
    }
    glm::vec3 centroid() const { return (v[0] + v[1] + v[2]) * (1.0f / 3.0f); }
};

struct TriangleSoup {
    std::vector<Triangle> triangles;   // index = triangle id
    std::vector<uint32_t> material;    // per triangle, index into Scene::materials

    size_t size() const { return triangles.size(); }
    // Triangle i's material, 0 for a soup without materials.
    uint32_t material_of(size_t i) const { return i < material.size() ? material[i] : 0; }
    Aabb bounds() const {
        Aabb b;
        for (const Triangle& t : triangles) b.grow(t.bounds());
        return b;
    }
    void add(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, uint32_t mat) {
        triangles.push_back(Triangle{{a, b, c}});
        material.push_back(mat);
    }
};

}  // namespace canopy
