// Shading model of shade.comp: the glTF 2.0 metallic-roughness BRDF (the spec's
// Appendix B: Lambert diffuse plus GGX specular with the height-correlated
// Smith visibility and Schlick's Fresnel) lit by KHR_lights_punctual lights.
// The includer includes material.glsl and declares LIGHT_WORD(i), GpuLight's
// 16-byte words (texels: see scene_buffers.glsl).

#define kPi 3.14159265358979

float max3(vec3 c) { return max(c.r, max(c.g, c.b)); }

vec3 schlick(vec3 f0, float f90, float cos_theta) {
    float k = 1.0 - clamp(cos_theta, 0.0, 1.0);
    float k2 = k * k;
    return f0 + (vec3(f90) - f0) * (k2 * k2 * k);
}

// n, v, l unit; n faces v (n . v > 0) and l (n . l > 0).
vec3 brdf(Material m, vec3 n, vec3 v, vec3 l) {
    vec3 diffuse = m.diffuse.rgb;
    float roughness = m.diffuse.a;
    vec3 h = normalize(l + v);
    float n_l = clamp(dot(n, l), 0.0, 1.0);
    float n_v = clamp(dot(n, v), 1e-4, 1.0);
    float n_h = clamp(dot(n, h), 0.0, 1.0);
    vec3 f = schlick(m.f0.rgb, m.f0.a, dot(v, h));
    float a = max(roughness * roughness, 1e-3);
    float a2 = a * a;
    float dd = n_h * n_h * (a2 - 1.0) + 1.0;
    float d = a2 / (kPi * dd * dd);
    float vis = 0.5 / (n_l * sqrt(n_v * n_v * (1.0 - a2) + a2) + n_v * sqrt(n_l * n_l * (1.0 - a2) + a2));
    return (vec3(1.0) - f) * diffuse / kPi + f * (d * vis);
}

// What light `k` adds at p (unshadowed), and the shadow ray that decides it:
// from `origin` along `dir` for t in [0, tmax). False when the light cannot
// contribute here: behind the surface (n . l <= 0), outside a spot's cone,
// beyond its range, or below kMinLightContribution.
bool light_sample(uint k, Material m, vec3 p, vec3 n, vec3 v, vec3 weight, vec3 origin,
                  out vec3 contribution, out vec3 dir, out float tmax) {
    contribution = vec3(0.0); dir = vec3(0.0); tmax = 0.0;
    // GpuLight's words: position, type; direction, range; radiance, cos_outer; cos_inner.
    uvec4 w0 = LIGHT_WORD(4u * k), w1 = LIGHT_WORD(4u * k + 1u), w2 = LIGHT_WORD(4u * k + 2u);
    vec3 position = uintBitsToFloat(w0.xyz), direction = uintBitsToFloat(w1.xyz), radiance = uintBitsToFloat(w2.xyz);
    uint type = w0.w;
    vec3 l;
    float attenuation = 1.0;
    if (type == kLightDirectional) {
        l = -direction;
        dir = l;
        tmax = kInfinity;
    } else {
        vec3 to_light = position - p;
        float dist2 = dot(to_light, to_light);
        float dist = sqrt(dist2);
        if (!(dist > 0.0)) return false;
        l = to_light / dist;
        float range = uintBitsToFloat(w1.w);
        if (range > 0.0) {
            if (dist >= range) return false;
            float r = dist / range;
            float r2 = r * r;
            attenuation = clamp(1.0 - r2 * r2, 0.0, 1.0);
        }
        attenuation /= dist2;
        if (type == kLightSpot) {
            float cd = dot(direction, -l);
            float cos_outer = uintBitsToFloat(w2.w), cos_inner = uintBitsToFloat(LIGHT_WORD(4u * k + 3u).x);
            if (cd <= cos_outer) return false;
            float s = clamp((cd - cos_outer) / max(cos_inner - cos_outer, 1e-6), 0.0, 1.0);
            attenuation *= s * s;
        }
        // To the light itself, not beyond it: t in [0, 1) along the unnormalised direction.
        dir = position - origin;
        tmax = 1.0;
    }
    float n_l = dot(n, l);
    if (n_l <= 0.0) return false;
    contribution = weight * brdf(m, n, v, l) * radiance * (attenuation * n_l);
    return max3(contribution) >= kMinLightContribution;
}
