// The triangle test in the includer's kTriangleTest mode (a specialisation
// constant; src/accel/accuracy.h). Accepts r.tmin <= t < tmax; u, v weight v1
// and v2 (Embree's convention). Mirrors src/accel/intersect.h.

// Watertight ray-triangle test of Woop, Benthin and Wald, JCGT 2(1), 2013,
// every product `precise` (in the precise kernel variants): a contracted edge
// function is no longer exactly antisymmetric between the two triangles of an
// edge, and rays through it leak.
bool intersect_triangle_watertight(RayPrep r, vec3 v0, vec3 v1, vec3 v2, float tmax,
                                   out float t_out, out float u_out, out float v_out) {
    CANOPY_PRECISE vec3 a = v0 - r.org, b = v1 - r.org, c = v2 - r.org;
    CANOPY_PRECISE float ax = a[r.kx] - r.shear.x * a[r.kz], ay = a[r.ky] - r.shear.y * a[r.kz];
    CANOPY_PRECISE float bx = b[r.kx] - r.shear.x * b[r.kz], by = b[r.ky] - r.shear.y * b[r.kz];
    CANOPY_PRECISE float cx = c[r.kx] - r.shear.x * c[r.kz], cy = c[r.ky] - r.shear.y * c[r.kz];
    CANOPY_PRECISE float u = cx * by - cy * bx;
    CANOPY_PRECISE float v = ax * cy - ay * cx;
    CANOPY_PRECISE float w = bx * ay - by * ax;
    t_out = kInfinity; u_out = 0.0; v_out = 0.0;
    if ((u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0)) return false;
    CANOPY_PRECISE float det = u + v + w;
    if (det == 0.0) return false;
    CANOPY_PRECISE float az = r.shear.z * a[r.kz], bz = r.shear.z * b[r.kz], cz = r.shear.z * c[r.kz];
    CANOPY_PRECISE float t = (u * az + v * bz + w * cz) / det;
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = v / det;
    v_out = w / det;
    return true;
}

// Moller and Trumbore, JGT 2(1), 1997, no epsilon on the determinant.
bool intersect_triangle_mt(RayPrep r, vec3 v0, vec3 v1, vec3 v2, float tmax,
                           out float t_out, out float u_out, out float v_out) {
    t_out = kInfinity; u_out = 0.0; v_out = 0.0;
    CANOPY_PRECISE vec3 e1 = v1 - v0, e2 = v2 - v0;
    CANOPY_PRECISE vec3 pv = cross(r.dir, e2);
    CANOPY_PRECISE float det = dot(e1, pv);
    if (det == 0.0) return false;
    float inv_det = 1.0 / det;
    CANOPY_PRECISE vec3 s = r.org - v0;
    CANOPY_PRECISE float u = dot(s, pv) * inv_det;
    if (!(u >= 0.0 && u <= 1.0)) return false;
    CANOPY_PRECISE vec3 q = cross(s, e1);
    CANOPY_PRECISE float v = dot(r.dir, q) * inv_det;
    if (!(v >= 0.0 && u + v <= 1.0)) return false;
    CANOPY_PRECISE float t = dot(e2, q) * inv_det;
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = u;
    v_out = v;
    return true;
}

bool intersect_triangle(RayPrep r, vec3 v0, vec3 v1, vec3 v2, float tmax,
                        out float t_out, out float u_out, out float v_out) {
    if (kTriangleTest == kTriangleWatertight) return intersect_triangle_watertight(r, v0, v1, v2, tmax, t_out, u_out, v_out);
    return intersect_triangle_mt(r, v0, v1, v2, tmax, t_out, u_out, v_out);
}
