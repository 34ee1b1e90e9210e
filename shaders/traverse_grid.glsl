// 3D-DDA closest-hit traversal of the uniform grid (J. Amanatides and A. Woo,
// "A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987); the
// includer declares `grid` (GpuGridHeader), `grid_data` (cell_count + 1 offsets,
// then the refs) and `triangles`. Mirrors trace_closest_cpu(const FlatGrid&,
// const Ray&) in src/accel/grid_traversal.cpp operation by operation.
//
// The ray is clipped to the grid box, its entry point's cell found, and the
// cells it crosses visited in order: t_next[a] is the distance at which the ray
// crosses the next cell plane of axis a, so the current cell spans
// [t_enter, t_exit = min(t_next)]. t_next is recomputed from the plane itself
// (lo + i * cell_size, hi for the last plane: the builder's cell bounds) at each
// step rather than accumulated by adding t_delta = cell_size / |dir|, so its
// rounding stays a few ulps however many cells the ray crosses: the builder's
// cell epsilon covers that, and a triangle is never missed in the cell where
// the ray meets it.
//
// Hits and the mailbox: every hit found is kept as the best so far, even one
// beyond the current cell's t_exit (a triangle that reaches into later cells);
// later tests run with tmax = best, so a closer hit in a later cell still
// replaces it, and the walk stops after the first cell whose t_exit >= best
// (no later cell can hold a closer hit). Hence retesting a triangle can never
// change the answer (a hit then had t < best, so now best <= t; a miss stays a
// miss as best only shrinks), and every tested triangle goes into the mailbox,
// a ring of the last kGridMailbox ids, to skip repeats in adjacent cells.
//
// An axis along which the ray does not move (|dir| < 1e-20, RayPrep's
// threshold) never steps (t_next = inf). The walk takes at most
// res_x + res_y + res_z + 3 steps, so it ends even for NaN rays.

#define kGridMailbox 8

float grid_cell_plane(float lo, float hi, float cell_size, uint res, uint i) {
    precise float p = lo + float(i) * cell_size;
    return i == res ? hi : p;
}

void trace_closest_grid(RayPrep r, out float hit_t, out uint hit_id, out float hit_u, out float hit_v) {
    hit_t = kInfinity; hit_id = kNoHit; hit_u = 0.0; hit_v = 0.0;
    float best = r.tmax;
    vec3 lo = grid.lo, hi = grid.hi, cs = grid.cell_size, inv_cell = grid.inv_cell;
    uint res[3] = uint[3](grid.res_x, grid.res_y, grid.res_z);
    uint ref_base = grid.cell_count + 1u;

    // Clip to the grid box. An axis the ray does not move along bounds nothing
    // if the origin lies in its slab.
    float t_enter = r.tmin, t_leave = r.tmax;
    bool frozen[3];
    for (int a = 0; a < 3; ++a) {
        frozen[a] = abs(r.dir[a]) < 1e-20;
        if (frozen[a]) {
            if (r.org[a] < lo[a] || r.org[a] > hi[a]) return;
        } else {
            precise float t0 = (lo[a] - r.org[a]) * r.inv_dir[a];
            precise float t1 = (hi[a] - r.org[a]) * r.inv_dir[a];
            t_enter = max(t_enter, min(t0, t1));
            t_leave = min(t_leave, max(t0, t1) * kBoxFarScale);
        }
    }
    if (!(t_enter <= t_leave)) return;

    // Starting cell from the entry point, clamped at the faces (NaN to 0); the
    // next plane crossing per axis.
    int cell[3];
    int step[3];
    float t_next[3];
    for (int a = 0; a < 3; ++a) {
        precise float p = r.org[a] + t_enter * r.dir[a];
        precise float f = floor((p - lo[a]) * inv_cell[a]);
        if (!(f >= 0.0)) f = 0.0;
        if (f > float(res[a] - 1u)) f = float(res[a] - 1u);
        cell[a] = int(f);
        if (frozen[a]) {
            step[a] = 0;
            t_next[a] = kInfinity;
        } else {
            step[a] = r.dir[a] > 0.0 ? 1 : -1;
            int plane = r.dir[a] > 0.0 ? cell[a] + 1 : cell[a];
            precise float tn = (grid_cell_plane(lo[a], hi[a], cs[a], res[a], uint(plane)) - r.org[a]) * r.inv_dir[a];
            t_next[a] = tn;
        }
    }

    uint mailbox[kGridMailbox];
    for (int m = 0; m < kGridMailbox; ++m) mailbox[m] = kNoHit;
    uint mail_head = 0u;
    int max_steps = int(res[0] + res[1] + res[2]) + 3;
    for (int s = 0; s < max_steps; ++s) {
        float t_exit = min(t_next[0], min(t_next[1], t_next[2]));
        uint c = uint(cell[0]) + res[0] * (uint(cell[1]) + res[1] * uint(cell[2]));
        uint begin = grid_data[c], end = grid_data[c + 1u];
        for (uint k = begin; k < end; ++k) {
            uint id = grid_data[ref_base + k];
            bool seen = false;
            for (int m = 0; m < kGridMailbox; ++m) seen = seen || mailbox[m] == id;
            if (seen) continue;
            mailbox[mail_head & uint(kGridMailbox - 1)] = id;
            ++mail_head;
            float t, u, v;
            if (intersect_triangle(r, triangles[id].v0, triangles[id].v1, triangles[id].v2, best, t, u, v)) {
                best = t;
                hit_t = t; hit_id = triangles[id].id; hit_u = u; hit_v = v;
            }
        }
        if (best <= t_exit) break;
        int a = t_next[0] <= t_next[1] && t_next[0] <= t_next[2] ? 0 : (t_next[1] <= t_next[2] ? 1 : 2);
        cell[a] += step[a];
        if (cell[a] < 0 || cell[a] >= int(res[a])) break;
        int plane = step[a] > 0 ? cell[a] + 1 : cell[a];
        precise float tn = (grid_cell_plane(lo[a], hi[a], cs[a], res[a], uint(plane)) - r.org[a]) * r.inv_dir[a];
        t_next[a] = tn;
    }
}
