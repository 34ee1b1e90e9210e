// Brute force over the soup on the CPU, the ground truth that the tests hold
// every structure's traversal to.
#pragma once

#include "accel/accuracy.h"
#include "accel/ray.h"
#include "scene/triangle_soup.h"

namespace canopy {

// Every triangle, same triangle test: the definition of the right answer.
Hit trace_closest_brute_force(const TriangleSoup& soup, const Ray& ray, const Accuracy& accuracy = {});

}  // namespace canopy
