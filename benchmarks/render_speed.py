"""Render speed: the GPU ray caster against the NumPy reference, and the LIC inner loop against
the driver's raw trilinear fetch rate.

Run: ``python benchmarks/render_speed.py [--quick]``. Prints a table and writes it to
``benchmarks/results/render_speed.txt``. Every number that compares two things is a ratio of
measurements taken in this run on this machine; absolute times mean something only on a real GPU.

1. GPU render vs ``lic3d.reference.render`` on the same small scene (tornado 32^3, 64^2 pixels).
2. LIC steps per second of the full renderer (tornado 128^3, 512^2, default settings with fixed
   noise, counters taken in a separate run so they do not slow the timed one) for each
   integrator, and the trilinear fetches per second this implies (euler 2 per step: field +
   noise; midpoint 3; rk4 5; adaptive noise fetches two levels where it blends them).
3. Raw dependent trilinear fetch rate of the same driver: a micro-benchmark shader walks a chain
   of fetches, each coordinate depending on the previous fetch (as in LIC), alternating between
   a field-like RGBA16F 128^3 texture and a noise-like R32F 64^3 texture. The ratio of (2) to
   (3) says how close the LIC loop runs to the fetch limit.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import moderngl
import numpy as np
from _report import Report

import lic3d

FETCHES_PER_STEP = {"euler": 2, "midpoint": 3, "rk4": 5}

FETCH_SHADER = """
#version 430
uniform sampler3D u_field;
uniform sampler3D u_noise;
uniform int u_pairs;
uniform vec2 u_viewport;
out vec4 frag;
void main() {
    vec3 p = vec3(gl_FragCoord.xy / u_viewport, 0.5);
    float acc = 0.0;
    for (int i = 0; i < u_pairs; ++i) {
        vec4 f = textureLod(u_field, p, 0.0);
        p += 0.004 * (f.xyz - 0.5) + vec3(0.0021, 0.0013, 0.0017);
        float n = textureLod(u_noise, p * 2.0, 0.0).r;
        p += vec3(0.0005 * n);
        acc += f.w + n;
    }
    frag = vec4(acc);
}
"""

VERTEX = """
#version 430
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up: compiles, uploads
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def raw_fetch_rate(ctx: moderngl.Context, size: int, pairs: int, repeats: int) -> float:
    """Dependent trilinear fetches per second at a size x size viewport."""
    rng = np.random.default_rng(0)
    field = ctx.texture3d(
        (128,) * 3, 4, rng.random((128,) * 3 + (4,)).astype("f2").tobytes(), dtype="f2"
    )
    noise = ctx.texture3d((64,) * 3, 1, rng.random((64,) * 3).astype("f4").tobytes(), dtype="f4")
    for tex in (field, noise):
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    program = ctx.program(vertex_shader=VERTEX, fragment_shader=FETCH_SHADER)
    program["u_field"] = 0
    program["u_noise"] = 1
    program["u_pairs"] = pairs
    program["u_viewport"] = (float(size), float(size))
    target = ctx.texture((size, size), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    vao = ctx.vertex_array(program, [])

    def draw():
        fbo.use()
        field.use(0)
        noise.use(1)
        vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.finish()

    seconds = median_time(draw, repeats)
    for res in (vao, fbo, target, program, field, noise):
        res.release()
    return size * size * pairs * 2 / seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, smaller scenes")
    args = parser.parse_args()
    repeats = 2 if args.quick else 5
    big = 256 if args.quick else 512
    out = Report("render_speed", quick=args.quick)
    small_field = lic3d.datasets.tornado((32, 32, 32))
    field = lic3d.datasets.tornado((128, 128, 128))
    with lic3d.Renderer(size=(64, 64)) as small, lic3d.Renderer(size=(big, big)) as r:
        out()

        # 1. GPU vs reference
        gpu_s = median_time(lambda: small.render(small_field), repeats)
        ref_s = median_time(lambda: lic3d.reference.render(small_field, size=(64, 64)), 1)
        out("1. GPU render vs NumPy reference (tornado 32^3, 64x64, default settings)")
        out(
            f"   GPU {gpu_s * 1e3:9.1f} ms | reference {ref_s * 1e3:9.1f} ms | "
            f"reference / GPU = {ref_s / gpu_s:.1f}x"
        )
        out()

        # 3. raw fetch rate (measured before 2 so 2 can be expressed against it)
        with lic3d.gpu.current(r.ctx):  # this renderer's context, current for the raw GL calls
            rate = raw_fetch_rate(r.ctx, big, pairs=32, repeats=repeats)
        out(
            f"3. raw dependent trilinear fetch rate ({big}x{big}, RGBA16F 128^3 + R32F 64^3): "
            f"{rate / 1e6:.0f} M fetches/s"
        )
        out()

        # 2. LIC inner loop
        out(f"2. LIC inner loop (tornado 128^3, {big}x{big}, default settings, fixed noise)")
        out(
            "   integrator | render ms | LIC evals | LIC steps | M steps/s | M fetches/s | "
            "of raw rate"
        )
        for integrator in ("euler", "midpoint", "rk4"):
            opts = dict(integrator=integrator, noise_mode="fixed")  # one noise fetch a step
            counted = r.render(field, counters=True, **opts).stats
            seconds = median_time(lambda o=opts: r.render(field, **o), repeats)
            steps = counted["lic_steps"]
            # ray samples also fetch the field once each; count them as fetches too
            fetches = steps * FETCHES_PER_STEP[integrator] + counted["ray_samples"]
            out(
                f"   {integrator:10s} | {seconds * 1e3:9.1f} | {counted['lic_evaluations']:9d} | "
                f"{steps:9d} | {steps / seconds / 1e6:9.1f} | {fetches / seconds / 1e6:11.1f} | "
                f"{fetches / seconds / rate:10.0%}"
            )
    out.save("render_speed.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
