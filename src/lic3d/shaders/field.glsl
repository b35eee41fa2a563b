// Vector field texture: rgb = v / vmax, a = |v| / vmax (see lic3d/field.py).
// Positions are box-local: (world - field origin) / length unit (lic3d/derived.py), so the
// domain is [0, u_extent] with its largest side 1.
uniform sampler3D u_field;
uniform vec3 u_field_scale;   // 1 / (spacing * nodes): local position -> texture coordinate
uniform vec3 u_field_offset;  // 0.5 / nodes: node i sits at texel centre (i + 0.5) / nodes
uniform vec3 u_extent;        // (nodes - 1) * spacing
#include "filter.glsl"
uniform vec3 u_field_inv_spacing;  // local position -> node index (interpolation="exact")

vec4 field_texel(vec3 p) {
#ifdef INTERP_EXACT
    vec4 t = trilinear_exact(u_field, p * u_field_inv_spacing, false);
#else
    vec4 t = textureLod(u_field, p * u_field_scale + u_field_offset, 0.0);
#endif
#ifdef FIELD_RGBA8
    // stored as round(127 v) + 128 in a normalised byte: undo the affine encoding
    t.xyz = t.xyz * (255.0 / 127.0) - (128.0 / 127.0);
#endif
    return t;
}

bool in_domain(vec3 p) {
    return all(greaterThanEqual(p, vec3(0.0))) && all(lessThanEqual(p, u_extent));
}
