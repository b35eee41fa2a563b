"""The cost of the kernel and stepping options against the defaults, as render time ratios.

Run: ``python benchmarks/kernels.py [--quick]``. Writes ``benchmarks/results/kernels.txt``
(``--quick``: 128^2 renders of a 32^3 tornado, one repeat, to ``benchmarks/results/quick/``).

Scenes: the tornado (96^3, 256^2, the default camera; dense noise, adaptive) and the same with
its node vectors' signs drawn at random (an unsigned field: only ``orientation="line"`` shows
its streamlines). Variants (each compiled in only when used, ``shaders/lic.glsl``):

* ``kernel``: ``"tent"``, :func:`lic3d.kernels.asymmetric`, a user array of the Gaussian's
  weights (the same variant as the default: a check that the uniform block costs the same) and
  a signed array (``KERNEL_SIGNED``: one ``abs`` per step and a multiply at the end);
* ``normalize=False`` (``SPEED_STEPS``): steps of ``h |v| / vmax`` and the std of rho looked up
  at each sample's speed;
* ``orientation="line"`` (``ORIENT_LINE``): 8 ``texelFetch`` and sign tests per field read
  instead of one filtered fetch; ``interpolation="exact"`` (8 fetches for the field *and* the
  noise) for comparison;
* both together.

Rows: ``render_ms`` (best of N; the variants of a scene alternate, so machine load hits all
alike), its ratio to the default of the same scene, the LIC steps counted (``counters=True``,
one more render) and the time per LIC step relative to the default's. On llvmpipe (CPU) every
texture fetch is arithmetic, so the 8-fetch reads cost more than they would on a GPU's texture
units; absolute times mean something only on a real GPU.
"""

from __future__ import annotations

import argparse

import numpy as np
from _report import Report

import lic3d
from lic3d import kernels


def random_signs(field: lic3d.VectorField, seed: int = 5) -> lic3d.VectorField:
    flips = np.random.default_rng(seed).choice([-1.0, 1.0], size=field.shape)
    return lic3d.VectorField(field.data * flips[..., None], spacing=field.spacing)


def variants(lic_steps: int) -> dict[str, dict]:
    t = np.arange(-lic_steps, lic_steps + 1) / lic_steps
    hat = (1 - 2 * (3 * t) ** 2) * np.exp(-0.5 * (3 * t) ** 2)
    return {
        "default (gaussian)": {},
        "kernel='tent'": dict(kernel="tent"),
        "kernel=asymmetric()": dict(kernel=kernels.asymmetric()),
        "kernel=gaussian weights array": dict(kernel=kernels.weights("gaussian", lic_steps)),
        "kernel=signed array (hat)": dict(kernel=hat),
        "normalize=False": dict(normalize=False),
        "orientation='line'": dict(orientation="line"),
        "interpolation='exact'": dict(interpolation="exact"),
        "line + normalize=False": dict(orientation="line", normalize=False),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small scenes, one repeat")
    args = parser.parse_args()
    shape, size = (32, 128) if args.quick else (96, 256)
    repeats = 1 if args.quick else 9
    lic_steps = lic3d.options.DEFAULT_LIC_STEPS
    out = Report(
        "kernels",
        f"tornado {shape}^3, {size}^2 renders, lic_steps={lic_steps}, best of {repeats}",
        quick=args.quick,
    )
    tornado = lic3d.datasets.tornado(shape)
    scenes = {"tornado": tornado, "tornado, random signs": random_signs(tornado)}
    table = variants(lic_steps)
    with lic3d.Renderer(size=(size, size)) as r:
        for scene, field in scenes.items():
            names = (
                list(table)
                if scene == "tornado"
                else ["default (gaussian)"] + [k for k in table if "line" in k or "exact" in k]
            )
            for name in names:  # compile and upload outside the timings
                r.render(field, **table[name])
            best = {name: np.inf for name in names}
            for _ in range(repeats):
                for name in names:
                    frame = r.render(field, **table[name])
                    best[name] = min(best[name], frame.stats["render_ms"])
            steps = {
                name: r.render(field, counters=True, **table[name]).stats["lic_steps"]
                for name in names
            }
            out()
            out(f"## {scene}")
            head = f"{'render_ms':>11s}{'ratio':>8s}{'LIC steps':>14s}{'per step':>10s}"
            out(f"{'variant':34s}{head}")
            base_ms, base_steps = best[names[0]], steps[names[0]]
            for name in names:
                ratio = best[name] / base_ms
                per_step = ratio * base_steps / max(steps[name], 1)
                out(f"{name:34s}{best[name]:11.1f}{ratio:7.2f}x{steps[name]:14,d}{per_step:9.2f}x")
    path = out.save("kernels.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
