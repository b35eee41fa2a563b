// Rays, their sample schedule and sample classification, shared by the ray caster and the
// empty-space pass (lic3d/derived.py has the same in NumPy, for lic3d.reference).
// A pixel's ray is q + t d (q on the focal plane), clipped to the box and to t >= t_eye.
//
// The sample schedule: sample i of a ray sits at distance t_i along it and stands for a length
// dt_i of it; its opacity is corrected by dt_i over the reference length (the sample's
// `exponent`). Everything that walks a ray (the ray loop, brick skipping, the layer slabs, the
// passes of a split ray) goes through ray_sample, first_sample_at and the count in make_ray.
// Fixed noise: a constant step, t_i = t0 + (i + u) * step, dt_i = step, with the pixel's jitter
// u, for i = 0 .. n - 1 between the box entry t0 and exit t1. ADAPTIVE_STEPS (noise_mode=
// "adaptive", lic3d/derived.py RaySchedule): the step is step * min(s(t), cap), s the
// footprint ratio, s(t) = max(1, a (t - t_eye)) with a = u_level_scale * (d . forward)
// (perspective; a constant s orthographic), and cap = max(1, (t1 - t0) / (MIN_RAY_SAMPLES
// step)) per ray, so that a ray through a thin part of the box still takes MIN_RAY_SAMPLES
// samples there. Samples sit at equal steps of x(t) = integral dt / (step min(s, cap)):
// constant up to where s reaches 1 (kb samples past t0, at t_s), then geometric, t - t_eye =
// tau_s exp((x - kb) a step), up to where s reaches the cap (kc, at t_c), then constant again
// (step * cap). Distances are taken from t_s (t = t_s + tau_s expm1(...)), never from the eye:
// t_eye and tau are about the camera's distance, which float32 would subtract away on a far view.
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
#ifdef ADAPTIVE_STEPS
// Footprint ratio (pixel footprint over noise voxel) per local eye depth (perspective), or
// everywhere (orthographic): lic3d/derived.py LocalView.level_scale.
uniform float u_level_scale;
#endif

struct Ray {
    vec3 q;      // point on the focal plane
    vec3 d;      // unit direction
    vec3 inv_d;  // 1 / d, with tiny components instead of zero (no 0 * inf = NaN)
    float t0;    // where the ray enters the box (or the eye, if inside)
    float t1;    // where it leaves the kept part of the box (t1 < t0: it misses it)
    float u;     // jitter in [0, 1)
    int n;       // number of samples
#ifdef ADAPTIVE_STEPS
    float step;  // the base step times the orthographic footprint ratio (perspective: 1)
    float a;     // d(s)/dt beyond s = 1 (perspective; 0 orthographic)
    float t_eye; // where the eye is
    float kb;    // continuous sample index (from t0) where s reaches 1
    float t_s;   // the distance there, t0 + kb * step (or t0, if s >= 1 already)
    float tau_s; // t_s - t_eye
    float cap;   // the largest step ratio of this ray
    float kc;    // continuous sample index where s reaches the cap (perspective)
    float t_c;   // the distance there
#endif
#ifdef SLICES
    int slice;        // the nearest slice met in [t0, t1] (-1: none); samples stop before it
    float t_hit;      // where
    vec4 slice_plane; // its (n, c)
    vec2 slice_info;  // its (surface, cap)
#endif
};

struct Sample {
    int i;           // index along the ray
    float t;         // distance along the ray from q
    float exponent;  // its length over the reference length: opacity correction exponent
    float s;         // footprint ratio there (1 without ADAPTIVE_STEPS)
    float ratio;     // its step over the base step: min(s, cap) (1 without ADAPTIVE_STEPS)
};

#ifdef ADAPTIVE_STEPS
// exp(y) - 1 and log(1 + z) for y, z >= 0, to float32's relative precision near 0 (where
// exp and log are 1 + y and a difference of numbers near 1; GLSL's log has an absolute error
// bound of 2^-21 there): series below y = log 2 and z = 1, the built-ins above.
float expm1_pos(float y) {
    if (y >= 0.69314718) return exp(y) - 1.0;
    // Horner, written out: loops here would count against a driver's loop budget per sample
    float e = 1.0 + y * (1.0 / 10.0);
    e = 1.0 + y * (1.0 / 9.0) * e;
    e = 1.0 + y * (1.0 / 8.0) * e;
    e = 1.0 + y * (1.0 / 7.0) * e;
    e = 1.0 + y * (1.0 / 6.0) * e;
    e = 1.0 + y * (1.0 / 5.0) * e;
    e = 1.0 + y * (1.0 / 4.0) * e;
    e = 1.0 + y * (1.0 / 3.0) * e;
    e = 1.0 + y * (1.0 / 2.0) * e;
    return y * e;
}

float log1p_pos(float z) {
    if (z >= 1.0) return log(1.0 + z);
    float w = z / (2.0 + z);  // log(1 + z) = 2 atanh(w), w < 1/3
    float w2 = w * w;
    float e = 1.0 / 13.0 + w2 * (1.0 / 15.0);
    e = 1.0 / 11.0 + w2 * e;
    e = 1.0 / 9.0 + w2 * e;
    e = 1.0 / 7.0 + w2 * e;
    e = 1.0 / 5.0 + w2 * e;
    e = 1.0 / 3.0 + w2 * e;
    e = 1.0 + w2 * e;
    return 2.0 * w * e;
}

// Continuous sample index of distance t, counted from t0 (x(t) - x(t0)), and its inverse.
float ray_index(Ray r, float t) {
    if (t <= r.t_s) return (t - r.t0) / r.step;
    if (t <= r.t_c) return r.kb + log1p_pos((t - r.t_s) / r.tau_s) / (r.a * r.step);
    return r.kc + (t - r.t_c) / (r.step * r.cap);
}

float ray_distance(Ray r, float x) {
    if (x <= r.kb) return r.t0 + x * r.step;
    if (x <= r.kc) return r.t_s + r.tau_s * expm1_pos((x - r.kb) * (r.a * r.step));
    return r.t_c + (x - r.kc) * (r.step * r.cap);
}
#endif

uniform vec3 u_box_lo;         // the box rays are clipped to (local): the domain, less what
uniform vec3 u_box_hi;         // clip_box removes (empty, lo >= hi somewhere, if it misses)
#if CLIP_PLANES > 0
// clip_planes (lic3d/clipping.py): plane k keeps n . x <= c, u_clip_planes[k] = (n, c), local.
// Written out, not looped: loops would count against a driver's loop budget per invocation.
uniform vec4 u_clip_planes[CLIP_PLANES];

void clip_by(vec4 plane, vec3 q, vec3 d, inout float t0, inout float t1) {
    float dn = dot(plane.xyz, d);
    float c = plane.w - dot(plane.xyz, q);
    if (dn > 0.0) t1 = min(t1, c / dn);
    else if (dn < 0.0) t0 = max(t0, c / dn);
    else if (c < 0.0) t1 = -1.0e30;  // parallel, outside: nothing kept
}

void clip(vec3 q, vec3 d, inout float t0, inout float t1) {
    clip_by(u_clip_planes[0], q, d, t0, t1);
#if CLIP_PLANES > 1
    clip_by(u_clip_planes[1], q, d, t0, t1);
#endif
#if CLIP_PLANES > 2
    clip_by(u_clip_planes[2], q, d, t0, t1);
#endif
#if CLIP_PLANES > 3
    clip_by(u_clip_planes[3], q, d, t0, t1);
#endif
#if CLIP_PLANES > 4
    clip_by(u_clip_planes[4], q, d, t0, t1);
#endif
#if CLIP_PLANES > 5
    clip_by(u_clip_planes[5], q, d, t0, t1);
#endif
}
#endif

#ifdef SLICES
// Opaque slices (lic3d/slices.py): slice k lies at n . x = c, u_slices[k] = (n, c), local;
// u_slice_info[k] = (surface, cap). A ray stops at the nearest one in its kept interval
// [t0, t1] (within SLICE_TOLERANCE (1 + |t0|): a cap is its clipping plane, t = t0 by the same
// formula as clip_by); a cap only for rays entering the kept region through it (n . d < 0).
// Written out, not looped, as clip().
uniform vec4 u_slices[SLICES];
uniform vec2 u_slice_info[SLICES];

void slice_by(int k, inout Ray r, float t1) {
    vec4 plane = u_slices[k];
    float dn = dot(plane.xyz, r.d);
    float c = plane.w - dot(plane.xyz, r.q);
    float t = c / dn;
    float tol = SLICE_TOLERANCE * (1.0 + abs(r.t0));
    bool ok = dn != 0.0 && r.t0 <= t1 && t >= r.t0 - tol && t <= t1 + tol && t < r.t_hit;
    if (u_slice_info[k].y > 0.0) ok = ok && dn < 0.0;
    if (ok) {
        r.t_hit = t;
        r.slice = k;
        r.slice_plane = plane;
        r.slice_info = u_slice_info[k];
    }
}

