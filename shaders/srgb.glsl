// Linear radiance, clamped to [0, 1], to an sRGB RGBA8 pixel (R in the low byte).
//
// Above the linear segment, 1.055 * c^(1/2.4) - 0.055 is a polynomial of
// degree 5 in t = c^(1/4) (two square roots), fitted here on Chebyshev nodes
// of t over [0.0031308^(1/4), 1]: at most 0.002 of an 8-bit step from the
// exact curve in float, so the rounded byte differs from the exact one only
// for a value within 0.002 of a step's midpoint (0.09% of values in [0, 1]).
// llvmpipe compiles pow() to a log2 and an exp2 polynomial with range
// reduction; this is two roots and five multiply-adds.
float to_srgb(float c) {
    c = clamp(c, 0.0, 1.0);
    float t = sqrt(sqrt(c));
    float p = ((((-0.0653806371 * t + 0.280971055) * t - 0.567387739) * t + 1.24977997) * t + 0.163495493) * t -
              0.0614833354;
    return c <= 0.0031308 ? 12.92 * c : p;
}

uint srgb_pixel(vec3 color) {
    uvec3 c = uvec3(round(255.0 * vec3(to_srgb(color.r), to_srgb(color.g), to_srgb(color.b))));
    return c.r | (c.g << 8) | (c.b << 16) | (255u << 24);
}
