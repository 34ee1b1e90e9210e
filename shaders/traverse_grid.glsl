// PLACEHOLDER: 3D-DDA traversal of the uniform grid, being written.
void trace_closest_grid(RayPrep r, out float hit_t, out uint hit_id, out float hit_u, out float hit_v) {
    hit_t = kInfinity; hit_id = kNoHit; hit_u = 0.0; hit_v = 0.0;
}
