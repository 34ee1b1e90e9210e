#version 450
#extension GL_GOOGLE_include_directive : require
// Camera kernel: one primary ray per pixel through the pixel's centre, row 0 at
// the top of the image.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

layout(std430, set = 0, binding = kCameraBindingRays) writeonly buffer Rays { GpuRay rays[]; };
layout(std430, set = 0, binding = kCameraBindingStatus) buffer Status { uint still; };
layout(push_constant) uniform Push { CameraParams cam; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= cam.count) return;
    uint pixel = cam.first_pixel + i;
    uint x = pixel % cam.width, y = pixel / cam.width;
    float sx = (2.0 * (float(x) + 0.5) / float(cam.width) - 1.0) * cam.aspect * cam.tan_half_fov;
    float sy = (1.0 - 2.0 * (float(y) + 0.5) / float(cam.height)) * cam.tan_half_fov;
    rays[i].origin = cam.eye;
    rays[i].tmin = 0.0;
    vec3 dir = normalize(cam.forward + sx * cam.right + sy * cam.up);
    rays[i].dir = dir;
    // A ray that does not move along an axis (an axis-aligned view's centre
    // row or column): the trace kernels need their code for it (layout.h).
    if (still_axis(dir)) atomicOr(still, 1u);
    rays[i].tmax = uintBitsToFloat(0x7F800000u);  // +inf
}
