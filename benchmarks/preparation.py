"""Time to first image: what a field costs before its first draw, this tree against an older one.

Run: ``python benchmarks/preparation.py [--old REV] [--sizes 128,256,384] [--quick]``. Checks
``REV`` (default: the last commit before the issue "Time to first image") out into a temporary
git worktree and measures, for each grid size N, in a fresh child process per tree (the trees
alternate, so the load of a shared machine hits both alike):

* ``dataset``: ``datasets.tornado((N,) * 3)``, time and peak memory (VmHWM) of the child;
* ``VectorField``: the constructor on a loaded float32 array (validation, NaN check, vmax;
  the array is copied, as for any user array) and, new tree only, with ``copy=False``;
* ``prepare``: the first render's wall time outside its draw calls (the field texture's
  encoding and upload, brick occupancy for the default ``empty_space="bricks"``, magnitude
  importance); the new tree also reports its own breakdown (``Frame.stats["prepare_ms"]``);
* ``render``: the cached render (``render_ms``);
* ``peak``: the largest resident memory during ``VectorField`` plus the first render, above
  what the process held before the array was loaded, as a multiple of the float32 field;
* ``lambda2``: the same for the first render with ``importance="lambda2"`` (the feature
  volume, its upload and its bricks);
* ``step``: ``VectorField`` plus the preparation of a further field of the same shape once the
  renderer's field cache is full, as for each new time step of an unsteady flow (the new tree
  writes it into the evicted field's texture).

The children use only the public API that both trees have. Writes
``benchmarks/results/preparation.txt``. Load times against VTK's reader are in
``benchmarks/load_speed.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _report import Report, old_tree

ROOT = Path(__file__).resolve().parent.parent
#: The last commit before the issue "Time to first image".
DEFAULT_OLD = "e8a75ce"

DATASET_CHILD = r"""
import json, sys, time
import lic3d
n = int(sys.argv[1])
start = time.perf_counter()
field = lic3d.datasets.tornado((n,) * 3)
seconds = time.perf_counter() - start
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
print(json.dumps({"dataset_s": seconds, "dataset_peak": int(hwm) * 1024}))
"""

PREPARE_CHILD = r"""
import json, sys, time
import numpy as np
import lic3d

def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096

def hwm():
    line = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
    return int(line.split()[1]) * 1024

path, size, adopt = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "adopt"
out = {}
with lic3d.Renderer(size=(size, size)) as r:
    r.render(lic3d.datasets.tornado((17,) * 3))  # context, shaders and noise: not measured
    r.render(lic3d.datasets.tornado((17,) * 3), importance="lambda2")
    base = rss()
    data = np.load(path)
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # reset VmHWM to the current resident size
    start = time.perf_counter()
    field = lic3d.VectorField(data, copy=False) if adopt else lic3d.VectorField(data)
    out["field_s"] = time.perf_counter() - start
    first = r.render(field).stats
    out["peak"] = hwm() - base
    cached = r.render(field).stats
    out["prepare_s"] = (first["wall_time_ms"] - first["render_ms"]) / 1e3
    out["render_s"] = cached["render_ms"] / 1e3
    out["breakdown"] = first.get("prepare_ms", {})
    lam = r.render(field, importance="lambda2").stats
    out["lambda2_s"] = (lam["wall_time_ms"] - lam["render_ms"]) / 1e3
    out["lambda2_breakdown"] = lam.get("prepare_ms", {})
    # time steps: new fields of the same shape, the third one once the cache is full
    for step in (1, 2):
        data = data[::-1].copy()  # other values (the tornado flipped in z), same shape
        start = time.perf_counter()
        field = lic3d.VectorField(data, copy=False) if adopt else lic3d.VectorField(data)
        made = time.perf_counter() - start
        stats = r.render(field).stats
    out["step_s"] = made + (stats["wall_time_ms"] - stats["render_ms"]) / 1e3
    out["step_breakdown"] = stats.get("prepare_ms", {})
