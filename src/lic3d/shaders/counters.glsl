// Work counters, compiled in only when a render asks for them (COUNTERS defined).
#ifdef COUNTERS
layout(std430, binding = 0) buffer Counters {
    uint c_ray_samples;        // samples the ray caster visited
    uint c_lic_evaluations;    // samples at which the LIC integral was computed
    uint c_lic_steps;          // integration steps of those LICs
    uint c_empty_space_work;   // samples examined by the layer pass / empty bricks jumped
    uint c_culled_fragments;   // slicing: fragments the mask pass culled (no colour pass)
};
#define COUNT(name, n) atomicAdd(name, uint(n))
#else
#define COUNT(name, n)
#endif
