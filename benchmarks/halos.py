"""Halos: how well streaks in front separate from those behind, with and without limb darkening.

Run: ``python benchmarks/halos.py [--quick]``. Writes ``benchmarks/results/halos.txt``
(``--quick``: 96^2, written to ``benchmarks/results/quick/``). Profiles run from ``-reach`` to
``reach`` pixels, ``reach = max(4, size / 48)``.

The scene of ``tests/test_halos.py``: two thin slabs of flow seen from above, the one in front
along x, the one behind along y, sparse noise (separate streaks). The front slab rendered
alone gives the front streaks' mask (alpha > 0.5), the back slab alone where something lies
behind. For each ``TransferFunction(halo=, halo_width=)``: the luminance profile across the
front streaks' edges where they cross a streak behind (:func:`lic3d.metrics.edge_profile`,
signed pixel distance, negative outside), the dip at the edge
(:func:`lic3d.metrics.edge_separation`: 0 none, 1 a black outline), the mean luminance of the
covered pixels (halos darken the image) and the render time as a ratio to no halo (the halo
is a table change: it costs nothing by itself; opaque bands can end rays sooner).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from _report import ROOT, Report

import lic3d
from lic3d import TransferFunction
from lic3d.metrics import LUMA, edge_profile, edge_separation

sys.path.insert(0, str(ROOT / "tests"))
from test_halos import bundle_masks, bundle_options, bundles

SETTINGS = ((0.0, 0.3), (0.25, 0.3), (0.5, 0.3), (0.75, 0.3), (1.0, 0.3), (0.5, 0.15), (0.5, 0.6))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="96^2")
    args = parser.parse_args()
    size = 96 if args.quick else 384
    out = Report("halos", f"two crossed slabs, sparse noise, {size}^2", quick=args.quick)
    opts = bundle_options()
    with lic3d.Renderer(size=size) as r:
        front, behind = bundle_masks(r)
        field = bundles()
        rows = []
        for halo, width in SETTINGS:
            tf = TransferFunction(opacity=[0.0, 1.0], halo=halo, halo_width=width)
            r.render(field, transfer=tf, **opts)  # upload the tables
            frames = [r.render(field, transfer=tf, **opts) for _ in range(3)]
            ms = min(f.stats["render_ms"] for f in frames)
            rows.append((halo, width, frames[0], ms))
    out(f"front edges crossing streaks behind: {np.count_nonzero(front & behind):,d} px")
    reach = max(4, size // 48)
    out(f"{'halo':>5s} {'width':>6s} {'dip':>6s} {'mean L':>7s} {'x time':>7s}  profile by pixel")
    base_ms = rows[0][3]
    covered = behind | front
    for halo, width, frame, ms in rows:
        lum = frame.pixels[..., :3] @ LUMA
        prof = edge_profile(frame, front, behind, reach=reach)
        text = " ".join("  -  " if np.isnan(v) else f"{v:.3f}" for v in prof)
        out(
            f"{halo:5.2f} {width:6.2f} {edge_separation(frame, front, behind, reach=reach):6.3f} "
            f"{lum[covered].mean():7.3f} {ms / base_ms:7.2f}  {text}"
        )
    path = out.save("halos.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
