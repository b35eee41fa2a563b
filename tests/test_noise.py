"""Noise templates: band limits, statistics, periodicity, determinism (no GL)."""

import io
import tracemalloc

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


def test_box_shaped_dense_template():
    """Edges (nx, ny, nz) = (40, 24, 16): array (16, 24, 40); the spectrum inside the band of
    each axis' own frequencies; zero mean, unit variance; one period along every axis."""
    tpl = noise.dense((40, 24, 16), rng=3)
    assert tpl.data.shape == (16, 24, 40) and tpl.size == (40, 24, 16)
    assert abs(float(tpl.data.mean())) < 1e-6
    assert float(tpl.data.std()) == pytest.approx(1.0, abs=1e-5)
    power = np.abs(np.fft.fftn(tpl.data.astype(np.float64))) ** 2
    fz, fy, fx = np.meshgrid(*(np.fft.fftfreq(n) for n in (16, 24, 40)), indexing="ij")
    f = np.sqrt(fx**2 + fy**2 + fz**2)
    inside = (f >= 0.125) & (f < 0.25)
    assert power[~inside].sum() < 1e-10 * power.sum()
    assert np.count_nonzero(power[inside] > 1e-6 * power.max()) > 0.99 * inside.sum()


def test_dense_spectrum_is_white_inside_the_band():
    """The modes with f_x = 0 (where irfftn keeps only the Hermitian part of what it is given)
    have the power of the others: without the sqrt(2) of the construction they had half."""
    tpl = noise.dense(64, rng=1)
    power = np.abs(np.fft.rfftn(tpl.data.astype(np.float64))) ** 2
    mask = noise._band_mask((64, 64, 64), 0.125, 0.25)
    plane, rest = power[..., 0][mask[..., 0]], power[..., 1:][mask[..., 1:]]
    assert plane.size > 500
    assert 0.8 < plane.mean() / rest.mean() < 1.25  # measured 1.02; a bin's power is chi^2_2


def test_domain_size_covers_the_box():
    """Every period is at least the box along its axis (no two points of the box see the same
    noise), edges are multiples of 8 and at least 32, and the default budget holds."""
    for extent, scale in [
        ((3.0, 3.0, 0.04), 3 / 256),
        ((1.0, 1.0, 1.0), 1 / 256),
        ((2.0, 1.0, 0.5), 2 / 256),
        ((1.0, 0.3, 0.2), 1 / 300),
        ((5.0, 1e-3, 0.0), 5 / 200),
    ]:
        edges = np.array(noise.domain_size(extent, scale))
        assert np.all(edges * scale >= np.array(extent) * (1 - 1e-9)), (extent, edges)
        assert np.all(edges % 8 == 0) and np.all(edges >= noise.DOMAIN_MIN_EDGE)
        assert np.prod(edges) <= noise.DOMAIN_VOXELS
        assert np.all(edges < np.maximum(np.array(extent) / scale, 32) + 8)  # no larger
    assert noise.domain_size((1, 1, 1), 1 / 256) == (256, 256, 256)
    assert noise.domain_size((3, 3, 0.04), 3 / 256) == (256, 256, 32)
    assert noise.domain_size((0, 0, 0), 1.0) == (32, 32, 32)


def test_domain_size_beyond_the_budget_scales_every_edge_alike():
    """Noise finer than max(extent) / 256 on a cube: the budget caps the template, which then
    repeats (the same number of times along each axis); edges stop at 512."""
    edges = noise.domain_size((1.0, 1.0, 1.0), 1 / 1024)
    assert edges == (256, 256, 256)
    edges = noise.domain_size((1.0, 0.5, 0.5), 1 / 1024)
    assert np.prod(edges) <= noise.DOMAIN_VOXELS and edges[1] == edges[2]
    assert abs(edges[0] - 2 * edges[1]) <= 8  # the ratio of the box, up to the rounding to 8
    assert noise.domain_size((1.0, 0.01, 0.01), 1 / 4096)[0] == 512


