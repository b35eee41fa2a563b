"""Shared plumbing of the benchmark scripts: a report that prints, records the machine and GL
renderer it ran on, and is saved to benchmarks/results/ (benchmarks/results/quick/ for --quick
runs, which git ignores, so a smoke test never overwrites the recorded results); optional
matplotlib."""

from __future__ import annotations

import argparse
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
        self.header = len(self.lines)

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

    def save_parts(self, name: str, run: list[str], parts: list[str]) -> Path:
        """Save as :meth:`save`, keeping the sections (``## part: ...``) of the ``parts`` not
        ``run`` from the file already there, in the order of ``parts``, with a line naming
        them and the date of the run they come from."""
        earlier = self.path(name)
        kept = earlier_sections(earlier, set(parts) - set(run)) if earlier.exists() else {}
        if kept:
            date = kept.pop("_date")
            sections = {**kept, **sections_of(self.lines[self.header :])}
            self.lines[self.header :] = [
                f"(sections {', '.join(p for p in parts if p in kept)} kept from the earlier "
                f"run of {date})",
                *[line for p in parts if p in sections for line in sections[p]],
            ]
        return self.save(name)


def run_parts(name: str, parts: dict, doc: str, *, repeats: tuple[int, int], extra=None) -> int:
    """The command line of a benchmark made of parts: ``--quick``, ``--parts a,b`` (each
    ``parts[p](out, args)``, ``args.repeats`` from ``repeats`` = (quick, full)), ``extra(parser)``
    for more options; the report goes to ``results/<name>.txt``, keeping the parts not run."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller scenes, fewer repeats")
    if extra is not None:
        extra(parser)
    parser.add_argument("--parts", default=",".join(parts), help="comma-separated parts")
    args = parser.parse_args()
    args.repeats = repeats[0] if args.quick else repeats[1]
    chosen = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = set(chosen) - set(parts)
    if unknown:
        parser.error(f"unknown parts {sorted(unknown)}; choose from {', '.join(parts)}")
    out = Report(name, f"parts: {', '.join(chosen)}", quick=args.quick)
    for part in chosen:
        parts[part](out, args)
    out.save_parts(f"{name}.txt", chosen, list(parts))
    return 0


def sections_of(lines: list[str]) -> dict[str, list[str]]:
    """The lines of each part's section (from the blank line before its ``## part:`` title)."""
    sections: dict[str, list[str]] = {}
    current = None
    for line in (part for text in lines for part in text.split("\n")):  # out("\n## ...")
        if line.startswith("## ") and ":" in line:
            current = line[3:].split(":", 1)[0]
            sections[current] = [""]
        if current is not None and (line or sections[current][-1:] != [""]):
            sections[current].append(line)
    return {name: body if body[-1] else body[:-1] for name, body in sections.items()}


def earlier_sections(path: Path, wanted: set[str]) -> dict[str, list[str]]:
    """The sections of the results file ``path`` of the parts in ``wanted``, and its date
    (``"_date"``), or nothing when it holds none."""
    lines = path.read_text().splitlines()
    kept = {p: body for p, body in sections_of(lines).items() if p in wanted}
    if kept:
        dates = [line.split(" | ")[0].removeprefix("date: ") for line in lines[:5]]
        kept["_date"] = next((d for d in dates if d[:1].isdigit()), "an unknown date")
    return kept


def frame_ms(stats: dict) -> float:
    """What a render cost per frame, ms: ``render_ms`` plus the slicing renderer's proxy
    geometry (``prepare_ms["slabs"]``: the slab schedule and polygons, NumPy, remade for every
    view before the first draw), so that both renderers are timed with their per-view work
    (the ray caster's ``render_ms`` includes its layer pass)."""
    return stats["render_ms"] + stats["prepare_ms"].get("slabs", 0.0)


def pyplot():
    """matplotlib.pyplot with the Agg backend, or None when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt
