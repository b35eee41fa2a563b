// The obstacle mask (lic3d/obstacles.py; docs/math.md, section "Obstacles"): a node volume of
// 0 and 1 in a normalised 8-bit texture of the field's shape, interpolated like the field; a
// point is solid where the mask is >= 0.5. Included by lic.glsl (OBSTACLES: streamlines stop
// at the solid) and by the ray passes (OBSTACLES_SHOW: the solid drawn as an opaque body).
#include "field.glsl"

uniform sampler3D u_obstacles;

// The mask at node-index coordinates x (node i at x = i), clamped at the edges.
float mask_at_index(vec3 x) {
#ifdef INTERP_EXACT
    return trilinear_exact(u_obstacles, x, false).r;
#else
    return textureLod(u_obstacles, (x + 0.5) / vec3(textureSize(u_obstacles, 0)), 0.0).r;
#endif
}

// The mask at local point p, read as the field is (field_texel).
float mask_at(vec3 p) {
    return node_volume(u_obstacles, p).r;
}

bool solid(vec3 p) {
    return mask_at(p) >= 0.5;
}

// Inside the domain and outside the solid: where a LIC step may end (the solid read in the
// period on the axes of boundary="periodic").
bool in_flow(vec3 p) {
    if (!in_domain(p)) return false;
#ifdef PERIODIC
    p = wrap_position(p);
#endif
    return !solid(p);
}

#ifdef OBSTACLES_SHOW
uniform vec3 u_obstacle_color;  // the body's colour, linear RGB

// The body's surface on the ray q + t d between t_out (not solid) and t_in (solid):
// BISECTION_STEPS (lic3d/obstacles.py) bisections, the middle of the last interval. Written out, not looped:
// loops would count against a driver's loop budget per invocation.
#define OBSTACLE_BISECT { float m = 0.5 * (lo + hi); if (solid(q + m * d)) hi = m; else lo = m; }
float obstacle_hit(vec3 q, vec3 d, float t_out, float t_in) {
    float lo = t_out;
    float hi = t_in;
    OBSTACLE_BISECT OBSTACLE_BISECT OBSTACLE_BISECT OBSTACLE_BISECT
    OBSTACLE_BISECT OBSTACLE_BISECT OBSTACLE_BISECT OBSTACLE_BISECT
    return 0.5 * (lo + hi);
}

// The body's colour at local point p seen along the unit ray direction d: the normal -grad m
// by central differences of one node per axis, a headlight with an ambient term.
vec3 obstacle_shade(vec3 p, vec3 d) {
    vec3 x = p * u_field_inv_spacing;
    vec3 ex = vec3(1.0, 0.0, 0.0);
    vec3 ey = vec3(0.0, 1.0, 0.0);
    vec3 ez = vec3(0.0, 0.0, 1.0);
    vec3 g = vec3(mask_at_index(x + ex) - mask_at_index(x - ex),
                  mask_at_index(x + ey) - mask_at_index(x - ey),
                  mask_at_index(x + ez) - mask_at_index(x - ez));
    vec3 n = -g * u_field_inv_spacing;
    float len = length(n);
    float c = len > 0.0 ? max(dot(n / len, -d), 0.0) : 1.0;
    return u_obstacle_color * (OBSTACLE_AMBIENT + (1.0 - OBSTACLE_AMBIENT) * c);
}
#endif
