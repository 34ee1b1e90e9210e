// The box test in the includer's kBoxTest mode (src/accel/accuracy.h).
// Returns the entry distance, or kMissT when the box is missed. Mirrors
// intersect_box in src/accel/intersect.h.
//
// Robust: slabs from (b - o) * inv_dir, far distances padded by pbrt's
// conservative bound (kBoxFarScale, layout.h), tmax padded likewise; an axis
// the ray does not move along bounds nothing if the origin lies within the
// slab (inclusive) and misses otherwise; the interval is narrowed by ordered
// compares, candidate first (GLSL's min and max are undefined for a NaN
// operand), and every sentinel is finite.
// Plain: fma(b, inv_dir, -org_inv), min/max, no padding.

// `t` raised by the robust test's relative padding (|t| * kBoxPadding):
// boxes and pushed children are pruned against the best hit only beyond it.
float padded(float t) {
    precise float p = t + abs(t) * kBoxPadding;
    return kBoxTest == kBoxRobust ? p : t;
}

// `leave_out` gets the exit distance (undefined on a miss): the interval a cell
// walk (the kd-tree's) starts from.
float intersect_box(RayPrep r, vec3 lo, vec3 hi, float tmax, out float leave_out) {
    leave_out = 0.0;
    if (kBoxTest != kBoxRobust) {
        vec3 t0 = fma(lo, r.inv_dir, -r.org_inv);
        vec3 t1 = fma(hi, r.inv_dir, -r.org_inv);
        vec3 tn = min(t0, t1);
        vec3 tf = max(t0, t1);
        float enter = max(max(tn.x, tn.y), max(tn.z, r.tmin));
        float leave = min(min(tf.x, tf.y), min(tf.z, tmax));
        leave_out = leave;
        return enter <= leave ? enter : kMissT;
    }
    precise vec3 t0 = (lo - r.org) * r.inv_dir;
    precise vec3 t1 = (hi - r.org) * r.inv_dir;
    bvec3 order = lessThan(t0, t1);
    vec3 tn = mix(t1, t0, order);
    vec3 tf = mix(t0, t1, order) * kBoxFarScale;
    if (r.any_still) {
        bvec3 outside = bvec3(r.still.x && (r.org.x < lo.x || r.org.x > hi.x),
                              r.still.y && (r.org.y < lo.y || r.org.y > hi.y),
                              r.still.z && (r.org.z < lo.z || r.org.z > hi.z));
        if (any(outside)) return kMissT;
        tn = mix(tn, vec3(-kMissT), r.still);
        tf = mix(tf, vec3(kMissT), r.still);
    }
    float enter = r.tmin, leave = padded(tmax);
    enter = tn.x > enter ? tn.x : enter;
    enter = tn.y > enter ? tn.y : enter;
    enter = tn.z > enter ? tn.z : enter;
    leave = tf.x < leave ? tf.x : leave;
    leave = tf.y < leave ? tf.y : leave;
    leave = tf.z < leave ? tf.z : leave;
    leave_out = leave;
    return enter <= leave ? enter : kMissT;
}

float intersect_box(RayPrep r, vec3 lo, vec3 hi, float tmax) {
    float leave;
    return intersect_box(r, lo, hi, tmax, leave);
}
