"""VectorField validation, geometry and texture encodings (no GL)."""

import warnings

import numpy as np
import pytest

import lic3d
from lic3d import VectorField


def test_geometry():
    data = np.zeros((4, 5, 6, 3), dtype=np.float32)
    f = VectorField(data, spacing=(0.5, 2.0, 1.0), origin=(1, 2, 3))
    assert f.shape == (4, 5, 6)
    np.testing.assert_array_equal(f.nodes, [6, 5, 4])
    np.testing.assert_allclose(f.extent, [2.5, 8.0, 3.0])
    np.testing.assert_allclose(f.bounds, [[1, 2, 3], [3.5, 10, 6]])
    np.testing.assert_allclose(f.center, [2.25, 6, 4.5])
    assert not f.data.flags.writeable
    data[0, 0, 0] = 1.0  # the field copied its input
    assert f.data[0, 0, 0, 0] == 0.0


def test_from_xyz_transposes():
    xyz = np.random.default_rng(0).random((6, 5, 4, 3))
    f = VectorField.from_xyz(xyz)
    assert f.shape == (4, 5, 6)
    np.testing.assert_array_equal(f.data[3, 2, 1], xyz[1, 2, 3])


def test_dtypes():
    assert VectorField(np.zeros((2, 2, 2, 3), dtype=np.int16)).data.dtype == np.float32
    assert VectorField(np.zeros((2, 2, 2, 3))).data.dtype == np.float64


def test_magnitude_without_overflow():
    data = np.zeros((2, 2, 2, 3))
    data[..., 0] = 3e200
    data[..., 1] = 4e200
    f = VectorField(data)
    np.testing.assert_allclose(f.magnitude(), 5e200)
    assert f.max_magnitude == pytest.approx(5e200)


def test_non_finite_vectors_become_zero_with_one_warning():
    data = np.ones((3, 3, 3, 3), dtype=np.float32)
    data[0, 0, 0, 1] = np.nan
    data[1, 2, 0, 0] = np.inf
    data[2, 2, 2] = -np.inf
    with pytest.warns(lic3d.NonFiniteWarning, match="3 of 27 vectors") as record:
        f = VectorField(data)
    assert len(record) == 1
    assert f.n_nonfinite == 3
    assert np.all(np.isfinite(f.data))
    np.testing.assert_array_equal(f.data[0, 0, 0], 0.0)
    np.testing.assert_array_equal(f.data[1, 1, 1], 1.0)


def test_finite_field_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        VectorField(np.ones((2, 2, 2, 3)))


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (np.zeros((4, 4, 4)), r"shape \(nz, ny, nx, 3\).*got shape \(4, 4, 4\)"),
        (np.zeros((4, 4, 4, 2)), r"shape \(nz, ny, nx, 3\).*got shape \(4, 4, 4, 2\)"),
        (np.zeros((1, 4, 4, 3)), r"at least 2 nodes on every axis.*\(1, 4, 4\)"),
        (np.zeros((4, 4, 4, 3), dtype=complex), "real numeric dtype.*complex128"),
        (np.zeros((4, 4, 4, 3), dtype=bool), "real numeric dtype.*bool"),
        (np.full((2, 2, 2, 3), "a"), "real numeric dtype"),
    ],
)
def test_data_errors(data, match):
    with pytest.raises(ValueError, match=match):
        VectorField(data)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spacing": 0.0}, r"spacing must be > 0 on every axis; got \[0.0, 0.0, 0.0\]"),
        ({"spacing": (1, -1, 1)}, r"spacing must be > 0 on every axis; got \[1.0, -1.0, 1.0\]"),
        ({"spacing": (1, 1)}, r"spacing must be 3 real numbers \(x, y, z\); got shape \(2,\)"),
        ({"spacing": np.nan}, "spacing must be finite"),
        ({"spacing": 1e308}, "spacing must be between 1e-300 and 1e\\+300"),
        ({"origin": (0, np.inf, 0)}, "origin must be finite"),
        ({"origin": "here"}, "origin must be 3 real numbers"),
    ],
)
def test_geometry_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VectorField(np.zeros((3, 3, 3, 3)), **kwargs)


