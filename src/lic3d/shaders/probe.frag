#version 430
// Evaluates rho at a list of points (or, with TRACE, where the forward trace from each ends):
// fragment (x, y) handles point y * u_width + x.
#include "lic.glsl"

layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };  // (local p, s)
uniform int u_count;
uniform int u_width;
#if defined(TRACE) || defined(NOISE_GRADIENT)
out vec4 frag_out;   // TRACE: end point of the forward trace (local) and the steps taken;
                     // NOISE_GRADIENT: (LIC(grad N), rho)
#else
out float frag_out;  // rho
#endif

void main() {
    int i = int(gl_FragCoord.y) * u_width + int(gl_FragCoord.x);
    vec4 point = points[min(i, u_count - 1)];
    vec3 r = point.xyz;
    vec3 v_r = field_texel(r).xyz;
#ifdef NOISE_ADAPTIVE
    set_levels(point.w);  // the footprint ratio s of the point
#endif
#ifdef TRACE
    NOISE_T acc = NOISE_T(0.0);
    float wsum = 0.0;
    int taken = 0;
    vec3 end = lic_side(r, start_direction(r, v_r), 1, acc, wsum, taken);
    frag_out = vec4(end, float(taken));
#else
    frag_out = lic(r, v_r);
#endif
}
