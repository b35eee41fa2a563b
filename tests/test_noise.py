"""Noise templates: band limits, statistics, periodicity, determinism (no GL)."""

import numpy as np
import pytest

import lic3d
from lic3d import noise


def radial_frequency(n):
    f = np.fft.fftfreq(n)
    return np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + f[None, None, :] ** 2)


@pytest.mark.parametrize("band", [(0.125, 0.25), (0.05, 0.1), (0.2, 0.45)])
def test_dense_spectrum_inside_band(band):
    tpl = noise.dense(32, band=band, rng=3)
    power = np.abs(np.fft.fftn(tpl.data.astype(np.float64))) ** 2
    f = radial_frequency(32)
    inside = (f >= band[0]) & (f < band[1])
    # float32 storage leaves ~1e-14 of the energy outside; a leaky filter would leave far more
    assert power[~inside].sum() < 1e-10 * power.sum()


def test_dense_statistics_and_shape():
    tpl = noise.dense(48, rng=1)
    assert tpl.data.shape == (48, 48, 48) and tpl.data.dtype == np.float32
    assert abs(float(tpl.data.mean())) < 1e-6
    assert float(tpl.data.std()) == pytest.approx(1.0, abs=1e-5)
    assert not tpl.data.flags.writeable


def test_dense_is_periodic():
    """The jump across the tile seam is as large as any jump between neighbours, no larger."""
    data = noise.dense(32, rng=5).data.astype(np.float64)
    for axis in range(3):
        seam = np.take(data, 0, axis) - np.take(data, -1, axis)
        inner = np.diff(data, axis=axis)
        ratio = np.sqrt(np.mean(seam**2)) / np.sqrt(np.mean(inner**2))
        assert 0.85 < ratio < 1.15
    # a non-periodic control (the same noise cropped) fails this test
    cropped = data[:24, :24, :24]
    seam = cropped[0] - cropped[-1]
    assert np.sqrt(np.mean(seam**2)) > 1.3 * np.sqrt(np.mean(np.diff(cropped, axis=0) ** 2))


def test_dense_deterministic_and_cached():
    a = noise.dense(16, rng=7)
    b = noise.dense(16, rng=7)
    assert a is b
    c = noise.dense(16, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a.data, c.data)
    assert not np.array_equal(a.data, noise.dense(16, rng=8).data)


@pytest.mark.parametrize(
    ("band", "match"),
    [
        ((0.0, 0.2), "0 < lo < hi < 0.5"),
        ((0.3, 0.2), "0 < lo < hi < 0.5"),
        ((0.2, 0.5), "0 < lo < hi < 0.5"),
        ((0.1,), "band must be"),
        ((0.01, 0.02), "holds no frequency"),
    ],
)
def test_dense_band_errors(band, match):
    with pytest.raises(ValueError, match=match):
        noise.dense(8, band=band)


@pytest.mark.parametrize("size", [3, 1000, 16.5, True])
def test_dense_size_errors(size):
    with pytest.raises(ValueError, match="size"):
        noise.dense(size)


def test_template_validation():
    with pytest.raises(ValueError, match=r"\(n, n, n\)"):
        lic3d.NoiseTemplate(np.zeros((4, 4, 5)))
    with pytest.raises(ValueError, match="finite"):
        lic3d.NoiseTemplate(np.full((4, 4, 4), np.nan))


def test_lic_std_predicts_uniform_flow_lic():
    """The predicted std of rho matches the std of the reference LIC along straight lines."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    tpl = noise.dense(32, rng=2)
    rng = np.random.default_rng(0)
    pts = np.column_stack([np.full(4000, 0.5), rng.random(4000), rng.random(4000)])
    for steps, h in [(0, 1.0), (10, 1.0), (20, 0.5)]:
        opts = dict(noise=tpl, noise_scale=1 / 64, lic_steps=steps, lic_step=h / 64)
        rho = lic3d.reference.probe(field, pts, **opts)
        w = lic3d.kernels.weights("gaussian", steps)
        predicted = noise.lic_std(tpl, w, h)
        assert np.std(rho) == pytest.approx(predicted, rel=0.05)
