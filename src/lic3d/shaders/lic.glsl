// The LIC integral, shared by the ray caster and the probe (lic3d/reference/lic.py is the same
// math; docs/math.md section 1):
//   rho(r) = sum_{taken j} w_j N(sigma(s_j)) / sum_{taken j} w_j,   s_j = j * h,
// sigma traced in box-local units along normalize(trilinear(v)); a direction stops where it
// leaves the domain, where the speed is at most MIN_SPEED (relative to vmax), or before a step
// one of whose stages (midpoint, RK4) has no flow. Variants (lic3d/gpu/programs.py):
//   KERNEL_SIGNED  a kernel with negative weights or a centre weight <= 0: a truncated streak
//                  is scaled by sum|w| / sum_taken|w| instead of divided by sum_taken w;
//   SPEED_STEPS    normalize=False: steps of h v / vmax instead of h v / |v|;
//   ORIENT_LINE    orientation="line": the field's sign is arbitrary; the 8 nodes around a
//                  point are turned to agree with the previous direction before blending.
//   OBSTACLES      obstacles="flow-stops"/"show": a step that ends in the solid is not taken,
//                  as one that leaves the domain; a point in the solid has rho = N(r).
#include "field.glsl"
#ifdef OBSTACLES
#include "obstacles.glsl"
#define IN_FLOW(p) in_flow(p)
#else
#define IN_FLOW(p) in_domain(p)
#endif
#include "noise.glsl"
#include "counters.glsl"

#ifdef KERNEL_TEXTURE
// Kernels longer than the block's 4 * KERNEL_VEC4 weights (lic3d/gpu/programs.py)
uniform sampler2D u_kernel;  // (2n + 1) x 1, entry n + j = kernel weight of sample j
#else
// The weights in a uniform block (faster than a texelFetch per step on llvmpipe: 11% with Euler,
// 5% with RK4; the same index in every lane on GPUs): weight of sample j at entry i = n + j, in
// [i / 4][i % 4].
layout(std140) uniform Kernel { vec4 u_kernel_weights[KERNEL_VEC4]; };
#endif
uniform int u_lic_steps;     // n, steps per direction
uniform float u_lic_step;    // h, local units
#ifdef KERNEL_SIGNED
uniform float u_kernel_abs_sum;  // sum |w| over all 2n + 1 weights
#define WEIGHT_MAGNITUDE(w) abs(w)
#else
#define WEIGHT_MAGNITUDE(w) (w)
#endif

#ifdef NOISE_ADAPTIVE
// The evaluation's footprint ratio s >= 1 scales the step (streaks of constant length on
// screen) and picks the noise levels; its blend fraction phi picks Var(rho) (u_rho_var, a
// table over phi in [0, 1], lic3d/derived.py NoiseLevels).
uniform float u_rho_var[PHI_TABLE];
float g_lic_step = 0.0;
float g_phi = 0.0;
int g_level = 0;
#define LIC_STEP g_lic_step

void set_levels(float s) {
#ifdef PERIODIC
    // boundary="periodic": level l reads the template at 2^-l r, which does not tile the
    // period for l >= 1 (a seam): only level 0 is used (lic3d/boundary.py, docs/math.md)
    s = min(s, 1.0);
#endif
    float level = log2(max(s, 1.0));
    int i = min(int(floor(level)), NOISE_LEVELS - 2);
    float phi = clamp(level - float(i), 0.0, 1.0);
    set_noise_levels(i, phi);
    g_phi = phi;
    g_level = i;
    g_lic_step = u_lic_step * max(s, 1.0);
}

// Standard deviation of rho for the current levels (straight streamlines).
float rho_std_here() {
    float x = g_phi * float(PHI_TABLE - 1);
    int k = min(int(x), PHI_TABLE - 2);
    return sqrt(mix(u_rho_var[k], u_rho_var[k + 1], x - float(k)));
}
#else
#define LIC_STEP u_lic_step
#endif

#ifdef SPEED_STEPS
// Var(rho) of straight streaks whose steps are x lic_step, at x_k = (k / SPEED_TABLE_SCALE)^2
// (lic3d.options.LicOptions.speed_var): rho is divided by its std at the speed of its sample.
uniform float u_speed_var[SPEED_TABLE];
float g_speed = 0.0;  // |v| / vmax where the last lic() started (0 outside or without flow)

float speed_var(float x) {
    float t = sqrt(clamp(x, 0.0, 2.0)) * float(SPEED_TABLE_SCALE);
    int k = min(int(t), SPEED_TABLE - 2);
    return mix(u_speed_var[k], u_speed_var[k + 1], t - float(k));
}

// Standard deviation of the last lic()'s rho at its speed (and noise levels).
float speed_rho_std() {
#ifdef NOISE_ADAPTIVE
    float a = cos(1.5707963267948966 * g_phi);
    float b = sin(1.5707963267948966 * g_phi);
    return sqrt(a * a * speed_var(exp2(g_phi) * g_speed)
                + b * b * speed_var(exp2(g_phi - 1.0) * g_speed));
#else
    return sqrt(speed_var(g_speed));
#endif
}
#endif

#ifndef MIN_SPEED
#error "MIN_SPEED is injected by the renderer"
#endif

#ifdef SURFACE_SLICES
// The unit normal of the "surface" slice whose LIC runs (raycast.frag slice_color), else 0:
// the field's normal component is removed, v - (v . n) n (lic3d/slices.py).
vec3 g_plane_normal = vec3(0.0);
#endif

#ifdef PATHLINE
// lines="pathline": the trace also advances in time. A step of local length l at texel speed
// |v| takes l / (|v| c) of the side's interval (c = u_time_speed: local length per interval
// at texel speed 1, backward and forward); g_inv_speed is 1 / |v| of the last direction (1
// with SPEED_STEPS, whose steps h v already scale with the speed).
uniform vec2 u_time_speed;
float g_inv_speed = 0.0;
float g_start_inv_speed = 0.0;
float g_side_speed = 1.0;
#endif

// The step direction of a field vector v (texel units, v / vmax): v / |v|, or with SPEED_STEPS
// v itself; zero where |v| <= MIN_SPEED (no flow).
vec3 unit_direction(vec3 v) {
#ifdef SURFACE_SLICES
    v -= dot(v, g_plane_normal) * g_plane_normal;
#endif
    float s = length(v);
#ifdef PATHLINE
#ifdef SPEED_STEPS
    g_inv_speed = 1.0;
#else
    g_inv_speed = s > MIN_SPEED ? 1.0 / s : 0.0;
#endif
#endif
#ifdef SPEED_STEPS
    return s > MIN_SPEED ? v : vec3(0.0);
#else
    return s > MIN_SPEED ? v / s : vec3(0.0);
#endif
}

// The step direction at p; with ORIENT_LINE the one that agrees with ref (non-zero).
vec3 direction(vec3 p, vec3 ref) {
#ifdef ORIENT_LINE
    return unit_direction(field_line(p, ref));
#else
    return unit_direction(field_texel(p).xyz);
#endif
}

// One step of signed length h from p, whose unit direction k1 is known and non-zero, into
// next. False where a stage of the step has no flow (the flow stops within the step): the step
// is not taken and the trace ends, as Euler's would at the next point.
bool integrate(vec3 p, float h, vec3 k1, out vec3 next) {
#ifdef PATHLINE
    // the same stages in (position, time): each stage's direction at its own time
    float f0 = g_time;
    float r1 = g_inv_speed / g_side_speed;
#if defined(INTEGRATOR_RK4)
    g_time = f0 + 0.5 * h * r1;
    vec3 k2 = direction(p + 0.5 * h * k1, k1);
    float r2 = g_inv_speed / g_side_speed;
    g_time = f0 + 0.5 * h * r2;
    vec3 k3 = direction(p + 0.5 * h * k2, k1);
    float r3 = g_inv_speed / g_side_speed;
    g_time = f0 + h * r3;
    vec3 k4 = direction(p + h * k3, k1);
    float r4 = g_inv_speed / g_side_speed;
    next = p + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
    g_time = f0 + (h / 6.0) * (r1 + 2.0 * (r2 + r3) + r4);
    return k2 != vec3(0.0) && k3 != vec3(0.0) && k4 != vec3(0.0);
#elif defined(INTEGRATOR_MIDPOINT)
    g_time = f0 + 0.5 * h * r1;
    vec3 k2 = direction(p + 0.5 * h * k1, k1);
    float r2 = g_inv_speed / g_side_speed;
    next = p + h * k2;
    g_time = f0 + h * r2;
    return k2 != vec3(0.0);
#else
    next = p + h * k1;
    g_time = f0 + h * r1;
    return true;
#endif
#elif defined(INTEGRATOR_RK4)
    vec3 k2 = direction(p + 0.5 * h * k1, k1);
    vec3 k3 = direction(p + 0.5 * h * k2, k1);
    vec3 k4 = direction(p + h * k3, k1);
    next = p + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
    return k2 != vec3(0.0) && k3 != vec3(0.0) && k4 != vec3(0.0);
#elif defined(INTEGRATOR_MIDPOINT)
    vec3 k2 = direction(p + 0.5 * h * k1, k1);
    next = p + h * k2;
    return k2 != vec3(0.0);
#else
    next = p + h * k1;
    return true;
#endif
}

