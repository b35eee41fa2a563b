"""The slicing renderer (``method="slicing"``, paper sec. 6.2): early-z culling on llvmpipe.

Run: ``python benchmarks/slicing.py [--quick] [--parts earlyz,llvmpipe,...]``. Each part prints
a table; the run is saved to ``benchmarks/results/slicing.txt``
(``benchmarks/results/quick/`` with ``--quick``), keeping the sections of the parts not run.
Ratios compare measurements of one run only (median of a few renders after a warm-up that
compiles and uploads, in rounds over the configurations; counters from one more render with
``counters=True``).

Parts
-----
``earlyz``    the same scene (tornado, the opaque and the semi-transparent transfer functions of
              ``output_sensitivity.py``) with slicing ``culling="none"`` (no mask pass), ``"ert"``
              and ``"full"`` (the mask's importance test), and the ray caster's ``"full"`` (with
              its default empty-space skipping, bricks): time, LIC evaluations, culled mask
              fragments.
``llvmpipe``  does a fragment that fails the early depth test skip the shader's work here?
              A scene whose pixels map one to one onto nodes of an importance array (an
              orthographic view straight down z, ``2 W + 1`` nodes across a ``W``-pixel-wide
              view, so pixel ``i`` samples node ``2 i + 1`` exactly), constant along z, and a
              transfer function with opacity 0 below t = 0.5 and a faint 0.02 above (no early
              termination): the array's 0/1 pattern decides exactly which pixels the mask culls
              on every slab. (i) everything culled (``culling="full"``, the colour pass never
              runs: the cost of the mask passes alone) against nothing culled with ``"none"``
              (no mask) and ``"full"`` (mask plus everything drawn: the mask's overhead); (ii) the
              same with ``TransferFunction(opacity=[0, 0])`` on the tornado; (iii) the
              granularity: half the pixels culled as checkerboards of 1 .. 32 pixel squares (the
              same count), and the share of the ideal saving each realises.
``formats``   target_format rgba16f and rgba8 against rgba32f: time, mean |difference| of the
              composited pixels (0..1 scale), LIC evaluations (early termination reads the
              target's alpha).
``proxy``     the proxy geometry's cost (``stats["prepare_ms"]["slabs"]``: slab schedule and
              polygons, NumPy) against the render, for 100 .. 2000 slabs; and what share of the
              viewport the proxy polygons cover per slab (from the counters: mask fragments per
              slab over the pixels; 100% for fullscreen quads).

Findings (llvmpipe, LLVM 15, 256 bits, 2 shared cores, 2026-12-17; benchmarks/results/slicing.txt)
------------------------------------------------------------------------------------------------
- Early-z works on llvmpipe: a fragment the mask pass culls does not run the colour pass.
  With every pixel culled the render costs the mask passes alone, some 5% of the unmasked
  render (52 ms against 1145 ms, 128^2, 129 slabs), and the counters agree (0 LIC
  evaluations).
- It works per block, not per pixel: llvmpipe shades 4x4-pixel blocks in SIMD lanes, and a
  block with one drawn pixel costs about as much as a fully drawn one. Half the pixels culled
  as a 1-pixel checkerboard, 2x2 squares, 1-pixel columns or rows saved 4-6% of the ideal;
  4x4 squares and larger 94-99%. Culling that is coherent in the image (early termination
  behind opaque regions, transparent regions of the importance) pays; a speckled importance
  does not.
- The mask passes are not free: where they cull nothing they cost one more draw per slab
  (+13%), and the importance test of ``culling="full"`` makes the mask dearer than
  ``"ert"``'s. The mask still runs over every slab's polygon behind the terminated pixels
  (one texel fetch each), so with the almost opaque transfer function slicing trails the ray
  caster's 34 ms by about 6x; with the semi-transparent one, where most samples are drawn, by
  1.3x.
- The 16-bit target matches rgba32f closely (mean |difference| 5e-5 opaque, 2e-4
  semi-transparent, of the 0..1 range); the 8-bit one is coarser (5e-4 and 4e-3 mean, up to
  0.7 in single nearly transparent pixels of the semi-transparent scene); the format's time
  is within the noise. Early termination reads the target's alpha, so the formats evaluate
  slightly different numbers of LICs (16-bit: 1.8% more in the semi-transparent scene).
- The proxy geometry (schedule and polygons, NumPy) costs 14-34 us per slab, 2-4% of the
  render for 94 .. 1878 slabs; the polygons cover 17% of the viewport per slab. The times of
  ``earlyz`` and ``formats`` include it (``_report.frame_ms``: it is made for every view, as
  the ray caster's layer pass is), those of ``llvmpipe`` (the shader's work) do not.
"""

