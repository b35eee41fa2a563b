#version 430
// Layered empty-space skipping (paper sec. 6.2): for each slab of LAYER_SAMPLES ray samples,
// store how many leading samples are transparent (importance opacity 0). The ray caster then
// starts each slab past them. One layer of the image array per slab; a draw handles the slabs
// [u_first_slab, u_first_slab + u_slabs) (drivers that cap loop iterations need several).
#include "ray.glsl"
#include "counters.glsl"
#ifdef OBSTACLES_SHOW
// a solid sample is not empty: the ray ends on the body there
#include "obstacles.glsl"
#endif

layout(r8ui, binding = 0) uniform writeonly uimage2DArray u_layers_out;
uniform int u_first_slab;
uniform int u_slabs;
out vec4 frag_unused;

void main() {
    Ray r = make_ray();
    ivec2 px = ivec2(gl_FragCoord.xy);
    int visited = 0;
    int last = min(u_first_slab + u_slabs, imageSize(u_layers_out).z);
    for (int s = u_first_slab; s < last; ++s) {
        int start = s * LAYER_SAMPLES;
        int stop = min(start + LAYER_SAMPLES, r.n);
        int i = start;
        for (; i < stop; ++i) {
            ++visited;
            vec3 p = sample_point(r, ray_sample(r, i));
#ifdef OBSTACLES_SHOW
            if (solid(p)) break;
#endif
            if (importance(importance_t(p, field_texel(p))) > 0.0) break;
        }
        // a slab past the ray's end is all empty
        imageStore(u_layers_out, ivec3(px, s), uvec4(i < stop ? i - start : LAYER_SAMPLES));
    }
    COUNT(c_empty_space_work, visited);
    frag_unused = vec4(0.0);
}
