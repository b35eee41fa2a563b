"""Clipping: what cutting half or more of the volume away saves (and costs nothing else).

Run: ``python benchmarks/clipping.py [--quick]``. Writes ``benchmarks/results/clipping.txt``
(``--quick``: a 48^3 tornado at 128^2, one repeat, written to ``benchmarks/results/quick/``).

The tornado at 128^3, 384^2, the default camera and noise. Rows: render time (best of N, the
variants alternating in one Renderer) and the counters (ray samples, LIC evaluations), each as
a ratio to the unclipped render: a plane through the middle (x = 0.5, removing x > 0.5), a
plane facing the camera through the middle, a clip box keeping the lower half, and a plane
that removes nothing (the cost of the clipping code itself).
"""

from __future__ import annotations

import argparse
import sys

from _report import Report

import lic3d

VARIANTS = {
    "none": {},
    "plane x = 0.5": dict(clip_planes=[((0.5, 0.5, 0.5), (1.0, 0.0, 0.0))]),
    "plane facing the eye": None,  # set from the camera
    "box: lower half": dict(clip_box=((0.0, 0.0, 0.0), (1.0, 1.0, 0.5))),
    "plane removing nothing": dict(clip_planes=[((2.0, 0.0, 0.0), (1.0, 0.0, 0.0))]),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="48^3 at 128^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (48, 128, 1) if args.quick else (128, 384, 3)
    field = lic3d.datasets.tornado(n)
    camera = lic3d.Camera.orbit(field)
    variants = dict(VARIANTS)
    variants["plane facing the eye"] = dict(clip_planes=[(field.center, -camera.forward)])
    out = Report("clipping", f"tornado {n}^3 at {size}^2, best of {repeats}", quick=args.quick)
    with lic3d.Renderer(size=size) as r:
        for opts in variants.values():
            r.render(field, camera=camera, **opts)  # compile, upload
        times = {k: [] for k in variants}
        for _ in range(repeats):
            for name, opts in variants.items():
                times[name].append(r.render(field, camera=camera, **opts).stats["render_ms"])
        stats = {
            name: r.render(field, camera=camera, counters=True, **opts).stats
            for name, opts in variants.items()
        }
    base = min(times["none"])
    ref = stats["none"]
    out(f"{'variant':>24s} {'render ms':>10s} {'x time':>7s} {'x samples':>10s} {'x LIC':>7s}")
    for name in variants:
        s = stats[name]
        out(
            f"{name:>24s} {min(times[name]):10.1f} {min(times[name]) / base:7.2f} "
            f"{s['ray_samples'] / ref['ray_samples']:10.2f} "
            f"{s['lic_evaluations'] / ref['lic_evaluations']:7.2f}"
        )
    path = out.save("clipping.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
