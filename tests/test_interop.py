"""lic3d.interop: fields from xarray objects and pyvista ImageData (and back)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import lic3d
from lic3d import VectorField, interop

SPACING = (0.5, 0.25, 2.0)  # (x, y, z)
ORIGIN = (1.0, -2.0, 3.0)
SHAPE = (4, 5, 6)  # (nz, ny, nx)


def _axes():
    nz, ny, nx = SHAPE
    return [o + s * np.arange(n) for o, s, n in zip(ORIGIN, SPACING, (nx, ny, nz), strict=True)]


def _analytic() -> np.ndarray:
    """v = (x, 2 y, 3 z) at the nodes, (nz, ny, nx, 3): every node's vector differs."""
    x, y, z = _axes()
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")
    return np.stack([xx, 2 * yy, 3 * zz], axis=-1)


def _data_array(**kw) -> xr.DataArray:
    x, y, z = _axes()
    return xr.DataArray(
        _analytic(),
        dims=("z", "y", "x", "component"),
        coords={"z": z, "y": y, "x": x, **kw},
    )


def _check(field: VectorField) -> None:
    np.testing.assert_allclose(field.data, _analytic(), rtol=1e-6)
    np.testing.assert_allclose(field.spacing, SPACING)
    np.testing.assert_allclose(field.origin, ORIGIN)


def test_data_array_gives_the_field_its_coordinates():
    _check(VectorField.from_xarray(_data_array()))


def test_data_array_with_other_dimension_order_and_names():
    da = _data_array().rename({"component": "vec", "z": "depth"})
    da = da.transpose("vec", "x", "depth", "y")
    _check(interop.from_xarray(da, dims=("depth", "y", "x")))  # "vec": the only length-3 dim


def test_dataset_of_components():
    da = _data_array()
    ds = xr.Dataset({n: da.isel(component=i) for i, n in enumerate(("u", "v", "w"))})
    _check(interop.from_xarray(ds))
    ds2 = ds.rename({"u": "a", "v": "b", "w": "c"})
    _check(interop.from_xarray(ds2, vectors=("a", "b", "c")))


def test_descending_coordinates_are_flipped():
    da = _data_array().isel(y=slice(None, None, -1), z=slice(None, None, -1))
    _check(interop.from_xarray(da))


def test_float32_coordinates_far_from_zero_count_as_uniform():
    x = (1e4 + 0.1 * np.arange(64)).astype(np.float32)  # steps off by ~1e-3 relative
    da = xr.DataArray(np.ones((2, 2, 64, 3)), dims=("z", "y", "x", "c"), coords={"x": x})
    field = interop.from_xarray(da)
    assert field.spacing[0] == pytest.approx(0.1, rel=1e-4)
    assert field.spacing[1] == 1.0 and field.origin[1] == 0.0  # no coordinate: index spacing


def test_non_uniform_coordinate_is_refused_by_name():
    x = np.array([0.0, 1.0, 2.0, 3.5, 4.0, 5.0])
    da = _data_array().assign_coords(x=x)
    with pytest.raises(ValueError, match="coordinate 'x' must be uniformly spaced"):
        interop.from_xarray(da)


def test_time_dimension_must_be_selected():
    da = xr.concat([_data_array(), _data_array()], dim="time")
    with pytest.raises(ValueError, match=r"isel\(time=0\)"):
        interop.from_xarray(da)
    _check(interop.from_xarray(da.isel(time=1)))


class _ImageData:
    """What lic3d.interop reads of a pyvista.ImageData (its documented attributes): dimensions
    (nx, ny, nz), spacing, origin, direction_matrix, point_data (VTK order: x fastest) and the
    active vectors' name. tests only; benchmarks/interop_check.py runs the real pyvista."""

    def __init__(self, point_data, direction=None, active=None):
        nz, ny, nx = SHAPE
        self.dimensions = (nx, ny, nz)
        self.spacing, self.origin = SPACING, ORIGIN
        self.direction_matrix = np.eye(3) if direction is None else direction
        self.point_data = point_data
        self.cell_data = {}
        self.active_vectors_name = active


