"""Contrast enhancement (``contrast=``, :mod:`lic3d.contrast`): analytic oracles of each mode,
what is kept (hue, alpha, background), degenerate images, and the render, reference and CLI
paths against :func:`lic3d.contrast.enhance`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import TransferFunction, cli
from lic3d.contrast import BINS, LUMA, enhance, mappings, recolour
from lic3d.frame import over
from lic3d.transfer import piecewise

MODES = ("stretch", "equalize", "clahe")


def _grey(y: np.ndarray, alpha=1.0) -> np.ndarray:
    """Straight RGBA (H, W, 4) float64 of grey luminance ``y`` (H, W)."""
    alpha = np.broadcast_to(np.asarray(alpha, dtype=np.float64), y.shape)
    return np.stack([y, y, y, alpha], axis=-1)


def _lum(image: np.ndarray) -> np.ndarray:
    return np.asarray(image, dtype=np.float64)[..., :3] @ LUMA


def _colours(rng, shape=(40, 50)) -> np.ndarray:
    """Random straight RGBA: random colours, alpha in (0, 1] with a quarter of pixels 0."""
    rgba = rng.random((*shape, 4))
    rgba[..., 3] = np.where(rng.random(shape) < 0.25, 0.0, 0.05 + 0.95 * rgba[..., 3])
    return rgba


# -- the modes' oracles ----------------------------------------------------------------------------
def test_equalize_gives_a_uniform_histogram():
    """Luminance u^2 (u uniform) equalises to a uniform luminance, within the binning."""
    rng = np.random.default_rng(1)
    u = (np.arange(256 * 256) + 0.5) / (256 * 256)
    y = rng.permutation(u**2).reshape(256, 256)
    before, _ = np.histogram(y, bins=16, range=(0, 1))
    assert before.max() > 4 * before.min()  # far from uniform
    out = _lum(enhance(_grey(y), "equalize"))
    counts, _ = np.histogram(out, bins=16, range=(0, 1))
    np.testing.assert_allclose(counts, y.size / 16, rtol=0.01)
    # the mapping is monotonic: the order of luminances is kept
    order = np.argsort(y, axis=None)
    assert np.all(np.diff(out.reshape(-1)[order]) >= -1e-12)


def test_equalize_weighs_pixels_by_alpha():
    """Each covered pixel counts with its alpha: the alpha-weighted histogram comes out
    uniform; the plain one does not where alpha and luminance are correlated."""
    rng = np.random.default_rng(2)
    y = rng.random((200, 200))
    alpha = 0.05 + 0.95 * y  # bright pixels are more opaque
    out = _lum(enhance(_grey(y, alpha), "equalize"))
    weighted, _ = np.histogram(out, bins=10, range=(0, 1), weights=alpha)
    np.testing.assert_allclose(weighted, alpha.sum() / 10, rtol=0.02)
    plain, _ = np.histogram(out, bins=10, range=(0, 1))
    assert plain[0] > 1.5 * plain[-1]


def test_stretch_maps_the_percentiles_to_0_and_1():
    rng = np.random.default_rng(3)
    y = 0.2 + 0.5 * rng.random((60, 70)) ** 2
    for alpha in (1.0, 0.4):  # equal weights: NumPy's percentiles
        lo, hi = np.percentile(y, [5, 90])
        out = _lum(enhance(_grey(y, alpha), "stretch", limits=(5, 90)))
        np.testing.assert_allclose(out, np.clip((y - lo) / (hi - lo), 0, 1), atol=1e-12)
        assert np.mean(out <= 1e-12) == pytest.approx(0.05, abs=1 / y.size)
        assert np.mean(out >= 1 - 1e-12) == pytest.approx(0.10, abs=1 / y.size)
    lo, hi = np.percentile(y, [1, 99])  # the default limits
    out = _lum(enhance(_grey(y), "stretch"))
    np.testing.assert_allclose(out, np.clip((y - lo) / (hi - lo), 0, 1), atol=1e-12)


def test_clahe_with_one_tile_and_no_clip_limit_is_equalize():
    rgba = _colours(np.random.default_rng(4))
    rgba[..., :3] = 0.3 + 0.2 * rgba[..., :3]  # a narrow histogram: the clip limit matters
    one = enhance(rgba, "clahe", tiles=1, clip=math.inf)
    assert np.array_equal(one, enhance(rgba, "equalize"))
    assert not np.array_equal(one, enhance(rgba, "clahe", tiles=1))  # the default clip limits


def test_clahe_clip_limit_bounds_the_slope_of_each_tile_mapping():
    rng = np.random.default_rng(5)
    y = np.clip(rng.normal(0.4, 0.05, (64, 96)), 0, 1)  # a narrow histogram: steep mappings
    rows, cols = np.nonzero(np.ones_like(y))
    w = np.ones(y.size)
    for clip in (1.5, 2.5, 7.0):
        tables = mappings(y.reshape(-1), w, rows, cols, y.shape, (6, 4), clip)
        assert tables.shape == (4, 6, BINS + 1)
        slopes = np.diff(tables, axis=-1) * BINS
        assert slopes.max() <= clip * (1 + 1e-9)
        assert slopes.max() >= clip * 0.999  # the limit is reached: it did clip
        assert slopes.min() >= 0
        np.testing.assert_allclose(tables[..., 0], 0)
        np.testing.assert_allclose(tables[..., -1], 1)
    free = mappings(y.reshape(-1), w, rows, cols, y.shape, (6, 4), math.inf)
    assert (np.diff(free, axis=-1) * BINS).max() > 10  # unclipped, the mapping is steep
    # clip 1: the identity
    one = enhance(_grey(y), "clahe", clip=1)
    np.testing.assert_allclose(_lum(one), y, atol=1e-9)


def test_clahe_is_local_and_blends_between_tile_centres():
    """Left half dark, right half bright: two tiles across (no clip) equalise each half on
    its own; the pixels left of the left tile's centre use the left tile's mapping only, and
    the mapping changes gradually between the two centres."""
    rng = np.random.default_rng(6)
    y = np.concatenate([0.3 * rng.random((32, 32)), 0.7 + 0.3 * rng.random((32, 32))], axis=1)
    image = _grey(y)
    out = _lum(enhance(image, "clahe", tiles=(2, 1), clip=math.inf))
    left = _lum(enhance(image[:, :32], "equalize"))
    np.testing.assert_allclose(out[:, :16], left[:, :16], atol=1e-12)
    assert out[:, :16].max() > 0.9  # the dark half spans the range on its own
    glob = _lum(enhance(image, "equalize"))
    assert glob[:, :16].max() < 0.55  # globally it stays in the lower half
    # between the centres (columns 16..47) each pixel blends the two tiles' mappings
    rows, cols = np.nonzero(np.ones_like(y))
    tables = mappings(y.reshape(-1), np.ones(y.size), rows, cols, y.shape, (2, 1), math.inf)
    u = y * BINS
    k = np.minimum(u.astype(int), BINS - 1)
    t = u - k
    mapped = [tables[0, j, k] * (1 - t) + tables[0, j, k + 1] * t for j in (0, 1)]
    fx = np.clip((np.arange(64) + 0.5 - 16) / 32, 0, 1)
    np.testing.assert_allclose(out, mapped[0] * (1 - fx) + mapped[1] * fx, atol=1e-12)


# -- what is kept ----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
def test_hue_alpha_and_background_are_kept(mode):
    rng = np.random.default_rng(7)
    rgba = _colours(rng)
    rgba[0, 0, :3] = 0.0  # a black covered pixel
    rgba[0, 0, 3] = 1.0
    out = enhance(rgba, mode)
    assert out.dtype == rgba.dtype and out.shape == rgba.shape
    assert np.array_equal(out[..., 3], rgba[..., 3])
    empty = rgba[..., 3] == 0
    assert np.array_equal(out[empty], rgba[empty])  # the background: bit for bit
    cov = ~empty
    c, c2 = rgba[cov, :3], out[cov, :3]
    assert c2.min() >= 0 and c2.max() <= 1
    y, y2 = c @ LUMA, c2 @ LUMA
    # the hue: the chroma vector RGB - Y keeps its direction
    chroma, chroma2 = c - y[:, None], c2 - y2[:, None]
    n, n2 = np.linalg.norm(chroma, axis=1), np.linalg.norm(chroma2, axis=1)
    both = (n > 1e-6) & (n2 > 1e-6)
    cos = (chroma[both] * chroma2[both]).sum(axis=1) / (n[both] * n2[both])
    np.testing.assert_allclose(cos, 1, atol=1e-9)
    # the chromaticity too where no channel reached 1
    free = (c2.max(axis=1) < 1 - 1e-9) & (y > 1e-6) & (y2 > 1e-6)
    assert free.sum() > 100
    np.testing.assert_allclose(
        c2[free] / c2[free].sum(axis=1, keepdims=True),
        c[free] / c[free].sum(axis=1, keepdims=True),
        atol=1e-9,
    )
    # the black pixel has no hue: it becomes grey
    assert out[0, 0, 0] == out[0, 0, 1] == out[0, 0, 2]


def test_recolour_reaches_the_luminance_asked_for():
    """Where scaling would push a channel past 1, the colour moves towards grey: the new
    luminance is still the one asked for, and the largest channel is 1."""
    rgb = np.array([[0.9, 0.3, 0.1], [0.2, 0.2, 0.8], [0.0, 0.0, 0.0], [0.1, 0.2, 0.05]])
    y = rgb @ LUMA
    y_new = np.array([0.9, 0.6, 0.25, 0.2])
    out = recolour(rgb, y, y_new)
    np.testing.assert_allclose(out @ LUMA, y_new, atol=1e-12)
    np.testing.assert_allclose(out[:2].max(axis=1), 1.0)  # the first two burn out
    np.testing.assert_allclose(out[2], 0.25)  # black -> grey
    np.testing.assert_allclose(out[3], rgb[3] * y_new[3] / y[3])  # a plain scale


@pytest.mark.parametrize("mode", MODES)
def test_empty_and_constant_images_stay_as_they_are(mode):
    empty = np.zeros((8, 9, 4))
    assert np.array_equal(enhance(empty, mode), empty)
    const = np.zeros((8, 9, 4))
    const[..., :3] = (0.3, 0.5, 0.2)
    const[..., 3] = np.where(np.arange(9) % 3 == 0, 0.0, 0.7)
    out = enhance(const, mode)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, const, atol=1e-12)
    one = np.zeros((5, 5, 4))  # a single covered pixel
    one[2, 2] = (0.4, 0.1, 0.6, 0.5)
    np.testing.assert_allclose(enhance(one, mode), one, atol=1e-12)


def test_uint8_rgb_and_frames_without_a_foreground():
    rng = np.random.default_rng(8)
    rgba = _colours(rng)
    u8 = np.rint(rgba * 255).astype(np.uint8)
    out = enhance(u8, "clahe")
    assert out.dtype == np.uint8
    assert np.array_equal(out[..., 3], u8[..., 3])
    expected = enhance(u8.astype(np.float64) / 255, "clahe")
    assert np.abs(out.astype(int) - np.rint(expected * 255)).max() == 0
    rgb = enhance(rgba[..., :3], "equalize")  # RGB: opaque
    assert rgb.shape == (40, 50, 3)
    opaque = rgba.copy()
    opaque[..., 3] = 1.0
    np.testing.assert_allclose(rgb, enhance(opaque, "equalize")[..., :3])
    frame = lic3d.Frame(rgba.astype(np.float32), {"render_ms": 1.0})
    assert frame.foreground is None
    done = enhance(frame, "stretch")
    np.testing.assert_allclose(done.pixels, enhance(frame.pixels, "stretch"), atol=1e-7)
    assert done.stats["render_ms"] == 1.0 and done.stats["contrast_ms"] >= 0
    assert np.array_equal(enhance(frame, "none").pixels, frame.pixels)


# -- render, reference, CLI ------------------------------------------------------------------------
SEMI = TransferFunction(opacity=piecewise([(0, 0), (0.3, 0), (1, 0.6)]))


@pytest.mark.parametrize("mode", MODES)
def test_render_with_contrast_is_enhance_of_the_render(renderer, tornado_small, mode):
    options = dict(transfer=SEMI, background="#3060a0", noise_mode="fixed")
    plain = renderer.render(tornado_small, **options)
    assert "contrast_ms" not in plain.stats
    done = renderer.render(tornado_small, contrast=mode, **options)
    assert np.array_equal(done.pixels, enhance(plain, mode).pixels)
    assert done.stats["contrast_ms"] > 0
    assert not np.array_equal(done.pixels, plain.pixels)
    # applied to the volume's colour, before the background: the same as enhancing the
    # transparent render and then putting it over the background
    bare = renderer.render(tornado_small, contrast=mode, transfer=SEMI, noise_mode="fixed")
    np.testing.assert_allclose(
        done.pixels, over(bare.pixels, lic3d.options.resolve_background("#3060a0")), atol=2e-6
    )
    # the background is untouched where nothing covers it
    empty = plain.foreground[..., 3] == 0
    assert empty.any() and np.array_equal(done.pixels[empty], plain.pixels[empty])


def test_render_contrast_parameters(renderer, tornado_small):
    base = renderer.render(tornado_small, noise_mode="fixed")
    for mode, extra in (
        ("stretch", dict(contrast_limits=(10, 80))),
        ("clahe", dict(contrast_tiles=(3, 2), contrast_clip=5.0)),
    ):
        done = renderer.render(tornado_small, noise_mode="fixed", contrast=mode, **extra)
        names = {k.removeprefix("contrast_"): v for k, v in extra.items()}
        assert np.array_equal(done.pixels, enhance(base, mode, **names).pixels)
        assert not np.array_equal(done.pixels, enhance(base, mode).pixels)


def test_reference_render_with_contrast():
    field = lic3d.datasets.tornado((10, 10, 10))
    options = dict(size=(14, 12), lic_steps=2, noise_mode="fixed", background="white")
    plain = lic3d.reference.render(field, **options)
    done = lic3d.reference.render(field, contrast="clahe", contrast_tiles=2, **options)
    assert np.array_equal(done.pixels, enhance(plain, "clahe", tiles=2).pixels)
    assert not np.array_equal(done.pixels, plain.pixels)


def test_cli_contrast(tmp_path, capsys):
    args = ["render", "tornado", "--shape", "12", "--size", "20", "--lic-steps", "3", "-q"]
    assert cli.main([*args, "-o", str(tmp_path / "plain.png")]) == 0
    assert cli.main([*args, "-o", str(tmp_path / "c.png"), "--contrast", "clahe"]) == 0
    clip = ["--contrast", "clahe", "--contrast-tiles", "2x3", "--contrast-clip", "inf"]
    assert cli.main([*args, "-o", str(tmp_path / "t.png"), *clip]) == 0
    limits = ["--contrast", "stretch", "--contrast-limits", "5,95"]
    assert cli.main([*args, "-o", str(tmp_path / "s.png"), *limits]) == 0
    plain, c, t, s = (
        np.asarray(Image.open(tmp_path / f"{n}.png")) for n in ("plain", "c", "t", "s")
    )
    field = lic3d.datasets.tornado((12, 12, 12))
    frame = lic3d.render(field, size=20, lic_steps=3, background="black")
    assert np.array_equal(plain, frame.rgba)
    assert np.array_equal(c, enhance(frame, "clahe").rgba)
    assert np.array_equal(t, enhance(frame, "clahe", tiles=(2, 3), clip=math.inf).rgba)
    assert np.array_equal(s, enhance(frame, "stretch", limits=(5, 95)).rgba)
    assert cli.main([*args, "-o", str(tmp_path / "x.png"), "--contrast-clip", "2"]) == 2
    err = capsys.readouterr().err
    assert (
        "lic3d: error: --contrast-clip is a parameter of --contrast clahe; got --contrast none"
        in err
    )
