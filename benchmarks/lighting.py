"""Lighting models: what each costs, and how close precomputed gradients come to the reference.

Run: ``python benchmarks/lighting.py [--quick]``. Writes ``benchmarks/results/lighting.txt``
(``--quick``: a 48^3 tornado at 128^2, one repeat, written to ``benchmarks/results/quick/``).

The tornado at 128^3, 384^2, the default camera and noise (adaptive), a light from the upper
left. Rows:

* render time of each ``lighting=`` model (best of N, all models alternating in one Renderer
  so that machine load hits them alike), as a ratio to the unlit render, and the LIC
  evaluations counted (``counters=True``): ``"central"`` takes seven LIC integrals per sample,
  every other model one;
* accuracy against ``"central"`` (the gradient of rho by central differences, the reference
  of paper sec. 5.2): luminance RMSE and SSIM (:func:`lic3d.metrics.ssim`) of ``"gradient"``
  with the noise gradients stored in float32, float16 and 8 bits (``noise_format``; the
  paper's storage), and of the unlit image for scale; and each stored format against float32
  (what 8-bit gradients cost by themselves).

The paper's claim: precomputed gradients give an image close to central differences at a
fraction of the cost.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from _report import Report

import lic3d
from lic3d.metrics import LUMA, ssim

MODELS = ("none", "gradient", "central", "zoeckler", "banks", "mallo")


def luminance(frame: lic3d.Frame) -> np.ndarray:
    """Luminance of the premultiplied colour (what the image shows over black)."""
    px = frame.pixels.astype(np.float64)
    return (px[..., :3] * px[..., 3:]) @ LUMA


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="48^3 at 128^2, one repeat")
    args = parser.parse_args()
    n, size, repeats = (48, 128, 1) if args.quick else (128, 384, 3)
    field = lic3d.datasets.tornado(n)
    light = lic3d.Light(direction=(-1.0, 1.0, 1.0), specular=0.4)
    out = Report("lighting", f"tornado {n}^3 at {size}^2, best of {repeats}", quick=args.quick)
    with lic3d.Renderer(size=size) as r:
        frames = {m: r.render(field, lighting=m, light=light) for m in MODELS}  # compile, upload
        times: dict[str, list[float]] = {m: [] for m in MODELS}
        for _ in range(repeats):
            for m in MODELS:
                times[m].append(r.render(field, lighting=m, light=light).stats["render_ms"])
        counts = {
            m: r.render(field, lighting=m, light=light, counters=True).stats["lic_evaluations"]
            for m in MODELS
        }
        stored = {
            fmt: r.render(field, lighting="gradient", light=light, noise_format=fmt)
            for fmt in ("float32", "float16", "unorm8")
        }
    base = min(times["none"])
    out(f"{'lighting':>10s} {'render ms':>10s} {'x unlit':>8s} {'LIC evaluations':>16s}")
    for m in MODELS:
        best = min(times[m])
        out(f"{m:>10s} {best:10.1f} {best / base:8.2f} {counts[m]:16,d}")
    out()
    ref = frames["central"]
    lum_ref = luminance(ref)
    out("against central differences (luminance RMSE, SSIM):")
    rows = [*((f"gradient {k}", f) for k, f in stored.items()), ("none", frames["none"])]
    for name, frame in rows:
        err = float(np.sqrt(np.mean((luminance(frame) - lum_ref) ** 2)))
        out(f"  {name:>18s}: RMSE {err:.4f}, SSIM {ssim(frame, ref):.4f}")
    out("stored gradient formats against float32 (luminance RMSE, SSIM):")
    for fmt in ("float16", "unorm8"):
        err = float(np.sqrt(np.mean((luminance(stored[fmt]) - luminance(stored["float32"])) ** 2)))
        out(f"  {fmt:>18s}: RMSE {err:.4f}, SSIM {ssim(stored[fmt], stored['float32']):.4f}")
    ratio = min(times["central"]) / min(times["gradient"])
    out()
    out(f"gradient takes {1 / ratio:.2f}x the time of central differences")
    path = out.save("lighting.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
