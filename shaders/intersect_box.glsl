// Slab test with pbrt's conservative far bound (kBoxFarScale, layout.h).
// Returns the entry distance, or +inf when the box is missed within
// [r.tmin, tmax]. Mirrors intersect_box in src/accel/intersect.h.
float intersect_box(RayPrep r, vec3 lo, vec3 hi, float tmax) {
    vec3 t0 = (lo - r.org) * r.inv_dir;
    vec3 t1 = (hi - r.org) * r.inv_dir;
    vec3 tn = min(t0, t1);
    vec3 tf = max(t0, t1) * kBoxFarScale;
    float enter = max(max(tn.x, tn.y), max(tn.z, r.tmin));
    float leave = min(min(tf.x, tf.y), min(tf.z, tmax));
    return enter <= leave ? enter : kInfinity;
}
