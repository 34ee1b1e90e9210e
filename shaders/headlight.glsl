// Shading without scene lights: the eye carries a headlight, which needs no
// shadow rays (the eye sees exactly what it lights). shade.comp shades by it,
// and so do the trace kernels with kShadeHits (the one-wave render), through
// this same function on the same vertices (GpuShadeTriangle's and
// GpuTriangle's are the same floats) and `precise` arithmetic, so both give
// the same pixels.

#define kBackground vec3(0.05, 0.05, 0.08)

// The radiance the headlight returns along unit direction d from a hit on a
// triangle whose (v1 - v0) x (v2 - v0) is n (`precise`), of a material with
// this emission and albedo (GpuMaterial's; either side), emission included.
// A triangle whose float normal vanishes (never hit: zero-area triangles are
// in no structure) gets the ambient part alone.
vec3 headlit_normal(vec3 emissive, vec3 albedo, vec3 n, vec3 d) {
    precise float n2 = dot(n, n);
    precise float facing = n2 > 0.0 ? abs(dot(n, d)) / sqrt(n2) : 0.0;
    return emissive + albedo * (0.1 + 0.9 * facing);
}

// The same from the triangle's vertices.
vec3 headlit(vec3 emissive, vec3 albedo, vec3 v0, vec3 v1, vec3 v2, vec3 d) {
    precise vec3 n = cross(v1 - v0, v2 - v0);
    return headlit_normal(emissive, albedo, n, d);
}
