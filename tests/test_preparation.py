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
    """Vectors of every kind the encoding has to round, with vmax = 8 (a power of two, so that
    scaled by 1/vmax the ties stay ties): exact half-float and rgba8 ties (normal and subnormal
    halves, both signs), zeros, negative zeros, the largest speed in two nodes, NaN and Inf."""
    data = np.clip(rng.normal(size=(*shape, 3)), -2, 2).astype(np.float32)
    data[0, 0, :4] = [(3e-6, -7e-8, 0.0), (0.0, -0.0, 0.0), (1e-30, 2e-9, -4e-5), (1, 1, 1)]
    data[1, 1, 1] = (np.nan, 0.0, 1.0)
    data[1, 1, 2] = (np.inf, 0.0, 1.0)
    data[2] *= 2.0 ** rng.integers(-30, 1, size=data[2].shape).astype(np.float32)
    data[3, 3, 3] = (8.0, 0.0, 0.0)  # vmax, attained twice
    data[3, 3, 4] = (0.0, -8.0, 0.0)
    k = np.arange(21, dtype=np.float64)
    ties = np.concatenate(
        [
            0.5 + (2 * k + 1) * 2.0**-12,  # halfway between half floats in [0.5, 1)
            -(2 * k + 1) * 2.0**-25,  # halfway between subnormal halves
            np.float32((k + 0.5) / 127),  # 127 x rounds to k + 1/2
        ]
    )
    data[4] = 0.0  # one tie per vector, so that its speed is the same tie
    data[4, ..., 0] = (8.0 * ties).astype(np.float32).reshape(7, 9)
    return data


def _ties(x: np.ndarray) -> tuple[int, int]:
    """How many values ``x`` (|x| < 1) lie exactly halfway between two half floats, and how
    many have ``127 x`` (in float32) exactly halfway between two integers."""
    x = np.abs(x.astype(np.float64))
    x = x[x > 0]
    ulp = 2.0 ** (np.maximum(np.floor(np.log2(x)), -14) - 10)  # half-float spacing at x
    half_ties = np.count_nonzero(np.mod(x / ulp, 1.0) == 0.5)
    scaled = (np.float32(127) * x.astype(np.float32)).astype(np.float64)
    return int(half_ties), int(np.count_nonzero(np.mod(scaled, 1.0) == 0.5))


CASES = [
    (1.0, np.float32),
    (2.0**-120, np.float32),  # vmax below 2**-100: prescaled, ties kept
    (1e-36, np.float32),
    (1e-44, np.float32),  # subnormal float32 data
    (4e37, np.float32),  # |v|^2 beyond float32, 1 / vmax below float32's normals
    (1e-300, np.float64),
    (1e300, np.float64),
]


def test_hostile_data_holds_ties():
    data = _hostile_data(np.random.default_rng(7))
    half_ties, byte_ties = _ties(data[4, ..., 0] / 8.0)
    assert half_ties >= 40 and byte_ties >= 10


@pytest.mark.parametrize("fmt", TEXTURE_FORMATS)
@pytest.mark.parametrize(("scale", "dtype"), CASES)
def test_gpu_texels_equal_texture_data(renderer, fmt, scale, dtype):
    """The texture the GPU encodes has the bits of VectorField.texture_data, for float32 data
    of any magnitude (the prescaled path for scales beyond float32's normals) and float64."""
    data = _hostile_data(np.random.default_rng(7)).astype(dtype) * dtype(scale)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteWarning)
        field = VectorField(data)
    expected = field.texture_data(fmt)
    got = _texels_on_gpu(renderer, field, fmt)
    np.testing.assert_array_equal(got, expected.view(READ_DTYPES[fmt]))


def test_huge_float32_speeds_are_encoded():
    """float32 speeds above float32's range (vmax 4.2e38) still give the unit vectors."""
    data = np.zeros((2, 2, 2, 3), np.float32)
    data[0, 0, 0] = (3e38, 3e38, 0.0)
    field = VectorField(data)
    assert field.max_magnitude == pytest.approx(3e38 * 2**0.5, rel=1e-6)
    np.testing.assert_allclose(field.texture_data("rgba32f")[0, 0, 0], [0.5**0.5, 0.5**0.5, 0, 1])


def test_strided_input_is_not_copied_whole():
    """from_xyz's transposed view is copied slab by slab: the peak is the field, not twice."""
    import tracemalloc

    data = np.random.default_rng(3).normal(size=(40, 40, 40, 3)).astype(np.float32)
    tracemalloc.start()
    try:
        VectorField.from_xyz(data)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1.2 * data.nbytes + (1 << 20)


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
        third = r.resources.field(steps[2], "rgba16f")
        assert third is textures[0]  # the least recently used one, rewritten
        np.testing.assert_array_equal(
            np.frombuffer(third.read(), np.uint16).reshape(9, 10, 11, 4),
            steps[2].texture_data("rgba16f").view(np.uint16),
        )
        other = r.resources.field(lic3d.datasets.tornado((9, 10, 12)), "rgba16f")
        assert other.size == (12, 10, 9)
        assert r.resources.uploads["field"] == 4


def test_rows_of_a_layer_as_slabs(renderer, monkeypatch):
    """Where one layer exceeds a storage block, layers are uploaded in bands of rows."""
    monkeypatch.setattr(lic3d.gpu.resources.Resources, "storage_nodes", lambda self, b: 50)
    field = VectorField(np.random.default_rng(12).normal(size=(3, 11, 13, 3)))
    for fmt in TEXTURE_FORMATS:
        got = _texels_on_gpu(renderer, field, fmt)
        np.testing.assert_array_equal(got, field.texture_data(fmt).view(READ_DTYPES[fmt]))


def test_a_failed_encoding_caches_nothing(monkeypatch):
    """A slab buffer the driver cannot allocate is a GLMemoryError; the half-made texture is
    released, not cached, and the next render uploads the field again."""
    field = lic3d.datasets.tornado((9, 9, 9))
    real = lic3d.gpu.session.Session.allocate

    def refuse(self, make, what, nbytes, hint):
        if "slab buffer" in what:
            raise lic3d.GLMemoryError(what.format(bytes=nbytes))
        return real(self, make, what, nbytes, hint)

    with lic3d.Renderer(size=16) as r:
        monkeypatch.setattr(lic3d.gpu.session.Session, "allocate", refuse)
        with pytest.raises(lic3d.GLMemoryError, match="slab buffer"):
            r.render(field, lic_steps=4)
        monkeypatch.undo()
        frame = r.render(field, lic_steps=4)
        assert "field" in frame.stats["uploads"]
        with lic3d.Renderer(size=16) as fresh:
            np.testing.assert_array_equal(frame.pixels, fresh.render(field, lic_steps=4).pixels)
