"""Noise generation, feature volumes, and what noise storage, lighting and importance volumes
cost at render time.

Run: ``python benchmarks/noise_and_features.py [--quick]``. Writes
``benchmarks/results/noise_and_features.txt``. Render costs are ratios against the default
scene measured in the same run, alternating the variants so that machine load hits all alike.

1. Template generation: ``noise.dense`` and ``noise.sparse`` at 64^3 and 128^3, the spectral
   gradient and the RGBA8 encoding of (grad N, N), and what the in-memory and on-disk caches
   save (a notebook re-render, a new process).
2. Feature volumes on the tornado: ``features.magnitude``, ``q_criterion``, ``lambda2``: time and
   peak traced memory (the chunked computation keeps it to a few hundred MB at 256^3); and what
   re-rendering with an unchanged importance array costs (its content hash) against the first
   render's checks and scaling.
3. Render time of the tornado at the default settings against: 8- and 16-bit noise,
   ``lighting="gradient"`` (a 4-channel noise texture integrated in the same loop),
   an importance volume holding the speed (the same image, with one more trilinear fetch per ray
   sample from a texture of its own).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import tracemalloc

import numpy as np
from _report import Report

import lic3d
from lic3d import TransferFunction, noise


def timed(fn, repeats: int = 1) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def _template_row(out: Report, kind: str, size: int) -> noise.NoiseTemplate:
    make = getattr(noise, kind)
    with tempfile.TemporaryDirectory() as folder:

        def call() -> noise.NoiseTemplate:
            return make(size, rng=1, cache_dir=folder)

        noise._MEMORY.clear()
        gen_s, tpl = timed(call)
        mem_s, _ = timed(call, 5)
        noise._MEMORY.clear()  # a new process: only the disk cache remains
        disk_s, _ = timed(call)
    name = f"{kind} {size}^3" + (f" ({tpl.params['points']} points)" if kind == "sparse" else "")
    out(f"{name:<34}{gen_s:>10.3f}{gen_s / mem_s:>11.0f}x{gen_s / disk_s:>11.1f}x")
    return tpl


def generation(out: Report, sizes: list[int]) -> None:
    out("1. noise templates (seconds; cache hits as speed-up over generating)")
    out(f"{'template':<34}{'generate':>10}{'memory hit':>12}{'disk hit':>12}")
    noise.sparse(8, points=2, rng=np.random.default_rng(0))  # import scipy.stats untimed
    for size in sizes:
        _template_row(out, "dense", size)
        tpl = _template_row(out, "sparse", size)
        grad_s, _ = timed(noise.NoiseTemplate(tpl.data).gradient)
        enc_s, _ = timed(lambda t=tpl: t.texture_data("unorm8", gradient=True), 3)
        out(f"{f'gradient {size}^3 (3 FFTs)':<34}{grad_s:>10.3f}")
        out(f"{f'(grad N, N) -> RGBA8 {size}^3':<34}{enc_s:>10.3f}")
    out()


def feature_volumes(out: Report, shape: int) -> None:
    field = lic3d.datasets.tornado((shape,) * 3)
    out(f"2. feature volumes, tornado {shape}^3 (output alone: {4 * shape**3 / 2**20:.0f} MiB)")
    out(f"{'feature':<14}{'seconds':>10}{'peak MiB':>10}")
    for name in ("magnitude", "q_criterion", "lambda2"):
        fn = getattr(lic3d.features, name)
        tracemalloc.start()
        seconds, _ = timed(lambda fn=fn: fn(field))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out(f"{name:<14}{seconds:>10.2f}{peak / 2**20:>10.0f}")
    values = np.random.default_rng(0).random(field.shape, dtype=np.float32)
    resolve = lic3d.importance.resolve_importance
    lic3d.importance._ARRAYS.clear()
    first, _ = timed(lambda: resolve(field, values))
    again, _ = timed(lambda: resolve(field, values.copy()), 3)
    out(
        f"importance array {shape}^3: first resolve (check, scale, hash) {first:.2f} s, the "
        f"same content again (hash only) {again:.2f} s: {first / again:.1f}x"
    )
    out()


def render_costs(out: Report, shape: int, size: int, repeats: int) -> None:
    field = lic3d.datasets.tornado((shape,) * 3)
    speed = np.linalg.norm(field.data.astype(np.float64), axis=-1)
    same_range = TransferFunction(value_range=(0.0, float(speed.max())))
    variants = {
        "default (float32 noise, speed importance)": {},
        "noise_format='float16'": {"noise_format": "float16"},
        "noise_format='unorm8'": {"noise_format": "unorm8"},
        "lighting='gradient'": {"lighting": "gradient"},
        "lighting='gradient', unorm8 noise": {"lighting": "gradient", "noise_format": "unorm8"},
        "importance = speed array (same image)": {"importance": speed, "transfer": same_range},
    }
    out(f"3. render time, tornado {shape}^3 at {size}^2, default camera and transfer function")
    out(f"{'variant':<44}{'time / default':>15}{'LIC evaluations':>17}")
    with lic3d.Renderer(size=size) as r:
        counts = {}
        for name, opts in variants.items():  # warm up: compile, upload; count work
            r.render(field, **opts)
            counts[name] = r.render(field, counters=True, **opts).stats["lic_evaluations"]
        times: dict[str, list[float]] = {name: [] for name in variants}
        for _ in range(repeats):
            for name, opts in variants.items():
                times[name].append(r.render(field, **opts).stats["render_ms"])
        base = statistics.median(times["default (float32 noise, speed importance)"])
        for name in variants:
            ratio = statistics.median(times[name]) / base
            out(f"{name:<44}{ratio:>14.2f}x{counts[name]:>17}")
        out(f"(default: {base:.0f} ms per frame on this machine)")
    out()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller templates and scenes")
    args = parser.parse_args()
    out = Report("noise_and_features", quick=args.quick)
    out()
    generation(out, [32, 64] if args.quick else [64, 128])
    feature_volumes(out, 64 if args.quick else 256)
    render_costs(out, 64 if args.quick else 128, 64 if args.quick else 256, 1 if args.quick else 5)
    print(f"written {out.save('noise_and_features.txt')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