float kernel_weight(int j) {
#ifdef KERNEL_TEXTURE
    return texelFetch(u_kernel, ivec2(u_lic_steps + j, 0), 0).r;
#else
    int i = u_lic_steps + j;
    return u_kernel_weights[i >> 2][i & 3];
#endif
}

// Walks one side (sgn = +1 forward, -1 backward) of the streamline through r, whose unit
// direction k0 is known (zero: the flow stops at r), adding w_j N(p_j) to acc and w_j to wsum
// (with NOISE_GRADIENT, N is the vec4 (grad N, N): the same weights integrate both).
// Returns the last point reached; `taken` counts the steps taken.
vec3 lic_side(vec3 r, vec3 k0, int sgn, inout NOISE_T acc, inout float wsum, inout int taken) {
    float h = float(sgn) * LIC_STEP;
#ifdef PATHLINE
    g_time = 0.0;  // each side starts at the frame's time, with the start's speed
    g_inv_speed = g_start_inv_speed;
    g_side_speed = sgn > 0 ? u_time_speed.y : u_time_speed.x;
#endif
    vec3 p = r;
#ifdef PERIODIC
    p = wrap_position(p);
#endif
    vec3 k = k0;
    for (int j = 1; j <= u_lic_steps; ++j) {
        if (k == vec3(0.0)) break;   // the flow stops here
        vec3 next;
        if (!integrate(p, h, k, next) || !IN_FLOW(next)) break;
#ifdef PERIODIC
        next = wrap_position(next);  // the noise is read in the period
#endif
        p = next;
        float w = kernel_weight(sgn * j);
        acc += w * noise_at(p);
        wsum += WEIGHT_MAGNITUDE(w);
        ++taken;
        if (j < u_lic_steps) k = direction(p, k);
    }
#ifdef PATHLINE
    g_time = 0.0;  // the ray caster's next fetch is at the frame's time
#endif
    return p;
}

// Unit direction at r if r is inside the domain, else zero (outside, rho is N(r)). With
// ORIENT_LINE v_r (blended across opposite signs) is not used: the nodes around r are turned
// to agree with the one of largest weighted length.
vec3 start_direction(vec3 r, vec3 v_r) {
#ifdef ORIENT_LINE
    return IN_FLOW(r) ? unit_direction(field_line(r, vec3(0.0))) : vec3(0.0);
#else
    vec3 k = IN_FLOW(r) ? unit_direction(v_r) : vec3(0.0);
#ifdef PATHLINE
    g_start_inv_speed = g_inv_speed;
#endif
    return k;
#endif
}

// rho at local position r, where v_r is the (already fetched) field vector at r; with
// NOISE_GRADIENT (LIC(grad N), rho), LIC(grad N) being grad rho for straight streamlines.
NOISE_T lic(vec3 r, vec3 v_r) {
#ifdef PERIODIC
    r = wrap_position(r);
#endif
#ifdef KERNEL_SIGNED
    float w0 = kernel_weight(0);
    float wsum = abs(w0);
    NOISE_T acc = w0 * noise_at(r);
#else
    float wsum = kernel_weight(0);
    NOISE_T acc = wsum * noise_at(r);
#endif
    vec3 k0 = start_direction(r, v_r);
#ifdef SPEED_STEPS
    g_speed = length(k0);
#endif
    int taken = 0;
    lic_side(r, k0, 1, acc, wsum, taken);
    lic_side(r, k0, -1, acc, wsum, taken);
    COUNT(c_lic_evaluations, 1);
    COUNT(c_lic_steps, taken);
#ifdef KERNEL_SIGNED
    // never a division by a sum that cancels; a full streak is sum w_j N(p_j) exactly
    return wsum > 0.0 ? acc * (u_kernel_abs_sum / wsum) : NOISE_T(0.0);
#else
    return acc / wsum;
#endif
}
