"""noise_mode="adaptive": octave levels of the template chosen by the pixel footprint.

Level l reads N(2^-l (r + dr_l)); an evaluation with footprint ratio s = 2^(i + phi) blends
levels i and i + 1 with weights cos and sin of pi phi / 2 and takes LIC steps s times as long
(docs/math.md section 3). The GPU and the reference share the definition; "fixed" is untouched.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import lic3d
from lic3d import Camera
from lic3d.derived import NoiseLevels

FIELD = lic3d.datasets.tornado(24)
POINTS = np.random.default_rng(1).random((300, 3)) * 0.9 + 0.05
OPTS = dict(lic_steps=10, noise_mode="adaptive")


def test_the_base_level_is_the_fixed_noise(renderer):
    """s <= 1 is level 0 with no shift and the base step: the fixed noise, bit for bit."""
    fixed = renderer.probe(FIELD, POINTS, lic_steps=10)
    for s in (None, 1.0, 0.25):
        np.testing.assert_array_equal(renderer.probe(FIELD, POINTS, s_depth=s, **OPTS), fixed)
    np.testing.assert_allclose(
        lic3d.reference.probe(FIELD, POINTS, s_depth=1.0, **OPTS),
        lic3d.reference.probe(FIELD, POINTS, lic_steps=10),
        atol=1e-12,
    )


@pytest.mark.parametrize("s", [1.5, 2.0, 2 * math.sqrt(2), 7.3, 1000.0])
def test_probe_matches_the_reference(renderer, s):
    gpu = renderer.probe(FIELD, POINTS, s_depth=s, **OPTS)
    ref = lic3d.reference.probe(FIELD, POINTS, s_depth=s, **OPTS)
    assert np.abs(gpu - ref).max() < 1e-4  # measured 1.3e-5 (fixed: the same)
    assert np.abs(gpu - renderer.probe(FIELD, POINTS, lic_steps=10)).max() > 0.1  # not level 0


def test_probe_per_point_levels_and_gradient(renderer):
    """One footprint ratio per point; the gradient of level l carries its factor 2^-l."""
    s = np.geomspace(1.0, 50.0, len(POINTS))
    gpu = renderer.probe(FIELD, POINTS, s_depth=s, gradient=True, **OPTS)
    ref = lic3d.reference.probe(FIELD, POINTS, s_depth=s, gradient=True, **OPTS)
    scale = np.abs(ref[:, :3]).max()
    assert np.abs(gpu[:, :3] - ref[:, :3]).max() < 2e-3 * scale  # float32 traces
    assert np.abs(gpu[:, 3] - ref[:, 3]).max() < 1e-4
    one = lic3d.reference.probe(FIELD, POINTS[:5], s_depth=s[:5], gradient=True, **OPTS)
    np.testing.assert_allclose(one, ref[:5], atol=1e-12)  # per point, not per batch


def test_lic_step_scales_with_s(renderer):
    """The trace of one evaluation takes steps s times lic_step (straight flow: exact)."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    start = np.array([[0.1, 0.5, 0.5]])
    lic = lic3d.options.resolve_lic(field, noise_mode="adaptive", lic_steps=4, lic_step=0.02)
    scene = lic3d.reference.lic.Scene(field, lic)
    blend = scene.blend(np.array([3.0]))
    zero = np.zeros(1)
    end, steps = scene.side(start, np.array([[1.0, 0, 0]]), 1, zero, zero.copy(), blend)
    assert steps[0] == 4 and end[0, 0] == pytest.approx(0.1 + 4 * 3 * 0.02)


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_render_matches_the_reference(renderer, projection):
    camera = Camera.orbit(FIELD, projection=projection, distance=6.0)  # far: s about 3..5
    gpu = renderer.render(FIELD, camera=camera, noise_mode="adaptive", lic_steps=10)
    ref = lic3d.reference.render(
        FIELD, camera=camera, size=(48, 48), noise_mode="adaptive", lic_steps=10
    )
    assert gpu.rgba[..., 3].any()
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3  # measured 2e-5
    fixed = renderer.render(FIELD, camera=camera, lic_steps=10)
    assert np.abs(gpu.pixels - fixed.pixels).max() > 0.1


def test_contrast_is_the_same_between_levels():
    """z = rho / rho_std has unit spread at phi = 0 and phi = 1/2 (weights cos, sin: disjoint
    bands are uncorrelated); the weights (1 - phi, phi) would lose 29% at phi = 1/2."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    rng = np.random.default_rng(0)
    pts = np.column_stack([0.45 + 0.1 * rng.random(6000), rng.random(6000), rng.random(6000)])
    opts = dict(noise_mode="adaptive", noise_scale=1 / 64, lic_steps=6, lic_step=1 / 256)
    lic = lic3d.options.resolve_lic(field, **opts)
    levels = NoiseLevels.of(field, lic)
    spread = {}
    for phi in (0.0, 0.5):
        s = 2.0 ** (1.0 + phi)
        rho = lic3d.reference.probe(field, pts, s_depth=s, **opts)
        spread[phi] = float(np.std(rho) / levels.rho_std(np.array([phi]))[0])
    assert spread[0.0] == pytest.approx(1.0, abs=0.1)
    assert spread[0.5] == pytest.approx(spread[0.0], rel=0.1), spread
    naive = (0.5**2 + 0.5**2) ** 0.5  # the variance the linear weights keep of disjoint bands
    assert abs(naive * spread[0.5] - spread[0.0]) > 0.2


def test_errors_of_s_depth(renderer):
    with pytest.raises(ValueError, match="s_depth sets the noise level of noise_mode='adaptive'"):
        renderer.probe(FIELD, POINTS, s_depth=2.0)
    with pytest.raises(ValueError, match="s_depth must be finite and > 0"):
        renderer.probe(FIELD, POINTS, s_depth=np.nan, noise_mode="adaptive")
    with pytest.raises(ValueError, match=r"s_depth must be a number or one per point \(300\)"):
        renderer.probe(FIELD, POINTS, s_depth=[1.0, 2.0], noise_mode="adaptive")
