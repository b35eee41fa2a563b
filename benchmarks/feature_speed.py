"""Feature importances per frame: lambda2, Q and the lambda2 importance volume, before and after
the closed-form eigenvalue solver and the cache-sized chunks.

Run: ``python benchmarks/feature_speed.py [--quick]``. Writes
``benchmarks/results/feature_speed.txt`` (``--quick``: smaller grids, fewer repeats, written to
``benchmarks/results/quick/``).

On the tornado (``datasets.tornado``, float32) at 128^3 and 256^3 (``--quick``: 32^3 and 64^3),
times ``features.lambda2``, ``features.q_criterion``, ``features.magnitude`` and
``importance.resolve_importance(field, "lambda2")`` (the volume a render with
``importance="lambda2"`` uploads; its per-field cache is cleared before each run) against the
implementation of commit e8a75ce (``np.linalg.eigvalsh`` on ``S^2 + O^2`` in float64 z-slabs,
float64 importance arrays), which is loaded from the git history into a temporary module and
measured in the same run, before and after alternating so that machine load hits both alike.
Times are the best of N runs; the ratio is before / after. Peak memory is the largest traced
allocation (``tracemalloc``) of one more untimed run, besides the field itself. The last table
compares the outputs: the largest difference relative to the largest ``|value|``.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from _report import Report

import lic3d
from lic3d import features, importance

BEFORE = "e8a75ce"  # the last commit with the eigvalsh-based features
ROOT = Path(__file__).resolve().parent.parent


def load_before(folder: str):
    """The features and importance modules of commit BEFORE, as submodules of lic3d (their
    relative imports then find the current lic3d's field and validators, unchanged since)."""
    modules = {}
    for name in ("features", "importance"):
        source = subprocess.run(
            ["git", "show", f"{BEFORE}:src/lic3d/{name}.py"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        path = Path(folder) / f"_before_{name}.py"
        path.write_text(source)
        spec = importlib.util.spec_from_file_location(f"lic3d._before_{name}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        modules[name] = module
    return modules["features"], modules["importance"]


def resolve_before(old_features, old_importance, field):
    """What ``resolve_importance(field, "lambda2")`` did at BEFORE (its ``_compute_feature``
    imports the current features module, so its body is repeated here with the old one)."""
    values, exp = old_features.scaled_criterion(field, "lambda2")
    values = -values
    return old_importance._normalised("lambda2", values, 2.0**exp, ("lambda2", field.uid), True)


def resolve_after(field):
    importance._FEATURES.pop(field, None)  # computed again, not taken from the per-field cache
    return importance.resolve_importance(field, "lambda2")


def timed(fn, *args) -> float:
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def peak_mib(fn, *args) -> float:
    tracemalloc.start()
    try:
        fn(*args)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller grids, fewer repeats")
    args = parser.parse_args()
    sizes = (32, 64) if args.quick else (128, 256)
    out = Report("feature_speed", f"before: commit {BEFORE}", quick=args.quick)
    with tempfile.TemporaryDirectory() as folder:
        try:
            old_features, old_importance = load_before(folder)
        except (OSError, subprocess.CalledProcessError) as error:
            print(f"needs git and commit {BEFORE} in this checkout's history: {error}")
            return 1
        rows = [
            ("lambda2", old_features.lambda2, features.lambda2),
            ("q_criterion", old_features.q_criterion, features.q_criterion),
            ("magnitude", old_features.magnitude, features.magnitude),
            (
                'resolve_importance("lambda2")',
                lambda f: resolve_before(old_features, old_importance, f),
                resolve_after,
            ),
        ]
        goal = None
        comparisons = []
        for n in sizes:
            field = lic3d.datasets.tornado((n,) * 3)
            repeats = 2 if args.quick else (3 if n <= 128 else 2)
            mib = field.data.nbytes / 2**20
            out(f"tornado {n}^3 ({mib:.0f} MiB of float32 vectors, output {mib / 3:.0f} MiB), "
                f"best of {repeats} (after) and {repeats} (before)")  # fmt: skip
            out(
                f"{'quantity':<31}{'before s':>10}{'after s':>10}{'ratio':>8}"
                f"{'before MiB':>12}{'after MiB':>11}"
            )
            for name, before, after in rows:
                after(field)  # warm up (imports, first-touch of the buffers)
                times_before, times_after = [], []
                for _ in range(repeats):
                    times_after.append(timed(after, field))
                    times_before.append(timed(before, field))
                t_before, t_after = min(times_before), min(times_after)
                m_before, m_after = peak_mib(before, field), peak_mib(after, field)
                out(
                    f"{name:<31}{t_before:>10.3f}{t_after:>10.3f}{t_before / t_after:>7.1f}x"
                    f"{m_before:>12.0f}{m_after:>11.0f}"
                )
                if name == "lambda2" and n == 256:
                    goal = t_after
            new_l2, old_l2 = features.lambda2(field), old_features.lambda2(field)
            new_q, old_q = features.q_criterion(field), old_features.q_criterion(field)
            new_imp = resolve_after(field)
            old_imp = resolve_before(old_features, old_importance, field)
            comparisons.append(
                (
                    n,
                    np.max(np.abs(new_l2 - old_l2)) / np.max(np.abs(old_l2)),
                    np.max(np.abs(new_q - old_q)) / np.max(np.abs(old_q)),
                    np.max(np.abs(new_imp.values - old_imp.values)),
                )
            )
            out()
        out("after vs before: max |difference| / max |value|")
        out(f"{'grid':<10}{'lambda2':>12}{'Q':>12}{'lambda2 volume':>16}")
        for n, d_l2, d_q, d_imp in comparisons:
            out(f"{f'{n}^3':<10}{d_l2:>12.2e}{d_q:>12.2e}{d_imp:>16.2e}")
        out(
            "(float32 eps = 1.2e-7: the new solver is within 2.5 eps of ||M|| per node, the old "
            "one was float64 eigvalsh rounded to float32)"
        )
        if goal is not None:
            verdict = "met" if goal < 2.0 else "NOT met"
            out(f"goal, lambda2 at 256^3 under 2 s: {verdict} ({goal:.2f} s, best of 2)")
    path = out.save("feature_speed.txt")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
