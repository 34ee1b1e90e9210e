// The primary ray of an image's pixel: from the eye through the pixel's
// centre, row 0 at the top (CameraParams, layout.h; the ray's origin is the
// eye, tmin 0 and tmax +inf). camera.comp writes it to the ray buffer; the
// one-wave trace kernel (kShadeHits) makes its own rays with this function
// instead, `precise` in both, so that the two trace the same rays bit for bit
// (and the one-wave pixels stay the shade pass's).

// The column and row of the tile's i-th pixel, the tile starting at
// (first_col, first_row) of an image `width` pixels wide. Without an integer
// division, which llvmpipe does one lane at a time (about 1 ms of the camera
// kernel's 6 for 800x600 rays): first_col + i is below 2^23 (layout.h), so it
// is exact as a float and the float quotient is within a row or two of the
// true one, which the loops then reach.
uvec2 tile_pixel(uint first_row, uint first_col, uint width, uint i) {
    uint p = first_col + i;
    uint q = uint(float(p) / float(width));
    int r = int(p) - int(q * width);
    while (r < 0) {
        q -= 1u;
        r += int(width);
    }
    while (r >= int(width)) {
        q += 1u;
        r -= int(width);
    }
    return uvec2(uint(r), first_row + q);
}

vec3 camera_dir(vec3 forward, vec3 right, vec3 up, float aspect, float tan_half_fov, uint width, uint height,
                uvec2 xy) {
    precise float sx = (2.0 * (float(xy.x) + 0.5) / float(width) - 1.0) * aspect * tan_half_fov;
    precise float sy = (1.0 - 2.0 * (float(xy.y) + 0.5) / float(height)) * tan_half_fov;
    precise vec3 dir = normalize(forward + sx * right + sy * up);
    return dir;
}
