"""Shared plumbing of the benchmark scripts: a report that prints, records the machine and GL
renderer it ran on, and is saved to benchmarks/results/ (benchmarks/results/quick/ for --quick
runs, which git ignores, so a smoke test never overwrites the recorded results); optional
matplotlib."""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import lic3d

RESULTS = Path(__file__).parent / "results"
ROOT = RESULTS.parent.parent


@contextlib.contextmanager
def old_tree(rev: str, path: Path) -> Iterator[Path]:
    """The commit ``rev`` checked out (detached) into a temporary git worktree at ``path``,
    removed afterwards; its ``src`` is the tree to put on ``PYTHONPATH``."""
    git = ["git", "-C", str(ROOT), "worktree"]
    subprocess.run([*git, "add", "--detach", "-q", str(path), rev], check=True)
    try:
        yield path
    finally:
        subprocess.run([*git, "remove", "--force", str(path)], check=True)


class Report:
    """Lines printed as they come and saved together; starts with the machine and renderer."""

    def __init__(self, title: str, *extra: str, quick: bool = False) -> None:
        self.lines: list[str] = []
        self.folder = RESULTS / "quick" if quick else RESULTS
        self.folder.mkdir(parents=True, exist_ok=True)
        with lic3d.Renderer(size=4) as probe:
            info = probe.info
        self(f"lic3d {title} benchmark")
        cpus = os.cpu_count()
        self(f"machine: {platform.platform()}, {cpus} CPUs, Python {platform.python_version()}")
        self(f"GL_RENDERER: {info['GL_RENDERER']} | GL_VERSION: {info['GL_VERSION']}")
        quick_note = ["quick (smaller scenes)"] if quick else []
        self(" | ".join([f"date: {time.strftime('%Y-%m-%d %H:%M:%S')}", *extra, *quick_note]))

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(text)

    def path(self, name: str) -> Path:
        """Where this run writes the file ``name``."""
        return self.folder / name

    def save(self, name: str) -> Path:
        path = self.path(name)
        path.write_text("\n".join(self.lines) + "\n")
        return path


def pyplot():
    """matplotlib.pyplot with the Agg backend, or None when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt
