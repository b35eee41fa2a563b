#version 430
// The slicing renderer (paper sec. 6.2; lic3d/passes/slicing.py): view-aligned slabs through
// the box drawn front to back and blended into the target, dst += (1 - dst.a) src. A fragment
// of slab u_slab takes its pixel's sample there (ray.glsl slab_sample: the slab's depth plus
// the pixel's jitter, so the Monte Carlo offset is per pixel, as in the ray caster) and, if it
// lies in the ray's kept interval, that sample's colour (sample.glsl, as the ray caster).
// Two programs come from this file:
//   MASK  once per slab, before it: writes depth 0 where the fragment is culled (its sample
//         outside the interval; MASK_ERT: its pixel's alpha, read from u_accum, already at
//         u_ert; MASK_IMPORTANCE: the sample transparent under the importance) and 1 where it
//         is drawn; no colour.
//   else  the colour pass, drawn at depth 0.5 with the test LESS, no depth writes and early
//         fragment tests forced: a culled fragment never runs it, so it runs no LIC (the
//         counters count what runs). It compiles in no culling of its own.
// u_slab = -1 draws the opaque slices (SLICES) behind everything, as the ray caster's last
// pass does, masked where the pixel was terminated.
// (Includes are textual and each file is taken once, whatever #ifdef it sits in: the shared
// ones come first, under conditions that hold wherever a later include would need them.)
#include "ray.glsl"
#include "counters.glsl"
#if defined(OBSTACLES) || defined(OBSTACLES_SHOW)
#include "obstacles.glsl"
#endif
#ifdef MASK
uniform float u_ert;          // early termination threshold on the pixel's alpha
uniform sampler2D u_accum;    // the target so far (premultiplied RGBA, slabs in front)
#else
layout(early_fragment_tests) in;
#include "sample.glsl"
out vec4 frag_color;          // premultiplied RGBA this sample adds (blended front to back)
#endif

uniform int u_slab;           // the slab of this draw (-1: the opaque slices)

#ifdef MASK
void main() {
#ifdef MASK_ERT
    // a terminated pixel first: one fetch, no ray (behind an opaque region, most fragments)
    if (texelFetch(u_accum, ivec2(gl_FragCoord.xy), 0).a >= u_ert) {
        COUNT(c_culled_fragments, 1);
        gl_FragDepth = 0.0;
        return;
    }
#endif
    Ray r = pixel_ray();
    bool keep;
    bool sampled = false;
    Sample s;
    if (u_slab < 0) {
#ifdef SLICES
        keep = r.slice >= 0;
#else
        keep = false;
#endif
    } else {
        s = slab_sample(r, u_slab);
        keep = slab_taken(r, s);
        sampled = keep;
    }
#ifdef MASK_IMPORTANCE
    if (sampled) {
        vec3 p = sample_point(r, s);
#ifdef OBSTACLES_SHOW
        bool body = solid(p);  // the solid has no speed, yet ends the pixel on the body
#else
        bool body = false;
#endif
        keep = body || importance(importance_t(p, field_texel(p))) > 0.0;
    }
#endif
    COUNT(c_ray_samples, sampled ? 1 : 0);
    COUNT(c_culled_fragments, keep ? 0 : 1);
    gl_FragDepth = keep ? 1.0 : 0.0;
}
#else
void main() {
    Ray r = pixel_ray();
    frag_color = vec4(0.0);
    if (u_slab < 0) {
#ifdef SLICES
        if (r.slice >= 0) frag_color = vec4(slice_color(r), 1.0);
#endif
        return;
    }
    Sample s = slab_sample(r, u_slab);
    if (!slab_taken(r, s)) return;
#ifndef MASKED
    COUNT(c_ray_samples, 1);
#endif
    vec3 p = sample_point(r, s);
#ifdef OBSTACLES_SHOW
    if (solid(p)) {  // the body: its surface between the previous sample and this one
        float t_out = u_slab > 0 ? max(slab_sample(r, u_slab - 1).t, r.t0) : r.t0;
        float t_hit = obstacle_hit(r.q, r.d, min(t_out, s.t), s.t);
        frag_color = vec4(obstacle_shade(r.q + t_hit * r.d, r.d), 1.0);
        return;
    }
#endif
    frag_color = sample_color(r, s, p);
}
#endif