from __future__ import annotations

import statistics
import sys

import numpy as np
from _report import frame_ms, run_parts

import lic3d
from lic3d import Camera, TransferFunction
from lic3d.transfer import piecewise, z_table

# the transfer functions of output_sensitivity.py's table 1
OPAQUE = TransferFunction(opacity=[0.95, 0.95], density_opacity=z_table([(-1.0, 0.8), (1.0, 1.0)]))
SEMI = TransferFunction(opacity=piecewise([(0.0, 0.0), (0.5, 0.0), (1.0, 0.3)]))
CLEAR = TransferFunction(opacity=[0.0, 0.0])
# the pattern scene's: a node of importance 1 is drawn (faintly: no early termination), 0 culled
STEP = TransferFunction(
    opacity=piecewise([(0.0, 0.0), (0.49, 0.0), (0.51, 0.02), (1.0, 0.02)]), value_range=(0.0, 1.0)
)


def measure(renderer, configs, repeats, *, proxy: bool = True) -> list[dict]:
    """Each ``(field, options)`` of ``configs`` rendered once with counters and once to warm up
    (compile, upload), then timed ``repeats`` times in rounds over all of them (so that the
    load of the shared cores falls on every configuration alike): its median ms, last frame
    and counters. The ms are ``render_ms`` plus, with ``proxy``, the slicing renderer's proxy
    geometry (``_report.frame_ms``)."""
    results = []
    for field, opts in configs:
        counted = renderer.render(field, counters=True, **opts).stats
        renderer.render(field, **opts)
        results.append(
            {
                "times": [],
                "evals": counted["lic_evaluations"],
                "samples": counted["ray_samples"],
                "culled": counted.get("culled_fragments", 0),
                "slabs": counted.get("slabs"),
                "passes": counted.get("passes"),
            }
        )
    for _ in range(repeats):
        for (field, opts), result in zip(configs, results, strict=True):
            frame = renderer.render(field, **opts)
            ms = frame_ms(frame.stats) if proxy else frame.stats["render_ms"]
            result["times"].append(ms)
            result["frame"] = frame
            result["proxy_ms"] = frame.stats["prepare_ms"].get("slabs")
    for result in results:
        result["ms"] = statistics.median(result["times"])
    return results


def proxy_kind(renderer, field, size) -> str:
    """What the proxy polygons cover per slab, from the counters of a render with
    ``culling="ert"`` and no slices: every mask fragment is either culled or counted as a
    ray sample, so their sum over the slabs' pixels is the polygons' share of the viewport."""
    stats = renderer.render(
        field, method="slicing", culling="ert", transfer=CLEAR, counters=True
    ).stats
    share = (stats["culled_fragments"] + stats["ray_samples"]) / (stats["passes"] * size * size)
    kind = "fullscreen quads: the TEMPORARY stub lic3d.slabs" if share > 0.999 else "convex hulls"
    return f"proxy polygons cover {share:.1%} of the viewport per slab ({kind})"