def test_domain_size_of_extreme_ratios():
    """A box of 1e600 noise voxels (the ratio overflows float64) gets the budget's template,
    as any box far finer than the budget; a voxel larger than the box the smallest one."""
    assert noise.domain_size((1e300, 1e300, 1e300), 1e-300) == (256, 256, 256)
    edges = noise.domain_size((1e300, 1.0, 1e-300), 1e-300)
    assert np.prod(edges) <= noise.DOMAIN_VOXELS and edges[2] == noise.DOMAIN_MIN_EDGE
    assert edges[0] == edges[1]  # both beyond any edge: scaled alike
    assert noise.domain_size((1.0, 1.0, 1.0), 1e300) == (32, 32, 32)


def test_for_domain_makes_the_named_kind():
    dense = noise.for_domain((1.0, 0.5, 0.25), 1 / 128)
    assert dense.kind == "dense" and dense.size == (128, 64, 32) and dense.band == (0.125, 0.25)
    assert noise.for_domain((1.0, 0.5, 0.25), 1 / 128) is dense  # cached: one texture
    sparse = noise.for_domain((1.0, 0.5, 0.25), 1 / 128, kind="sparse")
    assert sparse.kind == "sparse" and sparse.size == (128, 64, 32)
    assert sparse.params["points"] == noise.default_points((128, 64, 32)) == 64
    with pytest.raises(ValueError, match="noise must be one of 'dense', 'sparse'"):
        noise.for_domain((1, 1, 1), 0.1, kind="white")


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


@pytest.mark.parametrize("size", [3, 1000, 16.5, True, (8, 8), (8, 8, 600), (8, 2, 8), "64"])
def test_dense_size_errors(size):
    with pytest.raises(ValueError, match="size"):
        noise.dense(size)


def test_template_validation():
    with pytest.raises(ValueError, match=r"\(nz, ny, nx\) with every edge >= 2"):
        lic3d.NoiseTemplate(np.zeros((4, 4, 1)))
    assert lic3d.NoiseTemplate(np.zeros((4, 3, 5))).size == (5, 3, 4)  # (nx, ny, nz)
    with pytest.raises(ValueError, match="finite"):
        lic3d.NoiseTemplate(np.full((4, 4, 4), np.nan))


@pytest.mark.parametrize("shape", [(3, 4, 5), (6, 2, 3), (2, 5, 7)])
def test_autocorrelation_is_the_mean_product_of_the_trilinear_noise(shape):
    """R~(d) = mean over positions a of N~(a) N~(a + d e_x), by exact quadrature: on each piece
    where both factors are linear (cells split at the lag's fraction along x) the product is
    quadratic per axis, integrated exactly by 2 Gauss points; boxes of odd and even edges."""
    from scipy import ndimage

    tpl = noise.NoiseTemplate(np.random.default_rng(5).standard_normal(shape))
    data = tpl.data.astype(np.float64)
    nz, ny, nx = shape
    gauss = np.array([0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)])
    lags = np.array([0.0, 0.3, 1.0, 1.7, -1.2, nx + 0.4])
    got = tpl.autocorrelation(lags)
    for d, value in zip(lags, got, strict=True):
        cut = 1.0 - (d - np.floor(d))  # the second factor's kink inside each cell
        pieces = [(0.0, cut), (cut, 1.0)] if 0 < cut < 1 else [(0.0, 1.0)]
        x = np.concatenate(
            [np.arange(nx)[:, None] + a + (b - a) * gauss[None, :] for a, b in pieces], axis=1
        )
        wx = np.concatenate([np.full(2, (b - a) / 2) for a, b in pieces])
        k, j, i = np.meshgrid(
            (np.arange(nz)[:, None] + gauss).ravel(),
            (np.arange(ny)[:, None] + gauss).ravel(),
            x.ravel(),
            indexing="ij",
        )
        weight = np.tile(wx, nx) / (4 * nx * ny * nz)  # mean over the tile

        def recon(shift, k=k, j=j, i=i):
            coords = np.stack([k.ravel(), j.ravel(), i.ravel() + shift])
            values = ndimage.map_coordinates(data, coords, order=1, mode="grid-wrap")
            return values.reshape(k.shape)

        brute = float(np.sum(recon(0.0) * recon(d) * weight))
        assert value == pytest.approx(brute, abs=1e-6), (d, value, brute)


