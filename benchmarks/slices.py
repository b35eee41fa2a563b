"""Slices: what a standalone slice costs against probe, and what an opaque slice or a cap saves.

Run: ``python benchmarks/slices.py [--quick]``. Writes ``benchmarks/results/slices.txt``
(``--quick``: a 48^3 tornado, 256^2 slices and 128^2 renders, one repeat, written to
``benchmarks/results/quick/``).

The tornado at 128^3, the default noise (adaptive) and LIC. Part 1: a 1024^2 z slice through
the middle (``Renderer.slice``, "volume" and "surface" modes) against ``Renderer.probe`` of the
same 1024^2 points (``lic3d.slices.pixel_points``), best of N, with the ratio slice / probe.
Part 2 (384^2 renders, the default camera): the volume rendering with one opaque slice
through the middle (z = 1/2), and the near half cut away with the cut capped (``clip_caps``),
each against the same render without the slice or cap: render time, ray samples and LIC
evaluations, as ratios.
"""

from __future__ import annotations

import argparse
import sys
import time

from _report import Report

import lic3d
from lic3d.slices import pixel_points


def _best(repeats: int, run) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append((time.perf_counter() - start) * 1e3)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="48^3, 256^2 slices, one repeat")
    args = parser.parse_args()
    n, side, size, repeats = (48, 256, 128, 1) if args.quick else (128, 1024, 384, 5)
    field = lic3d.datasets.tornado(n)
    camera = lic3d.Camera.orbit(field)
    out = Report("slices", f"tornado {n}^3, {side}^2 slices, {size}^2 renders, best of {repeats}",
                 quick=args.quick)  # fmt: skip
    where = dict(axis="z", position=0.5, size=side)
    points = pixel_points(field, **where).reshape(-1, 3)
    out(f"1. a {side}^2 z slice against probe of its {len(points):,d} points (ms, wall)")
    with lic3d.Renderer(size=size) as r:
        s = lic3d.slices.slice_view(field, **where)
        lic = lic3d.options.resolve_lic(field)
        footprint = max(2.0 * s.half[1] / s.size[1] / lic.noise_scale, 1.0)  # as the slice's
        r.probe(field, points, s_depth=footprint)  # compile, upload
        probe_ms = _best(repeats, lambda: r.probe(field, points, s_depth=footprint))
        out(f"{'probe':>24s} {probe_ms:10.1f}")
        for mode in ("volume", "surface"):
            r.slice(field, mode=mode, **where)
            ms = _best(repeats, lambda mode=mode: r.slice(field, mode=mode, **where))
            evals = r.slice(field, mode=mode, counters=True, **where).stats["lic_evaluations"]
            out(f"{'slice ' + mode:>24s} {ms:10.1f}   x probe {ms / probe_ms:5.2f}   "
                f"{evals:,d} LIC evaluations")  # fmt: skip
        out()
        out(f"2. renders at {size}^2 with an opaque slice or a cap, against the same without")
        cut = dict(clip_planes=[(field.center, -camera.forward)])
        pairs = {
            "slice z = 1/2": ({}, dict(slices=[lic3d.Slice.axis("z", 0.5)])),
            "capped cut (near half)": (cut, dict(cut, clip_caps=True)),
        }
        out(f"{'variant':>24s} {'ms':>9s} {'ms base':>9s} {'x time':>7s} {'x samples':>10s} "
            f"{'x LIC':>7s}")  # fmt: skip
        for name, (base, opts) in pairs.items():
            for o in (base, opts):
                r.render(field, camera=camera, **o)  # compile, upload
            times = {0: [], 1: []}
            for _ in range(repeats):  # alternating
                for k, o in enumerate((base, opts)):
                    times[k].append(r.render(field, camera=camera, **o).stats["render_ms"])
            s0 = r.render(field, camera=camera, counters=True, **base).stats
            s1 = r.render(field, camera=camera, counters=True, **opts).stats
            t0, t1 = min(times[0]), min(times[1])
            out(f"{name:>24s} {t1:9.1f} {t0:9.1f} {t1 / t0:7.2f} "
                f"{s1['ray_samples'] / s0['ray_samples']:10.2f} "
                f"{s1['lic_evaluations'] / s0['lic_evaluations']:7.2f}")  # fmt: skip
    path = out.save("slices.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
