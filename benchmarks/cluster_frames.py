"""Frames per second of a sweep in one process against a dask LocalCluster on this machine.

Run: ``python benchmarks/cluster_frames.py [--quick]``. Writes
``benchmarks/results/cluster_frames.txt`` (``--quick``: 8 frames at 96^2, to
``benchmarks/results/quick/``). Needs ``dask[distributed]``.

The tornado at 64^3, an orbit of 24 frames at 256^2, default options. Rows: one process
(``Renderer.render_frames``), then ``lic3d.distributed.render_frames`` on LocalClusters of 1, 2
(and, where the machine has them, more) single-threaded worker processes, started before the
clock (their start-up and first-frame costs are given apart). Each as frames per second and
the ratio to one process. On llvmpipe every worker rasterises on the CPU cores the others use
(llvmpipe itself runs one thread per core), so a 2-core machine gains little; with one GPU per
worker the sweep scales with the GPUs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import distributed
from _report import Report

import lic3d
from lic3d import animation
from lic3d import distributed as ldist


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 frames at 96^2")
    args = parser.parse_args()
    frames, size = (8, 96) if args.quick else (24, 256)
    field = lic3d.datasets.tornado(64)
    cams = animation.orbit(field, frames)
    out = Report("cluster frames", f"tornado 64^3, {frames} frames at {size}^2", quick=args.quick)
    with lic3d.Renderer(size=size) as r:
        r.render(field, camera=cams[0])  # compile, upload, tables: not the sweep's cost
        start = time.perf_counter()
        r.render_frames(field, cameras=cams, progress=False)
        one = frames / (time.perf_counter() - start)
    out(f"{'setting':>28s} {'frames/s':>9s} {'x one':>6s} {'start s':>8s}")
    out(f"{'one process':>28s} {one:9.2f} {1.0:6.2f} {'':>8s}")
    for workers in sorted({1, 2, os.cpu_count() or 1}):
        start = time.perf_counter()
        with (
            distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            ldist.render_frames(field, cameras=cams[:workers], client=client, size=size)
            startup = time.perf_counter() - start  # processes, contexts, first frames
            start = time.perf_counter()
            ldist.render_frames(field, cameras=cams, client=client, size=size, progress=False)
            fps = frames / (time.perf_counter() - start)
        name = f"LocalCluster, {workers} worker{'s' if workers > 1 else ''}"
        out(f"{name:>28s} {fps:9.2f} {fps / one:6.2f} {startup:8.1f}")
    out.save("cluster_frames.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
