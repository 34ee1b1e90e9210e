#version 450
#extension GL_GOOGLE_include_directive : require
// Camera kernel: one primary ray per pixel through the pixel's centre, row 0 at
// the top of the image.
#include "layout.h"
#include "camera.glsl"

layout(local_size_x = kCameraGroupSize) in;

// A GpuRay as two 16-byte words in its field order (layout.h), one store each
// instead of one per field.
layout(std430, set = 0, binding = kCameraBindingRays) writeonly buffer Rays { uvec4 ray_words[]; };
layout(std430, set = 0, binding = kCameraBindingStatus) buffer Status { uint still; };
layout(push_constant) uniform Push { CameraParams cam; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= cam.count) return;
    vec3 dir = camera_dir(cam.forward, cam.right, cam.up, cam.aspect, cam.tan_half_fov, cam.width, cam.height,
                          tile_pixel(cam.first_row, cam.first_col, cam.width, i));
    ray_words[2u * i] = record_word(cam.eye, 0.0);                          // origin, tmin
    ray_words[2u * i + 1u] = record_word(dir, uintBitsToFloat(0x7F800000u));  // dir, tmax = +inf
    // A ray that does not move along an axis (an axis-aligned view's centre
    // row or column): the trace kernels need their code for it (layout.h).
    if (still_axis(dir)) atomicOr(still, 1u);
}