void slice_hits(inout Ray r, float t1) {
    r.slice = -1;
    r.t_hit = 1.0e30;
    r.slice_plane = vec4(0.0);
    r.slice_info = vec2(0.0);
    slice_by(0, r, t1);
#if SLICES > 1
    slice_by(1, r, t1);
#endif
#if SLICES > 2
    slice_by(2, r, t1);
#endif
#if SLICES > 3
    slice_by(3, r, t1);
#endif
#if SLICES > 4
    slice_by(4, r, t1);
#endif
#if SLICES > 5
    slice_by(5, r, t1);
#endif
#if SLICES > 6
    slice_by(6, r, t1);
#endif
#if SLICES > 7
    slice_by(7, r, t1);
#endif
#if SLICES > 8
    slice_by(8, r, t1);
#endif
#if SLICES > 9
    slice_by(9, r, t1);
#endif
#if SLICES > 10
    slice_by(10, r, t1);
#endif
#if SLICES > 11
    slice_by(11, r, t1);
#endif
#if SLICES > 12
    slice_by(12, r, t1);
#endif
#if SLICES > 13
    slice_by(13, r, t1);
#endif
#if SLICES > 14
    slice_by(14, r, t1);
#endif
#if SLICES > 15
    slice_by(15, r, t1);
#endif
}

int first_sample_at(Ray r, float t);
#endif

// The pixel's ray: q, d, the kept interval [t0, t1] (box, eye, clip planes), the jitter and
// (SLICES) the slice it meets; not its sample schedule (make_ray). The slicing renderer's
// fragments need no more (their samples come from the slab stack).
Ray pixel_ray() {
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
    vec3 ta = (u_box_lo - r.q) * r.inv_d;
    vec3 tb = (u_box_hi - r.q) * r.inv_d;
    vec3 tmin = min(ta, tb);
    vec3 tmax = max(ta, tb);
    r.t0 = max(max(max(tmin.x, tmin.y), tmin.z), t_eye);
    float t1 = min(min(tmax.x, tmax.y), tmax.z);
    if (any(greaterThanEqual(u_box_lo, u_box_hi))) t1 = -1.0e30;  // a clip box missing it
#if CLIP_PLANES > 0
    clip(r.q, r.d, r.t0, t1);
#endif
    r.t1 = t1;
#ifdef JITTER
    r.u = texelFetch(u_jitter, ivec2(gl_FragCoord.xy) % textureSize(u_jitter, 0), 0).r;
#else
    r.u = 0.0;
#endif
#ifdef ADAPTIVE_STEPS
    r.t_eye = t_eye;
#ifdef PERSPECTIVE
    r.a = u_level_scale * dot(r.d, u_forward);
#else
    r.a = 0.0;
#endif
#endif
#ifdef SLICES
    slice_hits(r, t1);
#endif
    return r;
}

// The pixel's ray with its sample schedule: r.n samples (ray_sample), none past the nearest
// slice (SLICES_ONLY: none, the standalone slice).
Ray make_ray() {
    Ray r = pixel_ray();
    float t1 = r.t1;
#ifdef ADAPTIVE_STEPS
    r.cap = max((t1 - r.t0) / (float(MIN_RAY_SAMPLES) * u_ray_step), 1.0);
#ifdef PERSPECTIVE
    r.step = u_ray_step;
#else
    r.step = u_ray_step * min(max(u_level_scale, 1.0), r.cap);
#endif
    float t_eye = r.t_eye;
    // s = 1 at t - t_eye = 1 / a: kb samples of the constant step past t0 (never, orthographic
    // or where a underflows)
    float tau0 = r.t0 - t_eye;
    float a_step = r.a * r.step;
    r.kb = a_step > 1.0e-30 ? max(1.0 - r.a * tau0, 0.0) / a_step : 1.0e30;
    r.t_s = r.kb > 0.0 ? r.t0 + r.kb * r.step : r.t0;
    r.tau_s = r.kb > 0.0 ? 1.0 / max(r.a, 1.0e-30) : tau0;  // unused where a = 0
    // s reaches the cap at t_c (s at t_s is 1, or s(t0) >= 1 where kb = 0)
    float s_s = r.kb > 0.0 ? 1.0 : r.a * tau0;
    bool capped = r.kb < 1.0e30 && s_s < r.cap;
    r.kc = capped ? r.kb + log(r.cap / s_s) / a_step : (r.kb < 1.0e30 ? r.kb : 1.0e30);
    r.t_c = capped ? r.t_s + r.tau_s * (r.cap / s_s - 1.0) : r.t_s;
    r.n = r.t0 <= t1
        ? int(min(floor(ray_index(r, t1) - r.u) + 1.0, float(u_max_samples)))
        : 0;
#else
    r.n = r.t0 <= t1
        ? int(min(floor((t1 - r.t0) / u_ray_step - r.u) + 1.0, float(u_max_samples)))
        : 0;
#endif
#ifdef SLICES
#ifdef SLICES_ONLY
    r.n = 0;
#else
    if (r.slice >= 0) r.n = min(r.n, max(first_sample_at(r, r.t_hit), 0));
#endif
#endif
    return r;
}

