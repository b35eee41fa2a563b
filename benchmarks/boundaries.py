"""Boundaries: what a periodic render costs against a clamped one of the same field.

Run: ``python benchmarks/boundaries.py [--quick]``. Writes ``benchmarks/results/boundaries.txt``
(``--quick``: a 32^3 field at 96^2, one repeat, written to ``benchmarks/results/quick/``).

The ABC flow sampled as one period (``lic3d.datasets.abc(64, endpoint=False)``) at 256^2, the
default camera and noise (adaptive), ``boundary="clamp"`` against ``"periodic"`` and a channel
(periodic in x and y). Rows: render time (best of N, the variants alternating in one Renderer)
and the counters, each as a ratio to the clamped render: ray samples (the periodic box is one
spacing longer per axis), LIC evaluations, LIC steps (periodic streaks are never cut at the
periodic faces) and the steps per evaluation.
"""

from __future__ import annotations

import argparse
import sys

from _report import Report

import lic3d

VARIANTS = {
    "clamp": dict(boundary="clamp"),
    "periodic": dict(boundary="periodic"),
    "periodic x, y": dict(boundary=("periodic", "periodic", "clamp")),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="32^3 at 96^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (32, 96, 1) if args.quick else (64, 256, 3)
    field = lic3d.datasets.abc(n, endpoint=False)
    camera = lic3d.Camera.orbit(field)
    out = Report(
        "boundaries", f"abc {n}^3 (one period) at {size}^2, best of {repeats}", quick=args.quick
    )
    with lic3d.Renderer(size=size) as r:
        for opts in VARIANTS.values():
            r.render(field, camera=camera, **opts)  # compile, upload
        times = {k: [] for k in VARIANTS}
        for _ in range(repeats):
            for name, opts in VARIANTS.items():
                times[name].append(r.render(field, camera=camera, **opts).stats["render_ms"])
        stats = {
            name: r.render(field, camera=camera, counters=True, **opts).stats
            for name, opts in VARIANTS.items()
        }
    base = min(times["clamp"])
    ref = stats["clamp"]
    out(
        f"{'boundary':>14s} {'render ms':>10s} {'x time':>7s} {'x samples':>10s} {'x LIC':>7s} "
        f"{'x steps':>8s} {'steps/LIC':>10s}"
    )
    for name in VARIANTS:
        s = stats[name]
        out(
            f"{name:>14s} {min(times[name]):10.1f} {min(times[name]) / base:7.2f} "
            f"{s['ray_samples'] / ref['ray_samples']:10.2f} "
            f"{s['lic_evaluations'] / ref['lic_evaluations']:7.2f} "
            f"{s['lic_steps'] / ref['lic_steps']:8.2f} "
            f"{s['lic_steps'] / s['lic_evaluations']:10.1f}"
        )
    path = out.save("boundaries.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
