"""Obstacles: NaN nodes (or a user mask) kept as a solid mask; obstacles="flow-stops" stops
streamlines at the solid, obstacles="show" draws it as an opaque lit body (GPU and reference)."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import lic3d
from lic3d import Camera, VectorField, datasets, reference
from lic3d.field import NonFiniteWarning

N = 24  # nodes per axis of the test fields
CENTER = np.array([0.5, 0.5, 0.5])
RADIUS = 0.2


def _sphere_mask(n: int = N, center=CENTER, radius: float = RADIUS) -> np.ndarray:
    x = np.linspace(0.0, 1.0, n)
    z, y, x = np.meshgrid(x, x, x, indexing="ij")
    return (x - center[0]) ** 2 + (y - center[1]) ** 2 + (z - center[2]) ** 2 < radius**2


def _uniform_with_sphere(n: int = N, nan: bool = True) -> VectorField:
    """Uniform flow +x on the unit cube with a solid sphere (NaN nodes, or a user mask)."""
    data = np.zeros((n, n, n, 3), np.float32)
    data[..., 0] = 1.0
    mask = _sphere_mask(n)
    spacing = 1.0 / (n - 1)
    if nan:
        data[mask] = np.nan
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NonFiniteWarning)
            return VectorField(data, spacing=spacing)
    data[mask] = 0.0
    return VectorField(data, spacing=spacing, obstacles=mask)


# -- the mask ----------------------------------------------------------------------------------
def test_nan_nodes_become_the_obstacle_mask_and_the_warning_points_at_the_option():
    data = np.ones((4, 5, 6, 3), np.float32)
    data[1, 2, 3, 0] = np.nan
    data[2, 0, 0] = np.nan
    data[3, 4, 5, 2] = np.inf  # Inf is an overflow, not a solid: zeroed, not an obstacle
    with pytest.warns(NonFiniteWarning, match=r"3 of 120 .*2 NaN .*obstacles="):
        field = VectorField(data)
    mask = field.obstacles
    assert mask.shape == (4, 5, 6) and mask.dtype == np.bool_
    assert np.flatnonzero(mask).tolist() == [np.ravel_multi_index(i, (4, 5, 6)) for i in
                                            [(1, 2, 3), (2, 0, 0)]]
    assert not mask.flags.writeable
    with pytest.raises(ValueError):
        mask[0, 0, 0] = True
    assert np.all(field.data[1, 2, 3] == 0) and np.all(field.data[3, 4, 5] == 0)
    assert field.n_nonfinite == 3


def test_no_nan_no_mask():
    data = np.ones((3, 3, 3, 3), np.float32)
    data[0, 0, 0, 0] = np.inf
    with pytest.warns(NonFiniteWarning):
        assert VectorField(data).obstacles is None
    assert VectorField(np.ones((3, 3, 3, 3))).obstacles is None


def test_user_mask_is_validated_copied_and_merged_with_nan_nodes():
    data = np.ones((3, 4, 5, 3))
    mask = np.zeros((3, 4, 5), bool)
    mask[1, 1, 1] = True
    field = VectorField(data, obstacles=mask)
    mask[0, 0, 0] = True  # a copy: later changes to the caller's array do not reach the field
    assert np.flatnonzero(field.obstacles).tolist() == [np.ravel_multi_index((1, 1, 1), (3, 4, 5))]
    assert not field.obstacles.flags.writeable
    assert np.all(field.data == 1.0)  # the mask does not change the vectors
    data[2, 2, 2] = np.nan
    with pytest.warns(NonFiniteWarning):
        merged = VectorField(data, obstacles=mask)
    assert merged.obstacles.sum() == 3
    assert VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((3, 4, 5), bool)).obstacles is None
    with pytest.raises(ValueError, match=r"obstacles must be a bool array of the node shape "
                                         r"\(nz, ny, nx\) = \(3, 4, 5\).*; got shape \(5, 4, 3\)"):
        VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((5, 4, 3), bool))
    with pytest.raises(ValueError, match=r"obstacles must be a bool array .*; got dtype float64"):
        VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((3, 4, 5)))


def test_mask_costs_one_byte_per_node_not_a_float_copy():
    n = 64
    data = np.ones((n, n, n, 3), np.float32)
    data[::2, ::3, ::5] = np.nan
    tracemalloc.start()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteWarning)
        field = VectorField(data, copy=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert field.data.base is not None and np.shares_memory(field.data, data)
    # the bool mask (n^3 bytes) and the chunk temporaries (~0.7 MB): a float copy of the data
    # would be data.nbytes = 12 n^3 bytes (3.1 MB)
    assert peak < data.nbytes / 2, peak
    assert field.obstacles.sum() == len(range(0, n, 2)) * len(range(0, n, 3)) * len(range(0, n, 5))
