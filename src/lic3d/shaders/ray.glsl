// Ray setup and sample classification shared by the ray caster and the empty-space pass.
// A pixel's ray is q + t d (q on the focal plane); its samples are t_i = t0 + (i + u) * step,
// i = 0 .. n - 1, between the box entry t0 and exit t1 (lic3d/reference.py does the same).
#include "field.glsl"

uniform vec2 u_viewport;      // image size in pixels
uniform vec3 u_focal;         // focal point (local)
uniform vec3 u_half_right;    // right * half width of the view in the focal plane
uniform vec3 u_half_up;       // up * half height
uniform vec3 u_eye;           // camera position (local)
uniform vec3 u_forward;       // unit view direction
uniform float u_eye_distance; // |focal - eye|
uniform float u_ray_step;     // world units
uniform int u_max_samples;    // guard against runaway loops
uniform sampler2D u_jitter;   // per-pixel start offsets in [0, 1), tiled
uniform sampler2D u_opacity;  // 256 x 1 importance opacity over t
uniform vec2 u_mag_map;       // t = clamp(a * m + b)

struct Ray {
    vec3 q;      // point on the focal plane
    vec3 d;      // unit direction
    vec3 inv_d;  // 1 / d, with tiny components instead of zero (no 0 * inf = NaN)
    float t0;    // first sample offset: entry (or the eye, if inside)
    float u;     // jitter in [0, 1)
    int n;       // number of samples
};

Ray make_ray() {
    Ray r;
    vec2 ndc = gl_FragCoord.xy / u_viewport * 2.0 - 1.0;
    r.q = u_focal + ndc.x * u_half_right + ndc.y * u_half_up;
#ifdef PERSPECTIVE
    vec3 to_q = r.q - u_eye;
    float t_eye = -length(to_q);
    r.d = to_q / -t_eye;
#else
    float t_eye = -u_eye_distance;
    r.d = u_forward;
#endif
    r.inv_d = 1.0 / mix(r.d, vec3(1e-20), lessThan(abs(r.d), vec3(1e-20)));
    vec3 ta = (vec3(0.0) - r.q) * r.inv_d;
    vec3 tb = (u_extent - r.q) * r.inv_d;
    vec3 tmin = min(ta, tb);
    vec3 tmax = max(ta, tb);
    r.t0 = max(max(max(tmin.x, tmin.y), tmin.z), t_eye);
    float t1 = min(min(tmax.x, tmax.y), tmax.z);
#ifdef JITTER
    r.u = texelFetch(u_jitter, ivec2(gl_FragCoord.xy) % textureSize(u_jitter, 0), 0).r;
#else
    r.u = 0.0;
#endif
    r.n = r.t0 <= t1
        ? int(min(floor((t1 - r.t0) / u_ray_step - r.u) + 1.0, float(u_max_samples)))
        : 0;
    return r;
}

vec3 sample_point(Ray r, int i) {
    return r.q + (r.t0 + (float(i) + r.u) * u_ray_step) * r.d;
}

// Normalised importance t at local point p, whose field texel f is known: the speed (the
// texel's alpha), or with IMPORTANCE_VOLUME the importance texture (values / their max |value|,
// interpolated like the field). Then the importance opacity of t (0: transparent).
#ifdef IMPORTANCE_VOLUME
uniform sampler3D u_importance;
#endif
float importance_t(vec3 p, vec4 f) {
#ifdef IMPORTANCE_VOLUME
#ifdef INTERP_EXACT
    float s = trilinear_exact(u_importance, p * u_field_inv_spacing, false).r;
#else
    float s = textureLod(u_importance, p * u_field_scale + u_field_offset, 0.0).r;
#endif
#else
    float s = f.a;
#endif
    return clamp(u_mag_map.x * s + u_mag_map.y, 0.0, 1.0);
}

// Texture coordinate of u in [0, 1] for a LUT_SIZE-entry table whose entry i holds the value
// at i / (LUT_SIZE - 1): the ends fall on the first and last texel centres.
vec2 lut_coord(float u) {
    return vec2(clamp(u, 0.0, 1.0) * (float(LUT_SIZE - 1) / float(LUT_SIZE)) + 0.5 / float(LUT_SIZE), 0.5);
}

float importance(float t) {
    return textureLod(u_opacity, lut_coord(t), 0.0).r;
}

#ifdef ESS_BRICKS
// Brick occupancy: 1 where some sample in the brick may be visible (conservative, computed in
// lic3d/renderer.py from the field and the importance transfer function), 0 where none can.
uniform usampler3D u_bricks;
uniform vec3 u_brick_extent;  // world size of one brick

// If p lies in an empty brick, the index of the first sample at or past that brick's exit
// (biased low by 1e-3 of a step, so a sample in the next brick is never skipped); else -1.
int skip_empty_brick(Ray r, vec3 p) {
    ivec3 nb = textureSize(u_bricks, 0);
    ivec3 b = clamp(ivec3(floor(p / u_brick_extent)), ivec3(0), nb - 1);
    if (texelFetch(u_bricks, b, 0).r != 0u) return -1;
    vec3 lo = vec3(b) * u_brick_extent;
    vec3 ta = (lo - r.q) * r.inv_d;
    vec3 tb = (lo + u_brick_extent - r.q) * r.inv_d;
    vec3 tmax = max(ta, tb);
    float t_exit = min(min(tmax.x, tmax.y), tmax.z);
    return int(ceil((t_exit - r.t0) / u_ray_step - r.u - 1e-3));
}
#endif
