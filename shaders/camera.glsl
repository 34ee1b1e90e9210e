// The primary ray of an image's pixel: from the eye through the pixel's
// centre, row 0 at the top (CameraParams, layout.h; the ray's origin is the
// eye, tmin 0 and tmax +inf). camera.comp writes it to the ray buffer; the
// one-wave trace kernel (kShadeHits) makes its own rays with this function
// instead, `precise` in both, so that the two trace the same rays bit for bit
// (and the one-wave pixels stay the shade pass's).
vec3 camera_dir(vec3 forward, vec3 right, vec3 up, float aspect, float tan_half_fov, uint width, uint height,
                uint pixel) {
    uint x = pixel % width, y = pixel / width;
    precise float sx = (2.0 * (float(x) + 0.5) / float(width) - 1.0) * aspect * tan_half_fov;
    precise float sy = (1.0 - 2.0 * (float(y) + 0.5) / float(height)) * tan_half_fov;
    precise vec3 dir = normalize(forward + sx * right + sy * up);
    return dir;
}
