"""Output sensitivity: the cost must follow what is visible, not the data size (paper sec. 7).

Run: ``python benchmarks/output_sensitivity.py [--quick] [--parts table1,table2,...]``. Each
part prints a table, writes it to ``benchmarks/results/output_sensitivity.txt`` and, when
matplotlib is installed, writes ``benchmarks/results/output_sensitivity_<part>.png``. Ratios
compare measurements of this run only.

Parts
-----
``table1``   LIC evaluations and render time for culling none / ert / full (no empty-space
             skipping, bricks, layers), almost opaque and semi-transparent transfer functions
             (paper table 1: opaque 31x fewer evaluations with ert, semi-transparent 7.5x with
             ert + empty space), for ray casting and slicing (``method="slicing"``, whose
             "full" is its mask pass's importance test: shown on each full row).
``table2``   render time of the same view of the tornado resampled at 32^3 .. 256^3 (512^3 with
             ``--big``), upload excluded (paper table 2: 32^3 -> 256^3 costs 1.24x), ray
             casting and slicing.
``viewport`` time against viewport size 128^2 .. 1024^2 (paper fig. 8b), ray casting and
             slicing.
``steps``    time against lic_steps (paper fig. 8c): linear, constant cost per LIC step.
``cameras``  render time over 120 camera positions on a sphere (Halton), box plot (fig. 8d).
``twostep``  against the two-step pipeline (LIC at every node, then ray cast the LIC volume):
             time and memory at 64^3 .. 256^3 for the same image; where they cross.

A run of some of the parts replaces their sections in ``output_sensitivity.txt`` and keeps the
others' from the earlier run (the header says which). Times are medians of ``repeats`` renders
after a warm-up render (compile, upload) of ``Frame.stats["render_ms"]``; the slicing
renderer's include its proxy geometry, made for every view on the CPU before the first draw
(``_report.frame_ms``), as the ray caster's include its layer pass.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from _report import frame_ms, pyplot, run_parts

import lic3d
from lic3d import Camera, TransferFunction
from lic3d.transfer import piecewise, z_table

# "almost opaque": every sample at least 0.76 opaque, the streaks modulating it a little
OPAQUE = TransferFunction(opacity=[0.95, 0.95], density_opacity=z_table([(-1.0, 0.8), (1.0, 1.0)]))
# "semi-transparent": velocity masking as in the paper's fig. 9c, the faster half of the speed
# range shown at up to 0.3 opacity per noise voxel, the rest clear
SEMI = TransferFunction(opacity=piecewise([(0.0, 0.0), (0.5, 0.0), (1.0, 0.3)]))


def median_ms(renderer, field, repeats, **opts) -> tuple[float, lic3d.Frame]:
    frame = renderer.render(field, **opts)  # warm-up: compile, upload
    times = []
    for _ in range(repeats):
        frame = renderer.render(field, **opts)
        times.append(frame_ms(frame.stats))
    return statistics.median(times), frame


def part_table1(out, args):
    size = 128 if args.quick else 256
    field = lic3d.datasets.tornado((64, 64, 64) if args.quick else (128, 128, 128))
    modes = [
        ("none", "none", "none"),
        ("ert", "ert", "none"),
        ("full (importance only)", "full", "none"),
        ("full + bricks", "full", "bricks"),
        ("full + layers", "full", "layers"),
    ]
    out(f"\n## table1: culling, tornado {field.shape[0]}^3, {size}x{size}")
    out(
        "   slicing: view-aligned slabs, a depth mask pass per slab (no mask for none); its full "
        "is the mask's importance test (no bricks or layers), repeated on each full row"
    )
    results = {}
    with lic3d.Renderer(size=(size, size)) as r:
        for tf_name, tf in (("almost opaque", OPAQUE), ("semi-transparent", SEMI)):
            out(f"   {tf_name} transfer function")
            out(f"   {'':24s} {'ray casting':-^63s} | {'slicing':-^35s} |")
            out(
                f"   {'mode':24s} {'LIC evals':>11s} {'ray samples':>12s} {'ms':>9s} "
                f"{'evals: none/x':>14s} {'time: none/x':>13s} | {'LIC evals':>11s} {'ms':>9s} "
                f"{'time: none/x':>13s} | {'slicing / ray casting':>21s}"
            )
            rows = []
            for name, culling, ess in modes:
                opts = dict(transfer=tf, culling=culling, empty_space=ess)
                counted = r.render(field, counters=True, **opts).stats
                ms, _ = median_ms(r, field, args.repeats, **opts)
                rows.append((name, counted["lic_evaluations"], counted["ray_samples"], ms))
            sliced = {}
            for culling in ("none", "ert", "full"):
                opts = dict(transfer=tf, culling=culling, method="slicing")
                counted = r.render(field, counters=True, **opts).stats
                ms, _ = median_ms(r, field, args.repeats, **opts)
                sliced[culling] = (counted["lic_evaluations"], ms)
            none_evals, none_ms = rows[0][1], rows[0][3]
            visible = rows[2][1] / rows[1][2]
            out(f"   ({visible:.0%} of the samples before termination are visible)")
            for (name, evals, samples, ms), (_, culling, _) in zip(rows, modes, strict=True):
                s_evals, s_ms = sliced[culling]
                out(
                    f"   {name:24s} {evals:11d} {samples:12d} {ms:9.1f} "
                    f"{none_evals / max(evals, 1):13.1f}x {none_ms / ms:12.1f}x | "
                    f"{s_evals:11d} {s_ms:9.1f} {sliced['none'][1] / s_ms:12.1f}x | "
                    f"{s_ms / ms:20.2f}x"
                )
            results[tf_name] = (rows, sliced)
    plt = pyplot()
    if plt:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
        for ax, (tf_name, (rows, sliced)) in zip(axes, results.items(), strict=True):
            names = [row[0] for row in rows] + [f"slicing {c}" for c in sliced]
            evals = [row[1] for row in rows] + [v[0] for v in sliced.values()]
            times = [row[3] for row in rows] + [v[1] for v in sliced.values()]
            colors = ["C0"] * len(rows) + ["C1"] * len(sliced)
            ax.barh(names, evals, color=colors)
            ax.set_xscale("log")
            ax.set_xlabel("LIC evaluations")
            ax.set_title(tf_name)
            for i, (value, ms) in enumerate(zip(evals, times, strict=True)):
                ax.text(value, i, f" {ms:.0f} ms", va="center", fontsize=8)
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_table1.png"), dpi=110)


def part_table2(out, args):
    size = 128 if args.quick else 256
    shapes = [32, 64, 128] if args.quick else [32, 64, 128, 256]
    if args.big:
        shapes.append(512)
    out(f"\n## table2: data size, same view of the tornado, {size}x{size}, upload excluded")
    out(f"   {'':20s} {'ray casting':-^29s} | {'slicing':-^29s} |")
    out(
        f"   {'nodes':>7s} {'texture MiB':>12s} {'ms':>9s} {'x 32^3':>8s} {'LIC evals':>10s} | "
        f"{'ms':>9s} {'x 32^3':>8s} {'LIC evals':>10s} | {'slicing / ray casting':>21s}"
    )
    rows = []
    with lic3d.Renderer(size=(size, size)) as r:
        for n in shapes:
            field = lic3d.datasets.tornado((n, n, n))
            ms, _ = median_ms(r, field, args.repeats)
            evals = r.render(field, counters=True).stats["lic_evaluations"]
            s_ms, _ = median_ms(r, field, args.repeats, method="slicing")
            s_evals = r.render(field, counters=True, method="slicing").stats["lic_evaluations"]
            rows.append((n, n**3 * 8 / 2**20, ms, evals, s_ms, s_evals))
            del field
    base, s_base = rows[0][2], rows[0][4]
    for n, mib, ms, evals, s_ms, s_evals in rows:
        out(
            f"   {n:5d}^3 {mib:12.1f} {ms:9.1f} {ms / base:8.2f} {evals:10d} | "
            f"{s_ms:9.1f} {s_ms / s_base:8.2f} {s_evals:10d} | {s_ms / ms:20.2f}x"
        )
    big = [row for row in rows if row[0] == 256]
    if big:
        out(
            f"   32^3 -> 256^3: ray casting {big[0][2] / base:.2f}x, slicing "
            f"{big[0][4] / s_base:.2f}x (paper 1.24x, target <= 1.15x)"
        )
    plt = pyplot()
    if plt:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        labels = [f"{r[0]}^3" for r in rows]
        ax.plot(labels, [r[2] for r in rows], "o-", label="ray casting")
        ax.plot(labels, [r[4] for r in rows], "s-", label="slicing")
        ax.set(
            ylabel="render time [ms]",
            xlabel="field size",
            ylim=(0, None),
            title="render time vs data size",
        )
        ax.legend()
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_table2.png"), dpi=110)


def part_viewport(out, args):
    sizes = [128, 256, 512] if args.quick else [128, 256, 512, 1024]
    field = lic3d.datasets.tornado((96, 96, 96))
    out("\n## viewport: time against viewport size (tornado 96^3, default settings)")
    out(f"   {'':10s} {'ray casting':-^34s} | {'slicing':-^34s} |")
    out(
        f"   {'pixels':>10s} {'ms':>9s} {'ms / Mpixel':>12s} {'x previous':>11s} | "
        f"{'ms':>9s} {'ms / Mpixel':>12s} {'x previous':>11s} | {'slicing / ray casting':>21s}"
    )
    rows = []
    for s in sizes:
        with lic3d.Renderer(size=(s, s)) as r:
            ms, _ = median_ms(r, field, args.repeats)
            s_ms, _ = median_ms(r, field, args.repeats, method="slicing")
        rows.append((s, ms, s_ms))
    for i, (s, ms, s_ms) in enumerate(rows):
        prev = f"{ms / rows[i - 1][1]:11.2f}" if i else f"{'':11s}"
        s_prev = f"{s_ms / rows[i - 1][2]:11.2f}" if i else f"{'':11s}"
        mpix = s * s / 1e6
        out(
            f"   {s:4d}x{s:<5d} {ms:9.1f} {ms / mpix:12.1f} {prev} | {s_ms:9.1f} "
            f"{s_ms / mpix:12.1f} {s_prev} | {s_ms / ms:20.2f}x"
        )
    out("   (4x the pixels; the paper measured 2.3x from 512^2 to 1024^2)")
    plt = pyplot()
    if plt:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.loglog([s * s for s, _, _ in rows], [ms for _, ms, _ in rows], "o-", label="ray casting")
        ax.loglog([s * s for s, _, _ in rows], [ms for _, _, ms in rows], "s-", label="slicing")
        ax.set(xlabel="pixels", ylabel="render time [ms]", title="time vs viewport")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_viewport.png"), dpi=110)


def part_steps(out, args):
    size = 128 if args.quick else 256
    field = lic3d.datasets.tornado((96, 96, 96))
    steps = [5, 10, 20, 30, 45, 60]
    out(f"\n## steps: time against lic_steps (tornado 96^3, {size}x{size}, lic_step fixed)")
    rows = []
    with lic3d.Renderer(size=(size, size)) as r:
        for n in steps:
            ms, _ = median_ms(r, field, args.repeats, lic_steps=n)
            total = r.render(field, lic_steps=n, counters=True).stats["lic_steps"]
            rows.append((n, ms, total))
    x = np.array([row[2] for row in rows], dtype=float)
    y = np.array([row[1] for row in rows])
    slope, offset = np.polyfit(x, y, 1)
    fit = slope * x + offset
    r2 = 1 - np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2)
    out(f"   {'lic_steps':>9s} {'LIC steps':>11s} {'ms':>9s} {'ns / step':>10s}")
    for n, ms, total in rows:
        out(f"   {n:9d} {total:11d} {ms:9.1f} {ms * 1e6 / total:10.2f}")
    out(f"   linear fit: {slope * 1e6:.2f} ns per LIC step + {offset:.1f} ms, R^2 = {r2:.4f}")
    plt = pyplot()
    if plt:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot(steps, y, "o", label="measured")
        ax.plot(steps, fit, "-", label=f"linear fit, R²={r2:.3f}")
        ax.set(xlabel="lic_steps (per direction)", ylabel="render time [ms]", ylim=(0, None))
        ax.legend()
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_steps.png"), dpi=110)


def part_cameras(out, args):
    size = 128 if args.quick else 256
    n = 30 if args.quick else 120
    field = lic3d.datasets.tornado((96, 96, 96))
    out(f"\n## cameras: {n} camera positions on a sphere (Halton), {size}x{size}")
    times = []
    with lic3d.Renderer(size=(size, size)) as r:
        r.render(field)
        for direction in Camera.sphere_positions(n):
            az, el = Camera.orbit_angles(direction)
            frame = r.render(field, camera=Camera.orbit(field, azimuth=az, elevation=el))
            times.append(frame.stats["render_ms"])
    q = np.percentile(times, [0, 25, 50, 75, 100])
    out(
        f"   min {q[0]:.1f} | lower quartile {q[1]:.1f} | median {q[2]:.1f} | upper quartile "
        f"{q[3]:.1f} | max {q[4]:.1f} ms; max / min = {q[4] / q[0]:.2f}"
    )
    plt = pyplot()
    if plt:
        fig, ax = plt.subplots(figsize=(3.5, 4))
        ax.boxplot(times, whis=(0, 100))
        ax.set(ylabel="render time [ms]", xticks=[], title=f"{n} cameras")
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_cameras.png"), dpi=110)


def part_twostep(out, args):
    size = 128 if args.quick else 256
    shapes = [32, 64, 96] if args.quick else [64, 128, 192, 256]
    out(f"\n## twostep: LIC at every node then ray cast, vs on the fly ({size}x{size})")
    out("   noise_scale = 2 grid cells, so the LIC volume resolves the noise in both pipelines")
    out(
        f"   {'nodes':>7s} | {'on the fly ms':>13s} {'MiB':>6s} | {'LIC volume ms':>13s} "
        f"{'ray cast ms':>11s} {'total ms':>9s} {'MiB':>6s} | {'two-step / on the fly':>21s} "
        f"{'RMSE':>8s}"
    )
    rows = []
    with lic3d.Renderer(size=(size, size)) as r:
        for n in shapes:
            field = lic3d.datasets.tornado((n, n, n))
            opts = dict(noise_scale=2.0 / (n - 1))
            fly_ms, fly = median_ms(r, field, args.repeats, **opts)
            start = time.perf_counter()
            volume = r.lic_volume(field, **opts)
            volume_ms = (time.perf_counter() - start) * 1e3
            cast_ms, two = median_ms(r, field, args.repeats, lic_volume=volume, **opts)
            field_mib = n**3 * 8 / 2**20  # rgba16f field texture
            noise_mib = 64**3 * 4 / 2**20
            volume_mib = n**3 * 4 / 2**20
            total = volume_ms + cast_ms
            rmse = lic3d.metrics.rmse(fly, two)
            rows.append((n, fly_ms, total))
            out(
                f"   {n:5d}^3 | {fly_ms:13.1f} {field_mib + noise_mib:6.1f} | {volume_ms:13.1f} "
                f"{cast_ms:11.1f} {total:9.1f} {field_mib + noise_mib + volume_mib:6.1f} | "
                f"{total / fly_ms:20.1f}x {rmse:8.4f}"
            )
    faster = [n for n, fly_ms, total in rows if total < fly_ms]
    if faster:
        out(f"   the two-step pipeline wins up to {max(faster)}^3 nodes for one frame")
    else:
        out(
            "   on-the-fly LIC wins at every size measured (crossover below "
            f"{shapes[0]}^3 for one frame); the two-step pipeline pays off only when the LIC "
            "volume is reused over many frames of a static field and noise"
        )
    ratio = [total / fly for _, fly, total in rows]
    out(
        "   frames needed to amortise the LIC volume: "
        + ", ".join(
            f"{n}^3: {volume:.0f}"
            for (n, _, _), volume in zip(rows, [max(0.0, x - 1) for x in ratio], strict=True)
        )
    )
    plt = pyplot()
    if plt:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot([f"{n}^3" for n, _, _ in rows], [f for _, f, _ in rows], "o-", label="on the fly")
        ax.plot([f"{n}^3" for n, _, _ in rows], [t for _, _, t in rows], "s-", label="two-step")
        ax.set(yscale="log", ylabel="time for one frame [ms]", xlabel="field size")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out.path("output_sensitivity_twostep.png"), dpi=110)


PARTS = {
    "table1": part_table1,
    "table2": part_table2,
    "viewport": part_viewport,
    "steps": part_steps,
    "cameras": part_cameras,
    "twostep": part_twostep,
}


def _big(parser) -> None:
    parser.add_argument("--big", action="store_true", help="table2 also at 512^3 (~2 GB RAM)")


def main() -> int:
    return run_parts("output_sensitivity", PARTS, __doc__, repeats=(2, 3), extra=_big)


if __name__ == "__main__":
    sys.exit(main())