def part_earlyz(out, args):
    size = 128 if args.quick else 256
    field = lic3d.datasets.tornado((64, 64, 64) if args.quick else (128, 128, 128))
    out(f"\n## earlyz: slicing culling none / ert / full, tornado {field.shape[0]}^3, {size}^2")
    rows = [
        ("slicing none (no mask)", dict(method="slicing", culling="none")),
        ("slicing ert", dict(method="slicing", culling="ert")),
        ("slicing full", dict(method="slicing", culling="full")),
        ("ray casting full+bricks", dict(method="raycast", culling="full")),
    ]
    with lic3d.Renderer(size=(size, size)) as r:
        out(f"   {proxy_kind(r, field, size)}")
        for tf_name, tf in (("almost opaque", OPAQUE), ("semi-transparent", SEMI)):
            out(f"   {tf_name} transfer function")
            out(
                f"   {'mode':24s} {'slabs':>6s} {'LIC evals':>10s} {'ray samples':>12s} "
                f"{'culled frags':>13s} {'ms':>9s} {'evals: none/x':>14s} {'time: none/x':>13s}"
            )
            configs = [(field, dict(transfer=tf, **o)) for _, o in rows]
            measured = list(
                zip([name for name, _ in rows], measure(r, configs, args.repeats), strict=True)
            )
            none = measured[0][1]
            for name, m in measured:
                slabs = f"{m['slabs']:6d}" if m["slabs"] is not None else f"{'-':>6s}"
                out(
                    f"   {name:24s} {slabs} {m['evals']:10d} {m['samples']:12d} "
                    f"{m['culled']:13d} {m['ms']:9.1f} {none['evals'] / max(m['evals'], 1):13.1f}x "
                    f"{none['ms'] / m['ms']:12.1f}x"
                )
            full, cast = measured[2][1], measured[3][1]
            out(f"   slicing full / ray casting full+bricks: time {full['ms'] / cast['ms']:.2f}x")


def pattern_scene(width: int, depth_nodes: int):
    """A field of ``(depth_nodes, 2 width + 1, 2 width + 1)`` nodes (spacing 1) seen straight down
    z by an orthographic camera that maps pixel ``(i, j)``'s centre onto node ``(2 i + 1, 2 j +
    1)``, and a function turning a ``(width, width)`` boolean pixel pattern (row 0 at the top,
    True: drawn) into the importance array that culls exactly the False pixels."""
    n = 2 * width + 1
    rng = np.random.default_rng(7)
    data = np.empty((depth_nodes, n, n, 3), np.float32)
    data[...] = (1.0, 0.4, 0.2)  # a uniform flow: every LIC step costs the same
    data += 0.05 * rng.standard_normal(data.shape).astype(np.float32)
    field = lic3d.VectorField(data)
    centre = np.array([width, width, (depth_nodes - 1) / 2.0])
    camera = Camera(
        position=centre + (0.0, 0.0, 4.0 * width),
        focal_point=centre,
        view_up=(0.0, 1.0, 0.0),
        projection="orthographic",
        parallel_scale=float(width),
    )
    pixel = np.maximum(np.arange(n) - 1, 0) // 2  # node 2 i + 1 -> pixel i

    def importance(pattern: np.ndarray) -> np.ndarray:
        rows = pattern[::-1]  # GL rows run up, the image's down; y runs up with the rows
        plane = rows[pixel[:, None], pixel[None, :]].astype(np.float32)
        return np.ascontiguousarray(np.broadcast_to(plane, (depth_nodes, n, n)))

    return field, camera, importance


