// The colour of one volume sample with inline LIC, shared by the ray caster (raycast.frag)
// and the slicing renderer (slicing.frag): the importance, the LIC and its density, the
// colormap, lighting and (adaptive noise) the unresolved layers; and the opaque slices' colour.
// LIC_VOLUME reads rho from a precomputed volume instead (the two-step pipeline the paper
// argues against; kept for comparison).
#include "ray.glsl"
#include "lic.glsl"
#if defined(LIGHTING_GRADIENT) || defined(LIGHTING_CENTRAL) || defined(LIGHTING_LINE)
#include "lighting.glsl"
#endif

uniform sampler2D u_colors;   // 256 x 1 RGB colormap over t (COLOR_SCALAR: over t_c)
uniform sampler2D u_density;  // 256 x 1 (luminance, opacity) over z in [-Z_RANGE, Z_RANGE]
uniform float u_inv_rho_std;  // z = rho / rho_std
#ifdef LIC_VOLUME
uniform sampler3D u_lic_volume;    // rho precomputed at the field's nodes (two-step pipeline)
#endif

// The colour of a sample (lic3d.importance.resolve_color): the colormap at the importance's t,
// or with COLOR_SCALAR at t_c = clamp(a s_c + b) of another scalar s_c, read from the field
// texel (COLOR_SPEED, COLOR_COMPONENT: no extra fetch), the importance volume's value
// (COLOR_IMPORTANCE_VALUE: the same volume) or a volume of its own (COLOR_VOLUME).
#ifdef COLOR_SCALAR
uniform vec2 u_color_map;     // (a, b) of t_c
#endif
#ifdef COLOR_VOLUME
uniform sampler3D u_color_volume;  // values / their max |value|, interpolated like the field
#endif
#ifdef COLOR_BLEND
uniform float u_color_weight; // the LIC luminance's weight w
#endif

#ifdef COLOR_SCALAR
// Stored colour scalar at p (field texel f, stored importance s_imp).
float color_value(vec3 p, vec4 f, float s_imp) {
#if defined(COLOR_SPEED)
    return f.a;
#elif defined(COLOR_COMPONENT)
    return f[COLOR_COMPONENT];
#elif defined(COLOR_VOLUME)
    return node_volume(u_color_volume, p).r;
#else
    return s_imp;  // COLOR_IMPORTANCE_VALUE
#endif
}
#endif

// Colour of colormap colour c at LIC luminance lum: c lum (color_mode="multiply"), or with
// COLOR_BLEND (1 - w) c + w lum (the grey LIC texture with weight w).
vec3 color_at(vec3 c, float lum) {
#ifdef COLOR_BLEND
    return mix(c, vec3(lum), u_color_weight);
#else
    return c * lum;
#endif
}

#if defined(NOISE_ADAPTIVE) && !defined(LIC_VOLUME)
#define UNRESOLVED_LAYERS
// The layers of base-level noise that a sample of footprint ratio s > 1 does not resolve
// (lic3d.derived.Coverage, docs/math.md section 3): a uniform layer behind the sample whose
// opacity makes the mean transmittance that of the base level.
uniform sampler3D u_cover;    // rate L per noise voxel over (a, log2 k, angle class q)
uniform vec3 u_cover_tau;     // (1 / tau_par^2, 1 / tau_perp^2, 1 / log2(tau_par / tau_perp))
uniform float u_cover_perp;   // log2 tau_perp
uniform float u_cover_luminance;

float cover_rate(float a, float k, float q) {
    vec3 x = vec3(a * float(COVER_ROWS - 1), log2(k) / COVER_LOG2_STEP, q * float(COVER_CLASSES - 1));
    vec3 size = vec3(float(COVER_ROWS), float(COVER_COLS), float(COVER_CLASSES));
    return textureLod(u_cover, (clamp(x, vec3(0.0), size - 1.0) + 0.5) / size, 0.0).r;
}

