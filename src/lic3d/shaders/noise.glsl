// Periodic noise template tiling world space; voxel i centred at (i + 0.5) * noise_scale. By
// default the tile covers the field's box (lic3d/noise.py, for_domain), so nothing repeats.
// The texture holds N / s_N (one channel), or with NOISE_GRADIENT (grad N / s_g, N / s_N) with
// the gradient per noise voxel; NOISE_UNORM8 stores x as round(127 x) + 128 in a normalised
// byte (lic3d/noise.py, NoiseTemplate.texture_data). NOISE_T is what the LIC accumulates.
uniform sampler3D u_noise;      // REPEAT wrap, linear filtering
uniform vec3 u_noise_inv_tile;  // 1 / (noise_scale * template edges), per local length
uniform vec3 u_noise_offset;    // field origin / tile, modulo 1 (local -> world noise phase)
uniform vec4 u_noise_decode;    // (s_g / noise_scale (x3), s_N): texel -> (grad N per local length, N)

#include "filter.glsl"
uniform vec3 u_noise_size;      // template edges in voxels (interpolation="exact")

#ifdef NOISE_GRADIENT
#define NOISE_T vec4
#define NOISE_VALUE(x) ((x).w)
#else
#define NOISE_T float
#define NOISE_VALUE(x) (x)
#endif

NOISE_T noise_at(vec3 p) {
#ifdef INTERP_EXACT
    vec3 x = (p * u_noise_inv_tile + u_noise_offset) * u_noise_size - 0.5;
    vec4 t = trilinear_exact(u_noise, x, true);
#else
    vec4 t = textureLod(u_noise, p * u_noise_inv_tile + u_noise_offset, 0.0);
#endif
#ifdef NOISE_UNORM8
    t = t * (255.0 / 127.0) - (128.0 / 127.0);
#endif
#ifdef NOISE_GRADIENT
    return t * u_noise_decode;
#else
    return t.r * u_noise_decode.w;
#endif
}
