#version 430
// Ray caster with inline LIC (paper sec. 6.2): rays from the focal plane, clipped to the domain
// box, front-to-back emission-absorption, importance check before each LIC, early ray
// termination on the accumulated opacity. One pass normally; where the driver caps the loop
// iterations of a shader invocation (llvmpipe: 65535, all loops together) the renderer splits
// each ray into segments of u_pass_samples samples, one pass each, continuing from u_previous.
#include "lic.glsl"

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
uniform sampler2D u_colors;   // 256 x 1 RGB colormap over t
uniform sampler2D u_opacity;  // 256 x 1 importance opacity over t
uniform sampler2D u_density;  // 256 x 1 (luminance, opacity) over z in [-Z_RANGE, Z_RANGE]
uniform vec2 u_mag_map;       // t = clamp(a * m + b)
uniform float u_inv_rho_std;  // z = rho / rho_std
uniform float u_opacity_exponent; // ray_step / reference length
uniform float u_ert;          // early ray termination threshold on accumulated alpha
uniform int u_first_sample;   // this pass takes samples [u_first_sample, + u_pass_samples)
uniform int u_pass_samples;
uniform sampler2D u_previous; // premultiplied RGBA accumulated by the earlier passes

out vec4 frag_color;          // premultiplied RGBA accumulated so far (background: lic3d/frame.py)

void main() {
    vec4 acc = u_first_sample > 0 ? texelFetch(u_previous, ivec2(gl_FragCoord.xy), 0) : vec4(0.0);
    if (acc.a >= u_ert) {      // terminated in an earlier pass
        frag_color = acc;
        return;
    }
    vec2 ndc = gl_FragCoord.xy / u_viewport * 2.0 - 1.0;
    vec3 q = u_focal + ndc.x * u_half_right + ndc.y * u_half_up;
#ifdef PERSPECTIVE
    vec3 to_q = q - u_eye;
    float t_eye = -length(to_q);
    vec3 d = to_q / -t_eye;
#else
    float t_eye = -u_eye_distance;
    vec3 d = u_forward;
#endif
    // slab intersection with the box [0, u_extent]
    // tiny components instead of zero keep every slab distance finite (no 0 * inf = NaN)
    vec3 inv_d = 1.0 / mix(d, vec3(1e-20), lessThan(abs(d), vec3(1e-20)));
    vec3 ta = (vec3(0.0) - q) * inv_d;
    vec3 tb = (u_extent - q) * inv_d;
    vec3 tmin = min(ta, tb);
    vec3 tmax = max(ta, tb);
    float t0 = max(max(max(tmin.x, tmin.y), tmin.z), t_eye);
    float t1 = min(min(tmax.x, tmax.y), tmax.z);
    int samples = 0;
    if (t0 <= t1) {
#ifdef JITTER
        float u = texelFetch(u_jitter, ivec2(gl_FragCoord.xy) % textureSize(u_jitter, 0), 0).r;
#else
        float u = 0.0;
#endif
        int n = int(min(floor((t1 - t0) / u_ray_step - u) + 1.0, float(u_max_samples)));
        n = min(n, u_first_sample + u_pass_samples);
        for (int i = u_first_sample; i < n; ++i) {
            vec3 p = q + (t0 + (float(i) + u) * u_ray_step) * d;
            ++samples;
            vec4 f = field_texel(p);
            float t = clamp(u_mag_map.x * f.a + u_mag_map.y, 0.0, 1.0);
            float a_imp = textureLod(u_opacity, vec2(t, 0.5), 0.0).r;
            if (a_imp > 0.0) {   // transparent samples cost no LIC
                float z = lic(p, f.xyz) * u_inv_rho_std;
                vec2 lum_op = textureLod(u_density, vec2(z / (2.0 * Z_RANGE) + 0.5, 0.5), 0.0).rg;
                float a = 1.0 - pow(1.0 - a_imp * lum_op.y, u_opacity_exponent);
                vec3 c = textureLod(u_colors, vec2(t, 0.5), 0.0).rgb * lum_op.x;
                acc += (1.0 - acc.a) * vec4(a * c, a);
                if (acc.a >= u_ert) break;
            }
        }
    }
    COUNT(c_ray_samples, samples);
    frag_color = acc;
}
