"""Render speed of this tree against an older commit, measured in one run.

Run: ``python benchmarks/before_after.py [--old REV] [--rounds N] [--quick]``. Checks ``REV``
(default: the commit before the renderer was split into gpu/ and passes/) out into a temporary
git worktree and times the same scenes with both trees in alternating child processes
(``PYTHONPATH`` selects the tree), round after round, so that the load of a shared machine hits
both alike. Prints per scene the median render time of each tree, the spread of the rounds and
the ratio new / old, and writes ``benchmarks/results/before_after.txt``. Also the LIC loop's
fetch rate as a share of the driver's raw dependent-fetch rate (``render_speed.py``), for both.

The child uses only the public API that both trees have (``Renderer.render`` with
``counters=True``), so any commit since the counters were added can be compared. The scenes use
fixed noise in both trees (``noise_mode="fixed"`` where the tree has the keyword; older trees
know no other), so that both do the same work.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _report import Report, old_tree
from render_speed import FETCHES_PER_STEP, raw_fetch_rate

import lic3d

ROOT = Path(__file__).resolve().parent.parent
#: The last commit before the renderer was reshaped (issue "Room to grow").
DEFAULT_OLD = "13b2e65"

CHILD = r"""
import json, sys, time
import lic3d
shape, size, repeats = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
field = lic3d.datasets.tornado((shape,) * 3)
semi = lic3d.TransferFunction(opacity=lic3d.transfer.piecewise([(0, 0), (0.3, 0), (1, 0.7)]))
# fixed noise, the only noise of trees before noise_mode (the default is adaptive since)
import lic3d.options
fixed = {"noise_mode": "fixed"} if hasattr(lic3d.options, "NOISE_MODES") else {}
scenes = {
    "euler": dict(integrator="euler", **fixed),
    "rk4": dict(integrator="rk4", **fixed),
    "semi, bricks": dict(transfer=semi, **fixed),
    "semi, layers": dict(transfer=semi, empty_space="layers", **fixed),
    "lit": dict(lighting="gradient", **fixed),
}
out = {}
with lic3d.Renderer(size=(size, size)) as r:
    for name, opts in scenes.items():
        counted = r.render(field, counters=True, **opts).stats
        times = []
        for _ in range(repeats):
            times.append(r.render(field, **opts).stats["render_ms"])
        out[name] = {"ms": min(times), "lic_steps": counted["lic_steps"],
                     "ray_samples": counted["ray_samples"]}
print(json.dumps(out))
"""


def run_tree(src: Path, shape: int, size: int, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, "-c", CHILD, str(shape), str(size), str(repeats)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=DEFAULT_OLD, help=f"commit to compare ({DEFAULT_OLD})")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (5)")
    parser.add_argument("--quick", action="store_true", help="smaller scene, 2 rounds")
    args = parser.parse_args()
    shape, size, repeats = (64, 256, 2) if args.quick else (128, 512, 3)
    rounds = 2 if args.quick else args.rounds
    old_rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", args.old],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    new_rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    out = Report(
        "before_after",
        f"old {old_rev} vs new {new_rev} (working tree)",
        f"tornado {shape}^3, {size}x{size}, best of {repeats} per round, {rounds} rounds",
        quick=args.quick,
    )
    with tempfile.TemporaryDirectory() as tmp, old_tree(args.old, Path(tmp) / "old") as tree:
        samples: dict[str, list[dict]] = {"old": [], "new": []}
        for k in range(rounds):
            order = ("old", "new") if k % 2 == 0 else ("new", "old")
            for which in order:
                src = tree / "src" if which == "old" else ROOT / "src"
                samples[which].append(run_tree(src, shape, size, repeats))
    with lic3d.Renderer(size=4) as r, lic3d.gpu.current(r.ctx):
        rate = raw_fetch_rate(r.ctx, size, pairs=32, repeats=3)
    out(f"raw dependent trilinear fetch rate: {rate / 1e6:.0f} M fetches/s")
    out()
    out("scene        | old ms (min-max)        | new ms (min-max)        | new/old | old/new raw")
    for scene in samples["new"][0]:
        old = [s[scene]["ms"] for s in samples["old"]]
        new = [s[scene]["ms"] for s in samples["new"]]
        steps = [samples[w][0][scene]["lic_steps"] for w in ("old", "new")]
        work = f"  (LIC steps {steps[1] / steps[0] - 1:+.3%})" if steps[0] != steps[1] else ""
        row = (
            f"{scene:12s} | {statistics.median(old):7.1f} ({min(old):6.1f}-{max(old):6.1f}) | "
            f"{statistics.median(new):7.1f} ({min(new):6.1f}-{max(new):6.1f}) | "
            f"{statistics.median(new) / statistics.median(old):7.3f} |"
        )
        integrator = scene if scene in FETCHES_PER_STEP else "euler"
        counts = samples["new"][0][scene]
        fetches = counts["lic_steps"] * FETCHES_PER_STEP[integrator] + counts["ray_samples"]
        shares = [fetches / (statistics.median(x) / 1e3) / rate for x in (old, new)]
        row += f" {shares[0]:4.0%} / {shares[1]:4.0%}"
        out(row + work)
    out()
    out("Spread: the min-max of the rounds' best times; a ratio within it is noise. Where the")
    out("trees do different work (float32 rounding moving a sample), the LIC steps differ.")
    out.save("before_after.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
