// The tracers `canopy verify` can hold to its cases: one of our structures on
// the CPU reference traversal or on the GPU, or Embree (ROBUST or its default
// mode), each made afresh for every case's triangles.
#pragma once

#include <memory>

#include "accel/accuracy.h"
#include "accel/structure.h"
#include "gpu/context.h"
#include "verify/verify.h"

namespace canopy::verify {

std::unique_ptr<TracerFactory> cpu_tracers(const StructureType& type, const Accuracy& accuracy, const Params& build = {});
std::unique_ptr<TracerFactory> gpu_tracers(gpu::Context& ctx, const StructureType& type, const Accuracy& accuracy,
                                           const Params& build = {});
// RTC_SCENE_FLAG_ROBUST when `robust`; `accuracy` is the mode whose origin
// method the secondary-ray cases apply.
std::unique_ptr<TracerFactory> embree_tracers(const Accuracy& accuracy, bool robust);

}  // namespace canopy::verify
