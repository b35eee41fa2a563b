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


def test_shift_correlation_finds_a_period():
    """White noise tiled with period 24 in x: 1 at the period, ~0 elsewhere; pixels below
    min_alpha are left out (here a transparent half whose colour would correlate at any
    shift); errors name the shift."""
    rng = np.random.default_rng(0)
    tile = rng.random((96, 24))
    lum = np.tile(tile, (1, 4))
    image = np.ones((96, 96, 4))
    image[..., :3] = lum[..., None]
    image[:, 48:, 3] = 0.2  # translucent: left out at min_alpha = 0.5
    image[:, 48:, :3] = 1.0
    assert metrics.shift_correlation(image, (24, 0), min_alpha=0.1) < 0.99
    assert metrics.shift_correlation(image, (-24, 0)) == pytest.approx(1.0)
    assert abs(metrics.shift_correlation(image, (12, 0))) < 0.1
    assert abs(metrics.shift_correlation(image, (0, 5))) < 0.1
    with pytest.raises(ValueError, match="shift must be smaller than the image 96 x 96"):
        metrics.shift_correlation(image, (0, 100))
    with pytest.raises(ValueError, match="fewer than 2 opaque pixel pairs"):
        metrics.shift_correlation(image, (60, 0))
