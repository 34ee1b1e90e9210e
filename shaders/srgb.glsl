// Linear radiance, clamped to [0, 1], to an sRGB RGBA8 pixel (R in the low byte).
float to_srgb(float c) {
    c = clamp(c, 0.0, 1.0);
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1.0 / 2.4) - 0.055;
}

uint srgb_pixel(vec3 color) {
    uvec3 c = uvec3(round(255.0 * vec3(to_srgb(color.r), to_srgb(color.g), to_srgb(color.b))));
    return c.r | (c.g << 8) | (c.b << 16) | (255u << 24);
}
