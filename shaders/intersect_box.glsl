// Slab test with pbrt's conservative far bound (kBoxFarScale, layout.h),
// tmax padded likewise; an axis the ray does not move along bounds nothing if
// the origin lies within the slab (inclusive) and misses otherwise. Returns the
// entry distance, or +inf when the box is missed. Mirrors intersect_box in
// src/accel/intersect.h.

// `t` moved away from zero by the box test's relative padding: boxes and
// pushed children are pruned against the best hit only beyond it.
float padded(float t) { return t + abs(t) * (kBoxFarScale - 1.0); }

float intersect_box(RayPrep r, vec3 lo, vec3 hi, float tmax) {
    vec3 t0 = (lo - r.org) * r.inv_dir;
    vec3 t1 = (hi - r.org) * r.inv_dir;
    vec3 tn = min(t0, t1);
    vec3 tf = max(t0, t1) * kBoxFarScale;
    if (r.any_still) {
        bvec3 outside = bvec3(r.still.x && (r.org.x < lo.x || r.org.x > hi.x),
                              r.still.y && (r.org.y < lo.y || r.org.y > hi.y),
                              r.still.z && (r.org.z < lo.z || r.org.z > hi.z));
        if (any(outside)) return kInfinity;
        tn = mix(tn, vec3(-kInfinity), r.still);
        tf = mix(tf, vec3(kInfinity), r.still);
    }
    float enter = max(max(tn.x, tn.y), max(tn.z, r.tmin));
    float leave = min(min(tf.x, tf.y), min(tf.z, padded(tmax)));
    return enter <= leave ? enter : kInfinity;
}
