"""Animations: what a frame of a sweep costs against re-rendering one static frame.

Run: ``python benchmarks/animation.py [--quick]``. Writes ``benchmarks/results/animation.txt``
(``--quick``: a 48^3 tornado at 128^2, 6 frames, to ``benchmarks/results/quick/``).

The tornado at 96^3, 256^2, default options (adaptive noise). One Renderer renders, in turn:
the same static frame again and again (the baseline: nothing changes between calls); an orbit
(``lic3d.animation.orbit``: the camera changes); a flow loop (``lic3d.animation.phases``: the
ripple kernel's phase changes, so its weights are uploaded per frame and rho's std is
recomputed; the unresolved layers' table is shared by every phase); an unsteady sequence
(``lic3d.FieldSequence`` of the tornado's time steps: a new field per frame, written into a
recycled texture, its bricks recomputed). Rows: the first frame's wall ms (uploads, shader
compiles, the coverage table), the median wall ms per later frame and its ratio to the static
frame, and of that the median ms of preparation (field upload and encoding, brick ranges and
bricks: ``Frame.stats["prepare_ms"]`` less the option checks) and of drawing (``render_ms``).
The paper's claim (sec. 7, fig. 10): the only extra cost of unsteady flow is the transfer of
the field. The pathline row integrates along pathlines through each step's time (three
field textures bound, the trace reading two per fetch).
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
        "unsteady (time steps)": None,
        "unsteady, pathline LIC": None,
    }
    rows = {}
    sequence = lic3d.FieldSequence(lambda t: lic3d.datasets.tornado(n, time=int(t)), range(frames))
    for name, sweep in sweeps.items():
        with lic3d.Renderer(size=size) as r:  # each sweep starts cold: first frame comparable
            if sweep is None:  # the sequence: one time step per frame, one value range
                lines = "pathline" if "pathline" in name else "streamline"
                anim = r.render_frames(
                    sequence, progress=False, kernel=kernels.ripple(0.0), lines=lines
                )
            else:
                opts = {"kernel": kernels.ripple(0.0)} if "cameras" in sweep else {}
                anim = r.render_frames(field, progress=False, **sweep, **opts)
        ms = [f.stats["wall_time_ms"] for f in anim]  # with uploads, compiles and tables
        prep = [sum(v for k, v in f.stats["prepare_ms"].items() if k != "options") for f in anim]
        draw = [f.stats["render_ms"] for f in anim]
        rows[name] = (ms[0], *(statistics.median(x[1:]) for x in (ms, prep, draw)))
    base = rows["static (same frame)"][1]
    out(
        f"{'sweep':>26s} {'first ms':>9s} {'ms/frame':>9s} {'x static':>9s} {'prepare':>8s} "
        f"{'draw':>7s}"
    )
    for name, (first, per, prep, draw) in rows.items():
        out(f"{name:>26s} {first:9.0f} {per:9.0f} {per / base:9.2f} {prep:8.1f} {draw:7.0f}")
    out.save("animation.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
