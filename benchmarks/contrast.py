"""Contrast enhancement: how much each ``contrast=`` mode spreads the luminance, and its cost.

Run: ``python benchmarks/contrast.py [--quick]``. Writes ``benchmarks/results/contrast.txt``
(``--quick``: a 32^3 tornado at 128^2, one repeat, written to ``benchmarks/results/quick/``).

The tornado at 128^3, 512^2, default camera and transfer function, transparent background (so
the covered pixels are those with alpha > 0), rendered with each mode; the modes alternate
within each repeat so that machine load hits all alike. Columns, over the covered pixels'
luminance (Rec. 709 luma of the straight colour, each pixel weighted by its alpha, as the
enhancement itself weighs them):

* ``p5..p95``: the 5th and 95th percentiles and their distance (the spread that most of the
  image uses);
* ``std``: the standard deviation;
* ``entropy``: of the 256-bin histogram, in bits (8 is a flat histogram);
* ``contrast ms``: ``Frame.stats["contrast_ms"]`` of the renders (best of N), and
  ``enhance ms``: :func:`lic3d.contrast.enhance` of the plain render (best of 20), the same work;
* ``/ render``: ``contrast ms`` over the render time (``render_ms``, the best of all the renders
  of the run: the draw is the same for every mode, the enhancement runs on the CPU after it).
  On llvmpipe the render is slow, so the ratio is small; on a GPU it would be larger.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from _report import Report

import lic3d
from lic3d.contrast import BINS, CONTRASTS, LUMA, enhance, percentiles


def spread(frame: lic3d.Frame) -> tuple[float, float, float, float]:
    """(p5, p95, std, entropy in bits) of the alpha-weighted luminance of the covered pixels."""
    px = frame.pixels.astype(np.float64)
    covered = px[..., 3] > 0
    y, w = px[covered, :3] @ LUMA, px[covered, 3]
    p5, p95 = percentiles(y, w, [5, 95])
    mean = np.average(y, weights=w)
    std = float(np.sqrt(np.average((y - mean) ** 2, weights=w)))
    hist, _ = np.histogram(y, bins=BINS, range=(0, 1), weights=w)
    p = hist[hist > 0] / hist.sum()
    return float(p5), float(p95), std, float(-(p * np.log2(p)).sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="32^3 at 128^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (32, 128, 1) if args.quick else (128, 512, 3)
    field = lic3d.datasets.tornado(n)
    title = f"tornado {n}^3 at {size}^2, best of {repeats}"
    out = Report("contrast", title, quick=args.quick)
    times: dict[str, list[tuple[float, float]]] = {m: [] for m in CONTRASTS}
    frames: dict[str, lic3d.Frame] = {}
    with lic3d.Renderer(size=size) as r:
        r.render(field)  # compile and upload first
        for _ in range(repeats):
            for mode in CONTRASTS:
                frame = r.render(field, contrast=mode)
                times[mode].append((frame.stats.get("contrast_ms", 0.0), frame.stats["render_ms"]))
                frames[mode] = frame
    covered = int((frames["none"].pixels[..., 3] > 0).sum())
    renders = [t[1] for m in CONTRASTS for t in times[m]]
    render_ms = min(renders)
    out(f"covered pixels: {covered:,d} of {size * size:,d}; luminance weighted by alpha")
    out(f"render_ms of the {len(renders)} renders: best {render_ms:.1f}, worst {max(renders):.1f}")
    out(
        f"{'contrast':>10s} {'p5':>6s} {'p95':>6s} {'p95-p5':>7s} {'std':>6s} {'entropy':>8s} "
        f"{'contrast ms':>12s} {'enhance ms':>11s} {'/ render':>9s}"
    )
    for mode in CONTRASTS:
        p5, p95, std, entropy = spread(frames[mode])
        c_ms = min(t[0] for t in times[mode])
        e_ms = 0.0
        if mode != "none":
            e_ms = min(enhance(frames["none"], mode).stats["contrast_ms"] for _ in range(20))
        out(
            f"{mode:>10s} {p5:6.3f} {p95:6.3f} {p95 - p5:7.3f} {std:6.3f} {entropy:8.2f} "
            f"{c_ms:12.1f} {e_ms:11.1f} {c_ms / render_ms:9.4f}"
        )
    path = out.save("contrast.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
