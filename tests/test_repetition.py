"""The default noise never visibly repeats: no period of the template fits inside the box.

The scene of the issue "Noise that never visibly repeats": a thin slab of uniform +x flow
(3 x 3 x 0.04 world units, 64 x 64 x 8 nodes) at 512 x 512 with default options, seen from
above (the slab fills the image) and obliquely (orthographic, so that a world shift is one image
shift everywhere). The shifts are one and two periods of the former default template, 64 noise
voxels (0.75 world units), across the streaks (y) and along them (x). An explicit 64^3 template
is the control: it must still repeat, so the test can fail.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import lic3d
from lic3d import Camera, VectorField
from lic3d.metrics import shift_correlation

SIZE = 512
#: One period of the former default template (64 voxels of max(extent) / 256), world units.
TILE = 64 * 3.0 / 256
#: What the issue asks for: below this at one and two periods.
BOUND = 0.15


def slab() -> VectorField:
    data = np.zeros((8, 64, 64, 3), dtype=np.float32)
    data[..., 0] = 1.0
    return VectorField(data, spacing=(3.0 / 63, 3.0 / 63, 0.04 / 7))


def top_camera(field: VectorField) -> Camera:
    """Straight down, the slab's middle 2.78 x 2.78 filling the image (a tile is 138 px)."""
    c = field.center
    return Camera(c + (0.0, 0.0, 1.39 / math.tan(math.radians(15.0))), c, (0.0, 1.0, 0.0))


def oblique_camera(field: VectorField) -> Camera:
    """Orthographic, 50 degrees above the slab and turned 25 degrees about z, framed as the
    top view."""
    camera = Camera.orbit(field, azimuth=25.0, elevation=50.0, projection="orthographic")
    return dataclasses.replace(camera, parallel_scale=1.39)


def pixel_shift(camera: Camera, world: np.ndarray, size: int = SIZE) -> tuple[float, float]:
    """Image shift (dx right, dy down) in pixels of a world displacement, seen by the camera
    (exact for an orthographic camera; on the focal plane for a perspective one)."""
    half_height = camera.parallel_scale
    pixel = 2.0 * half_height / size
    return float(world @ camera.right) / pixel, -float(world @ camera.up) / pixel


def correlations(frame: lic3d.Frame, camera: Camera) -> dict[str, float]:
    """Luminance correlation at 1 and 2 former tiles across (y) and along (x) the streaks."""
    out = {}
    for axis, unit in (("across", (0.0, 1.0, 0.0)), ("along", (1.0, 0.0, 0.0))):
        for periods in (1, 2):
            shift = pixel_shift(camera, periods * TILE * np.array(unit), frame.size[1])
            out[f"{axis} x{periods}"] = shift_correlation(frame, shift)
    return out


@pytest.fixture(scope="module")
def scene():
    field = slab()
    with lic3d.Renderer(size=SIZE) as r:
        yield field, r


@pytest.mark.parametrize("view", ["top", "oblique"])
def test_default_noise_does_not_repeat(scene, view):
    field, renderer = scene
    camera = top_camera(field) if view == "top" else oblique_camera(field)
    if view == "top":
        assert pixel_shift(camera, np.array([0.0, TILE, 0.0]))[1] == pytest.approx(-138, abs=1)
    frame = renderer.render(field, camera=camera)
    assert np.count_nonzero(frame.pixels[..., 3] >= 0.5) > 0.25 * SIZE**2
    found = correlations(frame, camera)
    assert max(abs(v) for v in found.values()) < BOUND, found
    # the control: the former default, a 64^3 template, repeats at exactly these shifts
    control = renderer.render(field, camera=camera, noise=lic3d.noise.dense(64))
    repeated = correlations(control, camera)
    assert min(repeated.values()) > 0.5, repeated


def test_default_template_covers_the_box():
    """The template the renderer picks has every period at least as long as the box."""
    field = slab()
    lic = lic3d.options.resolve_lic(field)
    tile = np.array(lic.noise.size) * lic.noise_scale
    assert np.all(tile >= field.extent * (1 - 1e-9))
    assert lic.noise.size == (256, 256, 32)  # a flat box needs few voxels across its thickness
