// Trilinear interpolation done in the shader from 8 texelFetch, in full float precision
// (interpolation="exact"). Texture units on many GPUs blend with 8-bit weights; this does not.
// x is in texel index space (texel i at x = i); periodic wraps, otherwise clamps to the edge.
#ifdef PERIODIC
// boundary="periodic" (lic3d/boundary.py): PERIODIC is the bvec3 of the periodic axes.
// Grid index i (any integer) wrapped into [0, n): floor of a float division may be one off for
// exact multiples, which the two corrections undo.
ivec3 wrap_index(ivec3 i, ivec3 n) {
    ivec3 w = i - n * ivec3(floor(vec3(i) / vec3(n)));
    w += n * ivec3(lessThan(w, ivec3(0)));
    w -= n * ivec3(greaterThanEqual(w, n));
    return w;
}

// a on the periodic axes, b on the others
ivec3 periodic_pick(ivec3 a, ivec3 b) {
    return ivec3(PERIODIC.x ? a.x : b.x, PERIODIC.y ? a.y : b.y, PERIODIC.z ? a.z : b.z);
}
#endif

vec4 trilinear_exact(sampler3D tex, vec3 x, bool periodic) {
    ivec3 n = textureSize(tex, 0);
    vec3 base = floor(x);
    vec3 f = x - base;
    ivec3 i0, i1;
    if (periodic) {
        base -= vec3(n) * floor(base / vec3(n));  // in [0, n): % is undefined for negatives
        i0 = min(ivec3(base), n - 1);
        i1 = (i0 + 1) % n;
    } else {
        i0 = clamp(ivec3(base), ivec3(0), n - 1);
        i1 = clamp(ivec3(base) + 1, ivec3(0), n - 1);
#ifdef PERIODIC
        // grid data wraps on the periodic axes of boundary="periodic" (lic3d/boundary.py)
        i0 = periodic_pick(wrap_index(ivec3(base), n), i0);
        i1 = periodic_pick(wrap_index(ivec3(base) + 1, n), i1);
#endif
    }
    vec4 c00 = mix(texelFetch(tex, i0, 0), texelFetch(tex, ivec3(i1.x, i0.y, i0.z), 0), f.x);
    vec4 c10 = mix(texelFetch(tex, ivec3(i0.x, i1.y, i0.z), 0),
                   texelFetch(tex, ivec3(i1.x, i1.y, i0.z), 0), f.x);
    vec4 c01 = mix(texelFetch(tex, ivec3(i0.x, i0.y, i1.z), 0),
                   texelFetch(tex, ivec3(i1.x, i0.y, i1.z), 0), f.x);
    vec4 c11 = mix(texelFetch(tex, ivec3(i0.x, i1.y, i1.z), 0), texelFetch(tex, i1, 0), f.x);
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}
