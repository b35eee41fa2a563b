"""The notebook viewer's latency: slider change to the first (coarse) image and to the full one.

Run: ``python benchmarks/viewer.py [--quick]``. Writes ``benchmarks/results/viewer.txt``
(``--quick``: 256^2, a 64^3 field, to ``benchmarks/results/quick/``).

The tornado at 128^3 in a ``lic3d.viewer`` of 512^2 (its default preview: half the pixels per
side, twice the ray step; ``settle`` 0.25 s), driven directly as a slider would drive it. Rows:
(1) one change after the first image: ms to the preview and to the full image, against the ms
of a plain full render of the same view (the floor); (2) a simulated drag, 30 azimuth changes
40 ms apart: how many renders started (previews, full images, full images aborted by a later
change), how many states were dropped unseen, and the ms from the drag's last change to its
full image.
"""

from __future__ import annotations

import argparse
import sys
import time

from _report import Report

import lic3d


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="256^2, 64^3")
    args = parser.parse_args()
    n, size = (64, 256) if args.quick else (128, 512)
    field = lic3d.datasets.tornado(n)
    out = Report("viewer", f"tornado {n}^3, viewer {size}^2", quick=args.quick)
    events: list[tuple[float, str]] = []
    with lic3d.viewer(field, size=size, background="black") as v:
        v.on_image = lambda image, kind: events.append((time.perf_counter(), kind))
        v.wait(600)
        events.clear()
        start = time.perf_counter()
        v.set(azimuth=60)
        v.wait(600)
        first = next(t for t, k in events if k == "coarse") - start
        full = next(t for t, k in events if k == "full") - start
        with lic3d.Renderer(size=size) as r:
            r.render(field, **v.render_options())
            plain = r.render(field, **v.render_options()).stats["wall_time_ms"]
        out(f"one change: preview {first * 1e3:.0f} ms, full image {full * 1e3:.0f} ms "
            f"(a plain render of the view: {plain:.0f} ms; preview / plain "
            f"{first * 1e3 / plain:.2f})")  # fmt: skip
        v.wait(600)
        before = dict(v.stats)
        events.clear()
        for k in range(30):
            v.set(azimuth=60 + 3 * k)
            time.sleep(0.04)
        last = time.perf_counter()
        v.wait(600)
        done = next(t for t, k in reversed(events) if k == "full") - last
        d = {key: v.stats[key] - before.get(key, 0) for key in v.stats}
        out(f"drag of 30 changes 40 ms apart: {d.get('coarse', 0)} previews and "
            f"{d.get('full', 0)} full images started, {d.get('aborted', 0)} of them aborted, "
            f"{d.get('images', 0)} full image shown, "
            f"{d.get('dropped', 0)} states dropped unseen; full image {done * 1e3:.0f} ms "
            f"after the last change")  # fmt: skip
    out.save("viewer.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
