// The triangle test in the includer's kTriangleTest mode (a specialisation
// constant; src/accel/accuracy.h). Accepts r.tmin <= t < tmax; u, v weight v1
// and v2 (Embree's convention). Mirrors src/accel/intersect.h.

// a * b - c * d rounded about once: each product split exactly into a float
// and its error (Dekker 1971, Veltkamp's splitting; intersect.h), no fma(),
// which Vulkan lets a driver compute as a multiply and an add.
void two_product(float a, float b, out float p, out float e) {
    CANOPY_PRECISE float pp = a * b;
    CANOPY_PRECISE float ca = 4097.0 * a, cb = 4097.0 * b;
    CANOPY_PRECISE float ah = ca - (ca - a), bh = cb - (cb - b);
    CANOPY_PRECISE float al = a - ah, bl = b - bh;
    CANOPY_PRECISE float ee = al * bl - (((pp - ah * bh) - al * bh) - ah * bl);
    p = pp;
    e = ee;
}

float difference_of_products(float a, float b, float c, float d) {
    float ab, ab_err, cd, cd_err;
    two_product(a, b, ab, ab_err);
    two_product(c, d, cd, cd_err);
    CANOPY_PRECISE float r = (ab - cd) + (ab_err - cd_err);
    return r;
}

// Where the ray meets the triangle's plane: a = v0 - o (intersect.h).
float plane_t(vec3 a, vec3 v0, vec3 v1, vec3 v2, vec3 dir) {
    CANOPY_PRECISE vec3 e1 = v1 - v0, e2 = v2 - v0;
    float nx = difference_of_products(e1.y, e2.z, e1.z, e2.y);
    float ny = difference_of_products(e1.z, e2.x, e1.x, e2.z);
    float nz = difference_of_products(e1.x, e2.y, e1.y, e2.x);
    CANOPY_PRECISE float t = ((nx * a.x + ny * a.y) + nz * a.z) / ((nx * dir.x + ny * dir.y) + nz * dir.z);
    return t;
}

// Watertight ray-triangle test of Woop, Benthin and Wald, JCGT 2(1), 2013,
// every product `precise` (in the precise kernel variants): a contracted edge
// function is no longer exactly antisymmetric between the two triangles of an
// edge, and rays through it leak. t (kTriangleWatertight) from the triangle's
// plane relative to the ray origin, or (kTriangleWoop) the paper's, from the
// sheared coordinates, which loses t's bits far from the origin (intersect.h).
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
    CANOPY_PRECISE float t;
    if (kTriangleTest == kTriangleWoop) {
        CANOPY_PRECISE float az = r.shear.z * a[r.kz], bz = r.shear.z * b[r.kz], cz = r.shear.z * c[r.kz];
        t = (u * az + v * bz + w * cz) / det;
    } else {
        t = plane_t(a, v0, v1, v2, r.dir);
    }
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
    if (kTriangleTest != kTriangleMollerTrumbore) return intersect_triangle_watertight(r, v0, v1, v2, tmax, t_out, u_out, v_out);
    return intersect_triangle_mt(r, v0, v1, v2, tmax, t_out, u_out, v_out);
}
