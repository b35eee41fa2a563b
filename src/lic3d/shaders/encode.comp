#version 430
// The field texture from the float32 vectors of a slab of z-layers (field.py, "Texture formats"):
// x = clamp(v * u_inverse_scale, -1, 1) and s = (x.x^2 + x.y^2) + x.z^2 in float32, each
// operation rounded once ("precise": no fused multiply-adds), then
//   FIELD_RGBA16F: (x, min(sqrt(s), 1)) rounded to half floats, to nearest even
//   FIELD_RGBA8:   (roundEven(127 x) + 128, roundEven(255 min(sqrt(s), 1)))
//   otherwise:     (x, min(sqrt(s), 1)) as float32.
// Each texel's bits are computed here and stored through an unsigned-integer view of the
// texture, so no driver conversion rounds them: the texels equal VectorField.texture_data.
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, binding = 1) readonly buffer Vectors { float u_vectors[]; };
#if defined(FIELD_RGBA16F)
layout(rg32ui, binding = 0) uniform writeonly uimage3D u_texels;
#elif defined(FIELD_RGBA8)
layout(r32ui, binding = 0) uniform writeonly uimage3D u_texels;
#else
layout(rgba32f, binding = 0) uniform writeonly image3D u_texels;
#endif

uniform ivec3 u_nodes;       // (nx, ny, layers of this slab)
uniform int u_first_layer;   // z of the slab's first layer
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

void main() {
    ivec3 p = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(p, u_nodes))) return;
    int i = 3 * ((p.z * u_nodes.y + p.y) * u_nodes.x + p.x);
    precise vec3 x = clamp(vec3(u_vectors[i], u_vectors[i + 1], u_vectors[i + 2]) * u_inverse_scale,
                           -1.0, 1.0);
    precise float s = x.x * x.x + x.y * x.y;
    s = s + x.z * x.z;
    float m = min(sqrt(s), 1.0);
    ivec3 at = ivec3(p.xy, p.z + u_first_layer);
#if defined(FIELD_RGBA16F)
    imageStore(u_texels, at, uvec4(half_bits(x.x) | (half_bits(x.y) << 16),
                                   half_bits(x.z) | (half_bits(m) << 16), 0u, 0u));
#elif defined(FIELD_RGBA8)
    uvec3 c = uvec3(roundEven(127.0 * x) + 128.0);
    uint a = uint(roundEven(255.0 * m));
    imageStore(u_texels, at, uvec4(c.x | (c.y << 8) | (c.z << 16) | (a << 24), 0u, 0u, 0u));
#else
    imageStore(u_texels, at, vec4(x, m));
#endif
}
