"""Run time against error: what each accuracy setting costs and how wrong it is.

Run: ``python benchmarks/time_vs_error.py [--quick] [--size N]``. Writes
``benchmarks/results/time_vs_error.txt`` (tables) and, when matplotlib is installed,
``benchmarks/results/time_vs_error.png`` (Pareto plot).

Parts
-----
1. **Images.** For each scene a converged reference is rendered by the GPU at fine settings
   (ray and LIC steps 1/8 of the defaults with the streak length in world units kept, ``rk4``,
   ``rgba32f``, exact interpolation); it is confirmed against ``lic3d.reference.render`` (float64
   NumPy) on a small image. Each setting in :data:`SWEEP` is then timed (median of several
   renders) and compared with the reference: RMSE of premultiplied linear RGBA and SSIM of the
   luminance (:mod:`lic3d.metrics`). The Pareto front (nothing both faster and more accurate) is
   named per scene, and the defaults are checked against it.
2. **Analytic truth.** Solid-body rotation: end point of a quarter turn traced with n steps, per
   integrator, GPU (float32) and reference (float64), with the fitted order of convergence.
   Uniform oblique flow: probe error against the discrete line sum per texture format.
3. **Filtering precision.** Probe error of the GPU against the reference on the tornado, for
   each texture format, with the texture unit's filter and with ``interpolation="exact"``, next
   to the format's own quantisation error; and the render-time cost of the exact mode.

Later features add entries to :data:`SWEEP` (a name and the options it changes).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from _report import Report, pyplot

import lic3d
from lic3d import metrics
from lic3d.options import resolve_render
from lic3d.transfer import TransferFunction, piecewise

FINE = 8  # reference refinement of the ray and LIC steps


def scenes() -> dict[str, tuple[lic3d.VectorField, TransferFunction]]:
    tornado = lic3d.datasets.tornado((64, 64, 64))
    return {
        "tornado-opaque": (
            tornado,
            TransferFunction(opacity=piecewise([(0.0, 0.0), (0.3, 0.0), (0.45, 1.0)])),
        ),
        "tornado-semi": (
            tornado,
            TransferFunction(opacity=piecewise([(0.0, 0.0), (0.4, 0.0), (1.0, 0.15)])),
        ),
        "abc": (lic3d.datasets.abc((48, 48, 48)), TransferFunction()),
    }


def lic_scale(factor: float) -> dict[str, float]:
    """LIC step times ``factor`` with the streak length kept (steps divided by it)."""
    return {"lic_factor": factor}


#: name -> changes relative to the defaults. ``ray`` / ``lic_factor`` scale the default steps.
SWEEP: dict[str, dict[str, object]] = {
    "default": {},
    "ray x0.25": {"ray": 0.25},
    "ray x0.5": {"ray": 0.5},
    "ray x2": {"ray": 2.0},
    "ray x4": {"ray": 4.0},
    "lic x0.25": lic_scale(0.25),
    "lic x0.5": lic_scale(0.5),
    "lic x2": lic_scale(2.0),
    "lic x4": lic_scale(4.0),
    "midpoint": {"integrator": "midpoint"},
    "rk4": {"integrator": "rk4"},
    "rgba8": {"texture_format": "rgba8"},
    "rgba32f": {"texture_format": "rgba32f"},
    "exact": {"interpolation": "exact"},
    "ray x2 lic x2": {"ray": 2.0, **lic_scale(2.0)},
    "ray x2 rgba8": {"ray": 2.0, "texture_format": "rgba8"},
    "ray x0.5 lic x0.5": {"ray": 0.5, **lic_scale(0.5)},
    "ray x0.5 midpoint": {"ray": 0.5, "integrator": "midpoint"},
    "ray x0.5 lic x0.5 rk4": {"ray": 0.5, "integrator": "rk4", **lic_scale(0.5)},
}


def options_for(field, transfer, change: dict) -> dict:
    base = resolve_render(field, transfer=transfer)
    ray = base.ray_step * float(change.get("ray", 1.0))
    factor = float(change.get("lic_factor", 1.0))
    steps = max(1, round(base.lic.lic_steps / factor))
    opts = {
        "transfer": transfer,
        "ray_step": ray,
        "lic_steps": steps,
        "lic_step": base.lic.lic_step * base.lic.lic_steps / steps,
    }
    for key in ("integrator", "texture_format", "interpolation"):
        if key in change:
            opts[key] = change[key]
    return opts


def reference_options(field, transfer) -> dict:
    opts = options_for(field, transfer, {"ray": 1 / FINE, "lic_factor": 1 / FINE})
    opts.update(integrator="rk4", texture_format="rgba32f", interpolation="exact")
    return opts


def timed(renderer, field, camera, opts, repeats):
    renderer.render(field, camera=camera, **opts)  # warm-up: compile, upload
    frames = [renderer.render(field, camera=camera, **opts) for _ in range(repeats)]
    return frames[-1], statistics.median(f.stats["render_ms"] for f in frames)


def pareto(rows: list[dict]) -> set[str]:
    front = set()
    for r in rows:
        dominated = any(
            o["ms"] <= r["ms"]
            and o["rmse"] <= r["rmse"]
            and (o["ms"] < r["ms"] or o["rmse"] < r["rmse"])
            for o in rows
        )
        if not dominated:
            front.add(r["name"])
    return front


def default_verdict(rows: list[dict], margin: float = 0.1) -> str:
    """'on the front', or which settings beat the default by more than ``margin`` on both axes."""
    d = next(r for r in rows if r["name"] == "default")
    better = [
        r["name"]
        for r in rows
        if r["ms"] < (1 - margin) * d["ms"] and r["rmse"] < (1 - margin) * d["rmse"]
    ]
    return "on or near the front" if not better else "dominated by " + ", ".join(better)


def part_images(out, size, repeats, confirm_size):
    results = {}
    camera_for = {}
    with lic3d.Renderer(size=(size, size)) as r, lic3d.Renderer(size=(confirm_size,) * 2) as rs:
        for scene, (field, transfer) in scenes().items():
            camera = lic3d.Camera.orbit(field)
            camera_for[scene] = camera
            ref_opts = reference_options(field, transfer)
            start = time.perf_counter()
            reference = r.render(field, camera=camera, **ref_opts)
            ref_ms = (time.perf_counter() - start) * 1e3
            # trust the converged reference: the same settings in float64 NumPy on a small image
            small_gpu = rs.render(field, camera=camera, **ref_opts)
            start = time.perf_counter()
            small_ref = lic3d.reference.render(field, camera=camera, size=rs.size, **ref_opts)
            numpy_s = time.perf_counter() - start
            out(f"\n## {scene}: {size}x{size}, converged reference {ref_ms / 1e3:.1f} s on the GPU")
            out(
                f"   confirmed against lic3d.reference.render at {confirm_size}x{confirm_size} "
                f"({numpy_s:.0f} s): RMSE {metrics.rmse(small_gpu, small_ref):.2e}, "
                f"max |diff| {np.abs(small_gpu.pixels - small_ref.pixels).max():.2e}"
            )
            rows = []
            for name, change in SWEEP.items():
                opts = options_for(field, transfer, change)
                frame, ms = timed(r, field, camera, opts, repeats)
                rows.append(
                    {
                        "name": name,
                        "ms": ms,
                        "rmse": metrics.rmse(frame, reference),
                        "ssim": metrics.ssim(frame, reference),
                    }
                )
            front = pareto(rows)
            base_ms = next(x["ms"] for x in rows if x["name"] == "default")
            out(f"   {'setting':24s} {'ms':>8s} {'x default':>9s} {'RMSE':>9s} {'SSIM':>7s}  front")
            for row in sorted(rows, key=lambda x: x["ms"]):
                mark = "*" if row["name"] in front else ""
                out(
                    f"   {row['name']:24s} {row['ms']:8.1f} {row['ms'] / base_ms:9.2f} "
                    f"{row['rmse']:9.2e} {row['ssim']:7.4f}  {mark}"
                )
            out(f"   Pareto front: {', '.join(x['name'] for x in rows if x['name'] in front)}")
            out(f"   defaults: {default_verdict(rows)}")
            results[scene] = (rows, front)
    return results


def fit_order(h: np.ndarray, err: np.ndarray, floor: float) -> float:
    keep = err > floor
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(h[keep]), np.log(err[keep]), 1)[0])


def part_analytic(out):
    out("\n## Analytic truth: solid-body rotation, quarter turn at radius 0.3 (arc 0.471)")
    field = lic3d.datasets.rotation((9, 9, 9))
    radius, arc = 0.3, 0.3 * math.pi / 2
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    start = np.column_stack(
        [0.5 + radius * np.cos(angles), 0.5 + radius * np.sin(angles), np.full(16, 0.5)]
    )
    exact = np.column_stack(
        [0.5 - radius * np.sin(angles), 0.5 + radius * np.cos(angles), np.full(16, 0.5)]
    )
    ns = np.array([2, 3, 4, 6, 8, 16, 32, 64, 128])
    out(f"   {'integrator':10s} {'impl':9s} " + " ".join(f"n={n:<7d}" for n in ns) + " order")
    with lic3d.Renderer(size=8) as r:
        for integrator, expected in (("euler", 1), ("midpoint", 2), ("rk4", 4)):
            for impl, trace, floor in (
                ("reference", lic3d.reference.trace, 1e-8),
                ("GPU f32", r.trace, 1e-6),
            ):
                errs = []
                for n in ns:
                    kw = dict(lic_steps=int(n), lic_step=arc / n, integrator=integrator)
                    end, _ = trace(field, start, texture_format="rgba32f", **kw)
                    errs.append(float(np.linalg.norm(end - exact, axis=1).max()))
                errs = np.array(errs)
                order = fit_order(arc / ns, errs, floor)
                out(
                    f"   {integrator:10s} {impl:9s} "
                    + " ".join(f"{e:9.2e}" for e in errs)
                    + f" {order:5.2f} (expected {expected})"
                )
        out("   max end-point error over 16 start points; the fit uses errors above the float")
        out("   floor (reference 1e-8: the field itself is stored in float32; GPU 1e-6: float32")
        out("   positions).")

        out("\n## Analytic truth: uniform oblique flow, probe vs the discrete line sum")
        d = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
        ufield = lic3d.VectorField(np.broadcast_to(d, (9, 9, 9, 3)), spacing=1 / 8)
        pts = 0.15 + 0.7 * np.random.default_rng(0).random((2000, 3))
        opts = dict(noise_scale=1 / 40, lic_steps=12, lic_step=0.01)
        line = lic3d.reference.probe(ufield, pts, texture_format="rgba32f", **opts)
        for fmt in ("rgba32f", "rgba16f", "rgba8"):
            for interp in ("hardware", "exact"):
                rho = r.probe(ufield, pts, texture_format=fmt, interpolation=interp, **opts)
                out(f"   {fmt:8s} {interp:8s} max |error| {np.abs(rho - line).max():.2e}")


def part_filtering(out, size, repeats):
    out("\n## Filtering precision: probe on the tornado 24^3 (16 steps of 0.02), 2000 points")
    field = lic3d.datasets.tornado((24, 24, 24))
    pts = np.random.default_rng(6).random((2000, 3))
    opts = dict(lic_steps=16, lic_step=0.02)
    exact32 = lic3d.reference.probe(field, pts, texture_format="rgba32f", **opts)
    out(f"   {'format':8s} {'quantisation':>13s} {'filter: hw':>11s} {'filter: exact':>14s}")
    with lic3d.Renderer(size=(size, size)) as r:
        for fmt in ("rgba32f", "rgba16f", "rgba8"):
            ref = lic3d.reference.probe(field, pts, texture_format=fmt, **opts)
            hw = r.probe(field, pts, texture_format=fmt, **opts)
            ex = r.probe(field, pts, texture_format=fmt, interpolation="exact", **opts)
            q = np.sqrt(np.mean((ref - exact32) ** 2))
            fh = np.sqrt(np.mean((hw - ref) ** 2))
            fe = np.sqrt(np.mean((ex - ref) ** 2))
            verdict = "filter dominates" if fh > q else "quantisation dominates"
            if fmt == "rgba32f":
                verdict = "filter only" if fh > 1e-5 else "both negligible"
            out(f"   {fmt:8s} {q:13.2e} {fh:11.2e} {fe:14.2e}   {verdict}")
        out("   RMS over the points. quantisation: reference with the format vs reference with")
        out("   rgba32f; filter: GPU vs reference reading the same texels.")
        big = lic3d.datasets.tornado((64, 64, 64))
        out(f"\n   exact interpolation cost, tornado 64^3 at {size}x{size} (median of {repeats}):")
        for fmt in ("rgba16f", "rgba8"):
            hw = {"texture_format": fmt}
            _, hw_ms = timed(r, big, None, hw, repeats)
            _, ex_ms = timed(r, big, None, {**hw, "interpolation": "exact"}, repeats)
            out(
                f"   {fmt:8s} hardware {hw_ms:8.1f} ms | exact {ex_ms:8.1f} ms | exact / hardware "
                f"{ex_ms / hw_ms:.2f}x"
            )


def plot(results, path: Path) -> bool:
    plt = pyplot()
    if plt is None:
        return False
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4.2))
    for ax, (scene, (rows, front)) in zip(np.atleast_1d(axes), results.items(), strict=True):
        for row in rows:
            on = row["name"] in front
            ax.scatter(
                row["ms"],
                row["rmse"],
                c="C3" if on else "C0",
                s=28 if on else 14,
                marker="*" if row["name"] == "default" else "o",
            )
            if on or row["name"] == "default":
                ax.annotate(
                    row["name"],
                    (row["ms"], row["rmse"]),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        pts = sorted((r["ms"], r["rmse"]) for r in rows if r["name"] in front)
        ax.plot(*zip(*pts, strict=True), c="C3", lw=0.8)
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="render time [ms]",
            ylabel="RMSE vs converged",
            title=scene,
        )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller images, fewer repeats")
    parser.add_argument("--size", type=int, default=None, help="image size (128)")
    args = parser.parse_args()
    size = args.size or (64 if args.quick else 128)
    repeats = 2 if args.quick else 3
    confirm = 12 if args.quick else 20
    out = Report("time_vs_error", quick=args.quick)
    out("times are medians of render_ms (draw to finish); compare them only within this run")
    results = part_images(out, size, repeats, confirm)
    part_analytic(out)
    part_filtering(out, size, repeats)
    out.save("time_vs_error.txt")
    if plot(results, out.path("time_vs_error.png")):
        print(f"wrote {out.path('time_vs_error.png')}")
    else:
        print("matplotlib not installed: no plot (pip install lic3d[plot])")
    return 0


if __name__ == "__main__":
    sys.exit(main())
