// Illumination of the streaks (paper sec. 5; lic3d/lighting.py has the same in NumPy), one
// model compiled in: LIGHTING_GRADIENT / LIGHTING_CENTRAL, two-sided Blinn-Phong with the
// normal n = -G / |G|, G = LIC(grad N) or the central differences of rho, unlit where |G| is ~0;
// LIGHTING_LINE (LINE_ZOECKLER, LINE_BANKS, LINE_MALLO), thin lines along the field's tangent.
uniform vec4 u_light;          // (ambient, diffuse, specular, shininess)
uniform vec3 u_light_dir;      // unit vector toward the light; zero: headlight (L = V)
#ifdef LIGHTING_LINE
#ifdef LINE_MALLO
uniform sampler2D u_mallo;     // F(alpha, beta) / F(0, 0) over (cos alpha, cos beta) in [-1, 1]
#endif

// color lit as a thin line along flow (any length; zero: unlit) seen from view (unit, toward
// the eye); weight: the illumination table's specular weight at the sample's density.
vec3 shade_line(vec3 color, vec3 flow, vec3 view, float weight) {
    float m = max(max(abs(flow.x), abs(flow.y)), abs(flow.z));
    if (!(m > 0.0)) return color;  // no direction (and no NaN from a vanishing speed)
    vec3 t = normalize(flow / m);
    vec3 l = u_light_dir == vec3(0.0) ? view : u_light_dir;
    float lt = dot(l, t);
    float vt = dot(view, t);
    float l_perp = sqrt(max(1.0 - lt * lt, 0.0));
    float v_perp = sqrt(max(1.0 - vt * vt, 0.0));
#ifdef LINE_MALLO
    vec3 h = l + view;
    h = dot(h, h) > 0.0 ? h * inversesqrt(dot(h, h)) : vec3(0.0);
    float ht = dot(h, t);
    float h_perp = sqrt(max(1.0 - ht * ht, 0.0));
    // cosines of the angles between the projections onto the plane normal to t
    float cos_a = l_perp * v_perp > 1e-12 ? (dot(l, view) - lt * vt) / (l_perp * v_perp) : 1.0;
    float cos_b = h_perp * v_perp > 1e-12 ? (dot(h, view) - ht * vt) / (h_perp * v_perp) : 1.0;
    cos_a = clamp(cos_a, -1.0, 1.0);
    cos_b = clamp(cos_b, -1.0, 1.0);
    float alpha = acos(cos_a);
    float diffuse = l_perp * (sin(alpha) + (3.14159265 - alpha) * cos_a) / 3.14159265;
    vec2 uv = (vec2(cos_a, cos_b) * 0.5 + 0.5) * (float(MALLO_TABLE - 1) / float(MALLO_TABLE))
        + 0.5 / float(MALLO_TABLE);
    float specular = pow(h_perp, u_light.w) * textureLod(u_mallo, uv, 0.0).r;
#else
#ifdef LINE_BANKS
    float diffuse = pow(l_perp, BANKS_EXPONENT);
#else
    float diffuse = l_perp;
#endif
    float specular = pow(max(l_perp * v_perp - lt * vt, 0.0), u_light.w);
#endif
    return clamp(color * (u_light.x + u_light.y * diffuse) + u_light.z * specular * weight,
                 0.0, 1.0);
}
#else
uniform float u_gradient_eps;  // |G| at or below this is treated as zero

vec3 shade_gradient(vec3 color, vec3 g, vec3 view) {
    float len = length(g);
    if (len <= u_gradient_eps) return color;
    vec3 n = -g / len;
    if (dot(n, view) < 0.0) n = -n;
    vec3 l = u_light_dir == vec3(0.0) ? view : u_light_dir;
    vec3 h = l + view;              // zero when the light is exactly behind: no highlight
    h = dot(h, h) > 0.0 ? h * inversesqrt(dot(h, h)) : vec3(0.0);
    float diffuse = max(dot(n, l), 0.0);
    float specular = pow(max(dot(n, h), 0.0), u_light.w);
    return clamp(color * (u_light.x + u_light.y * diffuse) + u_light.z * specular, 0.0, 1.0);
}
#endif
