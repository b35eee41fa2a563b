"""Procedural flows against their analytic oracles (MATH.md section 9)."""

import numpy as np
import pytest

from lic3d import datasets


def test_tornado_core_oracles():
    shape = (33, 65, 65)
    f = datasets.tornado(shape)
    z = np.linspace(0, 1, shape[0])
    assert f.data.dtype == np.float32
    np.testing.assert_allclose(f.spacing, [1 / 64, 1 / 64, 1 / 32])
    # on the core line (xc, yc, z) the horizontal velocity vanishes and the axial speed is
    # (r + r2 - 0.01) c / (1 + z): evaluate the formula there through a 1-node-wide evaluation
    from lic3d.datasets import _grid  # noqa: F401  (the grid helper is what tornado uses)

    k = 0  # z = 0: core at (0.5, 0.6)
    assert z[k] == 0
    grid = datasets.tornado((2, 11, 11))  # x, y nodes at multiples of 0.1 include (0.5, 0.6)
    u, v, w = grid.data[0, 6, 5]
    assert abs(u) < 1e-6 and abs(v) < 1e-6
    assert w == pytest.approx((0.1 + 0.2 - 0.01) * 1.0 / 1.0, rel=1e-6)
    assert w == pytest.approx(0.29, rel=1e-6)


def test_tornado_last_node_included_and_time_moves_core():
    a = datasets.tornado((5, 6, 7))
    np.testing.assert_allclose(a.bounds[1], [1, 1, 1])
    b = datasets.tornado((5, 6, 7), time=50)
    assert not np.allclose(a.data, b.data)


def test_uniform():
    f = datasets.uniform((3, 4, 5), direction=(0, 3, 4), speed=2)
    np.testing.assert_allclose(f.data, np.broadcast_to([0, 1.2, 1.6], (3, 4, 5, 3)), rtol=1e-6)
    with pytest.raises(ValueError, match="direction must be a non-zero vector"):
        datasets.uniform(direction=(0, 0, 0))


def test_rotation_is_solid_body():
    f = datasets.rotation((5, 5, 5), axis=(0, 0, 2), rate=3)
    x = np.linspace(0, 1, 5) - 0.5
    # v = 3 * z_hat x (p - c) = 3 * (-(y - 0.5), x - 0.5, 0)
    np.testing.assert_allclose(f.data[2, 1, 4], [3 * 0.25, 3 * 0.5, 0], atol=1e-6)
    np.testing.assert_allclose(f.data[:, 2, 2], 0, atol=1e-7)  # zero on the axis
    speed = f.magnitude()[0]
    radius = np.sqrt(x[None, :] ** 2 + x[:, None] ** 2)
    np.testing.assert_allclose(speed, 3 * radius, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("shape", [(1, 4, 4), (4, 4), "big", (4, 4, 10**5)])
def test_shape_errors(shape):
    with pytest.raises(ValueError, match="shape"):
        datasets.tornado(shape)


def test_abc_is_a_beltrami_field():
    """curl v = v (central differences, interior nodes) and div v = 0."""
    f = datasets.abc((33, 33, 33), a=1.0, b=0.7, c=0.4)
    np.testing.assert_allclose(f.bounds[1], [2 * np.pi] * 3)
    v = f.data.astype(np.float64)
    h = f.spacing[0]
    d = [np.gradient(v[..., i], h, axis=(2, 1, 0)) for i in range(3)]  # d[i][j] = dv_i / dx_j
    curl = np.stack([d[2][1] - d[1][2], d[0][2] - d[2][0], d[1][0] - d[0][1]], axis=-1)
    inner = (slice(1, -1),) * 3
    np.testing.assert_allclose(curl[inner], v[inner], atol=0.02)
    div = d[0][0] + d[1][1] + d[2][2]
    assert np.abs(div[inner]).max() < 0.02
