"""Checks that catch plausible one-line bugs the other tests would pass.

Each test names the bug it was written against (injected by hand and seen caught): an opacity
correction that is ignored at the default ray step, a brick skip that lands one sample too far,
a wrong constant shared by the GPU and the reference, and a kernel read mirrored (invisible with
symmetric kernels).
"""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import Camera, TransferFunction, VectorField
from lic3d.transfer import piecewise

SEMI = TransferFunction(opacity=piecewise([(0.0, 0.0), (0.3, 0.0), (1.0, 0.7)]))


@pytest.mark.parametrize("factor", [0.6, 1.7])
def test_gpu_matches_reference_at_other_ray_steps(renderer, tornado_small, factor):
    """Bug: ``a = a_imp * density opacity`` (no correction), exact at ray_step = noise_scale."""
    ns = float(tornado_small.extent.max()) / 256
    opts = dict(texture_format="rgba32f", lic_steps=8, ray_step=factor * ns, transfer=SEMI)
    gpu = renderer.render(tornado_small, **opts)
    ref = lic3d.reference.render(tornado_small, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert gpu.pixels[..., 3].max() > 0.3
    assert np.mean(diff > 1 / 255) < 0.005 and diff.max() < 0.1


@pytest.mark.parametrize("factor", [0.37, 1.0, 2.0, 3.1])
def test_uniform_slab_alpha_is_independent_of_ray_step(renderer, factor):
    """A uniform slab of opacity a0 per noise voxel and thickness D has optical depth
    ``-ln(1 - alpha) = (D / noise_scale) (-ln(1 - a0))`` at any ray step. With per-pixel jitter
    the expected sample count is exactly D / ray_step, so the mean over pixels matches to well
    under 1%."""
    field = lic3d.datasets.uniform((6, 6, 6), direction=(1.0, 1.0, 0.0))
    a0, ns = 0.02, 1.0 / 32.0
    flat = TransferFunction(opacity=[a0, a0], density_opacity=[1.0, 1.0])
    cam = Camera(
        (0.5, 0.5, 2.0), (0.5, 0.5, 0.5), view_up=(0, 1, 0),
        projection="orthographic", parallel_scale=0.4,
    )  # fmt: skip
    frame = renderer.render(
        field, camera=cam, transfer=flat, noise_scale=ns, ray_step=factor * ns, lic_steps=2
    )
    alpha = frame.pixels[..., 3].astype(np.float64)
    assert alpha.min() > 0.3  # every pixel sees the whole slab (D = 1)
    depth = -np.log1p(-alpha).mean()
    assert depth == pytest.approx((1.0 / ns) * -np.log1p(-a0), rel=0.01)


def _wall_behind_an_empty_brick() -> VectorField:
    """Flow only at nodes x >= 10 of a 33^3 grid: brick 0 (cells 0-7 and their apron, nodes
    0-9) is empty, and the speed rises from 0 at node 9 to 1 at node 10, so the first sample
    past brick 0 (x in [8, 8 + step)) is visible whenever it lands beyond x = 9."""
    data = np.zeros((33, 33, 33, 3), np.float32)
    data[:, :, 10:] = (0.0, 1.0, 0.3)
    return VectorField(data)


@pytest.mark.parametrize("empty_space", ["bricks", "layers"])
@pytest.mark.parametrize("cells", [1.3, 1.7])
def test_first_visible_sample_past_an_empty_brick(renderer, empty_space, cells):
    """Bug: the brick skip (or a layer's count) lands one sample too far. An opaque wall right
    past an empty brick, oblique rays of steps that are not one cell, jitter on: skipping gives
    the image of no skipping, bit for bit."""
    field = _wall_behind_an_empty_brick()
    wall = TransferFunction(
        opacity=piecewise([(0.0, 0.0), (0.002, 1.0)]), density_opacity=[1.0, 1.0]
    )
    cam = Camera(
        (-40.0, 4.0, 9.0), (16.0, 16.0, 16.0), projection="orthographic", parallel_scale=12.0
    )
    opts = dict(camera=cam, transfer=wall, ray_step=cells, noise_scale=0.5, lic_steps=3)
    none = renderer.render(field, empty_space="none", counters=True, **opts)
    skipped = renderer.render(field, empty_space=empty_space, counters=True, **opts)
    assert none.pixels[..., 3].min() > 0.99  # every ray ends on the wall
    assert skipped.stats["ray_samples"] < 0.7 * none.stats["ray_samples"]  # it did skip
    assert skipped.pixels.tobytes() == none.pixels.tobytes()


@pytest.mark.parametrize("texture_format", ["rgba16f", "rgba32f"])
def test_slow_flow_is_traced(renderer, texture_format):
    """Bug: a wrong MIN_SPEED shared by the GPU and the reference. Flow at 1e-4 of the
    maximum speed (100 times MIN_SPEED) is traced at full step length, analytically."""
    data = np.zeros((9, 9, 9, 3), np.float32)
    data[...] = (1e-4, 0.0, 0.0)
    data[0, 0, 0] = (1.0, 0.0, 0.0)  # vmax = 1, far from the traced points
    field = VectorField(data, spacing=1 / 8)
    points = np.array([[0.3, 0.5, 0.5], [0.4, 0.7, 0.6]])
    opts = dict(lic_steps=10, lic_step=0.02, texture_format=texture_format)
    expected = points + [0.2, 0.0, 0.0]
    for end, steps in (
        renderer.trace(field, points, **opts),
        lic3d.reference.trace(field, points, **opts),
    ):
        np.testing.assert_array_equal(steps, 10)
        np.testing.assert_allclose(end, expected, atol=1e-5)


def test_one_sided_kernel_gpu_matches_reference(monkeypatch, tornado_small):
    """Bug: the kernel read mirrored (``kernel_weight(-sgn * j)``), invisible with symmetric
    kernels. A forward-only ramp through both implementations (a fresh Renderer: the kernel
    texture is cached by name and length)."""
    symmetric = lic3d.kernels.weights

    def forward_ramp(kernel, lic_steps):
        w = np.zeros(2 * lic_steps + 1)
        w[lic_steps:] = np.arange(lic_steps + 1, 0, -1, dtype=np.float64)
        return w / w.sum()

    points = np.random.default_rng(7).random((300, 3)) * 0.8 + 0.1
    opts = dict(kernel="box", lic_steps=12, texture_format="rgba32f", interpolation="exact")
    with lic3d.Renderer(size=(4, 4)) as r:
        monkeypatch.setattr(lic3d.kernels, "weights", forward_ramp)
        gpu = r.probe(tornado_small, points, **opts)
        ref = lic3d.reference.probe(tornado_small, points, **opts)
        monkeypatch.setattr(lic3d.kernels, "weights", lambda k, n: forward_ramp(k, n)[::-1].copy())
        mirrored = lic3d.reference.probe(tornado_small, points, **opts)
    monkeypatch.setattr(lic3d.kernels, "weights", symmetric)
    np.testing.assert_allclose(gpu, ref, atol=1e-4)
    assert np.abs(mirrored - ref).mean() > 0.1  # the test can tell the two directions apart


@pytest.mark.parametrize("integrator", ["midpoint", "rk4"])
def test_a_step_whose_stage_has_no_flow_ends_the_trace(renderer, integrator):
    """Bug: a midpoint (or RK4 stage) where the flow stops gave a zero step that was counted
    and repeated to the end of the streak, weighting rho towards one point. Such a step is
    not taken: the trace ends where Euler's would."""
    data = np.zeros((9, 9, 9, 3), np.float32)
    data[..., :5, 0] = 1.0  # +x flow up to node 4 (x = 0.5): none from x = 0.625 on
    field = VectorField(data, spacing=1 / 8)
    points = np.array([[0.55, 0.5, 0.5], [0.35, 0.3, 0.6]])
    opts = dict(lic_steps=10, lic_step=0.2, integrator=integrator, texture_format="rgba32f")
    for end, steps in (
        renderer.trace(field, points, **opts),
        lic3d.reference.trace(field, points, **opts),
    ):
        # from 0.55 the first step's midpoint (0.65) has no flow; from 0.35 the second's
        np.testing.assert_array_equal(steps, [0, 1])
        np.testing.assert_allclose(end[:, 0], [0.55, 0.55], atol=1e-6)
    frame = renderer.render(field, counters=True, **opts)
    ref = lic3d.reference.render(field, size=renderer.size, **opts)
    assert frame.stats["lic_steps"] == ref.stats["lic_steps"]
