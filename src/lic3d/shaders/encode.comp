#version 430
// The field texture's texels from the float32 vectors of a slab of z-layers (field.py,
// "Texture formats"): x = clamp(u * u_inverse_scale, -1, 1) and s = (x.x^2 + x.y^2) + x.z^2 in
// float32, each operation rounded once ("precise": no fused multiply-adds), m = min(sqrt(s), 1),
// stored as
//   FIELD_RGBA16F: (x, m) rounded to half floats, to nearest even
//   FIELD_RGBA8:   (roundEven(127 x) + 128, roundEven(255 m))
//   otherwise:     (x, m) as float32.
// The slab is processed as a flat run of nodes, four per invocation (three vec4 loads); each
// texel's bits are computed here, so no driver conversion rounds them, and the texture is
// written from the output buffer by a plain copy: the texels equal VectorField.texture_data.
layout(local_size_x = 64) in;

layout(std430, binding = 1) readonly buffer Vectors { vec4 u_vectors[]; };
layout(std430, binding = 2) writeonly buffer Texels { uvec4 u_texels[]; };

uniform int u_quads;  // groups of four nodes in this slab (the last one may run past its end)
uniform float u_inverse_scale;

#ifdef FIELD_RGBA16F
// f (|f| <= 1) rounded to the nearest half float (ties to even), as half-float bits.
uint half_bits(float f) {
    uint x = floatBitsToUint(f);
    uint sign = (x >> 16) & 0x8000u;
    uint a = x & 0x7fffffffu;
    if (a < 0x38800000u) {  // below 2^-14: a subnormal half, a multiple of 2^-24 (exact scaling)
        return sign | uint(roundEven(uintBitsToFloat(a) * 16777216.0));
    }
    // rebias the exponent and drop 13 mantissa bits, rounding to nearest even
    return sign | ((a + 0x0fffu + ((a >> 13) & 1u) - 0x38000000u) >> 13);
}
#endif

#if defined(FIELD_RGBA16F)
#define Texel uvec2
#elif defined(FIELD_RGBA8)
#define Texel uint
#else
#define Texel uvec4
#endif

Texel texel(vec3 u) {
    precise vec3 x = clamp(u * u_inverse_scale, -1.0, 1.0);
    precise float s = x.x * x.x + x.y * x.y;
    s = s + x.z * x.z;
    float m = min(sqrt(s), 1.0);
#if defined(FIELD_RGBA16F)
    return uvec2(half_bits(x.x) | (half_bits(x.y) << 16), half_bits(x.z) | (half_bits(m) << 16));
#elif defined(FIELD_RGBA8)
    uvec3 c = uvec3(roundEven(127.0 * x) + 128.0);
    return c.x | (c.y << 8) | (c.z << 16) | (uint(roundEven(255.0 * m)) << 24);
#else
    return floatBitsToUint(vec4(x, m));
#endif
}

void main() {
    int q = int(gl_GlobalInvocationID.x);
    if (q >= u_quads) return;
    vec4 a = u_vectors[3 * q], b = u_vectors[3 * q + 1], c = u_vectors[3 * q + 2];
    Texel t0 = texel(a.xyz), t1 = texel(vec3(a.w, b.xy)), t2 = texel(vec3(b.zw, c.x));
    Texel t3 = texel(c.yzw);
#if defined(FIELD_RGBA16F)
    u_texels[2 * q] = uvec4(t0, t1);
    u_texels[2 * q + 1] = uvec4(t2, t3);
#elif defined(FIELD_RGBA8)
    u_texels[q] = uvec4(t0, t1, t2, t3);
#else
    u_texels[4 * q] = t0;
    u_texels[4 * q + 1] = t1;
    u_texels[4 * q + 2] = t2;
    u_texels[4 * q + 3] = t3;
#endif
}
