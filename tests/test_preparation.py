"""Preparing a field for its first image (issue "Time to first image"): the one-pass
validation and vmax, the texture encoding on the GPU, the brick ranges on the GPU."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import lic3d
from lic3d import VectorField
from lic3d.field import TEXTURE_FORMATS, NonFiniteWarning
from lic3d.gpu import current

READ_DTYPES = {"rgba8": np.uint8, "rgba16f": np.uint16, "rgba32f": np.uint32}


def _texels_on_gpu(renderer, field, fmt) -> np.ndarray:
    """The field texture's bits as the GPU holds them, (nz, ny, nx, 4)."""
    with current(renderer.ctx):
        tex = renderer.resources.field(field, fmt)
        raw = np.frombuffer(tex.read(), dtype=READ_DTYPES[fmt])
    return raw.reshape(*field.shape, 4)


def _hostile_data(rng, shape=(5, 7, 9)) -> np.ndarray:
    """Vectors of every kind the encoding has to round: subnormal halves, exact ties, zeros,
    negative zeros, the largest speed in several nodes, NaN and Inf."""
    data = rng.normal(size=(*shape, 3)).astype(np.float32)
    data[0, 0, :4] = [(3e-6, -7e-8, 0.0), (0.0, -0.0, 0.0), (1e-30, 2e-9, -4e-5), (1, 1, 1)]
    data[1, 1, 1] = (np.nan, 0.0, 1.0)
    data[1, 1, 2] = (np.inf, 0.0, 1.0)
    data[2] *= 2.0 ** rng.integers(-30, 3, size=data[2].shape).astype(np.float32)
    data[3, 3, 3] = data[3, 3, 4] = (4.0, -4.0, 4.0)  # vmax attained twice
    return data


@pytest.mark.parametrize("fmt", TEXTURE_FORMATS)
@pytest.mark.parametrize("scale", [1.0, 1e-36, 1e-40, 3e37, 1e-300, 1e300])
def test_gpu_texels_equal_texture_data(renderer, fmt, scale):
    """The texture the GPU encodes has the bits of VectorField.texture_data, for float32 data
    of any magnitude (the prescaled path for inverses beyond float32) and float64 data."""
    data = _hostile_data(np.random.default_rng(7))
    dtype = np.float32 if abs(math.log10(scale)) < 37 else np.float64
    data = data.astype(dtype) * dtype(scale)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteWarning)
        field = VectorField(data)
    expected = field.texture_data(fmt)
    got = _texels_on_gpu(renderer, field, fmt)
    np.testing.assert_array_equal(got, expected.view(READ_DTYPES[fmt]))


@pytest.mark.parametrize("fmt", TEXTURE_FORMATS)
def test_gpu_texels_of_a_multi_slab_field(renderer, fmt, monkeypatch):
    """Slabs of layers are uploaded one after another (the last one shorter)."""
    monkeypatch.setattr(lic3d.gpu.resources, "ENCODE_SLAB_NODES", 2 * 11 * 13 + 5)
    rng = np.random.default_rng(8)
    field = VectorField(rng.normal(size=(7, 11, 13, 3)))
    got = _texels_on_gpu(renderer, field, fmt)
    np.testing.assert_array_equal(got, field.texture_data(fmt).view(READ_DTYPES[fmt]))


def test_texture_data_definition():
    """The float32 encoding rule of field.py, spelled out on small data."""
    rng = np.random.default_rng(9)
    data = rng.normal(size=(3, 4, 5, 3)).astype(np.float32)
    field = VectorField(data)
    inv = np.float32(1.0 / field.max_magnitude)
    x = np.clip(data * inv, -1, 1)
    s = (x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]) + x[..., 2] * x[..., 2]
    m = np.minimum(np.sqrt(s), 1)
    expected = np.concatenate([x, m[..., None]], -1)
    np.testing.assert_array_equal(field.texture_data("rgba32f"), expected)
    half = np.concatenate([x, m[..., None]], -1).astype(np.float16)
    np.testing.assert_array_equal(field.texture_data("rgba16f"), half)
    u8 = np.concatenate([np.rint(127 * x) + 128, np.rint(255 * m)[..., None]], -1)
    np.testing.assert_array_equal(field.texture_data("rgba8"), u8.astype(np.uint8))


@pytest.mark.parametrize("scale", [1.0, 1e-36, 1e-25, 1e25, 3e37, 1e-200, 1e200])
def test_vmax_is_the_largest_speed(scale):
    rng = np.random.default_rng(10)
    data = rng.normal(size=(6, 5, 4, 3))
    dtype = np.float32 if abs(math.log10(scale)) < 30 else np.float64
    data = (data * scale).astype(dtype)
    exact = float(np.max(np.sqrt(np.sum((data.astype(np.float64) / scale) ** 2, axis=-1)))) * scale
    vmax = VectorField(data).max_magnitude
    assert vmax == pytest.approx(exact, rel=3e-7)


def test_vmax_does_not_depend_on_the_chunking(monkeypatch):
    rng = np.random.default_rng(11)
    data = rng.normal(size=(9, 8, 7, 3)).astype(np.float32)
    data[1, 2, 3] = np.nan
    with pytest.warns(NonFiniteWarning, match="1 of 504 vectors"):
        whole = VectorField(data)
    monkeypatch.setattr(lic3d.field, "CHUNK_NODES", 37)
    with pytest.warns(NonFiniteWarning, match="1 of 504 vectors"):
        chunked = VectorField(data)
    assert whole.max_magnitude == chunked.max_magnitude
    np.testing.assert_array_equal(whole.data, chunked.data)
    np.testing.assert_array_equal(whole.texture_data(), chunked.texture_data())


def test_stats_report_the_preparation_steps(renderer):
    """The first render of a field reports its encoding and brick steps; a cached one only the
    option checks; a new transfer function only re-classifies the bricks."""
    field = lic3d.datasets.tornado((13, 12, 11))
    first = renderer.render(field).stats["prepare_ms"]
    assert {"options", "field", "brick_ranges", "bricks"} <= set(first)
    assert all(v >= 0 for v in first.values())
    assert set(renderer.render(field).stats["prepare_ms"]) == {"options"}
    semi = lic3d.TransferFunction(opacity=lic3d.transfer.piecewise([(0, 0), (0.4, 0), (1, 1)]))
    assert set(renderer.render(field, transfer=semi).stats["prepare_ms"]) == {
        "options",
        "bricks",
    }
    volume = renderer.render(field, importance="lambda2").stats["prepare_ms"]
    assert {"importance", "brick_ranges", "bricks"} <= set(volume) and "field" not in volume


def test_a_new_time_step_reuses_the_evicted_texture():
    """Fields of one shape in turn (time steps) are written into the texture of the one the
    cache evicts, with their own texels; another shape gets a texture of its own."""
    steps = [lic3d.datasets.tornado((9, 10, 11), time=t) for t in range(4)]
    with lic3d.Renderer(size=8) as r, current(r.ctx):
        textures = [r.resources.field(f, "rgba16f") for f in steps[:2]]
        first = textures[0].glo
        third = r.resources.field(steps[2], "rgba16f")
        assert third.glo == first  # the least recently used one, rewritten
        np.testing.assert_array_equal(
            np.frombuffer(third.read(), np.uint16).reshape(9, 10, 11, 4),
            steps[2].texture_data("rgba16f").view(np.uint16),
        )
        other = r.resources.field(lic3d.datasets.tornado((9, 10, 12)), "rgba16f")
        assert other.size == (12, 10, 9)
        assert r.resources.uploads["field"] == 4
