// Rays, their sample schedule and sample classification, shared by the ray caster and the
// empty-space pass (lic3d/derived.py has the same in NumPy, for lic3d.reference).
// A pixel's ray is q + t d (q on the focal plane), clipped to the box and to t >= t_eye.
//
// The sample schedule: sample i of a ray sits at distance t_i along it and stands for a length
// dt_i of it; its opacity is corrected by dt_i over the reference length (the sample's
// `exponent`). Everything that walks a ray (the ray loop, brick skipping, the layer slabs, the
// passes of a split ray) goes through ray_sample, first_sample_at and the count in make_ray.
// This schedule has a constant step: t_i = t0 + (i + u) * step, dt_i = step, with the pixel's
// jitter u, for i = 0 .. n - 1 between the box entry t0 and exit t1.
#include "field.glsl"

uniform vec2 u_viewport;      // image size in pixels
uniform vec3 u_focal;         // focal point (local)
uniform vec3 u_half_right;    // right * half width of the view in the focal plane
uniform vec3 u_half_up;       // up * half height
uniform vec3 u_forward;       // unit view direction
uniform float u_eye_distance; // |focal - eye|
uniform float u_ray_step;     // local units
uniform float u_opacity_exponent; // ray_step / reference length (the noise voxel)
uniform int u_max_samples;    // guard against runaway loops
uniform sampler2D u_jitter;   // per-pixel start offsets in [0, 1), tiled
uniform sampler2D u_opacity;  // 256 x 1 importance opacity over t
uniform vec2 u_mag_map;       // t = clamp(a * m + b)

struct Ray {
    vec3 q;      // point on the focal plane
    vec3 d;      // unit direction
    vec3 inv_d;  // 1 / d, with tiny components instead of zero (no 0 * inf = NaN)
    float t0;    // where the ray enters the box (or the eye, if inside)
    float u;     // jitter in [0, 1)
    int n;       // number of samples
};

struct Sample {
    int i;           // index along the ray
    float t;         // distance along the ray from q
    float exponent;  // its length over the reference length: opacity correction exponent
};

Ray make_ray() {
    Ray r;
    vec2 ndc = gl_FragCoord.xy / u_viewport * 2.0 - 1.0;
    r.q = u_focal + ndc.x * u_half_right + ndc.y * u_half_up;
#ifdef PERSPECTIVE
    // q - eye from the view's vectors, not from the two positions: no cancellation when the
    // eye is close to the focal plane (a camera 1e-9 of the box from its focal point)
    vec3 to_q = u_eye_distance * u_forward + ndc.x * u_half_right + ndc.y * u_half_up;
    float t_eye = -length(to_q);
    r.d = to_q / -t_eye;
#else
    float t_eye = -u_eye_distance;
    r.d = u_forward;
#endif
    r.inv_d = 1.0 / mix(r.d, vec3(TINY_DIRECTION), lessThan(abs(r.d), vec3(TINY_DIRECTION)));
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

Sample ray_sample(Ray r, int i) {
    Sample s;
    s.i = i;
    s.t = r.t0 + (float(i) + r.u) * u_ray_step;
    s.exponent = u_opacity_exponent;
    return s;
}

// Index of the first sample at or past distance t, biased low by SKIP_BIAS of a step so that a
// sample at t itself is never skipped.
int first_sample_at(Ray r, float t) {
    return int(ceil((t - r.t0) / u_ray_step - r.u - SKIP_BIAS));
}

vec3 sample_point(Ray r, Sample s) {
    return r.q + s.t * r.d;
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
// lic3d/passes/empty_space.py from the field and the importance transfer function), 0 where
// none can.
uniform usampler3D u_bricks;
uniform vec3 u_brick_extent;  // size of one brick, local units

// True if p lies in an empty brick; t_exit is then where the ray leaves that brick.
bool in_empty_brick(Ray r, vec3 p, out float t_exit) {
    ivec3 nb = textureSize(u_bricks, 0);
    ivec3 b = clamp(ivec3(floor(p / u_brick_extent)), ivec3(0), nb - 1);
    t_exit = 0.0;
    if (texelFetch(u_bricks, b, 0).r != 0u) return false;
    vec3 lo = vec3(b) * u_brick_extent;
    vec3 ta = (lo - r.q) * r.inv_d;
    vec3 tb = (lo + u_brick_extent - r.q) * r.inv_d;
    vec3 tmax = max(ta, tb);
    t_exit = min(min(tmax.x, tmax.y), tmax.z);
    return true;
}
#endif