// Opacity of the unresolved layer of a sample with importance opacity a, flow direction flow
// (any length), unit ray direction dir, footprint ratio s > 1 and e = its exponent over s.
float unresolved(float a, vec3 flow, vec3 dir, float s, float e) {
    vec3 g = flow / max(max(abs(flow.x), abs(flow.y)), max(abs(flow.z), 1e-30));
    float len2 = dot(g, g);
    float c = dot(g, dir);
    float c2 = len2 > 0.0 ? min(c * c / len2, 1.0) : 0.0;  // cos^2 of the ray-flow angle
    // the correlation length along the ray, on the log scale from tau_perp to tau_par
    float log_u = -0.5 * log2(c2 * u_cover_tau.x + (1.0 - c2) * u_cover_tau.y);
    float q = clamp((log_u - u_cover_perp) * u_cover_tau.z, 0.0, 1.0);
    float fog = e * (s * cover_rate(a, 1.0, q) - cover_rate(a, s, q));
    return 1.0 - exp(min(fog, 0.0));
}
#endif

#ifdef LIGHTING_CENTRAL
// lighting="central": grad rho by central differences with a step of CENTRAL_DELTA noise
// voxels of the sample's level, six more LIC integrals (the accuracy reference for "gradient").
// Under adaptive noise the levels set for the sample (set_levels) serve all six.
uniform float u_central_delta;  // CENTRAL_DELTA noise voxels, local units

float rho_at(vec3 p) {
    return NOISE_VALUE(lic(p, field_texel(p).xyz));
}

vec3 central_gradient(vec3 p, float s) {
    float d = u_central_delta * s;
    vec3 dx = vec3(d, 0.0, 0.0);
    vec3 dy = vec3(0.0, d, 0.0);
    vec3 dz = vec3(0.0, 0.0, d);
    return vec3(rho_at(p + dx) - rho_at(p - dx), rho_at(p + dy) - rho_at(p - dy),
                rho_at(p + dz) - rho_at(p - dz)) / (2.0 * d);
}
#endif

#ifndef LIC_VOLUME
// z = rho / rho_std of the LIC at p (field texel f) at footprint ratio s >= 1 (adaptive noise:
// its levels; normalize=False: the std at the speed, lic.glsl), and rho itself.
float lic_z(vec3 p, vec4 f, float s, out NOISE_T rho) {
#ifdef NOISE_ADAPTIVE
    set_levels(s);
    float inv_rho_std = 1.0 / rho_std_here();
#else
    float inv_rho_std = u_inv_rho_std;
#endif
    rho = lic(p, f.xyz);
#ifdef SPEED_STEPS
    inv_rho_std = 1.0 / speed_rho_std();  // normalize=False: at the sample's speed
#endif
    return NOISE_VALUE(rho) * inv_rho_std;
}
#endif

// The colormap colour of a point p (field texel f, stored importance s_imp and its t): at t,
// or with COLOR_SCALAR at the colour scalar's t_c.
vec3 base_color(vec3 p, vec4 f, float s_imp, float t) {
#ifdef COLOR_SCALAR
    float t_c = clamp(u_color_map.x * color_value(p, f, s_imp) + u_color_map.y, 0.0, 1.0);
    return textureLod(u_colors, lut_coord(t_c), 0.0).rgb;
#else
    return textureLod(u_colors, lut_coord(t), 0.0).rgb;
#endif
}

#if defined(SLICES) && !defined(LIC_VOLUME)
// The opaque colour of the slice the ray met (lic3d/slices.py): the colormap at the
// importance's t (COLOR_SCALAR: t_c) with the density luminance of z = rho / rho_std at the
// hit, as a sample's colour; not lit, opaque. "surface" slices take the LIC of the field less
// its normal component (lic.glsl g_plane_normal).
vec3 slice_color(Ray r) {
    vec3 p = r.q + r.t_hit * r.d;
    vec4 f = field_texel(p);
    float s_imp = importance_value(p, f);
    float t = importance_t_of(s_imp);
#ifdef SURFACE_SLICES
    g_plane_normal = r.slice_info.x > 0.0 ? r.slice_plane.xyz : vec3(0.0);
#endif
#if defined(NOISE_ADAPTIVE) && defined(PERSPECTIVE)
    float s = max(r.a * (r.t_hit - r.t_eye), 1.0);  // the footprint ratio there (ray.glsl)
#elif defined(NOISE_ADAPTIVE)
    float s = max(u_level_scale, 1.0);
#else
    float s = 1.0;
#endif
    NOISE_T rho;
    float z = lic_z(p, f, s, rho);
#ifdef SURFACE_SLICES
    g_plane_normal = vec3(0.0);
#endif
    float lum = textureLod(u_density, lut_coord(z / (2.0 * Z_RANGE) + 0.5), 0.0).r;
    return color_at(base_color(p, f, s_imp, t), lum);
}
#endif

