// Gradient-based illumination (paper sec. 5.2; lic3d/lighting.py has the same in NumPy):
// two-sided Blinn-Phong with the normal n = -G / |G|, G = LIC(grad N); unlit where |G| is ~0.
uniform vec4 u_light;          // (ambient, diffuse, specular, shininess)
uniform vec3 u_light_dir;      // unit vector toward the light; zero: headlight (L = V)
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
