#version 430
// Ray caster with inline LIC (paper sec. 6.2): rays from the focal plane, clipped to the domain
// box, front-to-back emission-absorption compositing. Culling is compiled in by variant:
//   CULL_ERT         stop a ray once its *accumulated* opacity reaches u_ert;
//   CULL_IMPORTANCE  skip the LIC of samples whose importance opacity is 0;
//   ESS_BRICKS       jump over bricks that hold no visible sample;
//   ESS_LAYERS       start each slab of LAYER_SAMPLES samples past its leading empty samples.
//   OBSTACLES_SHOW   obstacles="show": a sample in the solid ends the ray on the opaque body
//                    (obstacles.glsl), before the importance check (the solid has no speed).
// The colour of each sample is sample.glsl's (shared with the slicing renderer).
// One pass normally; where the driver caps the loop iterations of a shader invocation
// (llvmpipe: 65535, all loops together) lic3d/passes/raycast.py splits each ray into segments
// of u_pass_samples samples, one pass each, continuing from u_previous.
#include "sample.glsl"

uniform float u_ert;          // early ray termination threshold on accumulated alpha
uniform int u_first_sample;   // this pass takes samples [u_first_sample, + u_pass_samples)
uniform int u_pass_samples;
uniform sampler2D u_previous; // premultiplied RGBA accumulated by the earlier passes
#ifdef ESS_LAYERS
uniform usampler2DArray u_layers;  // leading empty samples per slab (empty.frag)
#endif

out vec4 frag_color;          // premultiplied RGBA accumulated so far (background: lic3d/frame.py)

void main() {
    vec4 acc = u_first_sample > 0 ? texelFetch(u_previous, ivec2(gl_FragCoord.xy), 0) : vec4(0.0);
#ifdef CULL_ERT
    if (acc.a >= u_ert) {      // terminated in an earlier pass
        frag_color = acc;
        return;
    }
#endif
    Ray r = make_ray();
    int n = min(r.n, u_first_sample + u_pass_samples);
    int samples = 0;
    int skips = 0;
    for (int i = u_first_sample; i < n; ++i) {
#ifdef ESS_LAYERS
        if (i == u_first_sample || i % LAYER_SAMPLES == 0) {
            int slab = i / LAYER_SAMPLES;
            int first_full = slab * LAYER_SAMPLES
                + int(texelFetch(u_layers, ivec3(ivec2(gl_FragCoord.xy), slab), 0).r);
            if (i < first_full) {
                i = first_full - 1;  // ++i below
                continue;
            }
        }
#endif
        Sample s = ray_sample(r, i);
        vec3 p = sample_point(r, s);
#ifdef ESS_BRICKS
        float t_exit;
        if (in_empty_brick(r, p, t_exit)) {
            ++skips;
            i = max(first_sample_at(r, t_exit), i + 1) - 1;  // ++i below
            continue;
        }
#endif
        ++samples;
#ifdef OBSTACLES_SHOW
        if (solid(p)) {  // the body: its surface between the previous sample and this one
            float t_out = i > 0 ? ray_sample(r, i - 1).t : r.t0;
            float t_hit = obstacle_hit(r.q, r.d, min(t_out, s.t), s.t);
            acc += (1.0 - acc.a) * vec4(obstacle_shade(r.q + t_hit * r.d, r.d), 1.0);
            break;
        }
#endif
        vec4 add = sample_color(r, s, p);
        acc += (1.0 - acc.a) * add;
#ifdef CULL_ERT
        if (acc.a >= u_ert) break;
#endif
    }
#if defined(SLICES) && !defined(LIC_VOLUME)
    // behind the samples in front of it, once: in the pass that holds the ray's last sample
    // (or the next one; the last pass drawn where the ray has all u_max_samples)
    int pass_end = u_first_sample + u_pass_samples;
    bool last_pass = u_first_sample <= r.n && (r.n < pass_end || pass_end >= u_max_samples);
#ifdef CULL_ERT
    last_pass = last_pass && acc.a < u_ert;  // not where early termination ended the ray
#endif
    if (r.slice >= 0 && last_pass) acc += (1.0 - acc.a) * vec4(slice_color(r), 1.0);
#endif
    COUNT(c_ray_samples, samples);
    COUNT(c_empty_space_work, skips);
    frag_color = acc;
}