def _vtk_points() -> np.ndarray:
    x, y, z = _axes()
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")  # ravel: x fastest, as VTK's points
    return np.stack([xx.ravel(), yy.ravel(), zz.ravel()], axis=1)


def test_image_data_point_vectors_in_vtk_order():
    p = _vtk_points()
    v = p * [1.0, 2.0, 3.0]
    _check(VectorField.from_pyvista(_ImageData({"v": v, "speed": p[:, 0]})))
    both = _ImageData({"a": v, "b": -v}, active="a")
    _check(interop.from_pyvista(both))
    _check(interop.from_pyvista(_ImageData({"a": -v, "b": v}), vectors="b"))


def test_image_data_errors():
    v = _vtk_points()
    with pytest.raises(ValueError, match="vectors must name one of the grid's 3-component"):
        interop.from_pyvista(_ImageData({"a": v, "b": v}))
    with pytest.raises(ValueError, match="direction_matrix other than the identity"):
        interop.from_pyvista(_ImageData({"v": v}, direction=np.eye(3)[[1, 0, 2]]))
    with pytest.raises(ValueError, match=r"grid must be a pyvista\.ImageData"):
        interop.from_pyvista(np.zeros(3))


def test_a_field_from_xarray_renders_as_the_field_itself():
    field = lic3d.datasets.tornado(16)
    nz, ny, nx = field.shape
    x, y, z = (
        o + s * np.arange(n)
        for o, s, n in zip(field.origin, field.spacing, (nx, ny, nz), strict=True)
    )
    da = xr.DataArray(field.data, dims=("z", "y", "x", "c"), coords={"x": x, "y": y, "z": z})
    same = interop.from_xarray(da)
    opts = dict(size=24, lic_steps=4, noise_mode="fixed")
    a = lic3d.render(field, **opts)
    b = lic3d.render(same, **opts)
    assert np.array_equal(a.pixels, b.pixels)


class _FakePyvista:
    """What to_pyvista uses of pyvista: ImageData keeps the arrays it is given (as pyvista's
    shallow numpy -> VTK conversion does), so sharing memory with the field shows."""

    class ImageData:
        def __init__(self, dimensions, spacing, origin):
            self.dimensions, self.spacing, self.origin = dimensions, spacing, origin
            self.point_data = {}

        def set_active_vectors(self, name):
            self.active_vectors_name = name


def test_to_pyvista_gives_the_grid_its_own_copy_of_the_data(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "pyvista", _FakePyvista)
    for dtype in (np.float32, np.float64):
        field = VectorField(_analytic().astype(dtype), spacing=SPACING, origin=ORIGIN)
        grid = interop.to_pyvista(field)
        vectors = grid.point_data["vectors"]
        assert not np.shares_memory(vectors, field.data)  # VTK may write into its arrays
        assert vectors.flags.writeable
        np.testing.assert_array_equal(vectors, field.data.reshape(-1, 3))


def test_labelled_components_are_read_by_label():
    """A component dimension whose coordinate labels the components is read by label, in any
    order; unlabelled (or numbered) components are read in x, y, z order; labels that name
    no axis, or one axis twice, are an error that says so."""
    data = _analytic()
    x, y, z = _axes()
    for labels, axes in ((["z", "y", "x"], [2, 1, 0]), (["vz", "vx", "vy"], [2, 0, 1]),
                         (["W", "U", "V"], [2, 0, 1])):  # fmt: skip
        da = xr.DataArray(
            data[..., axes],  # component j holds the axis labels[j] names
            dims=("z", "y", "x", "component"),
            coords={"z": z, "y": y, "x": x, "component": labels},
        )
        _check(interop.from_xarray(da))
    _check(interop.from_xarray(_data_array(component=[0, 1, 2])))
    with pytest.raises(ValueError, match=r"labels \('x', 'x', 'z'\) must name each of x, y, z"):
        interop.from_xarray(_data_array(component=["x", "x", "z"]))
