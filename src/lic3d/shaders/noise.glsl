// Periodic noise template tiling world space; voxel i centred at (i + 0.5) * noise_scale.
uniform sampler3D u_noise;      // REPEAT wrap, linear filtering
uniform float u_noise_inv_tile; // 1 / (noise_scale * template size)
uniform vec3 u_noise_offset;    // field origin / tile, modulo 1 (local -> world noise phase)

#include "filter.glsl"
uniform float u_noise_size;     // template edge in voxels (interpolation="exact")

float noise_at(vec3 p) {
#ifdef INTERP_EXACT
    vec3 x = (p * u_noise_inv_tile + u_noise_offset) * u_noise_size - 0.5;
    return trilinear_exact(u_noise, x, true).r;
#else
    return textureLod(u_noise, p * u_noise_inv_tile + u_noise_offset, 0.0).r;
#endif
}
