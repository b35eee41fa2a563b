"""noise_mode="adaptive" against "fixed": a near, a middle and a far view of the same field.

Run: ``python benchmarks/adaptive_noise.py [--quick]``. Writes
``benchmarks/results/adaptive_noise.txt`` (``--quick``: a 32^3 tornado at 128^2, one repeat,
written to ``benchmarks/results/quick/``).

The tornado at 128^3, 512^2 (``--quick``: smaller), the default orbit camera at distances 1.5,
3 and 9 (in box sizes; the default frames the box at about 3.5). Adaptive noise reads the
octave level of the template that matches each sample's pixel footprint and scales the LIC and
ray steps with it, so a far view, whose streaks are short on screen, takes fewer samples and
fewer LIC steps; a near view where the footprint is about one noise voxel blends two levels
(two noise fetches per LIC step) for the same samples. Rows: render time (best of N, the two
modes alternating in one Renderer), the counters (``counters=True``: ray samples, LIC
evaluations, LIC steps), the footprint ratio of the view centre and the image's summed opacity
(adaptive over fixed: the unresolved layers keep it, docs/math.md section 3).
"""

from __future__ import annotations

import argparse
import sys

from _report import Report

import lic3d
from lic3d.derived import LocalView
from lic3d.options import resolve_render

DISTANCES = (1.5, 3.0, 9.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="32^3 at 128^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (32, 128, 1) if args.quick else (128, 512, 3)
    field = lic3d.datasets.tornado(n)
    title = f"tornado {n}^3 at {size}^2, best of {repeats}"
    out = Report("adaptive_noise", title, quick=args.quick)
    out(
        f"{'distance':>8s} {'s at centre':>11s} {'mode':>9s} {'render ms':>10s} "
        f"{'ray samples':>12s} {'LIC evals':>11s} {'LIC steps':>13s}"
    )
    with lic3d.Renderer(size=size) as r:
        for distance in DISTANCES:
            camera = lic3d.Camera.orbit(field, distance=distance * float(field.extent.max()))
            view = LocalView.of(
                field, resolve_render(field, camera=camera, noise_mode="adaptive"), (size, size)
            )
            s_centre = max(1.0, view.level_scale * view.eye_distance)
            rows = {}
            for mode in ("fixed", "adaptive"):  # compile and upload first
                r.render(field, camera=camera, noise_mode=mode)
            times = {"fixed": [], "adaptive": []}
            for _ in range(repeats):
                for mode in ("fixed", "adaptive"):
                    frame = r.render(field, camera=camera, noise_mode=mode)
                    times[mode].append(frame.stats["render_ms"])
            opacity = {}
            for mode in ("fixed", "adaptive"):
                frame = r.render(field, camera=camera, noise_mode=mode, counters=True)
                stats = frame.stats
                opacity[mode] = float(frame.pixels[..., 3].sum())
                rows[mode] = (min(times[mode]), stats)
                out(
                    f"{distance:8.1f} {s_centre:11.2f} {mode:>9s} {min(times[mode]):10.1f} "
                    f"{stats['ray_samples']:12,d} {stats['lic_evaluations']:11,d} "
                    f"{stats['lic_steps']:13,d}"
                )
            (tf, sf), (ta, sa) = rows["fixed"], rows["adaptive"]
            out(
                f"{'':8s} adaptive/fixed: time {ta / tf:.2f}x, ray samples "
                f"{sa['ray_samples'] / sf['ray_samples']:.2f}x, LIC evaluations "
                f"{sa['lic_evaluations'] / max(sf['lic_evaluations'], 1):.2f}x, LIC steps "
                f"{sa['lic_steps'] / max(sf['lic_steps'], 1):.2f}x, summed opacity "
                f"{opacity['adaptive'] / max(opacity['fixed'], 1e-30):.3f}x"
            )
    path = out.save("adaptive_noise.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
