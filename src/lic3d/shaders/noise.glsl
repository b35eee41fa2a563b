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

// The texel at c (in tiles), filtered and widened from 8 bits: x / s_N (and grad N / s_g).
vec4 noise_fetch(vec3 c) {
#ifdef INTERP_EXACT
    vec4 t = trilinear_exact(u_noise, c * u_noise_size - 0.5, true);
#else
    vec4 t = textureLod(u_noise, c, 0.0);
#endif
#ifdef NOISE_UNORM8
    t = t * (255.0 / 127.0) - (128.0 / 127.0);
#endif
    return t;
}

#ifdef NOISE_ADAPTIVE
// noise_mode="adaptive" (docs/math.md section 3): octave levels of the one template,
// N_l(r) = N(2^-l (r + dr_l)), the shift dr_l fixed per absolute level l (u_level_phase[l]:
// 2^-l (origin + dr_l) / tile modulo 1). A LIC evaluation whose footprint ratio is
// s = 2^(i + phi) blends levels i and i + 1 with weights cos and sin of pi phi / 2: the bands
// are disjoint, hence uncorrelated, and the blend keeps unit variance. set_levels (lic.glsl)
// chooses them for each evaluation through set_noise_levels.
uniform vec3 u_level_phase[NOISE_LEVELS];
// Per evaluation (set_levels): local length -> tiles of levels i and i + 1, their phases, and
// decode factors that include the weights cos and sin of pi phi / 2 and, for the gradient, the
// factor 2^-l of level l. One level costs what the fixed noise costs: an FMA, a fetch, a scale.
vec3 g_inv_tile_a = vec3(0.0);
vec3 g_inv_tile_b = vec3(0.0);
vec3 g_phase_a = vec3(0.0);
vec3 g_phase_b = vec3(0.0);
vec4 g_decode_a = vec4(0.0);
vec4 g_decode_b = vec4(0.0);    // zero when phi = 0: level i alone
bool g_two = false;

// Levels i and i + 1, blend fraction phi, for the next noise_at calls.
void set_noise_levels(int i, float phi) {
    float scale = exp2(-float(i));  // 2^-i
    g_inv_tile_a = u_noise_inv_tile * scale;
    g_inv_tile_b = u_noise_inv_tile * (0.5 * scale);
    g_phase_a = u_level_phase[i];
    g_phase_b = u_level_phase[i + 1];
    float wb = sin(1.5707963 * phi);
    g_decode_a = u_noise_decode * vec4(vec3(scale), 1.0) * cos(1.5707963 * phi);
    g_decode_b = u_noise_decode * vec4(vec3(0.5 * scale), 1.0) * wb;
    g_two = wb > 0.0;
}

NOISE_T level_noise(vec3 c, vec4 decode) {
    vec4 t = noise_fetch(c);
#ifdef NOISE_GRADIENT
    return t * decode;
#else
    return t.r * decode.w;
#endif
}

NOISE_T noise_at(vec3 p) {
    NOISE_T n = level_noise(p * g_inv_tile_a + g_phase_a, g_decode_a);
    if (g_two) n += level_noise(p * g_inv_tile_b + g_phase_b, g_decode_b);
    return n;
}
#else
NOISE_T noise_at(vec3 p) {
    vec4 t = noise_fetch(p * u_noise_inv_tile + u_noise_offset);
#ifdef NOISE_GRADIENT
    return t * u_noise_decode;
#else
    return t.r * u_noise_decode.w;
#endif
}
#endif
