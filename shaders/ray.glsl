// Per-ray values the box and triangle tests reuse (mirrors RayPrep in
// src/accel/intersect.h). The includer declares kBoxTest and kStillRays
// (specialisation constants, layout.h's kBox* and kSpecStillRays).

// `precise` (SPIR-V NoContraction) on the arithmetic whose rounding the robust
// tests depend on; the contracted kernel variants (CANOPY_CONTRACTED, the
// Moller-Trumbore modes) leave the compiler free to fuse it.
#ifdef CANOPY_CONTRACTED
#define CANOPY_PRECISE
#else
#define CANOPY_PRECISE precise
#endif

struct RayPrep {
    vec3 org;
    vec3 dir;
    vec3 inv_dir;
    vec3 org_inv;     // plain box test: org * inv_dir
    bvec3 still;      // robust box test: |dir| < 1e-20 on that axis, the ray does not move along it
    bool any_still;
    int kx, ky, kz;   // watertight test: kz is the axis of largest |dir|
    vec3 shear;       // (dir[kx]/dir[kz], dir[ky]/dir[kz], 1/dir[kz])
    float tmin;
    float tmax;
};

#define kInfinity uintBitsToFloat(0x7F800000u)

// Finite by its bits (not by isinf/isnan, which a compiler may fold away when
// it assumes no infinities or NaNs).
bool finite_bits(float x) { return (floatBitsToUint(x) & 0x7F800000u) != 0x7F800000u; }

RayPrep prepare_ray(vec3 org, vec3 dir, float tmin, float tmax) {
    RayPrep r;
    r.org = org;
    r.dir = dir;
    r.tmin = tmin;
    r.tmax = tmax;
    bool robust = kBoxTest == kBoxRobust;
    if (robust) {
        // NaN or infinite components, a zero direction or an empty interval:
        // inactive, the interval emptied, so the walk ends at the root.
        bool valid = finite_bits(org.x) && finite_bits(org.y) && finite_bits(org.z) && finite_bits(dir.x) &&
                     finite_bits(dir.y) && finite_bits(dir.z) && (dir.x != 0.0 || dir.y != 0.0 || dir.z != 0.0) &&
                     finite_bits(tmin) && tmin <= tmax;
        r.tmax = valid ? (tmax < kFarT ? tmax : kFarT) : -1.0;
        r.tmin = valid ? tmin : 0.0;
    }
    // Robust: along an axis the ray does not move, 1/dir would give 0 * inf =
    // NaN for an origin on a slab plane; such axes are marked and the slab test
    // treats them as an inclusive containment test (the inverse stays finite).
    // Without such rays in the dispatch (kStillRays false), none is marked and
    // the box test's code for them folds away.
    r.still = robust && kStillRays ? still_axes(dir) : bvec3(false);
    r.any_still = any(r.still);
    r.inv_dir = 1.0 / mix(dir, vec3(1.0), r.still);
    r.org_inv = org * r.inv_dir;
    vec3 ad = abs(dir);
    r.kz = ad.x > ad.y ? (ad.x > ad.z ? 0 : 2) : (ad.y > ad.z ? 1 : 2);
    r.kx = (r.kz + 1) % 3;
    r.ky = (r.kx + 1) % 3;
    if (dir[r.kz] < 0.0) {  // keep the winding, so the edge functions keep their signs
        int k = r.kx; r.kx = r.ky; r.ky = k;
    }
    r.shear = vec3(dir[r.kx] / dir[r.kz], dir[r.ky] / dir[r.kz], 1.0 / dir[r.kz]);
    return r;
}
