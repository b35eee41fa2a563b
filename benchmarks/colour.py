"""What colouring by another scalar costs: render time of each ``color_by`` source and blend mode
against colouring by the importance, in one run.

Run: ``python benchmarks/colour.py [--quick]``. Writes ``benchmarks/results/colour.txt``
(``--quick``: a 32^3 tornado at 128^2, one repeat, written to ``benchmarks/results/quick/``).

The tornado at 128^3, 512^2, default camera, transfer function and importance (the speed),
rendered with each colour option; the options alternate within each repeat so that machine load
hits all alike, and each row is the best ``render_ms`` of its repeats over the best of
``color_by="importance"``. Sources: ``"speed"`` and ``"z"`` (read from the field texel the
sample fetches anyway), ``"lambda2"`` (a volume of its own: one more trilinear fetch per sample
that gets a LIC), ``"lambda2"`` with ``importance="lambda2"`` (the importance's own value: no
second fetch; its row is over the importance-coloured render with that importance, since the
opacities, and so the work, differ), and ``color_mode="blend"``. ``lic_evaluations`` is the same
in every row of one importance (colour options change no opacity). The feature volume is
computed and uploaded before the timing (``prepare_ms`` of the first render).
"""

from __future__ import annotations

import argparse
import sys

from _report import Report

import lic3d

CASES = [
    ("importance", {}, {}),
    ("speed", {"color_by": "speed"}, {}),
    ("z", {"color_by": "z"}, {}),
    ("lambda2 (own texture)", {"color_by": "lambda2"}, {}),
    ("blend 0.5", {"color_mode": "blend"}, {}),
    ("z, blend 0.5", {"color_by": "z", "color_mode": "blend"}, {}),
    ("importance [lambda2]", {}, {"importance": "lambda2"}),
    ("lambda2 [lambda2] (shared)", {"color_by": "lambda2"}, {"importance": "lambda2"}),
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="32^3 at 128^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (32, 128, 1) if args.quick else (128, 512, 5)
    field = lic3d.datasets.tornado(n)
    out = Report("colour", f"tornado {n}^3 at {size}^2, best of {repeats}", quick=args.quick)
    times: dict[str, list[float]] = {name: [] for name, _, _ in CASES}
    work: dict[str, int] = {}
    with lic3d.Renderer(size=size) as r:
        for _name, colour, scene in CASES:  # compile (llvmpipe: at the first draw), upload
            r.render(field, **colour, **scene)  # and compute lambda2 first
        for _ in range(repeats):
            for name, colour, scene in CASES:
                times[name].append(r.render(field, **colour, **scene).stats["render_ms"])
        for name, colour, scene in CASES:
            work[name] = r.render(field, counters=True, **colour, **scene).stats["lic_evaluations"]
    out(f"{'colour':>28s} {'render ms':>10s} {'ratio':>7s} {'lic_evaluations':>16s}")
    for name, _, scene in CASES:
        base = "importance [lambda2]" if scene else "importance"
        best = min(times[name])
        ratio = best / min(times[base])
        out(f"{name:>28s} {best:10.1f} {ratio:7.3f} {work[name]:16,d}")
    out("rows in [lambda2] are over 'importance [lambda2]' (importance='lambda2'), others over")
    out("'importance' (the speed); ratio = best render_ms / best render_ms of that baseline")
    path = out.save("colour.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
