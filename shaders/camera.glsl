// The primary ray of an image's pixel: from the eye through the pixel's
// centre, row 0 at the top (CameraParams, layout.h; the ray's origin is the
// eye, tmin 0 and tmax +inf). camera.comp writes it to the ray buffer; the
// trace kernels with kCameraRays make their own rays with this function
// instead, and shade.comp a primary wave's directions, `precise` in all, so
// that every path traces and shades the same rays bit for bit.

// The column and row of the tile's i-th pixel, the tile starting at
// (first_col, first_row) of an image `width` pixels wide. (A float quotient
// corrected by a step, instead of the integer division llvmpipe does lane by
// lane, saved about 0.2 of the camera kernel's 5.5 ms for 800x600 rays: not
// kept.)
uvec2 tile_pixel(uint first_row, uint first_col, uint width, uint i) {
    uint p = first_col + i;
    return uvec2(p % width, first_row + p / width);
}

vec3 camera_dir(vec3 forward, vec3 right, vec3 up, float aspect, float tan_half_fov, uint width, uint height,
                uvec2 xy) {
    precise float sx = (2.0 * (float(xy.x) + 0.5) / float(width) - 1.0) * aspect * tan_half_fov;
    precise float sy = (1.0 - 2.0 * (float(xy.y) + 0.5) / float(height)) * tan_half_fov;
    precise vec3 dir = normalize(forward + sx * right + sy * up);
    return dir;
}
