# The BVH family's own kernel variants (CMakeLists.txt): the speculative
# any-hit walks (CANOPY_SPECULATIVE, traverse_bvh.glsl), for devices with
# subgroup votes in compute shaders.
set(family_variants speculative)
