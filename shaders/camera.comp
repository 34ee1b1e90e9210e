#version 450
#extension GL_GOOGLE_include_directive : require
// Camera kernel: one primary ray per pixel through the pixel's centre, row 0 at
// the top of the image.
#include "layout.h"

layout(local_size_x = kGroupSize) in;

// The GpuRay records written as two 16-byte vectors each (origin, tmin; dir,
// tmax: layout.h's offsets), which llvmpipe stores in two wide writes instead
// of eight scalar ones.
layout(std430, set = 0, binding = kCameraBindingRays) writeonly buffer Rays { vec4 ray_words[]; };
layout(push_constant) uniform Push { CameraParams cam; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= cam.count) return;
    uint pixel = cam.first_pixel + i;
    uint x = pixel % cam.width, y = pixel / cam.width;
    float sx = (2.0 * (float(x) + 0.5) / float(cam.width) - 1.0) * cam.aspect * cam.tan_half_fov;
    float sy = (1.0 - 2.0 * (float(y) + 0.5) / float(cam.height)) * cam.tan_half_fov;
    ray_words[2u * i] = vec4(cam.eye, 0.0);
    ray_words[2u * i + 1u] = vec4(normalize(cam.forward + sx * cam.right + sy * cam.up), uintBitsToFloat(0x7F800000u));
}
