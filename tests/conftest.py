"""Shared fixtures: one Renderer per session, GL error checks, reference-image comparison."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d.gpu import programs

programs.STRICT = True  # setting a uniform that no variant of the program declares raises

REFERENCES = Path(__file__).parent / "references"
OUTPUT = Path(__file__).parent / "output"


def pytest_addoption(parser):
    parser.addoption(
        "--regenerate-references",
        action="store_true",
        default=False,
        help="rewrite tests/references/*.png from the current renderer instead of comparing",
    )


@pytest.fixture(scope="session")
def renderer():
    with lic3d.Renderer(size=(48, 48)) as r:
        yield r


@pytest.fixture(autouse=True)
def _no_gl_error(request):
    """Every test that used the shared renderer must leave the GL error flag clear."""
    yield
    if "renderer" in request.fixturenames:
        request.getfixturevalue("renderer").check_error()


@pytest.fixture
def run_python(tmp_path):
    """Run a Python script in a fresh interpreter with this lic3d (in tmp_path); returns the
    completed process (stdout, stderr as text)."""

    def run(script: str, timeout: float = 120, as_file: bool = False):
        env = {**os.environ, "PYTHONPATH": str(Path(lic3d.__file__).parents[1])}
        command = [sys.executable, "-c", script]
        if as_file:  # multiprocessing's spawn re-imports the main module from its file
            path = tmp_path / "script.py"
            path.write_text(script)
            command = [sys.executable, str(path)]
        return subprocess.run(
            command,
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=tmp_path,
            env=env,
        )

    return run


@pytest.fixture(scope="session")
def tornado_small():
    return lic3d.datasets.tornado((24, 24, 24))


def _write_failure(name: str, actual: np.ndarray, expected: np.ndarray) -> Path:
    OUTPUT.mkdir(exist_ok=True)
    Image.fromarray(actual).save(OUTPUT / f"{name}_actual.png")
    diff = np.abs(actual.astype(np.int16) - expected.astype(np.int16)).max(axis=-1)
    scaled = np.clip(diff * 8, 0, 255).astype(np.uint8)
    Image.fromarray(scaled).save(OUTPUT / f"{name}_diff.png")
    return OUTPUT


@pytest.fixture
def compare_reference(request):
    """Compare an RGBA uint8 image with tests/references/<name>.png.

    Tolerance: every channel (alpha too) within ``max_abs`` levels, and at most ``budget`` of
    the pixels differing by more than 1 level. On failure the actual image and an 8x amplified
    diff are written to tests/output/.
    """
    regenerate = request.config.getoption("--regenerate-references")

    def check(name: str, rgba: np.ndarray, *, max_abs: int = 8, budget: float = 0.01) -> None:
        path = REFERENCES / f"{name}.png"
        if regenerate:
            REFERENCES.mkdir(exist_ok=True)
            Image.fromarray(rgba).save(path)
            return
        assert path.exists(), f"missing {path}; run pytest --regenerate-references"
        with Image.open(path) as image:
            expected = np.asarray(image.convert("RGBA"))
        assert expected.shape == rgba.shape, f"{name}: shape {rgba.shape} != {expected.shape}"
        diff = np.abs(rgba.astype(np.int16) - expected.astype(np.int16))
        worst = int(diff.max())
        frac = float(np.mean(diff.max(axis=-1) > 1))
        if worst > max_abs or frac > budget:
            out = _write_failure(name, rgba, expected)
            pytest.fail(
                f"{name}: max |diff| {worst} (allowed {max_abs}), {frac:.2%} of pixels differ by "
                f"more than 1 level (allowed {budget:.0%}); images in {out}"
            )

    return check
