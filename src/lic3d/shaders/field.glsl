// Vector field texture: rgb = v / vmax, a = |v| / vmax (see lic3d/field.py).
// Positions are box-local: (world - field origin) / length unit (lic3d/derived.py), so the
// domain is [0, u_extent] with its largest side 1.
uniform sampler3D u_field;
uniform vec3 u_field_scale;   // 1 / (spacing * nodes): local position -> texture coordinate
uniform vec3 u_field_offset;  // 0.5 / nodes: node i sits at texel centre (i + 0.5) / nodes
uniform vec3 u_extent;        // (nodes - 1) * spacing; nodes * spacing on periodic axes
#include "filter.glsl"
uniform vec3 u_field_inv_spacing;  // local position -> node index (interpolation="exact")

// The value of a volume of the field's nodes (the field, importance, colour, LIC or obstacle
// volume) at local p, interpolated like the field (interpolation="exact": in the shader).
vec4 node_volume(sampler3D volume, vec3 p) {
#ifdef INTERP_EXACT
    return trilinear_exact(volume, p * u_field_inv_spacing, false);
#else
    return textureLod(volume, p * u_field_scale + u_field_offset, 0.0);
#endif
}

// The decoded texel of a field texture at local p (every field texture has one geometry).
vec4 fetch_field(sampler3D field, vec3 p) {
    vec4 t = node_volume(field, p);
#ifdef FIELD_RGBA8
    // stored as round(127 v) + 128 in a normalised byte: undo the affine encoding
    t.xyz = t.xyz * (255.0 / 127.0) - (128.0 / 127.0);
#endif
    return t;
}

#ifdef PATHLINE
// lines="pathline" (lic3d.sequence.PathlineFrames): the field at the time g_time of the trace,
// a fraction of the interval to the next time step (g_time > 0) or from the previous one
// (g_time < 0), linear in time between u_field and the neighbour, held beyond it. g_time is 0
// at the frame's own time: there the field is u_field itself.
uniform sampler3D u_field_prev;
uniform sampler3D u_field_next;
uniform vec2 u_time_scale;  // texel of (previous, next) -> texel units of u_field
float g_time = 0.0;

vec4 field_texel(vec3 p) {
    vec4 t = fetch_field(u_field, p);
    if (g_time > 0.0) return mix(t, u_time_scale.y * fetch_field(u_field_next, p), min(g_time, 1.0));
    if (g_time < 0.0) return mix(t, u_time_scale.x * fetch_field(u_field_prev, p), min(-g_time, 1.0));
    return t;
}
#else
vec4 field_texel(vec3 p) {
    return fetch_field(u_field, p);
}
#endif

#ifdef PERIODIC
// boundary="periodic": on the axes of PERIODIC, u_extent is the period n * spacing and a
// position wraps into [0, period) (as lic3d.boundary.wrap); the field texture repeats there.
vec3 wrap_position(vec3 p) {
    return mix(p, p - u_extent * floor(p / u_extent), PERIODIC);
}
#endif

bool in_domain(vec3 p) {
#ifdef PERIODIC
    p = mix(p, vec3(0.0), PERIODIC);  // a periodic axis has no faces
#endif
    return all(greaterThanEqual(p, vec3(0.0))) && all(lessThanEqual(p, u_extent));
}

#ifdef ORIENT_LINE
// orientation="line" (lic3d/reference/lic.py Scene.field_line): the field vector (texel units)
// at p blended from its 8 nodes (clamped at the edges, as the field) after turning each node
// with dot(node, ref) < 0 around. A zero ref is replaced by the node of largest weight * length
// (the first of equals, in the order below). The blend then has dot(., ref) >= 0. Unrolled: on
// drivers that cap loop iterations (lic3d/passes/raycast.py) no loop may be added per step.
vec3 field_node(ivec3 i) {
    vec3 v = texelFetch(u_field, i, 0).xyz;
#ifdef FIELD_RGBA8
    v = v * (255.0 / 127.0) - (128.0 / 127.0);
#endif
    return v;
}

#define FIELD_PICK(k) { float m = w[k] * length(c[k]); if (m > best) { best = m; ref = c[k]; } }
#define FIELD_TURNED(k) (w[k] * (dot(c[k], ref) < 0.0 ? -c[k] : c[k]))

vec3 field_line(vec3 p, vec3 ref) {
    ivec3 n = textureSize(u_field, 0);
    vec3 x = p * u_field_inv_spacing;
    vec3 base = floor(x);
    vec3 f = x - base;
    vec3 g = 1.0 - f;
    ivec3 a = clamp(ivec3(base), ivec3(0), n - 1);
    ivec3 b = clamp(ivec3(base) + 1, ivec3(0), n - 1);
#ifdef PERIODIC
    a = periodic_pick(wrap_index(ivec3(base), n), a);
    b = periodic_pick(wrap_index(ivec3(base) + 1, n), b);
#endif
    vec3 c[8];  // node (i + dx, j + dy, k + dz) at index dx + 2 dy + 4 dz
    c[0] = field_node(a);
    c[1] = field_node(ivec3(b.x, a.y, a.z));
    c[2] = field_node(ivec3(a.x, b.y, a.z));
    c[3] = field_node(ivec3(b.x, b.y, a.z));
    c[4] = field_node(ivec3(a.x, a.y, b.z));
    c[5] = field_node(ivec3(b.x, a.y, b.z));
    c[6] = field_node(ivec3(a.x, b.y, b.z));
    c[7] = field_node(b);
    float w[8];
    w[0] = g.x * g.y * g.z;
    w[1] = f.x * g.y * g.z;
    w[2] = g.x * f.y * g.z;
    w[3] = f.x * f.y * g.z;
    w[4] = g.x * g.y * f.z;
    w[5] = f.x * g.y * f.z;
    w[6] = g.x * f.y * f.z;
    w[7] = f.x * f.y * f.z;
    if (ref == vec3(0.0)) {
        float best = w[0] * length(c[0]);
        ref = c[0];
        FIELD_PICK(1) FIELD_PICK(2) FIELD_PICK(3) FIELD_PICK(4)
        FIELD_PICK(5) FIELD_PICK(6) FIELD_PICK(7)
    }
    return ((FIELD_TURNED(0) + FIELD_TURNED(1)) + (FIELD_TURNED(2) + FIELD_TURNED(3)))
         + ((FIELD_TURNED(4) + FIELD_TURNED(5)) + (FIELD_TURNED(6) + FIELD_TURNED(7)));
}
#endif
