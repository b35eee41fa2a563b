"""The cost of noise that never repeats: a template that covers the box against a 64^3 one.

Run: ``python benchmarks/noise_tiling.py [--quick]``. Writes
``benchmarks/results/noise_tiling.txt`` and the README picture ``docs/noise_tiling.png``
(``--quick``: 256^2 renders, one repeat, written to ``benchmarks/results/quick/``, no picture).

Before: the 64^3 template that was the default (a 3 x 3 x 0.04 slab of uniform flow showed its
pattern 4 times per axis; luminance correlation 0.8 at one tile). Now: ``noise="dense"``, the
template of :func:`lic3d.noise.for_domain`, whose period is at least the box along every axis.
Both are made by the same generator here; the former generator (FFT of white noise in float64)
took about as long at 64^3.

Scenes (512^2): the slab of ``tests/test_repetition.py`` seen from above and obliquely, and the
tornado at 128^3 (a cube: the template is 256^3) with and without gradient lighting. Rows:

* the template's edges, its memory and the GPU texture's (float32, one channel, or four with
  gradient lighting);
* making it (``rng=None``: no cache) and, lit, its spectral gradient; the noise step of a
  first render in a new Renderer (``prepare_ms["noise"]``: the gradient when lit, the texels
  and the upload);
* the render time (``render_ms``, best of N, before and now alternating so that machine load
  hits both alike), and the LIC steps counted (``counters=True``; they differ a little because
  another noise makes other samples transparent); the shader is the same, one noise fetch per
  LIC step for any template size (``noise_at`` in ``shaders/lic.glsl``);
* on the slab, the luminance correlation at one and two former tiles across and along the
  streaks (:func:`lic3d.metrics.shift_correlation`, the issue's measure).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from _report import ROOT, Report

import lic3d

sys.path.insert(0, str(ROOT / "tests"))
from test_repetition import correlations, oblique_camera, slab, top_camera

BEFORE = 64


def fetches_per_step() -> int:
    """noise_at calls in the LIC loop of shaders/lic.glsl (``lic_side``: the per-step fetches)."""
    source = (ROOT / "src/lic3d/shaders/lic.glsl").read_text()
    loop = source[source.index("vec3 lic_side(") : source.index("vec3 start_direction(")]
    return len(re.findall(r"noise_at\(", loop))


def template(kind: str, field, lic) -> lic3d.NoiseTemplate:
    if kind == "before":
        return lic3d.noise.dense(BEFORE)
    return lic3d.noise.for_domain(field.extent, lic.noise_scale)


def mib(n: float) -> str:
    return f"{n / 2**20:.1f} MiB"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="256^2, one repeat, no picture")
    args = parser.parse_args()
    size = 256 if args.quick else 512
    repeats = 1 if args.quick else 3
    out = Report("noise_tiling", f"{size}^2 renders, best of {repeats}", quick=args.quick)
    out(f"noise fetches per LIC step: {fetches_per_step()} (the same shader for any template)")

    flat = slab()
    tornado = lic3d.datasets.tornado(128)
    scenes = {
        "slab, top": (flat, top_camera(flat), {}),
        "slab, oblique": (flat, oblique_camera(flat), {}),
        "tornado 128^3": (tornado, lic3d.Camera.orbit(tornado), {}),
        "tornado 128^3, lit": (tornado, lic3d.Camera.orbit(tornado), {"lighting": "gradient"}),
    }
    frames = {}
    for name, (field, camera, options) in scenes.items():
        lic = lic3d.options.resolve_lic(field)
        lit = options.get("lighting") == "gradient"
        out()
        out(f"## {name}")
        rows = {}
        for kind in ("before", "now"):
            tpl = template(kind, field, lic)
            start = time.perf_counter()
            fresh = lic3d.noise.dense(tpl.size, rng=None)
            made = time.perf_counter() - start
            start = time.perf_counter()
            if lit:
                fresh.gradient()
            grad = time.perf_counter() - start
            texels, _ = tpl.texture_data("float32", gradient=lit)
            with lic3d.Renderer(size=size) as r:
                first = r.render(field, camera=camera, noise=tpl, **options)
                counted = r.render(field, camera=camera, noise=tpl, counters=True, **options)
            rows[kind] = dict(
                tpl=tpl,
                made=made,
                grad=grad,
                texture=texels.nbytes,
                upload=first.stats["prepare_ms"]["noise"] / 1e3,
                steps=counted.stats["lic_steps"],
                times=[],
            )
        with lic3d.Renderer(size=size) as r:
            for kind in ("before", "now"):  # warm both: compile and upload once
                r.render(field, camera=camera, noise=rows[kind]["tpl"], **options)
            for _ in range(repeats):
                for kind in ("before", "now"):
                    frame = r.render(field, camera=camera, noise=rows[kind]["tpl"], **options)
                    rows[kind]["times"].append(frame.stats["render_ms"] / 1e3)
                    frames[name, kind] = frame
        b, n = rows["before"], rows["now"]
        out(f"{'':34s} {'before':>14s} {'now':>14s} {'now/before':>11s}")

        def row(label, vb, vn, text=str):
            ratio = vn / vb if vb else float("nan")
            out(f"{label:34s} {text(vb):>14s} {text(vn):>14s} {ratio:10.2f}x")

        out(
            f"{'template edges (nx, ny, nz)':34s} {'x'.join(map(str, b['tpl'].size)):>14s} "
            f"{'x'.join(map(str, n['tpl'].size)):>14s}"
        )
        row("template memory", b["tpl"].data.nbytes, n["tpl"].data.nbytes, mib)
        row("texture (float32" + (", 4 channels)" if lit else ")"), b["texture"], n["texture"], mib)
        row("make the template", b["made"], n["made"], lambda t: f"{t:.3f} s")
        if lit:
            row("its spectral gradient", b["grad"], n["grad"], lambda t: f"{t:.3f} s")
        row("first render: noise step", b["upload"], n["upload"], lambda t: f"{t:.3f} s")
        row("render_ms, best", min(b["times"]), min(n["times"]), lambda t: f"{t:.3f} s")
        row("LIC steps", b["steps"], n["steps"], lambda v: f"{v:,}")
        if name.startswith("slab"):
            for kind in ("before", "now"):
                found = correlations(frames[name, kind], camera)
                text = ", ".join(f"{k} {v:+.2f}" for k, v in found.items())
                out(f"correlation at former tiles, {kind}: {text}")

    path = out.save("noise_tiling.txt")
    print(f"wrote {path}")
    if not args.quick:
        picture(frames)
    return 0


def picture(frames) -> None:
    """docs/noise_tiling.png: the slab from above over black, before (left) and now (right),
    256 px each."""
    from PIL import Image

    width, height = 256, 256
    canvas = Image.new("RGB", (2 * width + 8, height), "black")
    for i, kind in enumerate(("before", "now")):
        image = frames["slab, top", kind].to_image().resize((width, height), Image.LANCZOS)
        canvas.paste(image, (i * (width + 8), 0), image)  # over black
    path = Path(ROOT / "docs" / "noise_tiling.png")
    canvas.save(path, optimize=True)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