def test_texture_format_error():
    f = VectorField(np.zeros((2, 2, 2, 3)))
    with pytest.raises(ValueError, match="texture_format must be one of 'rgba8', 'rgba16f'"):
        f.texture_data("rgba4")


def _random_field(seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    return VectorField(rng.normal(size=(6, 7, 8, 3)) * scale)


def test_rgba32f_encoding_is_scaled_velocity():
    f = _random_field(scale=1e30)  # would overflow float16 and be huge in float32: scaled first
    dec = f.decoded("rgba32f")
    vmax = f.max_magnitude
    np.testing.assert_allclose(dec[..., :3], f.data / vmax, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(dec[..., 3], f.magnitude() / vmax, rtol=1e-6, atol=1e-7)
    assert dec[..., 3].max() == pytest.approx(1.0)


@pytest.mark.parametrize("scale", [1e-30, 1.0, 1e30])
def test_rgba16f_precision(scale):
    """Relative error <= 2**-11 for components above 6.1e-5 vmax (half-float normal range)."""
    f = _random_field(1, scale)
    exact = f.data / f.max_magnitude
    dec = f.decoded("rgba16f")[..., :3]
    normal = np.abs(exact) >= 6.1e-5
    assert np.all(np.abs(dec - exact)[normal] <= 2.0**-11 * np.abs(exact)[normal])
    assert np.all(np.abs(dec - exact)[~normal] <= 3e-8 + 2.0**-11 * np.abs(exact)[~normal])


def test_rgba8_encoding():
    f = _random_field(2)
    exact = f.data / f.max_magnitude
    tex = f.texture_data("rgba8")
    assert tex.dtype == np.uint8
    dec = f.decoded("rgba8")
    assert np.abs(dec[..., :3] - exact).max() <= 0.5 / 127 + 1e-12
    assert np.abs(dec[..., 3] - f.magnitude() / f.max_magnitude).max() <= 0.5 / 255 + 1e-12
    zero = VectorField(np.zeros((2, 2, 2, 3)))
    np.testing.assert_array_equal(zero.decoded("rgba8"), 0.0)  # zero is exact: no drift


def test_zero_field_scale():
    f = VectorField(np.zeros((3, 3, 3, 3)))
    assert f.max_magnitude == 0.0 and f.velocity_scale == 1.0
    np.testing.assert_array_equal(f.decoded("rgba16f"), 0.0)


def test_copies_and_unpickled_objects_get_new_uids():
    """The renderer caches textures by uid; an object pickled in another process carries a uid
    that may belong to a different object here."""
    import copy
    import pickle

    field = lic3d.datasets.uniform((4, 4, 4))
    tf = lic3d.TransferFunction()
    for obj in (field, tf):
        for other in (copy.copy(obj), pickle.loads(pickle.dumps(obj))):
            assert other.uid != obj.uid
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(field)).data, field.data)


def test_copy_false_adopts_the_array():
    data = np.zeros((3, 4, 5, 3), dtype=np.float32)
    data[1, 2, 3] = (np.nan, 1.0, 2.0)
    with pytest.warns(lic3d.NonFiniteWarning):
        field = lic3d.VectorField(data, copy=False)
    assert np.shares_memory(field.data, data)
    assert not data.flags.writeable
    assert np.all(data[1, 2, 3] == 0.0)  # zeroed in place
    ints = np.zeros((2, 2, 2, 3), dtype=np.int16)
    assert not np.shares_memory(lic3d.VectorField(ints, copy=False).data, ints)
    strided = np.zeros((2, 2, 4, 3), dtype=np.float32)[:, :, ::2]
    assert not np.shares_memory(lic3d.VectorField(strided, copy=False).data, strided)
    kept = np.zeros((2, 2, 2, 3), dtype=np.float32)
    assert not np.shares_memory(lic3d.VectorField(kept).data, kept)
    assert kept.flags.writeable
