// The ray and hit file formats of `canopy trace` (see README.md):
//   binary ray: 8 little-endian float32, ox oy oz dx dy dz tmin tmax (32 bytes)
//   binary hit: float t, uint32 triangle_id, float u, float v (16 bytes);
//               a miss is triangle_id 0xFFFFFFFF with t = +inf
//   text: the same fields, whitespace-separated, one record per line.
#pragma once

#include <string>
#include <vector>

#include "accel/ray.h"

namespace canopy {

// Throws InputError naming the file and the problem.
std::vector<Ray> read_rays(const std::string& path, bool text);
void write_rays(const std::string& path, const std::vector<Ray>& rays, bool text);
std::vector<Hit> read_hits(const std::string& path, bool text);
void write_hits(const std::string& path, const std::vector<Hit>& hits, bool text);

}  // namespace canopy