print(json.dumps(out))
"""


def child(src: Path, script: str, *args) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, "-c", script, *map(str, args)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1] if done.stderr else "failed"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def rev(name: str) -> str:
    return subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", name],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=DEFAULT_OLD, help=f"commit to compare ({DEFAULT_OLD})")
    parser.add_argument("--sizes", default="128,256,384", help="grid sizes N (128,256,384)")
    parser.add_argument("--new-only", default="", help="sizes measured for the new tree only")
    parser.add_argument("--size", type=int, default=256, help="image size (256)")
    parser.add_argument("--quick", action="store_true", help="sizes 32,48 (smoke test)")
    args = parser.parse_args()
    sizes = [32, 48] if args.quick else [int(s) for s in args.sizes.split(",")]
    new_only = {int(s) for s in args.new_only.split(",") if s}
    out = Report(
        "preparation",
        f"old {rev(args.old)} vs new {rev('HEAD')} (working tree)",
        f"tornado N^3, first render at {args.size}x{args.size}, default options",
        quick=args.quick,
    )
    results: dict[int, dict[str, dict]] = {}
    with tempfile.TemporaryDirectory() as tmp, old_tree(args.old, Path(tmp) / "old") as tree:
        for n in sorted(set(sizes) | new_only):
            path = Path(tmp) / f"tornado{n}.npy"
            make = (
                "import sys, numpy as np, lic3d; "
                "np.save(sys.argv[1], lic3d.datasets.tornado((int(sys.argv[2]),) * 3).data)"
            )
            subprocess.run(
                [sys.executable, "-c", make, str(path), str(n)],
                env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
                check=True,
            )
            trees = ["new"] if n in new_only else ["old", "new"]
            if n % 2:
                trees.reverse()
            row: dict[str, dict] = {}
            for which in trees:
                src = tree / "src" if which == "old" else ROOT / "src"
                row[which] = {
                    **child(src, DATASET_CHILD, n),
                    **child(src, PREPARE_CHILD, path, args.size, "copy"),
                }
                print(which, n, row[which], flush=True)
            row["adopt"] = child(ROOT / "src", PREPARE_CHILD, path, args.size, "adopt")
            path.unlink()
            results[n] = row
    report(out, results)
    out.save("preparation.txt")
    return 0


def _s(value) -> str:
    return "      -" if value is None else f"{value:7.2f}"


def report(out: Report, results: dict[int, dict[str, dict]]) -> None:
    out()
    out("seconds (peak memory: multiples of the float32 field, 12 bytes per node)")
    out("N    tree  | dataset (peak) | VectorField | prepare | render | lambda2 | step  | peak")
    for n, row in results.items():
        field_bytes = 12 * n**3
        for which in ("old", "new", "adopt"):
            r = row.get(which)
            if r is None:
                continue
            if "error" in r:
                out(f"{n:<4} {which:5s} | {r['error']}")
                continue
            dataset = (
                f"{r['dataset_s']:6.2f} ({r['dataset_peak'] / field_bytes:4.1f}x)"
                if "dataset_s" in r
                else "             -"
            )
            out(
                f"{n:<4} {which:5s} | {dataset} | {_s(r['field_s'])}     | {_s(r['prepare_s'])} "
                f"| {r['render_s']:6.2f} | {_s(r['lambda2_s'])} | {r['step_s']:5.2f} "
                f"| {r['peak'] / field_bytes:4.2f}x"
            )
        if "old" in row and "error" not in row["old"]:
            old, new = row["old"], row["new"]
            old_total = old["field_s"] + old["prepare_s"]
            new_total = new["field_s"] + new["prepare_s"]
            out(
                f"     ratio new/old: VectorField {new['field_s'] / old['field_s']:.3f}, prepare "
                f"{new['prepare_s'] / old['prepare_s']:.3f}, VectorField + prepare "
                f"{new_total / old_total:.3f}, lambda2 {new['lambda2_s'] / old['lambda2_s']:.3f}"
            )
        adopt = row.get("adopt", {})
        if "breakdown" in adopt:
            steps = ", ".join(f"{k} {v / 1e3:.2f}" for k, v in adopt["breakdown"].items())
            total = adopt["field_s"] + adopt["prepare_s"]
            out(
                f"     new, copy=False: VectorField + prepare {total:.2f} s against render "
                f"{adopt['render_s']:.2f} s; Frame.stats['prepare_ms'] (s): {steps}"
            )
            steps = ", ".join(f"{k} {v / 1e3:.2f}" for k, v in adopt["step_breakdown"].items())
            out(f"     new, copy=False, a time step: {adopt['step_s']:.2f} s ({steps})")
    out()
    out("prepare = the first render's wall time outside its draws; 'adopt' is the new tree with")
    out("VectorField(data, copy=False) (no copy of the loaded array).")


if __name__ == "__main__":
    sys.exit(main())