def part_llvmpipe(out, args):
    width = 64 if args.quick else 128
    depth = 17 if args.quick else 33
    field, camera, importance = pattern_scene(width, depth)
    # fixed noise: one slab per ray_step (the adaptive schedule would stretch the steps of this
    # coarse view to MIN_RAY_SAMPLES slabs), every drawn fragment the same LIC work
    common = dict(
        method="slicing",
        camera=camera,
        transfer=STEP,
        ray_step=0.25,
        noise_mode="fixed",
        jitter=False,
    )
    out(
        f"\n## llvmpipe: does a fragment failing the early depth test skip its work? "
        f"({width}^2 pixels, field {field.shape[2]}x{field.shape[1]}x{field.shape[0]} nodes, "
        "pixel i on node 2i+1)"
    )
    yy, xx = np.mgrid[0:width, 0:width]
    blocks = [b for b in (1, 2, 4, 8, 16, 32) if 2 * b <= width]
    scenes = [
        ("(i) all drawn, culling none", "none", np.ones((width, width), bool)),
        ("    all drawn, culling full (mask)", "full", np.ones((width, width), bool)),
        ("    all culled by the mask", "full", np.zeros((width, width), bool)),
        *[
            (f"(iii) checkerboard {b:2d}x{b:<2d} px culled", "full", (xx // b + yy // b) % 2 == 0)
            for b in blocks
        ],
        ("      columns 1 px culled", "full", xx % 2 == 0),
        ("      rows 1 px culled", "full", yy % 2 == 0),
    ]
    configs = [
        (field, dict(culling=culling, importance=importance(pattern), **common))
        for _, culling, pattern in scenes
    ]
    tornado = lic3d.datasets.tornado((64, 64, 64))
    clear = [
        (tornado, dict(method="slicing", culling=culling, transfer=CLEAR))
        for culling in ("none", "full")
    ]
    with lic3d.Renderer(size=(width, width)) as r:
        measured = measure(r, configs + clear, args.repeats, proxy=False)
        kind = proxy_kind(r, field, width)
    base, full, culled = measured[:3]
    full_ms, mask_ms = full["ms"], culled["ms"]
    out(f"   {base['slabs']} slabs; {kind}")
    out(
        f"   {'scene':34s} {'culled px':>9s} {'LIC evals':>10s} {'culled frags':>13s} "
        f"{'ms':>9s} {'x none':>7s} {'saving / ideal':>15s}"
    )
    realised = {}
    for (name, _, pattern), m in zip(scenes, measured, strict=False):
        share = 1.0 - pattern.mean()
        saving = ""
        if 0.0 < share < 1.0:  # the ideal: drawn work in proportion to the pixels drawn
            ideal = full_ms - share * (full_ms - mask_ms)
            realised[name] = (full_ms - m["ms"]) / max(full_ms - ideal, 1e-9)
            saving = f"{realised[name]:14.0%}"
        out(
            f"   {name:34s} {share:9.0%} {m['evals']:10d} {m['culled']:13d} "
            f"{m['ms']:9.1f} {m['ms'] / base['ms']:6.2f}x {saving}"
        )
    out(
        "   saving / ideal: (ms all drawn - ms) / (share culled x (ms all drawn - ms all "
        "culled)), both with the mask; 100%: a culled fragment costs only its mask"
    )
    check = [m["evals"] / max(full["evals"], 1) for m in measured[3 : 3 + len(blocks)]]
    out(
        "   LIC evaluations of the checkerboards / all drawn: "
        + ", ".join(f"{c:.3f}" for c in check)
        + " (0.5: the mask culls exactly the chosen pixels)"
    )
    clear_none, clear_full = measured[-2:]
    out(
        f"   (ii) tornado 64^3, opacity [0, 0]: culling none {clear_none['ms']:.1f} ms "
        f"({clear_none['evals']} LIC evals), full {clear_full['ms']:.1f} ms "
        f"({clear_full['evals']} LIC evals, {clear_full['culled']} culled fragments): "
        f"{clear_none['ms'] / clear_full['ms']:.1f}x"
    )
    names = [name for name, _, _ in scenes]
    fine, fine2 = realised[names[3]], realised[names[4]]
    coarse = [(b, realised[names[3 + i]]) for i, b in enumerate(blocks) if b >= 4]
    out("   conclusion:")
    out(
        f"   - a fragment culled by the mask skips the colour pass's work: all culled "
        f"{mask_ms:.1f} ms against {full_ms:.1f} ms all drawn ({full_ms / mask_ms:.0f}x less; "
        f"the masked render then costs the mask passes alone, "
        f"{mask_ms / base['ms']:.1%} of the unmasked render); where it culls nothing the mask "
        f"costs {full_ms / base['ms'] - 1:+.0%}"
    )
    columns, rows_1px = realised[names[-2]], realised[names[-1]]
    out(
        f"   - but only whole blocks: a 1-pixel checkerboard realises {fine:.0%} and 2x2 "
        f"squares {fine2:.0%} of the ideal saving, squares of "
        + ", ".join(f"{b}: {x:.0%}" for b, x in coarse)
        + f", 1-pixel columns {columns:.0%}, rows {rows_1px:.0%}; llvmpipe runs the shader "
        "over 4x4-pixel blocks in SIMD lanes, and a block costs about the same while any of "
        "its pixels is drawn (single timings vary by some 30% on these shared cores)"
    )


def part_formats(out, args):
    size = 128 if args.quick else 256
    field = lic3d.datasets.tornado((64, 64, 64) if args.quick else (128, 128, 128))
    out(f"\n## formats: the blending target, slicing culling full, tornado {field.shape[0]}^3")
    with lic3d.Renderer(size=(size, size)) as r:
        for tf_name, tf in (("almost opaque", OPAQUE), ("semi-transparent", SEMI)):
            out(f"   {tf_name} transfer function")
            out(
                f"   {'target':8s} {'ms':>9s} {'x rgba32f':>10s} {'LIC evals':>10s} "
                f"{'mean |diff|':>12s} {'max |diff|':>11s}"
            )
            formats = ("rgba32f", "rgba16f", "rgba8")
            configs = [
                (field, dict(method="slicing", transfer=tf, target_format=f)) for f in formats
            ]
            results = dict(zip(formats, measure(r, configs, args.repeats), strict=True))
            ref = results["rgba32f"]
            for fmt, m in results.items():
                diff = np.abs(m["frame"].pixels - ref["frame"].pixels)
                out(
                    f"   {fmt:8s} {m['ms']:9.1f} {m['ms'] / ref['ms']:10.2f} {m['evals']:10d} "
                    f"{diff.mean():12.2e} {diff.max():11.2e}"
                )


def part_proxy(out, args):
    size = 128 if args.quick else 256
    field = lic3d.datasets.tornado((64, 64, 64))
    out(
        f"\n## proxy: proxy geometry (slab schedule + polygons) against the render, {size}^2, "
        "noise_mode='fixed' (one slab per ray_step of depth)"
    )
    out(
        f"   {'ray_step':>9s} {'slabs':>6s} {'proxy ms':>9s} {'us / slab':>10s} {'render ms':>10s} "
        f"{'proxy / render':>15s}"
    )
    diagonal = float(np.linalg.norm(field.extent))
    counts = [100, 500, 1000] if args.quick else [100, 250, 500, 1000, 2000]
    with lic3d.Renderer(size=(size, size)) as r:
        for n in counts:
            step = diagonal / n
            opts = dict(method="slicing", transfer=OPAQUE, ray_step=step, noise_mode="fixed")
            r.render(field, **opts)
            proxies, renders = [], []
            for _ in range(max(args.repeats, 3)):
                stats = r.render(field, **opts).stats
                proxies.append(stats["prepare_ms"]["slabs"])
                renders.append(stats["render_ms"])
            proxy, render = statistics.median(proxies), statistics.median(renders)
            out(
                f"   {step:9.4f} {stats['slabs']:6d} {proxy:9.2f} "
                f"{proxy * 1e3 / stats['slabs']:10.1f} {render:10.1f} {proxy / render:14.1%}"
            )
        out(f"   {proxy_kind(r, field, size)}")


PARTS = {
    "earlyz": part_earlyz,
    "llvmpipe": part_llvmpipe,
    "formats": part_formats,
    "proxy": part_proxy,
}


def main() -> int:
    return run_parts("slicing", PARTS, __doc__, repeats=(3, 5))


if __name__ == "__main__":
    sys.exit(main())
