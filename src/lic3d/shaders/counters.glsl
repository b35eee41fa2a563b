// Work counters, compiled in only when a render asks for them (COUNTERS defined).
#ifdef COUNTERS
layout(std430, binding = 0) buffer Counters {
    uint c_ray_samples;
    uint c_lic_evaluations;
    uint c_lic_steps;
};
#define COUNT(name, n) atomicAdd(name, uint(n))
#else
#define COUNT(name, n)
#endif
