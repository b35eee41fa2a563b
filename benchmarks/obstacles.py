"""Obstacles: the cost of the per-step mask fetch (flow-stops) and what the opaque body saves
(show), against obstacles="none" on the same scene.

Run: ``python benchmarks/obstacles.py [--quick]``. Writes ``benchmarks/results/obstacles.txt``
(``--quick``: a 32^3 field at 96^2, one repeat, written to ``benchmarks/results/quick/``).

The potential flow past a sphere (``sphere_potential_flow(obstacle=True)``, 64^3, the sphere as
the mask, the box [-1, 1]^3) at 192^2, a camera 2.5 from the centre, fixed noise; render time
the best of 3 (the variants alternating in one Renderer, after a warm-up render each). Two
transfer functions: the default one (the dense flow hides the body: "show" saves little) and the
"semi-transparent" preset (rays reach the body and end there). Rows: render time and the
counters (ray samples, LIC evaluations, LIC steps), each as a ratio to "none" with the same
transfer function. "flow-stops" takes the same samples and about the same LIC steps as "none"
(the zero flow of the NaN nodes stops those streamlines at the body too), so its time ratio is
the cost of the mask fetch per LIC step; "show" adds the body's bisection and shading and saves
the samples behind the body.
"""

from __future__ import annotations

import argparse
import sys

from _report import Report

import lic3d

MODES = ("none", "flow-stops", "show")
TRANSFERS = ("default", "semi-transparent")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="32^3 at 96^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (32, 96, 1) if args.quick else (64, 192, 3)
    field = lic3d.datasets.sphere_potential_flow(n, obstacle=True)
    camera = lic3d.Camera.orbit(field, distance=2.5)
    out = Report(
        "obstacles", f"sphere_potential_flow {n}^3 at {size}^2, best of {repeats}", quick=args.quick
    )
    out(
        f"{'transfer':>17s} {'obstacles':>11s} {'render ms':>10s} {'x time':>7s} "
        f"{'x samples':>10s} {'x LIC':>7s} {'x steps':>8s}"
    )
    with lic3d.Renderer(size=size) as r:
        for transfer in TRANSFERS:
            opts = dict(camera=camera, noise_mode="fixed", transfer=transfer)
            for mode in MODES:
                r.render(field, obstacles=mode, **opts)  # compile, upload
            times = {mode: [] for mode in MODES}
            for _ in range(repeats):
                for mode in MODES:
                    times[mode].append(r.render(field, obstacles=mode, **opts).stats["render_ms"])
            rows = {
                mode: (
                    min(times[mode]),
                    r.render(field, obstacles=mode, counters=True, **opts).stats,
                )
                for mode in MODES
            }
            base_ms, base = rows["none"]
            for mode, (ms, s) in rows.items():
                out(
                    f"{transfer:>17s} {mode:>11s} {ms:10.1f} {ms / base_ms:7.2f} "
                    f"{s['ray_samples'] / base['ray_samples']:10.2f} "
                    f"{s['lic_evaluations'] / base['lic_evaluations']:7.2f} "
                    f"{s['lic_steps'] / base['lic_steps']:8.2f}"
                )
    path = out.save("obstacles.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
