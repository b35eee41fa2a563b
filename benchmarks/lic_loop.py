"""The LIC inner loop against the raw dependent-fetch rate: where the time goes, variant by variant.

Run: ``python benchmarks/lic_loop.py [--quick] [--rounds N] [--only "label;label"]``. Prints the
tables and writes them to ``benchmarks/results/lic_loop.txt``. Not part of the test suite; about
6 minutes on 2 lightly loaded cores (twice that when other jobs keep them busy).

``benchmarks/render_speed.py`` finds the LIC loop (Euler) running at about 60% of the driver's
raw dependent trilinear fetch rate. This script measures variants of the loop in one run,
interleaved (every variant once per round, several rounds, a raw-rate measurement between every
two renders) so that the load of other processes falls on all of them alike, and reports for
each variant:

* the LIC loop's fetch rate, counted as render_speed.py counts it (field + noise fetches per
  step: euler 2, rk4 5, plus one field fetch per ray sample; the kernel weight's read is not
  counted), with the steps and samples of a counters render of the same variant, per CPU
  second of this process (on cores shared with other jobs the wall clock varies by 2x, the CPU
  time by up to ~15%: llvmpipe's two threads cost more CPU time when they run at once, sharing
  the memory system, than when another job keeps one of them waiting);
* that rate as a fraction of the raw dependent-fetch rate (render_speed.py's micro-benchmark: a
  chain of fetches alternating between an RGBA16F 128^3 and an R32F 64^3 texture, every lane
  doing the same number of fetches, one draw at a time), and the same on the wall clock;
* the ratio of its median rate to its baseline's (the library's shader as it is, with the
  variant's integrator and scene), and whether the two sets of rates over the rounds overlap
  (then the difference is within the noise of this run);
* whether its image is bit-identical to the reference's (the baseline's, or the variant named),
  else the largest difference of the float RGBA pixels;
* the SIMD lane use of its LIC loop (GL_ARB_shader_ballot): of the lane slots of the loop
  iterations a SIMD group executes, the fraction that takes a LIC step.

The library is not changed: each variant's renderer gets an :class:`EditedPrograms` as its
program cache (``Renderer.programs``, a :class:`lic3d.gpu.ProgramCache`), which compiles the
ray caster from the library's preprocessed source (``lic3d.gpu.preprocess``) with the variant's
edits and extra ``#define``s applied, and passes each program it compiles to the variant's hook
(to set the uniforms, buffers or textures the edits add). Every edit checks that the text it
replaces is there, so a change of the library's shaders stops the script instead of measuring
something else.

Variants (tornado 128^3, 512^2 pixels, default settings with fixed noise, Euler unless said; the
baseline reads the kernel weights from the uniform block ``Kernel``, ``vec4[KERNEL_VEC4]``):

``kernel texture``   a texelFetch of the weights' one-row R32F texture per step: the library's
                     ``KERNEL_TEXTURE`` variant (used for kernels beyond the block's 4096
                     weights), here for the default kernel, bound as the library makes it;
                     ``baseline`` / ``kernel texture`` is the uniform block's gain;
``kernel uniform``   the weights in a uniform float array of 2n + 1 (the block's float32
                     values) instead of the block;
``kernel ssbo``      the same in a shader storage buffer;
``kernel exp``       the Gaussian computed in the shader, ``exp(-x^2/2) / sum``;
``no domain test``   without ``in_domain`` in the loop (only to measure its cost: traces then
                     run on outside the box along the clamped border texels);
``domain clamp``     ``in_domain(p)`` as ``p == clamp(p, 0, extent)``;
``inversesqrt``      ``v * inversesqrt(dot(v, v))`` with the test on ``dot(v, v)``;
``inversesqrt no min`` the same without the MIN_SPEED test (zero speed gives NaN, which the
                     domain test then stops: not the library's semantics, only its cost);
``one loop``         both directions in one loop: a lane whose forward walk ends starts its
                     backward walk in the same iteration (the lanes of a SIMD group then wait
                     for the group's longest f + b, not longest f plus longest b);
``ray skip``         the ray loop advances each lane to its next sample that needs a LIC (past
                     empty bricks and transparent samples) in an inner loop before the group
                     runs the LIC, so that fewer lanes idle through the LIC of the others;
``field rgba32f``    ``texture_format="rgba32f"`` (an option, not an edit: llvmpipe decodes
                     half floats at every fetch);
``compacted (probe)``  the same LIC work without the ray caster's lane divergence:
                     ``Renderer.probe`` of the points where the baseline render evaluates the
                     LIC (recorded by its counters program), in pixel and sample order;
``c ...``            a scene whose noise grid coincides with the field grid (noise 128^3,
                     noise_scale = spacing, origin spacing / 2); ``field+noise``: one RGBA
                     texture (v, N) read once per step instead of the field and the noise
                     texture (RGBA32F: the same values; RGBA16F: the noise rounded to half
                     floats, compared with a noise_format="float16" render).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import moderngl
import numpy as np
from _report import Report
from render_speed import FETCH_SHADER, FETCHES_PER_STEP, VERTEX

import lic3d
from lic3d.gpu import ProgramCache, ShaderCompileError, preprocess
from lic3d.gpu.programs import numbered

# ---------------------------------------------------------------------------------------------
# shader edits: (old text, new text) pairs, applied in order to the ray caster's preprocessed
# source (raycast.frag with lic.glsl, field.glsl, ray.glsl ... included); old must occur (every
# occurrence is replaced)

LIC_FUNCTION = """NOISE_T lic(vec3 r, vec3 v_r) {
    float wsum = kernel_weight(0);
    NOISE_T acc = wsum * noise_at(r);
    vec3 k0 = start_direction(r, v_r);
    int taken = 0;
    lic_side(r, k0, 1, acc, wsum, taken);
    lic_side(r, k0, -1, acc, wsum, taken);
    COUNT(c_lic_evaluations, 1);
    COUNT(c_lic_steps, taken);
    return acc / wsum;
}"""

ONE_LOOP = """NOISE_T lic(vec3 r, vec3 v_r) {
    float wsum = kernel_weight(0);
    NOISE_T acc = wsum * noise_at(r);
    vec3 k0 = start_direction(r, v_r);
    int taken = 0;
    vec3 back;  // the first backward step
    bool back_ok = integrate(r, -u_lic_step, k0, back);
    float h = u_lic_step;
    int sgn = 1;
    vec3 p = r;
    vec3 k = k0;
    int j = 1;
    for (;;) {
        /*ITER*/
        vec3 next;
        bool ok = integrate(p, h, k, next);
        if (k == vec3(0.0) || j > u_lic_steps || !ok || !in_domain(next)) {
            if (sgn < 0) break;       // both directions done
            sgn = -1;                 // the forward walk ends: start backward, same iteration
            h = -u_lic_step;
            p = r;
            k = k0;
            j = 1;
            next = back;
            if (k == vec3(0.0) || j > u_lic_steps || !back_ok || !in_domain(next)) break;
        }
        p = next;
        float w = kernel_weight(sgn * j);
        acc += w * noise_at(p);
        wsum += w;
        ++taken;
        if (j < u_lic_steps) k = direction(p);
        ++j;
    }
    COUNT(c_lic_evaluations, 1);
    COUNT(c_lic_steps, taken);
    return acc / wsum;
}"""

RAY_HEAD = """    for (int i = u_first_sample; i < n; ++i) {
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
        vec4 f = field_texel(p);
        float t = importance_t(p, f);
        float a_imp = importance(t);
#ifdef CULL_IMPORTANCE
        if (a_imp <= 0.0) continue;   // transparent samples cost no LIC
#endif
"""

RAY_SKIP_HEAD = """    int i = u_first_sample;
    while (i < n) {
        // advance to the next sample that needs a LIC (past empty bricks and transparent
        // samples) before the SIMD group runs the LIC loop together
        Sample s;
        vec3 p;
        vec4 f;
        float t;
        float a_imp;
        bool found = false;
        for (; i < n; ++i) {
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
            s = ray_sample(r, i);
            p = sample_point(r, s);
#ifdef ESS_BRICKS
            float t_exit;
            if (in_empty_brick(r, p, t_exit)) {
                ++skips;
                i = max(first_sample_at(r, t_exit), i + 1) - 1;  // ++i below
                continue;
            }
#endif
            ++samples;
            f = field_texel(p);
            t = importance_t(p, f);
            a_imp = importance(t);
#ifdef CULL_IMPORTANCE
            if (a_imp <= 0.0) continue;   // transparent samples cost no LIC
#endif
            found = true;
            break;
        }
        if (!found) break;   // the ray (segment) ends
        ++i;                 // sample i is taken now
"""
RAY_SKIP = [(RAY_HEAD, RAY_SKIP_HEAD)]

# declarations the variants add go before this line of lic.glsl
LIC_UNIFORMS = "uniform int u_lic_steps;"
KERNEL_BLOCK_READ = "    int i = u_lic_steps + j;\n    return u_kernel_weights[i >> 2][i & 3];"


def kernel_uniform(size: int) -> list[tuple[str, str]]:
    return [
        (
            LIC_UNIFORMS,
            f"uniform float u_kernel_w[{size}];  // benchmark: weights j = -n..n\n{LIC_UNIFORMS}",
        ),
        (KERNEL_BLOCK_READ, "    return u_kernel_w[u_lic_steps + j];"),
    ]


KERNEL_SSBO = [
    (
        LIC_UNIFORMS,
        "layout(std430, binding = 4) readonly buffer KernelWeights { float u_kernel_w[]; };\n"
        + LIC_UNIFORMS,
    ),
    (KERNEL_BLOCK_READ, "    return u_kernel_w[u_lic_steps + j];"),
]
KERNEL_EXP = [
    (
        KERNEL_BLOCK_READ,
        "    float x = float(j) * u_kernel_x;  // j / (n sigma)\n"
        "    return u_kernel_norm * exp(-0.5 * x * x);",
    ),
    (LIC_UNIFORMS, f"uniform float u_kernel_x;\nuniform float u_kernel_norm;\n{LIC_UNIFORMS}"),
]
NO_DOMAIN = [
    (
        "if (!integrate(p, h, k, next) || !IN_FLOW(next)) break;",
        "if (!integrate(p, h, k, next)) break;",
    )
]
DOMAIN_CLAMP = [
    (
        "return all(greaterThanEqual(p, vec3(0.0))) && all(lessThanEqual(p, u_extent));",
        "return p == clamp(p, vec3(0.0), u_extent);",
    )
]
_UNIT_DIRECTION = """    float s = length(v);
    return s > MIN_SPEED ? v / s : vec3(0.0);"""
INVERSESQRT = [
    (
        _UNIT_DIRECTION,
        "    float q = dot(v, v);\n"
        "    return q > MIN_SPEED * MIN_SPEED ? v * inversesqrt(q) : vec3(0.0);",
    )
]
INVERSESQRT_NO_MIN = [(_UNIT_DIRECTION, "    return v * inversesqrt(dot(v, v));")]
ONE_LOOP_EDIT = [(LIC_FUNCTION, ONE_LOOP)]
FIELD_NOISE = [
    (
        LIC_UNIFORMS,
        "uniform sampler3D u_field_noise;  // benchmark: (v, N / s_N) where the grids coincide\n"
        + LIC_UNIFORMS,
    ),
    (
        """        acc += w * noise_at(p);
        wsum += w;
        ++taken;
        if (j < u_lic_steps) k = direction(p);""",
        """        vec4 vn = textureLod(u_field_noise, p * u_field_scale + u_field_offset, 0.0);
        acc += w * (vn.w * u_noise_decode.w);
        wsum += w;
        ++taken;
        if (j < u_lic_steps) k = unit_direction(vn.xyz);""",
    ),
]
# the counters program of a render records where it evaluates the LIC (box-local point and
# pixel * 4096 + sample index), for the compacted probe
RECORD_JOBS = [
    (
        "out vec4 frag_color;",
        """layout(std430, binding = 3) buffer Jobs {
    uint job_count;
    uint job_capacity;
    uint job_pad[2];
    vec4 jobs[];
};
out vec4 frag_color;""",
    ),
    (
        "        NOISE_T rho = lic(p, f.xyz);",
        """        {
            uint slot = atomicAdd(job_count, 1u);
            int pixel = int(gl_FragCoord.y) * int(u_viewport.x) + int(gl_FragCoord.x);
            if (slot < job_capacity) jobs[slot] = vec4(p, intBitsToFloat(pixel * 4096 + i));
        }
        NOISE_T rho = lic(p, f.xyz);""",
    ),
]

# SIMD lane utilisation, compiled into the counters program (and a counting probe) only; the
# ballot extension goes after line 1 (#version)
BALLOT = "#extension GL_ARB_shader_ballot : require"
GROUP_COUNTERS = """
layout(std430, binding = 2) buffer GroupCounters {
    uint g_width;   // lanes per SIMD group
    uint g_evals;   // lic() calls, counted once per SIMD group
    uint g_iters;   // LIC loop iterations, once per group
    uint g_steps;   // LIC loop iterations in which some lane steps, once per group
};
#define GROUP_LEADER (gl_SubGroupInvocationARB == readFirstInvocationARB(gl_SubGroupInvocationARB))
#define GROUP_COUNT(name) if (GROUP_LEADER) atomicAdd(name, 1u)
"""
INSTRUMENT_ONCE = [("#ifdef COUNTERS", GROUP_COUNTERS + "#ifdef COUNTERS")]  # counters.glsl
INSTRUMENT_ANY = [  # each must occur at least once (lic.glsl)
    ("++taken;", "++taken; GROUP_COUNT(g_steps);"),
    (
        "NOISE_T lic(vec3 r, vec3 v_r) {",
        "NOISE_T lic(vec3 r, vec3 v_r) {\n"
        "    if (GROUP_LEADER) { atomicAdd(g_evals, 1u); atomicMax(g_width, gl_SubGroupSizeARB); }",
    ),
]
INSTRUMENT_ITER = [  # the loop top: one of these
    (
        "if (k == vec3(0.0)) break;   // the flow stops here",
        "GROUP_COUNT(g_iters); if (k == vec3(0.0)) break;",
    ),
    ("/*ITER*/", "GROUP_COUNT(g_iters);"),
]


def replace(name: str, text: str, old: str, new: str, *, once: bool = False) -> str:
    """``text`` with ``old`` replaced by ``new``; raises if ``old`` is not there (or, with
    ``once``, not there exactly once)."""
    n = text.count(old)
    if n == 0 or (once and n != 1):
        raise RuntimeError(f"lic_loop: {name} holds {old!r} {n} times")
    return text.replace(old, new)


def edit_source(name: str, text: str, edits, instrument: bool) -> str:
    for old, new in edits:
        text = replace(name, text, old, new)
    if instrument:
        version, rest = text.split("\n", 1)
        text = f"{version}\n{BALLOT}\n{rest}"
        for old, new in INSTRUMENT_ONCE:
            text = replace(name, text, old, new, once=True)
        for old, new in INSTRUMENT_ANY:
            text = replace(name, text, old, new)
        if not any(old in text for old, _ in INSTRUMENT_ITER):
            raise RuntimeError(f"lic_loop: no LIC loop top found in {name}")
        for old, new in INSTRUMENT_ITER:
            text = text.replace(old, new)
    return text


class EditedPrograms(ProgramCache):
    """A renderer's program cache whose ray caster has ``edits`` and ``defines`` applied.

    Programs with counters (``COUNTERS``), and with ``instrument_all`` every program, count
    their SIMD lane use (GroupCounters, binding 2). ``on_compile(program)`` runs for each
    program compiled, before it draws.
    """

    EDITED = "raycast.frag"

    def __init__(
        self,
        ctx: moderngl.Context,
        edits=(),
        *,
        defines: dict | None = None,
        on_compile: Callable | None = None,
        instrument_all: bool = False,
    ) -> None:
        super().__init__(ctx)
        self.ctx = ctx
        self.edits = list(edits)
        self.defines = defines or {}
        self.on_compile = on_compile
        self.instrument_all = instrument_all

    def get(self, variant):
        compiles = self.compiles
        program = super().get(variant)
        if self.on_compile is not None and self.compiles != compiles:
            self.on_compile(program)
        return program

    def compile(
        self, fragment: str, defines: dict[str, object], *, vertex: str = ProgramCache.VERTEX
    ) -> moderngl.Program:
        edited = fragment == self.EDITED
        if edited:
            defines = {**defines, **self.defines}
        fs = edit_source(
            fragment,
            preprocess(fragment, defines),
            self.edits if edited else [],
            self.instrument_all or bool(defines.get("COUNTERS")),
        )
        try:
            program = self.ctx.program(
                vertex_shader=preprocess(vertex, defines), fragment_shader=fs
            )
        except Exception as exc:
            raise ShaderCompileError(f"lic_loop: {fragment}: {exc}\n{numbered(fs)}") from exc
        self.compiles += 1
        return program


# ---------------------------------------------------------------------------------------------
# scenes and variants


@dataclass
class Scene:
    name: str
    field: lic3d.VectorField
    options: dict  # render keywords


@dataclass
class Variant:
    label: str
    scene: str
    edits: list = field(default_factory=list)
    options: dict = field(default_factory=dict)  # render keywords on top of the scene's
    setup: Callable | None = None  # setup(ctx, scene, options) -> on_compile(program)
    defines: dict = field(default_factory=dict)  # #defines of the ray caster on top of its own
    baseline: str | None = None  # label of the variant it is compared with (None: its group's)
    image_reference: str | None = None  # label whose image it should reproduce (default baseline)
    probe: bool = False  # the compacted LIC: probe() of the points where the render runs lic()
    renderer: lic3d.Renderer | None = None
    of_raw: list[float] = field(default_factory=list)
    rates: list[float] = field(default_factory=list)  # counted fetches per CPU second, per round
    wall_rates: list[float] = field(default_factory=list)  # per wall-clock second
    stats: dict = field(default_factory=dict)
    pixels: np.ndarray | None = None
    points: np.ndarray | None = None

    def render_options(self, scenes: dict[str, Scene]) -> dict:
        return {**scenes[self.scene].options, **self.options}


def lic_keywords(scene: Scene, options: dict) -> dict:
    merged = {**scene.options, **options}
    return {k: v for k, v in merged.items() if k in lic3d.options.LIC_KEYWORDS}


def kernel_weights(scene: Scene, options: dict) -> np.ndarray:
    """The float32 kernel weights the renderer uploads (j = -n..n)."""
    lic = lic3d.options.resolve_lic(scene.field, **lic_keywords(scene, options))
    return lic.weights.astype(np.float32)


_KEEP: list = []  # GL objects the variants add, referenced until their contexts close
FIELD_NOISE_UNIT = 15  # a texture unit the renderer does not use: the texture stays bound


def set_kernel_texture(ctx, scene, options):
    """The kernel texture as the library makes it for kernels beyond the uniform block."""
    w = kernel_weights(scene, options)
    tex = ctx.texture((w.size, 1), 1, w.tobytes(), dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    _KEEP.append(tex)

    # the ray caster's unit of u_kernel: bound once, the renderer binds nothing else there (the
    # other programs compiled meanwhile, the brick passes, sample no texture)
    def bind(program) -> None:
        if program.variant.FRAGMENT == EditedPrograms.EDITED:
            program.texture("u_kernel", tex)

    return bind


def set_kernel_uniform(ctx, scene, options):
    w = tuple(kernel_weights(scene, options).tolist())
    return lambda program: program.set("u_kernel_w", w)


def set_kernel_ssbo(ctx, scene, options):
    buffer = ctx.buffer(kernel_weights(scene, options).tobytes())
    buffer.bind_to_storage_buffer(4)  # a binding the renderer does not use: stays bound
    _KEEP.append(buffer)
    return None


def set_kernel_exp(ctx, scene, options):
    lic = lic3d.options.resolve_lic(scene.field, **lic_keywords(scene, options))
    n = max(lic.lic_steps, 1)
    t = np.arange(-lic.lic_steps, lic.lic_steps + 1) / n
    k = np.exp(-0.5 * (t / lic3d.kernels.GAUSSIAN_SIGMA) ** 2)

    def on_compile(program):
        program.set("u_kernel_x", 1.0 / (n * lic3d.kernels.GAUSSIAN_SIGMA))
        program.set("u_kernel_norm", float(1.0 / k.sum()))

    return on_compile


def field_noise_setup(dtype: str):
    """Upload the (v, N / s_N) texture, RGBA32F (``"f4"``) or RGBA16F (``"f2"``)."""

    def setup(ctx, scene, options):
        lic = lic3d.options.resolve_lic(scene.field, **lic_keywords(scene, options))
        noise, _ = lic.noise.texture_data("float16" if dtype == "f2" else "float32")
        if noise.shape != scene.field.shape:
            raise RuntimeError("field+noise needs a noise template with the field's nodes")
        texels = np.empty((*scene.field.shape, 4), dtype=np.float32)
        texels[..., :3] = scene.field.texture_data(lic.texture_format)[..., :3]
        texels[..., 3] = noise
        data = texels.astype(np.float16 if dtype == "f2" else np.float32)
        tex = ctx.texture3d(scene.field.shape[::-1], 4, data.tobytes(), dtype=dtype)
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = False
        tex.use(FIELD_NOISE_UNIT)
        _KEEP.append(tex)  # released with the context
        return lambda program: program.set("u_field_noise", FIELD_NOISE_UNIT)

    return setup


def both(*setups):
    def setup(ctx, scene, options):
        hooks = [one(ctx, scene, options) for one in setups]

        def on_compile(program):
            for hook in hooks:
                if hook is not None:
                    hook(program)

        return on_compile

    return setup


def make_scenes(quick: bool) -> dict[str, Scene]:
    n = 64 if quick else 128
    tornado = lic3d.datasets.tornado((n, n, n))
    spacing = tornado.spacing
    # the noise grid on the field grid: noise voxel i centred at (i + 0.5) * noise_scale in
    # world units is field node i when the origin is spacing / 2 (lic3d.noise, noise.glsl)
    coincident = lic3d.VectorField(tornado.data, spacing=spacing, origin=spacing / 2)
    # fixed noise: one noise fetch per LIC step, the step u_lic_step (the edits rely on both)
    fixed = {"noise_mode": "fixed"}
    return {
        "tornado": Scene(
            f"tornado {n}^3, default settings, fixed noise (euler unless said)", tornado, fixed
        ),
        "coincident": Scene(
            f"tornado {n}^3, origin spacing/2, noise dense({n}), noise_scale = spacing",
            coincident,
            {"noise": lic3d.noise.dense(size=n), "noise_scale": float(spacing[0]), **fixed},
        ),
    }


def make_variants(lic_steps: int) -> list[Variant]:
    ku = kernel_uniform(2 * lic_steps + 1)
    kt = {"defines": {"KERNEL_TEXTURE": True}, "setup": set_kernel_texture}
    rk4 = {"integrator": "rk4"}
    f16 = {"noise_format": "float16"}
    f32 = {"texture_format": "rgba32f"}
    variants = [
        Variant("baseline", "tornado"),
        Variant("kernel texture", "tornado", **kt),
        Variant("kernel uniform", "tornado", ku, setup=set_kernel_uniform),
        Variant("kernel ssbo", "tornado", KERNEL_SSBO, setup=set_kernel_ssbo),
        Variant("kernel exp", "tornado", KERNEL_EXP, setup=set_kernel_exp),
        Variant("no domain test", "tornado", NO_DOMAIN),
        Variant("domain clamp", "tornado", DOMAIN_CLAMP),
        Variant("inversesqrt", "tornado", INVERSESQRT),
        Variant("inversesqrt no min", "tornado", INVERSESQRT_NO_MIN),
        Variant("one loop", "tornado", ONE_LOOP_EDIT),
        Variant("ray skip", "tornado", RAY_SKIP),
        Variant("field rgba32f", "tornado", options=f32),
        Variant(
            "kernel uniform, rgba32f",
            "tornado",
            ku,
            f32,
            set_kernel_uniform,
            image_reference="field rgba32f",
        ),
        Variant("compacted (probe)", "tornado", probe=True),
        Variant("rk4 baseline", "tornado", options=rk4),
        Variant("rk4 kernel texture", "tornado", options=rk4, **kt),
        Variant("rk4 kernel uniform", "tornado", ku, rk4, set_kernel_uniform),
        Variant("rk4 kernel uniform, rgba32f", "tornado", ku, {**rk4, **f32}, set_kernel_uniform),
        Variant("c baseline", "coincident"),
        Variant("c field+noise rgba32f", "coincident", FIELD_NOISE, setup=field_noise_setup("f4")),
        Variant("c noise float16", "coincident", options=f16),
        Variant(
            "c field+noise rgba16f",
            "coincident",
            FIELD_NOISE,
            setup=field_noise_setup("f2"),
            image_reference="c noise float16",
        ),
        Variant(
            "c field+noise, kernel unif",
            "coincident",
            ku + FIELD_NOISE,
            setup=both(set_kernel_uniform, field_noise_setup("f4")),
        ),
    ]
    first: dict = {}
    for v in variants:  # each (scene, integrator) group's first variant is its baseline
        key = (v.scene, v.options.get("integrator", "euler"))
        first.setdefault(key, v.label)
        if v.baseline is None:
            v.baseline = first[key]
        if v.image_reference is None:
            v.image_reference = v.baseline
    return variants


# ---------------------------------------------------------------------------------------------
# measurement


class RawFetch:
    """render_speed.py's raw dependent-fetch kernel, kept compiled for repeated draws; with
    ``field_dtype="f4"`` its field texture is RGBA32F instead of RGBA16F."""

    def __init__(self, size: int, pairs: int = 32, field_dtype: str = "f2") -> None:
        self.renderer = lic3d.Renderer(size=4)  # for its context
        self.size, self.pairs = size, pairs
        ctx = self.renderer.ctx
        with lic3d.gpu.current(ctx):
            rng = np.random.default_rng(0)
            field = rng.random((128,) * 3 + (4,)).astype("f2").astype(field_dtype)
            noise = rng.random((64,) * 3).astype("f4")
            self.field = ctx.texture3d((128,) * 3, 4, field.tobytes(), dtype=field_dtype)
            self.noise = ctx.texture3d((64,) * 3, 1, noise.tobytes(), dtype="f4")
            for tex in (self.field, self.noise):
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self.program = ctx.program(vertex_shader=VERTEX, fragment_shader=FETCH_SHADER)
            self.program["u_field"] = 0
            self.program["u_noise"] = 1
            self.program["u_pairs"] = pairs
            self.program["u_viewport"] = (float(size), float(size))
            self.target = ctx.texture((size, size), 4, dtype="f4")
            self.fbo = ctx.framebuffer(color_attachments=[self.target])
            self.vao = ctx.vertex_array(self.program, [])
        self.rate()  # warm-up

    def rate(self, draws: int = 3) -> tuple[float, float]:
        """Fetches per CPU second and per wall-clock second of ``draws`` draws, each finished
        before the next (llvmpipe runs draws queued together tile by tile, the later ones on
        warm caches: 4 queued draws cost 2.3x one, not 4x)."""
        ctx = self.renderer.ctx
        with lic3d.gpu.current(ctx):
            self.fbo.use()
            self.field.use(0)
            self.noise.use(1)
            ctx.finish()
            cpu, wall = time.process_time(), time.perf_counter()
            for _ in range(draws):
                self.vao.render(moderngl.TRIANGLES, vertices=3)
                ctx.finish()
            cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        fetches = draws * self.size * self.size * self.pairs * 2
        return fetches / cpu, fetches / wall

    def close(self) -> None:
        with lic3d.gpu.current(self.renderer.ctx):
            for res in (self.vao, self.fbo, self.target, self.program, self.field, self.noise):
                res.release()
        self.renderer.close()


def count(v: Variant, stats: dict, group: moderngl.Buffer, integrator: str) -> None:
    width, evals, iters, steps = np.frombuffer(group.read(), dtype=np.uint32).tolist()
    samples = stats["ray_samples"]
    v.stats = {
        # counted as render_speed.py counts: field + noise per step (rk4: 4 field + noise),
        # one field fetch per ray sample (for the probe: per point)
        "fetches": stats["lic_steps"] * FETCHES_PER_STEP[integrator] + samples,
        "steps": stats["lic_steps"],
        "samples": samples,
        "evals": stats["lic_evaluations"],
        "width": width,
        "step_slots": stats["lic_steps"] / max(1, width * steps),
        "iter_slots": stats["lic_steps"] / max(1, width * iters),
        "eval_slots": stats["lic_evaluations"] / max(1, width * evals),
    }


def group_counters(ctx: moderngl.Context) -> moderngl.Buffer:
    """The GroupCounters buffer at binding 2 (unused by the renderer), zeroed."""
    group = ctx.buffer(reserve=16)
    group.clear()
    group.bind_to_storage_buffer(2)
    return group


def prepare(v: Variant, scenes: dict[str, Scene], size: int) -> None:
    """Compile the variant (timed and counters programs), set it up, take its image and counts."""
    scene = scenes[v.scene]
    opts = v.render_options(scenes)
    r = v.renderer = lic3d.Renderer(size=(size, size))
    with lic3d.gpu.current(r.ctx):
        group = group_counters(r.ctx)
        on_compile = None if v.setup is None else v.setup(r.ctx, scene, v.options)
    r.programs = EditedPrograms(r.ctx, v.edits, defines=v.defines, on_compile=on_compile)
    v.pixels = r.render(scene.field, **opts).pixels  # compiles the timed program (and warms up)
    counted = r.render(scene.field, counters=True, **opts)
    with lic3d.gpu.current(r.ctx):
        count(v, counted.stats, group, opts.get("integrator", "euler"))
        group.release()


def prepare_probe(v: Variant, scenes: dict[str, Scene], size: int, evals: int) -> None:
    """Record the points where the render evaluates the LIC, in pixel and sample order, and
    count the probe's lane use (on a second renderer: the timed one compiles the plain probe)."""
    scene = scenes[v.scene]
    opts = v.render_options(scenes)
    lic = lic_keywords(scene, v.options)
    capacity = evals + evals // 100 + 1024
    with lic3d.Renderer(size=(size, size)) as r:
        r.programs = EditedPrograms(r.ctx, RECORD_JOBS, instrument_all=True)
        with lic3d.gpu.current(r.ctx):
            jobs = r.ctx.buffer(reserve=16 + 16 * capacity)
            jobs.write(np.array([0, capacity, 0, 0], dtype=np.uint32).tobytes())
            jobs.bind_to_storage_buffer(3)
            group = group_counters(r.ctx)
        r.render(scene.field, counters=True, **opts)
        with lic3d.gpu.current(r.ctx):
            n = int(np.frombuffer(jobs.read(4), dtype=np.uint32)[0])
            if n > capacity:
                raise RuntimeError(f"lic_loop: {n} LIC evaluations, room for {capacity}")
            rec = np.frombuffer(jobs.read(16 * n, offset=16), dtype=np.float32).reshape(n, 4)
            jobs.release()
            group.clear()
        order = np.argsort(rec[:, 3].view(np.int32), kind="stable")
        v.points = rec[order, :3].astype(np.float64) * scene.field.length_unit + scene.field.origin
        r.probe(scene.field, v.points, **lic)  # instrumented
        with lic3d.gpu.current(r.ctx):
            width, evals_g, iters, steps = np.frombuffer(group.read(), dtype=np.uint32).tolist()
            group.release()
    v.stats = {"width": width, "group": (evals_g, iters, steps)}
    v.renderer = lic3d.Renderer(size=(size, size))
    v.renderer.probe(scene.field, v.points, **lic)  # compiles the plain probe (warm-up)


def timed(v: Variant, scenes: dict[str, Scene]) -> tuple[float, float]:
    """Counted fetches per CPU second and per wall-clock second of one render (probe: one probe
    of all points; its time includes the upload of the points)."""
    scene = scenes[v.scene]
    opts = v.render_options(scenes)
    cpu, wall = time.process_time(), time.perf_counter()
    if v.probe:
        v.renderer.probe(scene.field, v.points, **lic_keywords(scene, v.options))
        wall = time.perf_counter() - wall
    else:
        wall = v.renderer.render(scene.field, **opts).stats["render_ms"] / 1e3
    cpu = time.process_time() - cpu
    return v.stats["fetches"] / cpu, v.stats["fetches"] / wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller scenes, 2 rounds")
    parser.add_argument("--rounds", type=int, default=None, help="rounds (default 4, quick 2)")
    parser.add_argument(
        "--only", default=None, help="labels separated by ; (their baselines are added)"
    )
    args = parser.parse_args()
    rounds = args.rounds or (2 if args.quick else 4)
    size = 256 if args.quick else 512
    # a run of some variants only is saved with the quick runs (git ignores them)
    out = Report(
        "lic_loop", f"{size}x{size} pixels, {rounds} rounds", quick=args.quick or bool(args.only)
    )
    scenes = make_scenes(args.quick)
    variants = make_variants(lic3d.options.DEFAULT_LIC_STEPS)
    if args.only:
        wanted = set(args.only.split(";"))
        for v in variants:
            if v.label in wanted:
                wanted |= {v.baseline, v.image_reference}
        variants = [v for v in variants if v.label in wanted]
    by_label = {v.label: v for v in variants}
    out()
    for key, scene in scenes.items():
        out(f"scene {key}: {scene.name}")
    start = time.perf_counter()
    raw = RawFetch(size)
    raw32 = RawFetch(size, field_dtype="f4")
    try:
        for v in variants:
            if v.probe:
                base = by_label[v.baseline]
                prepare_probe(v, scenes, size, base.stats["evals"])
                w, (evals_g, iters, steps) = v.stats["width"], v.stats["group"]
                v.stats.update(
                    fetches=base.stats["steps"] * 2 + len(v.points),
                    steps=base.stats["steps"],
                    samples=len(v.points),
                    evals=len(v.points),
                    step_slots=base.stats["steps"] / max(1, w * steps),
                    iter_slots=base.stats["steps"] / max(1, w * iters),
                    eval_slots=len(v.points) / max(1, w * evals_g),
                )
            else:
                prepare(v, scenes, size)
        out(
            f"compiled, counted and imaged {len(variants)} variants in "
            f"{time.perf_counter() - start:.0f} s"
        )
        # interleaved: raw A raw B raw C ... raw, A B C ... again
        raws = [raw.rate()]
        raws32 = []
        for k in range(rounds):
            for v in variants:
                cpu, wall = timed(v, scenes)
                v.rates.append(cpu)
                v.wall_rates.append(wall)
                raws.append(raw.rate())
            raws32.append(raw32.rate())
            print(f"round {k + 1}/{rounds} at {time.perf_counter() - start:.0f} s", flush=True)
        report(out, variants, by_label, raws, raws32)
    finally:
        raw.close()
        raw32.close()
        for v in variants:
            if v.renderer is not None:
                v.renderer.close()
    out()
    out(f"whole run {time.perf_counter() - start:.0f} s")
    out.save("lic_loop.txt")
    return 0


def report(out, variants, by_label, raws, raws32) -> None:
    raw = statistics.median(cpu for cpu, _ in raws)
    raw_wall = statistics.median(wall for _, wall in raws)
    out(
        f"raw dependent trilinear fetch rate (render_speed.py's kernel, {len(raws)} measurements "
        f"of 3 draws, one between every two timed renders): median {raw / 1e6:.0f} M fetches per "
        f"CPU second (range {min(c for c, _ in raws) / 1e6:.0f}-"
        f"{max(c for c, _ in raws) / 1e6:.0f}), {raw_wall / 1e6:.0f} M per wall-clock second "
        f"(range {min(w for _, w in raws) / 1e6:.0f}-{max(w for _, w in raws) / 1e6:.0f})"
    )
    raw32 = statistics.median(cpu for cpu, _ in raws32)
    out(
        f"the same kernel with an RGBA32F field texture: {raw32 / 1e6:.0f} M fetches per CPU "
        f"second ({raw32 / raw:.2f}x; {len(raws32)} measurements, one per round)"
    )
    out()
    out("Times are CPU seconds of this process (llvmpipe's 2 rasteriser threads do the work): on")
    out("2 cores shared with other jobs the wall clock varies by 2x, the CPU time by up to ~15%.")
    out("M fetch/cpu-s: counted fetches (render_speed.py's count) per CPU second, median over")
    out("rounds; of raw: rate / the median raw rate (median, range over rounds); vs base: median")
    out("rate / the baseline's median rate, range: lowest / highest and highest / lowest of the")
    out("per-round rates; 'noise' where that range holds 1.0 (the two sets of rates overlap);")
    out("wall: of raw on the wall clock (median), as render_speed.py reports it. The baselines")
    out("read the kernel from the uniform block; 'kernel texture' is the texelFetch kernel.")
    out()
    for v in variants:
        v.of_raw = [rate / raw for rate in v.rates]
    out(
        "variant                      | M fetch/cpu-s | of raw | range       | vs base "
        "| range       |        | wall   | image vs reference"
    )
    for v in variants:
        base = by_label[v.baseline]
        ratio = statistics.median(v.rates) / statistics.median(base.rates)
        lo, hi = min(v.rates) / max(base.rates), max(v.rates) / min(base.rates)
        ref = by_label[v.image_reference]
        if v.probe:
            image = "(probe: no image)"
        elif v is ref:
            image = "(reference)"
        elif np.array_equal(v.pixels, ref.pixels):
            image = "bit-identical"
        else:
            d = np.abs(v.pixels.astype(np.float64) - ref.pixels).max(axis=2)
            image = f"max |d| {d.max():.1e}, {np.count_nonzero(d)} px differ"
        if v.image_reference != v.baseline and not v.probe:
            image += f" (vs {v.image_reference})"
        if v is base:
            verdict = ""
        elif lo <= 1.0 <= hi:
            verdict = "noise"
        else:
            verdict = "faster" if lo > 1.0 else "slower"
        out(
            f"{v.label:28s} | {statistics.median(v.rates) / 1e6:13.1f} | "
            f"{statistics.median(v.of_raw):6.1%} | {min(v.of_raw):5.1%}-{max(v.of_raw):5.1%} | "
            f"{ratio:7.3f} | {lo:.3f}-{hi:.3f} | "
            f"{verdict:6s} | {statistics.median(v.wall_rates) / raw_wall:6.1%} | {image}"
        )
    for v in variants:
        if v.defines.get("KERNEL_TEXTURE"):
            base = by_label[v.baseline]
            gain = statistics.median(base.rates) / statistics.median(v.rates)
            out(f"uniform block kernel / texture kernel ({base.label}): {gain:.3f}x")
    out()
    out("counts (a counters render of each variant) and SIMD lane use (GL_ARB_shader_ballot):")
    out("step slots = LIC steps / (lanes x LIC-loop iterations in which some lane of the group")
    out("steps); iter slots: / all LIC-loop iterations; eval slots: LIC evaluations / (lanes x")
    out("lic() calls per group); per busy slot = of raw / step slots")
    out(
        "variant                      | LIC evals | LIC steps | samples  | lanes | step slots "
        "| iter slots | eval slots | per busy slot"
    )
    for v in variants:
        s = v.stats
        out(
            f"{v.label:28s} | {s['evals']:9d} | {s['steps']:9d} | {s['samples']:8d} | "
            f"{s['width']:5d} | {s['step_slots']:10.1%} | {s['iter_slots']:10.1%} | "
            f"{s['eval_slots']:10.1%} | {statistics.median(v.of_raw) / s['step_slots']:13.1%}"
        )
    out()
    out("per round: M fetches per CPU second of each variant, in the order measured")
    for v in variants:
        out(f"{v.label:28s} | " + " ".join(f"{rate / 1e6:6.1f}" for rate in v.rates))


if __name__ == "__main__":
    sys.exit(main())
