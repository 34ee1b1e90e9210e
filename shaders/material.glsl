// A material as the kernels read it: GpuMaterial's four 16-byte words, in
// field order, through the includer's MATERIAL_WORD(i) (texels: see
// scene_buffers.glsl). Fields a kernel does not use cost no fetch (the
// compiler drops unused texel fetches).
struct Material {
    vec4 diffuse, emissive, f0, albedo;
};

Material material(uint m) {
    return Material(uintBitsToFloat(MATERIAL_WORD(4u * m)), uintBitsToFloat(MATERIAL_WORD(4u * m + 1u)),
                    uintBitsToFloat(MATERIAL_WORD(4u * m + 2u)), uintBitsToFloat(MATERIAL_WORD(4u * m + 3u)));
}
