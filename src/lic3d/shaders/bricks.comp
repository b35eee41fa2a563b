#version 430
// The range (min, max) of the importance over each brick's nodes and one node of apron
// (passes/empty_space.py): brick b of an axis covers the nodes [CELLS b - 1, CELLS b + CELLS + 1]
// of that axis, clamped to the grid. The box is reduced one axis per run: x from the texture
// (FROM_TEXTURE, read as an image of its raw bits: the speed channel of the field texture in
// each SOURCE_* format, or an r32f importance volume), then y and z from the buffer of the
// previous run. rgba8 speeds come out as their byte (0-255), exactly. A grid too large for one
// storage block is reduced in slabs of bricks along z: the x run reads the slab's layers from
// u_source_z on, and the z run shifts its windows by u_shift (1 when the slab's first layer is
// the apron node below its first brick).
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(std430, binding = 3) writeonly buffer Ranges { vec2 u_ranges[]; };
uniform ivec3 u_out_size;  // outputs (x, y, z) of this run: bricks along the reduced axes
uniform int u_axis;        // the axis this run reduces: 0, 1 or 2
uniform ivec3 u_in_size;   // inputs (x, y, z): the grid nodes, or the previous run's outputs
uniform int u_shift;       // added to the windows: 1 where the input starts one node below brick 0

uniform int u_source_z;    // x run: the texture layer of the slab's first input layer
#define AT(p) imageLoad(u_values, p + ivec3(0, 0, u_source_z))
#if defined(SOURCE_RGBA16F)  // (x, y | z, speed) as half floats in two words
layout(rg32ui, binding = 1) readonly uniform uimage3D u_values;
vec2 value(ivec3 p) { return vec2(unpackHalf2x16(AT(p).y).y); }
#elif defined(SOURCE_RGBA8)  // the speed in the top byte
layout(r32ui, binding = 1) readonly uniform uimage3D u_values;
vec2 value(ivec3 p) { return vec2(float(AT(p).x >> 24)); }
#elif defined(SOURCE_RGBA32F)
layout(rgba32f, binding = 1) readonly uniform image3D u_values;
vec2 value(ivec3 p) { return vec2(AT(p).a); }
#elif defined(SOURCE_R32F)  // an importance volume
layout(r32f, binding = 1) readonly uniform image3D u_values;
vec2 value(ivec3 p) { return vec2(AT(p).r); }
#else
layout(std430, binding = 4) readonly buffer Partial { vec2 u_partial[]; };
vec2 value(ivec3 p) { return u_partial[(p.z * u_in_size.y + p.y) * u_in_size.x + p.x]; }
#endif

void main() {
    ivec3 o = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(o, u_out_size))) return;
    int first = max(o[u_axis] * BRICK_CELLS - 1 + u_shift, 0);
    int last = min(o[u_axis] * BRICK_CELLS + BRICK_CELLS + 1 + u_shift, u_in_size[u_axis] - 1);
    ivec3 p = o;
    p[u_axis] = first;
    vec2 range = value(p);
    for (int k = first + 1; k <= last; ++k) {
        p[u_axis] = k;
        vec2 v = value(p);
        range = vec2(min(range.x, v.x), max(range.y, v.y));
    }
    u_ranges[(o.z * u_out_size.y + o.y) * u_out_size.x + o.x] = range;
}
