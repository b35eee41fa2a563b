"""Obstacles: the cost of the per-step mask fetch (flow-stops) and what the opaque body saves
(show), against obstacles="none" on the same scene.

Run: ``python benchmarks/obstacles.py [--quick]``. Writes ``benchmarks/results/obstacles.txt``
(``--quick``: a 32^3 field at 96^2, written to ``benchmarks/results/quick/``).

The potential flow past a sphere (``sphere_potential_flow(obstacle=True)``, 96^3, the sphere
as the mask) at 256^2, the default camera, fixed noise, one run per variant after a warm-up
render. Two transfer functions: the default one (the dense flow hides the body: "show" saves
little) and the "semi-transparent" preset (rays reach the body and end there). Rows: render
time and the counters (ray samples, LIC evaluations, LIC steps), each as a ratio to "none" with
the same transfer function. "flow-stops" takes the same samples as "none" and fewer LIC steps
(streamlines end at the body); its time ratio is the mask fetch per step less the steps saved.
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
    parser.add_argument("--quick", action="store_true", help="32^3 at 96^2")
    args = parser.parse_args()
    n, size = (32, 96) if args.quick else (96, 256)
    field = lic3d.datasets.sphere_potential_flow(n, obstacle=True)
    camera = lic3d.Camera.orbit(field, distance=4.0)
    out = Report("obstacles", f"sphere_potential_flow {n}^3 at {size}^2, one run", quick=args.quick)
    out(
        f"{'transfer':>17s} {'obstacles':>11s} {'render ms':>10s} {'x time':>7s} "
        f"{'x samples':>10s} {'x LIC':>7s} {'x steps':>8s}"
    )
    with lic3d.Renderer(size=size) as r:
        for transfer in TRANSFERS:
            opts = dict(camera=camera, noise_mode="fixed", transfer=transfer)
            rows = {}
            for mode in MODES:
                r.render(field, obstacles=mode, **opts)  # compile, upload
                timed = r.render(field, obstacles=mode, **opts).stats["render_ms"]
                counted = r.render(field, obstacles=mode, counters=True, **opts).stats
                rows[mode] = (timed, counted)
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
