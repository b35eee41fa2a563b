"""Image metrics (no GL)."""

import numpy as np
import pytest

from lic3d import Frame, metrics


def image(seed, alpha=1.0):
    rng = np.random.default_rng(seed)
    px = np.empty((40, 50, 4))
    px[..., :3] = rng.random((40, 50, 3))
    px[..., 3] = alpha
    return px


def test_identical_images():
    a = image(0)
    assert metrics.rmse(a, a) == 0.0
    assert metrics.ssim(Frame(a), Frame(a)) == pytest.approx(1.0)


def test_rmse_of_a_constant_offset():
    a = image(1)
    a[..., :3] *= 0.5
    b = a.copy()
    b[..., :3] += 0.1
    assert metrics.rmse(a, b) == pytest.approx(np.sqrt(3 / 4) * 0.1)


def test_invisible_colour_does_not_count():
    a, b = image(2, alpha=0.0), image(3, alpha=0.0)
    assert metrics.rmse(a, b) == 0.0
    assert metrics.ssim(a, b) == pytest.approx(1.0)


def test_ssim_orders_distortions():
    a = image(4)
    rng = np.random.default_rng(9)
    small, large = a.copy(), a.copy()
    small[..., :3] = np.clip(a[..., :3] + 0.02 * rng.standard_normal(a[..., :3].shape), 0, 1)
    large[..., :3] = np.clip(a[..., :3] + 0.2 * rng.standard_normal(a[..., :3].shape), 0, 1)
    assert metrics.ssim(a, large) < metrics.ssim(a, small) < 1.0
    assert metrics.ssim(a, large) > 0.0
    assert metrics.ssim(a, image(5)) < 0.2  # unrelated noise images


def test_shape_errors():
    with pytest.raises(ValueError, match=r"images must have shape \(H, W, 4\)"):
        metrics.rmse(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)))
    with pytest.raises(ValueError, match="images must have the same shape"):
        metrics.ssim(np.zeros((4, 4, 4)), np.zeros((4, 5, 4)))