def test_lic_std_predicts_uniform_flow_lic():
    """The predicted std of rho matches the std of the reference LIC along straight lines."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    tpl = noise.dense(32, rng=2)
    rng = np.random.default_rng(0)
    # every streamline stays inside [0, 1] (at most 10 steps of 1/64 either way)
    pts = np.column_stack([0.2 + 0.6 * rng.random(8000), rng.random(8000), rng.random(8000)])
    for steps, h in [(0, 1.0), (10, 1.0), (20, 0.5)]:
        opts = dict(noise=tpl, noise_scale=1 / 64, lic_steps=steps, lic_step=h / 64)
        rho = lic3d.reference.probe(field, pts, **opts)
        w = lic3d.kernels.weights("gaussian", steps)
        predicted = noise.lic_std(tpl, w, h)
        # measured: within 2% for seeds 0..7 (points at one x gave up to 11%: fewer samples)
        assert np.std(rho) == pytest.approx(predicted, rel=0.03)


# -- sparse noise -----------------------------------------------------------------------------
def local_maxima(data: np.ndarray, threshold: float) -> np.ndarray:
    """Voxels above ``threshold`` that exceed all 26 periodic neighbours."""
    peak = data > threshold
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx or dy or dz:
                    peak &= data > np.roll(data, (dz, dy, dx), axis=(0, 1, 2))
    return np.argwhere(peak)


@pytest.mark.parametrize("points", [8, 20, 40])
def test_sparse_blob_count_is_the_point_count(points):
    """Halton points are well separated (these sets: at least 4.9 voxels apart, about 5
    sigma), so every point is one blob with its own maximum."""
    tpl = noise.sparse(32, points=points, sigma=1.0, rng=2)
    assert tpl.kind == "sparse" and tpl.params == {
        "size": (32,) * 3,
        "points": points,
        "sigma": 1.0,
    }
    assert abs(float(tpl.data.mean())) < 1e-5
    assert float(tpl.data.std()) == pytest.approx(1.0, abs=1e-5)
    assert len(local_maxima(tpl.data, float(tpl.data.mean()))) == points


def test_sparse_points_follow_the_shifted_halton_sequence():
    from scipy.stats import qmc

    tpl = noise.sparse(32, points=20, sigma=0.75, rng=4)
    shift = np.random.default_rng(4).random(3)
    halton = qmc.Halton(d=3, scramble=False)
    halton.fast_forward(1)
    expected = np.floor(np.mod(halton.random(20) + shift, 1.0) * 32).astype(int) % 32
    peaks = local_maxima(tpl.data, 0.0)[:, ::-1]  # (x, y, z)
    assert sorted(map(tuple, peaks)) == sorted(map(tuple, expected))


@pytest.mark.parametrize("sigma", [0.75, 1.0, 2.0, 3.0])
def test_sparse_blob_width_is_sigma(sigma):
    """One blob is the separable kernel ifft(exp(-sigma^2 k^2 / 2)) per axis: a Gaussian of
    width sigma up to the spectrum's truncation at the Nyquist frequency, exp(-sigma^2 pi^2/2)
    (0.6% at sigma = 1)."""
    tpl = noise.sparse(32, points=1, sigma=sigma, rng=0)
    data = tpl.data.astype(np.float64)
    k, j, i = np.unravel_index(np.argmax(data), data.shape)
    profile = np.roll(data[k, j, :], -i)
    kernel = np.fft.ifft(np.exp(-0.5 * sigma**2 * (2 * np.pi * np.fft.fftfreq(32)) ** 2)).real
    # affine normalisation: profile = a * kernel + b
    a, b = np.polyfit(kernel, profile, 1)
    np.testing.assert_allclose(profile, a * kernel + b, atol=1e-5)
    if sigma < 1:
        return  # sub-voxel blobs are band-limited, not Gaussian (documented in sparse())
    truncation = 2 * np.exp(-(sigma**2) * np.pi**2 / 2)
    for m in range(2):
        ratio = kernel[m + 1] / kernel[m]
        gauss = np.exp(-(2 * m + 1) / (2 * sigma**2))
        assert ratio == pytest.approx(gauss, rel=max(truncation, 1e-4))
    # and a blob is isotropic
    assert data[(k + 1) % 32, j, i] == pytest.approx(data[k, (j + 1) % 32, i], rel=1e-5)


def test_sparse_is_periodic_and_density_controlled():
    tpl = noise.sparse(32, points=200, sigma=1.5, rng=1)
    data = tpl.data.astype(np.float64)
    for axis in range(3):
        seam = np.take(data, 0, axis) - np.take(data, -1, axis)
        inner = np.diff(data, axis=axis)
        assert 0.8 < np.sqrt(np.mean(seam**2)) / np.sqrt(np.mean(inner**2)) < 1.2
    assert noise.sparse(64).params["points"] == noise.default_points(64) == 64


def test_sparse_deterministic_and_seeded():
    a = noise.sparse(16, points=10, rng=3)
    assert a is noise.sparse(16, points=10, rng=3)
    c = noise.sparse(16, points=10, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a.data, c.data)
    assert not np.array_equal(a.data, noise.sparse(16, points=10, rng=4).data)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"points": 0}, "points must be"),
        ({"points": 16**3 + 1}, "points must be"),
        ({"sigma": 0.2}, "sigma must be"),
        ({"sigma": 5.0}, "sigma must be"),
        ({"size": 2}, "size must be"),
    ],
)
def test_sparse_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        noise.sparse(**{"size": 16, **kwargs})


# -- gradients and quantisation -------------------------------------------------------------
def sine_template(n=(16, 16, 16), freq=(2, 1, 3)):
    """N = sin(2 pi (a x / nx + b y / ny + c z / nz)) at voxel indices: one Fourier mode of an
    (nz, ny, nx) template."""
    nx, ny, nz = n
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    phase = 2 * np.pi * (freq[0] * i / nx + freq[1] * j / ny + freq[2] * k / nz)
    return noise.NoiseTemplate(np.sin(phase)), phase


@pytest.mark.parametrize("n", [(16, 16, 16), (12, 20, 8)], ids=["cube", "box"])
def test_spectral_gradient_matches_analytic_sine(n):
    tpl, phase = sine_template(n)
    freq = np.array([2, 1, 3])
    for scale in (1.0, 0.25):
        grad = tpl.gradient(noise_scale=scale)
        expected = np.cos(phase)[..., None] * (2 * np.pi * freq / np.array(n)) / scale
        assert grad.shape == (n[2], n[1], n[0], 3) and grad.dtype == np.float32
        np.testing.assert_allclose(grad, expected, atol=2e-6 / scale)
    # central differences are off by sin(kh)/(kh): the spectral gradient is the exact one
    central = (np.roll(tpl.data, -1, axis=2) - np.roll(tpl.data, 1, axis=2)) / 2
    assert np.abs(central - tpl.gradient()[..., 0]).max() > 0.01


def test_spectral_gradient_drops_the_nyquist_mode():
    n = 8
    i = np.arange(n)
    nyquist = np.broadcast_to(np.cos(np.pi * i), (n, n, n))  # (-1)^i along x
    grad = noise.NoiseTemplate(nyquist).gradient()
    np.testing.assert_allclose(grad, 0.0, atol=1e-6)


def test_spectral_gradient_drops_the_nyquist_mode_of_every_even_axis():
    """(-1)^j along y (or z) times a smooth mode along x: the Nyquist factor has no derivative,
    the smooth one its exact one, on a box with odd and even edges (nx, ny, nz) = (5, 4, 6)."""
    nx, ny, nz = 5, 4, 6
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    smooth = 2 * np.pi * i / nx
    for axis, sign in ((1, (-1.0) ** j), (2, (-1.0) ** k)):
        grad = noise.NoiseTemplate(sign * np.cos(smooth)).gradient()
        np.testing.assert_allclose(grad[..., 0], -sign * np.sin(smooth) * 2 * np.pi / nx, atol=1e-5)
        np.testing.assert_allclose(grad[..., axis], 0.0, atol=1e-5)


def test_dense_gradient_is_consistent_with_the_noise_spectrum():
    """Parseval: mean |grad N|^2 = sum |k|^2 |N^|^2 / n^6, for a band-limited template."""
    tpl = noise.dense(32, rng=2)
    spec = np.abs(np.fft.fftn(tpl.data.astype(np.float64))) ** 2
    k2 = (2 * np.pi * radial_frequency(32)) ** 2
    expected = (k2 * spec).sum() / 32**6
    grad = tpl.gradient().astype(np.float64)
    assert np.mean(np.sum(grad**2, axis=-1)) == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize(
    ("fmt", "bound"), [("unorm8", 0.5 / 127), ("float16", 2.0**-11), ("float32", 1e-7)]
)
@pytest.mark.parametrize("gradient", [False, True])
def test_noise_quantisation_error_bounds(fmt, bound, gradient):
    tpl = noise.dense(16, rng=6)
    texels, (s_n, s_g) = tpl.texture_data(fmt, gradient=gradient)
    assert texels.shape == ((16,) * 3 + ((4,) if gradient else ()))
    assert texels.dtype == {"unorm8": np.uint8, "float16": np.float16, "float32": np.float32}[fmt]
    assert s_n == pytest.approx(np.abs(tpl.data).max())
    decoded = tpl.decoded(fmt, gradient=gradient)
    values = (
        tpl.data if not gradient else np.concatenate([tpl.gradient(), tpl.data[..., None]], axis=-1)
    )
    scales = s_n if not gradient else np.array([s_g, s_g, s_g, s_n])
    err = np.abs(decoded - values) / scales
    assert err.max() <= bound * (1 + 1e-6)
    if fmt == "unorm8":
        assert err.max() > 0.5 * bound  # the bound is tight: rounding, not truncation
        assert abs(float(np.mean(decoded - values))) < 1e-3 * float(np.max(scales))  # unbiased


def test_gradient_quantisation_uses_one_global_scale():
    """LIC is linear, so grad LIC(N) = LIC(grad N) needs one scale for every voxel."""
    tpl = noise.dense(16, rng=6)
    texels, (_, s_g) = tpl.texture_data("float32", gradient=True)
    np.testing.assert_allclose(texels[..., :3] * s_g, tpl.gradient(), atol=1e-6)
    assert s_g == pytest.approx(float(np.abs(tpl.gradient()).max()))


# -- caching ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "edges"),
    [
        (lambda d: noise.sparse(16, points=30, rng=11, cache_dir=d), "16x16x16"),
        (lambda d: noise.dense((8, 12, 16), rng=11, cache_dir=d), "8x12x16"),
    ],
    ids=["cube", "box"],
)
def test_disk_cache_round_trip(tmp_path, monkeypatch, make, edges):
    """The file is named by the edges (nx, ny, nz) and read back, not made again, for a box
    too (its array is (nz, ny, nx))."""
    noise._MEMORY.clear()
    a = make(tmp_path)
    assert a.params["size"] == tuple(int(n) for n in edges.split("x")) == a.size
    files = list(tmp_path.glob(f"lic3d-noise-{a.kind}-{edges}-*.npy"))
    assert len(files) == 1
    noise._MEMORY.clear()  # a new process: only the disk cache remains

    def fail(*args, **kwargs):
        raise AssertionError("the FFT ran although the template was on disk")

    monkeypatch.setattr(noise, "_irfftn", fail)
    b = make(tmp_path)
    np.testing.assert_array_equal(a.data, b.data)
    assert b.seed == 11 and b.params == a.params


def test_disk_cache_distinguishes_parameters_and_recovers_from_bad_files(tmp_path):
    noise._MEMORY.clear()
    a = noise.dense(16, rng=1, cache_dir=tmp_path)
    b = noise.dense(16, band=(0.1, 0.3), rng=1, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 2
    assert not np.array_equal(a.data, b.data)
    for path in tmp_path.glob("*.npy"):
        path.write_bytes(b"truncated")
    noise._MEMORY.clear()
    c = noise.dense(16, rng=1, cache_dir=tmp_path)
    np.testing.assert_array_equal(a.data, c.data)


def test_generator_seeded_noise_is_not_cached(tmp_path):
    noise.dense(16, rng=np.random.default_rng(1), cache_dir=tmp_path)
    assert not list(tmp_path.iterdir())


def test_memory_cache_is_bounded_in_bytes(monkeypatch):
    monkeypatch.setattr(noise, "_MEMORY_BYTES", 3 * 16**3 * 4)  # room for three 16^3 templates
    noise._MEMORY.clear()
    first = noise.dense(16, rng=100)
    for seed in range(101, 104):
        noise.dense(16, rng=seed)
    assert len(noise._MEMORY) == 3
    assert noise.dense(16, rng=100) is not first  # evicted, generated again (same values)
    np.testing.assert_array_equal(noise.dense(16, rng=100).data, first.data)


@pytest.mark.parametrize(
    "content",
    [b"", b"\x93NUMPY garbage", "nan", "complex"],
    ids=["empty", "garbage", "nan", "complex"],
)
def test_unusable_cache_files_are_regenerated(tmp_path, content):
    noise._MEMORY.clear()
    good = noise.dense(16, rng=21, cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.npy")
    if content == "nan":
        np.save(path, np.full((16, 16, 16), np.nan, np.float32))
    elif content == "complex":
        np.save(path, np.zeros((16, 16, 16), np.complex64))
    else:
        path.write_bytes(content)
    noise._MEMORY.clear()
    again = noise.dense(16, rng=21, cache_dir=tmp_path)
    np.testing.assert_array_equal(again.data, good.data)
    np.testing.assert_array_equal(np.load(path), good.data)  # and the file is mended


@pytest.mark.parametrize("shape", [(2**20,) * 3, (512, 512, 512)], ids=["10-PiB", "512-MiB"])
def test_cache_file_with_a_lying_header_is_regenerated(tmp_path, shape):
    """A small cache file whose header claims a huge array is a miss, found from the header."""
    noise._MEMORY.clear()
    good = noise.dense(16, rng=1, cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.npy")
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f4", "fortran_order": False, "shape": shape}
    )
    path.write_bytes(header.getvalue() + bytes(97))
    assert path.stat().st_size < 300
    noise._MEMORY.clear()
    tracemalloc.start()
    try:
        again = noise.dense(16, rng=1, cache_dir=tmp_path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20  # generating a 16^3 template takes about 1 MiB
    np.testing.assert_array_equal(again.data, good.data)
    np.testing.assert_array_equal(np.load(path), good.data)  # and the file is mended


def test_concurrent_cache_writers_do_not_collide(tmp_path):
    """Threads generating the same template each write through their own temporary file."""
    import threading

    barrier = threading.Barrier(4)
    errors, results = [], []

    def work():
        barrier.wait()
        try:
            results.append(noise.sparse(32, points=20, rng=np.int64(77), cache_dir=tmp_path))
        except Exception as exc:
            errors.append(exc)

    for _ in range(3):
        noise._MEMORY.clear()
        for p in tmp_path.iterdir():
            p.unlink()
        threads = [threading.Thread(target=work) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert not errors
    assert [p.suffix for p in tmp_path.iterdir()] == [".npy"]  # no temporary file left behind
    assert all(np.array_equal(r.data, results[0].data) for r in results)


def test_memory_bound_counts_derived_arrays():
    tpl = noise.NoiseTemplate(np.zeros((8, 8, 8)))
    before = tpl.nbytes
    tpl.gradient()
    assert tpl.nbytes == before + 3 * before


def test_copies_and_unpickled_templates_get_a_new_uid():
    import copy
    import pickle

    tpl = noise.dense(8, rng=1)
    for other in (copy.copy(tpl), pickle.loads(pickle.dumps(tpl))):
        assert other.uid != tpl.uid
        np.testing.assert_array_equal(other.data, tpl.data)


def test_render_options_are_checked_before_the_template_is_made(monkeypatch):
    """The box-sized template costs 0.4 s at 256^3: a render option that is wrong whatever
    the noise is refused before it is made."""
    from lic3d.options import resolve_render

    def made(*args, **kwargs):
        raise AssertionError("the noise template was made before the options were checked")

    monkeypatch.setattr(noise, "for_domain", made)
    field = lic3d.datasets.tornado(8)
    for bad in (dict(early_termination=5), dict(culling="most"), dict(camera="front"),
                dict(debug="levels", noise_mode="fixed"), dict(ray_step=-1.0),
                dict(background="nope")):  # fmt: skip
        with pytest.raises(ValueError):
            resolve_render(field, **bad)