// The premultiplied colour that sample s of ray r, at p, adds before compositing (times the
// transmittance 1 - alpha in front of it); vec4(0) where CULL_IMPORTANCE skips a transparent
// sample (no LIC). Its opacity is corrected by the sample's exponent (ray.glsl Sample).
vec4 sample_color(Ray r, Sample s, vec3 p) {
    vec4 f = field_texel(p);
    float s_imp = importance_value(p, f);
    float t = importance_t_of(s_imp);
    float a_imp = importance(t);
#ifdef CULL_IMPORTANCE
    if (a_imp <= 0.0) return vec4(0.0);  // transparent samples cost no LIC
#endif
#if defined(ORIENT_LINE) && (defined(LIGHTING_LINE) || defined(UNRESOLVED_LAYERS))
    // the line's tangent and the layers' flow: the nodes aligned before the blend (f.xyz,
    // the plain blend of nodes of opposite signs, cancels between them)
    vec3 flow = field_line(p, vec3(0.0));
#else
    vec3 flow = f.xyz;
#endif
#ifdef LIC_VOLUME
    // rho at the field's nodes, interpolated like the field (interpolation="exact" too)
    float rho_p = node_volume(u_lic_volume, p).r;
    float z = rho_p * u_inv_rho_std;
#else
    NOISE_T rho;
    float z = lic_z(p, f, s.s, rho);  // at the sample's footprint ratio (ray.glsl)
#endif
    // (luminance, opacity, specular weight of line lighting) at the density z
    vec3 lum_op = textureLod(u_density, lut_coord(z / (2.0 * Z_RANGE) + 0.5), 0.0).rgb;
    float a = 1.0 - pow(1.0 - a_imp * lum_op.y, s.exponent);
#ifdef DEBUG_LEVELS
    // debug="levels": the colour of the sample's noise level (level i blended into i + 1)
    const vec3 palette[LEVEL_COLORS] = vec3[](LEVEL_PALETTE);
    vec3 base = mix(palette[g_level % LEVEL_COLORS], palette[(g_level + 1) % LEVEL_COLORS],
                    g_phi);
#else
    vec3 base = base_color(p, f, s_imp, t);
#endif
    vec3 c = color_at(base, lum_op.x);
#if defined(LIGHTING_GRADIENT)
    vec3 grad = rho.xyz;
#elif defined(LIGHTING_CENTRAL)
    vec3 grad = central_gradient(p, s.s);
#endif
#if defined(LIGHTING_GRADIENT) || defined(LIGHTING_CENTRAL)
#define SHADE(color) shade_gradient(color, grad, -r.d)
#elif defined(LIGHTING_LINE)
#define SHADE(color) shade_line(color, flow, -r.d, lum_op.z)
#else
#define SHADE(color) (color)
#endif
    c = SHADE(c);
    vec4 add = vec4(a * c, a);
#ifdef UNRESOLVED_LAYERS
    if (s.s > 1.0) {
        vec3 fog_c = SHADE(color_at(base, u_cover_luminance));  // coloured, lit like it
        // the layer's rate per voxel times the sample's length (its exponent) over s
        float e = s.exponent / s.s;
        add += (1.0 - a) * unresolved(a_imp, flow, r.d, s.s, e) * vec4(fog_c, 1.0);
    }
#endif
    return add;
}