Sample ray_sample(Ray r, int i) {
    Sample s;
    s.i = i;
#ifdef ADAPTIVE_STEPS
    s.t = ray_distance(r, float(i) + r.u);
#ifdef PERSPECTIVE
    s.s = max(r.a * (s.t - r.t_eye), 1.0);
#else
    s.s = max(u_level_scale, 1.0);
#endif
    s.ratio = min(s.s, r.cap);
    s.exponent = u_opacity_exponent * s.ratio;  // the sample stands for a step this much longer
#else
    s.t = r.t0 + (float(i) + r.u) * u_ray_step;
    s.exponent = u_opacity_exponent;
    s.s = 1.0;
    s.ratio = 1.0;
#endif
    return s;
}

// Index of the first sample at or past distance t, biased low by SKIP_BIAS of a step so that a
// sample at t itself is never skipped.
int first_sample_at(Ray r, float t) {
#ifdef ADAPTIVE_STEPS
    return int(ceil(ray_index(r, t) - r.u - SKIP_BIAS));
#else
    return int(ceil((t - r.t0) / u_ray_step - r.u - SKIP_BIAS));
#endif
}

vec3 sample_point(Ray r, Sample s) {
    return r.q + s.t * r.d;
}

// Stored importance s at local point p, whose field texel f is known: the speed (the texel's
// alpha), or with IMPORTANCE_VOLUME the importance texture (values / their max |value|,
// interpolated like the field); its normalised value t; and the importance opacity of t
// (0: transparent).
#ifdef IMPORTANCE_VOLUME
uniform sampler3D u_importance;
#endif
float importance_value(vec3 p, vec4 f) {
#ifdef IMPORTANCE_VOLUME
    return node_volume(u_importance, p).r;
#else
    return f.a;
#endif
}

float importance_t_of(float s) {
    return clamp(u_mag_map.x * s + u_mag_map.y, 0.0, 1.0);
}

float importance_t(vec3 p, vec4 f) {
    return importance_t_of(importance_value(p, f));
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

#ifdef SLICING
// The slicing renderer's samples (lic3d/slabs.py SlabStack, docs/math.md section 14): sample k
// of every pixel lies at the depth w_k = (p - focal) . forward that the axis schedule gives at
// the continuous index k + u (u: the pixel's jitter), the schedule of a ray along forward from
// the box's nearest depth u_slab_w0 (adaptive noise: its footprint ratio is a function of the
// depth alone, s = max(1, u_level_scale (w + u_eye_distance)), capped by one cap for the whole
// stack). On the pixel's ray the sample is at t = w_k / cos, cos = d . forward, and stands for
// a length of the depth step over cos: its opacity exponent.
uniform float u_slab_w0;
#ifdef ADAPTIVE_STEPS
uniform vec4 u_axis_a;  // the axis schedule (RayShape): (step, a, kb, t_s)
uniform vec4 u_axis_b;  // (tau_s, cap, kc, t_c)
#endif

float slab_depth(float x) {
#ifdef ADAPTIVE_STEPS
    Ray a;
    a.t0 = u_slab_w0;
    a.step = u_axis_a.x;
    a.a = u_axis_a.y;
    a.kb = u_axis_a.z;
    a.t_s = u_axis_a.w;
    a.tau_s = u_axis_b.x;
    a.cap = u_axis_b.y;
    a.kc = u_axis_b.z;
    a.t_c = u_axis_b.w;
    return ray_distance(a, x);
#else
    return u_slab_w0 + x * u_ray_step;
#endif
}

Sample slab_sample(Ray r, int k) {
    Sample s;
    s.i = k;
    float w = slab_depth(float(k) + r.u);
#ifdef PERSPECTIVE
    float c = dot(r.d, u_forward);
#else
    float c = 1.0;
#endif
    s.t = w / c;
#ifdef ADAPTIVE_STEPS
#ifdef PERSPECTIVE
    s.s = max(u_level_scale * (w + u_eye_distance), 1.0);
#else
    s.s = max(u_level_scale, 1.0);
#endif
    s.ratio = min(s.s, u_axis_b.y);
#else
    s.s = 1.0;
    s.ratio = 1.0;
#endif
    s.exponent = u_opacity_exponent * s.ratio / c;
    return s;
}

// Whether sample s lies in ray r's kept interval, in front of the opaque slice it meets.
bool slab_taken(Ray r, Sample s) {
    bool taken = s.t >= r.t0 && s.t <= r.t1;
#ifdef SLICES
    if (r.slice >= 0) taken = taken && s.t < r.t_hit;
#endif
    return taken;
}
#endif
