// The trace kernel's entry (trace_head.glsl says how the parts fit): makes
// or reads ray i, has the structure's walk (`traverse`) answer it, and writes
// the hit, the work counts or, in the one-wave render, the pixel.
void main() {
    // The camera's fields, read while every lane still runs: llvmpipe loads a
    // uniform address once for all lanes only then (after a lane has left,
    // lane by lane: 4-5 ms of the 800x600 one-wave render on lavapipe).
    vec3 cam_eye, cam_forward, cam_right, cam_up;
    float cam_aspect, cam_tan;
    uint cam_width, cam_height, cam_row, cam_col;
    if (kCameraRays) {
        cam_eye = cam.eye;
        cam_forward = cam.forward;
        cam_right = cam.right;
        cam_up = cam.up;
        cam_aspect = cam.aspect;
        cam_tan = cam.tan_half_fov;
        cam_width = cam.width;
        cam_height = cam.height;
        cam_row = cam.first_row;
        cam_col = cam.first_col;
    }
    uint g = gl_GlobalInvocationID.x;
    if (g >= range.count) return;
    uint k = range.offset + g;
    uint i = kRayOrder ? texelFetch(order_texels, int(k >> 2u))[k & 3u]
                       : range.offset + coherent_ray(g, range.count, range.image_width);
    vec3 origin, dir;
    float tmin, tmax;
    if (kCameraRays) {  // the pixel's primary ray, as camera.comp makes it
        origin = cam_eye;
        dir = camera_dir(cam_forward, cam_right, cam_up, cam_aspect, cam_tan, cam_width, cam_height,
                         tile_pixel(cam_row, cam_col, cam_width, i));
        tmin = 0.0;
        tmax = uintBitsToFloat(0x7F800000u);
    } else {
        uvec4 w0 = texelFetch(ray_texels, int(2u * i)), w1 = texelFetch(ray_texels, int(2u * i + 1u));
        origin = uintBitsToFloat(w0.xyz);
        dir = uintBitsToFloat(w1.xyz);
        tmin = uintBitsToFloat(w0.w);
        tmax = uintBitsToFloat(w1.w);
    }
    TraceHit hit = no_hit();
    uvec2 counted = uvec2(0u);
    // Made here, a ray that does not move along an axis reaches a kernel
    // compiled without the code for it: it is left to the host (layout.h).
    if (kCameraRays && !kStillRays && still_axis(dir)) {
        hit.id = kIncomplete;
        atomicAdd(incomplete, 1u);
    } else {
        RayPrep r = prepare_ray(origin, dir, tmin, tmax);
        if (!traverse(r, hit, counted)) {
            hit.id = kIncomplete;
            atomicAdd(incomplete, 1u);
        }
    }
    // The one-wave render (kShadeHits) needs no hits, only the mark of an
    // unfinished ray (the host then traces the tile again without shading):
    // skipping the 16-byte store cut its cost over the primary rays alone by
    // about a third (README).
    if (!kShadeHits || hit.id == kIncomplete)
        hit_words[i] = uvec4(floatBitsToUint(hit.t), hit.id, floatBitsToUint(hit.u), floatBitsToUint(hit.v));
    // An unfinished ray's counts are partial: the host replaces them.
    if (kCountWork) work[i] = counted;
    // An unfinished ray's pixel is left to the shade pass the host then runs.
    if (kShadeHits && hit.id != kIncomplete) {
        vec3 color = kBackground;
        if (hit.id != kNoHit) {
            Material m = material(hit.hs.material);
            color = headlit_normal(m.emissive.rgb, m.albedo.rgb, hit.hs.n, dir);  // unit already (camera.glsl)
        }
        pixels[i] = srgb_pixel(color);
    }
}
