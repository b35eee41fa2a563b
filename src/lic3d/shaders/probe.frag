#version 430
// Evaluates rho at a list of points: fragment (x, y) handles point y * u_width + x.
#include "lic.glsl"

layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };
uniform int u_count;
uniform int u_width;
out float frag_rho;

void main() {
    int i = int(gl_FragCoord.y) * u_width + int(gl_FragCoord.x);
    if (i >= u_count) {
        frag_rho = 0.0;
        return;
    }
    vec3 r = points[i].xyz;
    frag_rho = lic(r, field_texel(r).xyz);
}
