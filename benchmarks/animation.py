"""Animations: what a frame of a sweep costs against re-rendering one static frame.

Run: ``python benchmarks/animation.py [--quick]``. Writes ``benchmarks/results/animation.txt``
(``--quick``: a 48^3 tornado at 128^2, 6 frames, to ``benchmarks/results/quick/``).

The tornado at 96^3, 256^2, default options (adaptive noise). One Renderer renders, in turn:
the same static frame again and again (the baseline: nothing changes between calls); an orbit
(``lic3d.animation.orbit``: the camera changes); a flow loop (``lic3d.animation.phases``: the
ripple kernel's phase changes, so its weights are uploaded per frame and rho's std is
recomputed; the unresolved layers' table is shared by every phase). Rows: median wall ms per frame
after the first and its ratio to the static frame, and the first frame's ms (uploads, shader
compiles, the coverage table).
"""

from __future__ import annotations

import argparse
import statistics
import sys

from _report import Report

import lic3d
from lic3d import animation, kernels


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="48^3 at 128^2, 6 frames")
    args = parser.parse_args()
    n, size, frames = (48, 128, 6) if args.quick else (96, 256, 24)
    field = lic3d.datasets.tornado(n)
    out = Report("animation", f"tornado {n}^3 at {size}^2, {frames} frames", quick=args.quick)
    sweeps = {
        "static (same frame)": dict(cameras=[lic3d.Camera.orbit(field)] * frames),
        "orbit": dict(cameras=animation.orbit(field, frames)),
        "flow loop (ripple phase)": dict(phases=animation.phases(frames)),
    }
    rows = {}
    for name, sweep in sweeps.items():
        with lic3d.Renderer(size=size) as r:  # each sweep starts cold: first frame comparable
            opts = {"kernel": kernels.ripple(0.0)} if "cameras" in sweep else {}
            anim = r.render_frames(field, progress=False, **sweep, **opts)
        ms = [f.stats["wall_time_ms"] for f in anim]  # with uploads, compiles and tables
        rows[name] = (ms[0], statistics.median(ms[1:]))
    base = rows["static (same frame)"][1]
    out(f"{'sweep':>26s} {'first ms':>9s} {'ms/frame':>9s} {'x static':>9s}")
    for name, (first, per) in rows.items():
        out(f"{name:>26s} {first:9.0f} {per:9.0f} {per / base:9.2f}")
    out.save("animation.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
