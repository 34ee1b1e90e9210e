// Morton codes of the triangles' centroids, the order of the Linear BVH
// (T. Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees,
// and k-d Trees", High Performance Graphics 2012; the Morton-order LBVH of
// Lauterbach et al. 2009).
#pragma once

#include <cstdint>

#include "scene/triangle_soup.h"

namespace canopy::lbvh {

// keys[i]: the 63-bit Morton code of triangle i's centroid in the
// centroids' box; ids[i] = i. Both arrays hold soup.size() elements.
void morton_codes(const TriangleSoup& soup, uint64_t* keys, uint32_t* ids);

}  // namespace canopy::lbvh
