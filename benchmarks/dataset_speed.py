"""Time and peak memory of the procedural datasets, chunked float32 generation against the
full-array float64 code it replaced, measured in one run.

Run: ``python benchmarks/dataset_speed.py [--quick] [--rounds N]``. Writes
``benchmarks/results/dataset_speed.txt``. "before" is the frozen copy of ``datasets.py`` at
commit e8a75ce that the tests compare against (``tests/_datasets_e8a75ce.py``), "after" is
``lic3d.datasets``; both build the same ``VectorField`` (bit-identical data).

Every measurement runs in a fresh ``python -c`` child (tracemalloc would slow numpy down): it
imports both modules, generates one field and reports the wall time, the part of it spent in
``VectorField(...)`` (validation, and for "before" the copy) and how far the peak resident set
rose above the resident set after the imports. On Linux the peak is the kernel's ``VmHWM``,
reset after the imports through ``/proc/self/clear_refs``; ``ru_maxrss``, the fallback
elsewhere, also holds the imports' peak and, for a child started by vfork and exec, the
parent's peak (here the benchmark's, with a GL context), which would hide the rise of a small
field. The children alternate before/after round by round, so the load of a shared machine hits
both alike; the table shows the best of the rounds (time) and the largest rise (memory). A case
whose expected peak does not fit in half the memory available when it starts is skipped.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from _report import Report

import lic3d

ROOT = Path(__file__).resolve().parent.parent
FROZEN = ROOT / "tests" / "_datasets_e8a75ce.py"

CHILD = r"""
import importlib.util, json, resource, sys, time
from lic3d import datasets, field

impl, name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
spec = importlib.util.spec_from_file_location("frozen_datasets", sys.argv[4])
frozen = importlib.util.module_from_spec(spec)
spec.loader.exec_module(frozen)
module = frozen if impl == "before" else datasets
spent = []


class Timed(field.VectorField):
    def __init__(self, *args, **kwargs):
        start = time.perf_counter()
        super().__init__(*args, **kwargs)
        spent.append(time.perf_counter() - start)


module.VectorField = Timed


def status(key):
    with open("/proc/self/status") as lines:
        return next(int(line.split()[1]) * 1024 for line in lines if line.startswith(key))


try:  # Linux: reset the peak (VmHWM) to the current resident set, after the imports
    with open("/proc/self/clear_refs", "w") as reset:
        reset.write("5")
    base = status("VmRSS:")
    peak = lambda: status("VmHWM:")
except OSError:
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
start = time.perf_counter()
f = getattr(module, name)(n)
seconds = time.perf_counter() - start
peak = peak()
print(json.dumps({"s": seconds, "field_s": sum(spent), "rise": peak - base,
                  "nbytes": f.data.nbytes}))
"""

#: Expected peak / float32 field size, measured at 96^3, with a margin: how much memory to ask for.
EXPECTED_PEAK = {
    "before": {"tornado": 9.5, "abc": 3.5, "sphere_potential_flow": 6.5},
    "after": {"tornado": 2.0, "abc": 2.0, "sphere_potential_flow": 2.0},
}


def available_bytes() -> int:
    """MemAvailable from /proc/meminfo (Linux), else a large number."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 50


def child(impl: str, name: str, n: int) -> dict | None:
    need = EXPECTED_PEAK[impl][name] * 12 * n**3
    if need > 0.5 * available_bytes():
        return None
    env = dict(os.environ)
    src = str(Path(lic3d.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, impl, name, str(n), str(FROZEN)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small shapes, 2 rounds")
    parser.add_argument("--rounds", type=int, default=None, help="rounds (default 3, quick 2)")
    args = parser.parse_args()
    rounds = args.rounds or (2 if args.quick else 3)
    sizes = [64, 96] if args.quick else [128, 256, 384, 512]
    names = ["tornado", "abc", "sphere_potential_flow"]
    out = Report(
        "dataset_speed",
        f"best of {rounds} alternating rounds (time), largest peak RSS rise (memory)",
        f"MemAvailable at start: {available_bytes() / 2**30:.1f} GiB",
        quick=args.quick,
    )
    out("seconds: generation in total, (of which VectorField(...) validation / copy);")
    out("peak: rise of the peak resident set during generation, in MiB and / float32 field size")
    out("(a case is skipped when EXPECTED_PEAK x field size exceeds half the available memory)")
    head = f"{'dataset':<22}{'n':>5}{'MiB':>6}"
    for impl in ("before", "after"):
        head += f" | {impl + ' s':>8}{'(field)':>8}{'peak':>7}{'x':>5}"
    out(head + f" | {'speed-up':>8}{'memory':>7}")
    for n in sizes:
        for name in names:
            results: dict[str, list[dict]] = {"before": [], "after": []}
            for _ in range(rounds):
                for impl in results:
                    r = child(impl, name, n)
                    if r is not None:
                        results[impl].append(r)
            size = 12 * n**3
            row = f"{name:<22}{n:>5}{size / 2**20:>6.0f}"
            best = {}
            for impl, runs in results.items():
                if not runs:
                    row += f" | {'skipped (memory)':>28}"
                    continue
                fastest = min(runs, key=lambda r: r["s"])
                rise = max(r["rise"] for r in runs)
                best[impl] = (fastest["s"], rise)
                in_field = f"({fastest['field_s']:.2f})"
                row += f" | {fastest['s']:>8.2f}{in_field:>8}"
                row += f"{rise / 2**20:>7.0f}{rise / size:>5.1f}"
            if len(best) == 2:
                speed = best["before"][0] / best["after"][0]
                memory = best["before"][1] / max(best["after"][1], 1)
                row += f" | {speed:>7.1f}x{memory:>6.1f}x"
            out(row)
    out()
    out(f"saved {out.save('dataset_speed.txt')}")


if __name__ == "__main__":
    main()
