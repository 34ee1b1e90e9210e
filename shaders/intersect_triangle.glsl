// Watertight ray-triangle test of Woop, Benthin and Wald, JCGT 2(1), 2013.
// Accepts r.tmin <= t < tmax; u, v weight v1 and v2 (Embree's convention).
// Mirrors intersect_triangle in src/accel/intersect.h.
bool intersect_triangle(RayPrep r, vec3 v0, vec3 v1, vec3 v2, float tmax,
                        out float t_out, out float u_out, out float v_out) {
    vec3 a = v0 - r.org, b = v1 - r.org, c = v2 - r.org;
    float ax = a[r.kx] - r.shear.x * a[r.kz], ay = a[r.ky] - r.shear.y * a[r.kz];
    float bx = b[r.kx] - r.shear.x * b[r.kz], by = b[r.ky] - r.shear.y * b[r.kz];
    float cx = c[r.kx] - r.shear.x * c[r.kz], cy = c[r.ky] - r.shear.y * c[r.kz];
    float u = cx * by - cy * bx;
    float v = ax * cy - ay * cx;
    float w = bx * ay - by * ax;
    t_out = kInfinity; u_out = 0.0; v_out = 0.0;
    if ((u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0)) return false;
    float det = u + v + w;
    if (det == 0.0) return false;
    float az = r.shear.z * a[r.kz], bz = r.shear.z * b[r.kz], cz = r.shear.z * c[r.kz];
    float t = (u * az + v * bz + w * cz) / det;
    if (!(t >= r.tmin && t < tmax)) return false;
    t_out = t;
    u_out = v / det;
    v_out = w / det;
    return true;
}
