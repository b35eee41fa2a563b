"""Procedural flows against their analytic oracles (``docs/math.md`` section 9)."""

import tracemalloc

import numpy as np
import pytest

import _datasets_e8a75ce as frozen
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


# -- every dataset: shape, dtype, domain ----------------------------------------------------------

S2 = np.sqrt(2.0)
# documented domain (lower, upper) and default shape of each dataset, written out independently
DOMAINS = {
    "tornado": ((0, 0, 0), (1, 1, 1), (128, 128, 128)),
    "abc": ((0, 0, 0), (2 * np.pi,) * 3, (64, 64, 64)),
    "uniform": ((0, 0, 0), (1, 1, 1), (32, 32, 32)),
    "rotation": ((0, 0, 0), (1, 1, 1), (32, 32, 32)),
    "taylor_green": ((0, 0, 0), (2 * np.pi,) * 3, (64, 64, 64)),
    "burgers_vortex": ((-1, -1, -1), (1, 1, 1), (64, 64, 64)),
    "hill_vortex": ((-2, -2, -2), (2, 2, 2), (64, 64, 64)),
    "sphere_potential_flow": ((-1, -1, -1), (1, 1, 1), (64, 64, 64)),
    "benard_rolls": ((0, 0, 0), (4 * S2, 2 * S2, 1), (32, 64, 128)),
    "double_gyre": ((0, 0, 0), (2, 1, 1), (64, 64, 128)),
    "lorenz": ((-25, -30, 0), (25, 30, 55), (64, 64, 64)),
}


def test_names_list_every_dataset_once():
    assert len(set(datasets.NAMES)) == len(datasets.NAMES)
    assert set(datasets.NAMES) == set(DOMAINS)
    assert datasets.NAMES[:4] == ("tornado", "abc", "uniform", "rotation")  # the CLI's order
    for name in datasets.NAMES:
        assert callable(getattr(datasets, name))


@pytest.mark.parametrize("name", datasets.NAMES)
@pytest.mark.parametrize("shape", [(3, 5, 7), (2, 2, 2), (2, 3, 2), 4, None])
def test_dataset_shape_dtype_domain(name, shape):
    lower, upper, default = DOMAINS[name]
    fn = getattr(datasets, name)
    f = fn() if shape is None else fn(shape)
    expected = default if shape is None else (shape,) * 3 if isinstance(shape, int) else shape
    assert f.shape == tuple(expected)
    assert f.data.dtype == np.float32
    assert np.all(np.isfinite(f.data))
    assert f.max_magnitude > 0 or shape in [(2, 2, 2), (2, 3, 2)]
    np.testing.assert_allclose(f.origin, lower, rtol=0, atol=1e-12)
    # the last node, origin + (n - 1) * spacing, is the documented far corner
    far = f.origin + (np.array(expected[::-1]) - 1) * f.spacing
    np.testing.assert_allclose(far, upper, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f.bounds, [lower, upper], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", datasets.NAMES)
@pytest.mark.parametrize("shape", [(1, 4, 4), (4, 1, 4), (4, 4, 1)])
def test_dataset_rejects_one_node_axes(name, shape):
    axis = shape.index(1)
    with pytest.raises(ValueError, match=rf"^shape\[{axis}\] must be an integer in \[2, "):
        getattr(datasets, name)(shape)


def test_grid_box_domain():
    z, y, x, spacing, origin = datasets._grid((3, 5, 9), (-1.0, 0.0, 2.0), (1.0, 2.0, 3.0))
    assert z.shape == (3, 1, 1) and y.shape == (1, 5, 1) and x.shape == (1, 1, 9)
    np.testing.assert_array_equal(origin, [-1, 0, 2])
    np.testing.assert_allclose(spacing, [2 / 8, 2 / 4, 1 / 2])
    assert (x[0, 0, 0], x[0, 0, -1], y[0, -1, 0], z[-1, 0, 0]) == (-1, 1, 2, 3)  # last node exact
    z, y, x, spacing, origin = datasets._grid(4, 0.0, 2.0)  # scalars: a cube
    np.testing.assert_array_equal(origin, [0, 0, 0])
    np.testing.assert_allclose(spacing, [2 / 3] * 3)


# dataset -> (pure velocity function, dataset kwargs, the same as function arguments)
PURE = {
    "taylor_green": (datasets._taylor_green_velocity, {"amplitude": 1.5}, (1.5,)),
    "burgers_vortex": (
        datasets._burgers_velocity,
        {"strain": 2.0, "circulation": 3.0, "viscosity": 0.05},
        (2.0, 3.0, 0.05),
    ),
    "hill_vortex": (datasets._hill_velocity, {"radius": 0.5, "speed": -2.0}, (0.5, -2.0)),
    "sphere_potential_flow": (datasets._sphere_velocity, {"radius": 0.3, "speed": 2.0}, (0.3, 2.0)),
    "benard_rolls": (
        datasets._benard_velocity,
        {"amplitude": 0.5, "wavenumber": 2.0, "rolls": 3},
        (0.5, 2.0),
    ),
    "double_gyre": (
        datasets._double_gyre_velocity,
        {"time": 1.7, "amplitude": 0.2, "omega": 1.1, "epsilon": 0.3},
        (1.7, 0.2, 1.1, 0.3),
    ),
    "lorenz": (
        datasets._lorenz_velocity,
        {"sigma": 9.0, "rho": 20.0, "beta": 2.5},
        (9.0, 20.0, 2.5),
    ),
}


@pytest.mark.parametrize("name", sorted(PURE))
def test_dataset_samples_its_formula_on_its_nodes(name):
    fn, kwargs, args = PURE[name]
    f = getattr(datasets, name)((9, 10, 11), **kwargs)
    k, j, i = np.meshgrid(*(np.arange(n) for n in f.shape), indexing="ij")
    x, y, z = (f.origin[a] + idx * f.spacing[a] for a, idx in enumerate((i, j, k)))
    expected = np.stack(np.broadcast_arrays(*fn(x, y, z, *args)), axis=-1)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(f.data, expected, rtol=1e-6, atol=1e-6 * scale)


# -- chunked generation: the same bits as the full-array formulas, bounded memory ------------------

# non-default parameters of every dataset (PURE's for the classical flows)
KWARGS = {
    "tornado": {"time": 37},
    "abc": {"a": 1.3, "b": -0.7, "c": 0.4},
    "uniform": {"direction": (0.3, -2.0, 1.1), "speed": 2.5},
    "rotation": {"axis": (1.0, 2.0, -0.5), "rate": -1.7, "center": (0.2, 0.9, 0.4)},
    **{name: kwargs for name, (_, kwargs, _) in PURE.items()},
}


def _assert_same_field(new, old):
    assert new.data.dtype == old.data.dtype == np.float32
    assert new.data.shape == old.data.shape
    np.testing.assert_array_equal(new.data.view(np.uint32), old.data.view(np.uint32))  # bits
    np.testing.assert_array_equal(new.spacing, old.spacing)
    np.testing.assert_array_equal(new.origin, old.origin)


def test_every_dataset_has_a_frozen_reference():
    assert set(KWARGS) == set(datasets.NAMES) == set(frozen.NAMES)


@pytest.mark.parametrize("name", datasets.NAMES)
@pytest.mark.parametrize("chunk", [None, 5, 17, 250])
def test_chunks_give_the_bits_of_the_full_array_formulas(name, chunk, monkeypatch):
    """Against a frozen copy of the full-array implementation (commit e8a75ce), at odd shapes
    and chunk sizes of one x row (5), uneven blocks of y rows (17)
    and z into uneven blocks of layers (250)."""
    if chunk is not None:
        monkeypatch.setattr(datasets, "_CHUNK_NODES", chunk)
    for shape in [(3, 5, 7), (2, 2, 2), (5, 4, 3), (7, 9, 11), 6]:
        for kwargs in ({}, KWARGS[name]):
            new = getattr(datasets, name)(shape, **kwargs)
            _assert_same_field(new, getattr(frozen, name)(shape, **kwargs))


@pytest.mark.parametrize("name", datasets.NAMES)
def test_default_chunks_give_the_bits_of_the_full_array_formulas(name):
    """A shape of several default-sized chunks (long x rows, uneven blocks of y rows)."""
    shape = (3, 29, 2 * datasets._CHUNK_NODES // 11 + 3)
    _assert_same_field(
        getattr(datasets, name)(shape, **KWARGS[name]),
        getattr(frozen, name)(shape, **KWARGS[name]),
    )


def _peak_bytes(fn):
    """Peak traced memory during ``fn()`` above the traced memory before it, and its result."""
    tracing = tracemalloc.is_tracing()  # e.g. python -X tracemalloc: leave it running
    if not tracing:
        tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        result = fn()
        return tracemalloc.get_traced_memory()[1] - before, result
    finally:
        if not tracing:
            tracemalloc.stop()


@pytest.mark.parametrize("name", datasets.NAMES)
def test_peak_memory_is_the_field_plus_a_chunk(name):
    """numpy's allocations are traced: no full-size float64 temporaries, no copy of the output.

    The full-array code of e8a75ce peaked at 3x (abc) to 9x (tornado) the field; today about
    0.35x of the field (1 MiB at 64^3) is VectorField's validation and the rest a chunk's
    float64 temporaries."""
    peak, field = _peak_bytes(lambda: getattr(datasets, name)(64))
    size = field.data.nbytes  # 3 MiB of float32
    assert size == 12 * 64**3
    assert peak < 1.5 * size + 2**20, (peak / size, peak)
    del field


# -- helpers for analytic oracles ------------------------------------------------------------------


def _jacobian(fn, p, h, *args):
    """Central-difference Jacobian ``J[n, i, j] = d v_i / d x_j`` of a pure velocity function."""
    cols = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        vp = np.stack(np.broadcast_arrays(*fn(*(p + e).T, *args)), axis=-1)
        vm = np.stack(np.broadcast_arrays(*fn(*(p - e).T, *args)), axis=-1)
        cols.append((vp - vm) / (2 * h))
    return np.stack(cols, axis=-1)


def _curl_div(jac):
    curl = np.stack(
        [jac[:, 2, 1] - jac[:, 1, 2], jac[:, 0, 2] - jac[:, 2, 0], jac[:, 1, 0] - jac[:, 0, 1]],
        axis=-1,
    )
    return curl, np.trace(jac, axis1=1, axis2=2)


def _velocity(fn, p, *args):
    return np.stack(np.broadcast_arrays(*fn(*np.asarray(p, float).T, *args)), axis=-1)


def _grid_derivatives(f):
    """``d[i][j] = d v_i / d x_j`` by central differences (float64) on the field's grid."""
    v = f.data.astype(np.float64)
    dx, dy, dz = f.spacing
    return [np.gradient(v[..., i], dz, dy, dx, axis=(0, 1, 2))[::-1] for i in range(3)]


INNER = (slice(1, -1),) * 3
EPS32 = 2.0**-24


# -- ABC -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [33, 65])
def test_abc_curl_equals_field_to_second_order(n):
    """Central differences of sin/cos carry the factor sin(h)/h, so the exact discrete error of
    curl v - v is at most (1 - sin(h)/h) * max(|a| + |c|, |b| + |a|, |c| + |b|) ~ h^2/6 * M, plus
    float32 rounding of the data amplified by 1/h."""
    a, b, c = 1.0, 0.7, 0.4
    f = datasets.abc(n, a=a, b=b, c=c)
    h = f.spacing[0]
    d = _grid_derivatives(f)
    curl = np.stack([d[2][1] - d[1][2], d[0][2] - d[2][0], d[1][0] - d[0][1]], axis=-1)
    m = max(a + c, b + a, c + b)
    err = np.abs(curl - f.data)[INNER].max()
    tol = (1 - np.sin(h) / h) * m + 4 * EPS32 * m / h
    assert err <= tol
    assert err >= 0.5 * (1 - np.sin(h) / h) * m  # the error is the truncation term, not noise


# -- Taylor-Green ----------------------------------------------------------------------------------


def test_taylor_green_divergence_free():
    f = datasets.taylor_green((33, 41, 49), amplitude=1.3)
    d = _grid_derivatives(f)
    div = (d[0][0] + d[1][1] + d[2][2])[INNER]
    hx, hy, _ = f.spacing
    # du/dx and dv/dy carry sin(hx)/hx and sin(hy)/hy: they cancel up to their difference
    tol = 1.3 * abs(np.sin(hx) / hx - np.sin(hy) / hy) + 8 * EPS32 * 1.3 / hy
    assert np.abs(div).max() <= tol
    assert np.all(f.data[..., 2] == 0)


def test_taylor_green_vortex_columns():
    amp = 1.3
    f = datasets.taylor_green((9, 13, 17), amplitude=amp)
    # nodes on x = pi/2, 3pi/2 (i = 4, 12 of 16) and y = pi/2, 3pi/2 (j = 3, 9 of 12)
    cols = f.data[:, [3, 9]][:, :, [4, 12]]
    assert np.abs(cols).max() < 1e-6
    assert np.abs(f.data[:, [2, 4, 8]][:, :, [3, 5]]).max() > 0.1  # but not off the columns
    z = np.linspace(0.3, 2.9, 5)
    for xc, yc, sign in [(0.5, 0.5, 1), (1.5, 0.5, -1), (0.5, 1.5, -1), (1.5, 1.5, 1)]:
        p = np.stack([np.full_like(z, xc * np.pi), np.full_like(z, yc * np.pi), z], axis=-1)
        jac = _jacobian(datasets._taylor_green_velocity, p, 1e-5, amp)
        curl, _ = _curl_div(jac)
        np.testing.assert_allclose(curl[:, 2], sign * 2 * amp * np.cos(z), atol=1e-8)
        s, o = (jac + jac.transpose(0, 2, 1)) / 2, (jac - jac.transpose(0, 2, 1)) / 2
        lam2 = np.linalg.eigvalsh(s @ s + o @ o)[:, 1]
        np.testing.assert_allclose(lam2, -(amp**2) * np.cos(z) ** 2, atol=1e-8)


# -- Burgers vortex --------------------------------------------------------------------------------


def test_burgers_vortex_components():
    a, g, nu = 2.0, 3.0, 0.05
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (200, 3))
    v = _velocity(datasets._burgers_velocity, p, a, g, nu)
    x, y, z = p.T
    r = np.hypot(x, y)
    np.testing.assert_allclose(v[:, 2], a * z, rtol=1e-14)
    u_r = (v[:, 0] * x + v[:, 1] * y) / r
    u_t = (-v[:, 0] * y + v[:, 1] * x) / r
    np.testing.assert_allclose(u_r, -a * r / 2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(u_t, g / (2 * np.pi * r) * (1 - np.exp(-a * r**2 / (4 * nu))))
    # vorticity omega_z = G a / (4 pi nu) exp(-a r^2 / (4 nu)); omega_x = omega_y = 0
    curl, div = _curl_div(_jacobian(datasets._burgers_velocity, p, 1e-5, a, g, nu))
    omega = g * a / (4 * np.pi * nu) * np.exp(-a * r**2 / (4 * nu))
    np.testing.assert_allclose(curl[:, 2], omega, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(curl[:, :2], 0, atol=1e-6)
    np.testing.assert_allclose(div, 0, atol=1e-8)


def test_burgers_vortex_axis_has_no_nan():
    a, g, nu = 2.0, 3.0, 0.05
    v0 = _velocity(datasets._burgers_velocity, [[0, 0, 0.5]], a, g, nu)[0]
    np.testing.assert_array_equal(v0, [0, 0, a * 0.5])
    eps = 1e-6
    v = _velocity(datasets._burgers_velocity, [[eps, 0, 0]], a, g, nu)[0]
    assert v[1] == pytest.approx(g * a * eps / (8 * np.pi * nu), rel=1e-5)  # solid-body limit
    f = datasets.burgers_vortex((3, 5, 7), strain=a, circulation=g, viscosity=nu)
    np.testing.assert_array_equal(f.data[:, 2, 3, :2], 0)  # x = y = 0 nodes
    np.testing.assert_allclose(f.data[:, 2, 3, 2], [-a, 0, a])


def test_burgers_vortex_default_core_radius():
    import inspect

    params = inspect.signature(datasets.burgers_vortex).parameters
    strain, nu = params["strain"].default, params["viscosity"].default
    assert np.sqrt(4 * nu / strain) == pytest.approx(0.3)


# -- Hill's spherical vortex -----------------------------------------------------------------------


def _unit_vectors(n, seed):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize(("a", "speed"), [(1.0, 1.0), (0.5, -2.0)])
def test_hill_inside_and_outside_match_on_the_sphere(a, speed):
    p = a * _unit_vectors(300, seed=2)
    vin = _velocity(datasets._hill_inside, p, a, speed)
    vout = _velocity(datasets._hill_outside, p, a, speed)
    np.testing.assert_allclose(vin, vout, rtol=0, atol=1e-13 * abs(speed))
    # on the sphere the flow is tangential (psi = 0 there), speed (3/2) U sin(theta)
    np.testing.assert_allclose(np.sum(vin * p, axis=1), 0, atol=1e-13)
    sin_t = np.hypot(p[:, 0], p[:, 1]) / a
    np.testing.assert_allclose(np.linalg.norm(vin, axis=1), 1.5 * abs(speed) * sin_t, atol=1e-13)


def test_hill_stagnation_ring_poles_and_centre():
    a, speed = 0.7, 1.3
    phi = np.linspace(0, 2 * np.pi, 13)
    ring = np.stack([a / S2 * np.cos(phi), a / S2 * np.sin(phi), 0 * phi], axis=-1)
    poles = [[0, 0, a], [0, 0, -a]]
    for pts in (ring, poles):
        np.testing.assert_allclose(_velocity(datasets._hill_velocity, pts, a, speed), 0, atol=1e-15)
    centre = _velocity(datasets._hill_velocity, [[0, 0, 0]], a, speed)[0]
    np.testing.assert_allclose(centre, [0, 0, -1.5 * speed])
    f = datasets.hill_vortex((5, 5, 5), radius=1.0, speed=speed)  # nodes at -2, -1, 0, 1, 2
    np.testing.assert_allclose(f.data[2, 2, 2], [0, 0, -1.5 * speed], rtol=1e-6)
    np.testing.assert_allclose(f.data[3, 2, 2], 0, atol=1e-7)  # the pole (0, 0, 1)
    np.testing.assert_allclose(f.data[2, 2, 3], [0, 0, 1.5 * speed], rtol=1e-6)  # equator


def test_hill_divergence_free_and_vorticity():
    a, speed = 0.8, 1.2
    rng = np.random.default_rng(3)
    p = rng.uniform(-1.5 * a, 1.5 * a, (600, 3))
    big_r = np.linalg.norm(p, axis=1)
    p = p[np.abs(big_r - a) > 1e-3]
    big_r = np.linalg.norm(p, axis=1)
    curl, div = _curl_div(_jacobian(datasets._hill_velocity, p, 1e-6, a, speed))
    np.testing.assert_allclose(div, 0, atol=1e-8)
    # omega = omega_phi e_phi with omega_phi = -(15 U / (2 a^2)) rho inside, 0 outside
    inside = big_r < a
    expected = 7.5 * speed / a**2 * np.stack([p[:, 1], -p[:, 0], 0 * p[:, 0]], axis=-1)
    expected[~inside] = 0
    np.testing.assert_allclose(curl, expected, atol=1e-7)
    assert inside.sum() > 50 and (~inside).sum() > 50


def test_hill_stream_function_and_far_field():
    """u_z = (1/rho) dpsi/drho and u_rho = -(1/rho) dpsi/dz in the xz-plane."""
    a, speed, h = 1.0, 1.0, 1e-6

    def psi(rho, z):
        r2 = rho**2 + z**2
        inner = -0.75 * speed / a**2 * rho**2 * (a**2 - r2)
        outer = 0.5 * speed * rho**2 * (1 - a**3 / np.sqrt(r2) ** 3)
        return np.where(r2 < a**2, inner, outer)

    rng = np.random.default_rng(4)
    rho, z = rng.uniform(0.05, 1.9, 300), rng.uniform(-1.9, 1.9, 300)
    keep = np.abs(np.hypot(rho, z) - a) > 1e-3
    rho, z = rho[keep], z[keep]
    v = _velocity(datasets._hill_velocity, np.stack([rho, 0 * rho, z], axis=-1), a, speed)
    np.testing.assert_allclose(v[:, 1], 0)
    np.testing.assert_allclose(
        v[:, 2] * rho, (psi(rho + h, z) - psi(rho - h, z)) / (2 * h), atol=1e-8
    )
    np.testing.assert_allclose(
        v[:, 0] * rho, -(psi(rho, z + h) - psi(rho, z - h)) / (2 * h), atol=1e-8
    )
    # far away: a dipole on the stream U e_z, |v - U e_z| = U (a/R)^3 sqrt(1 - 0.75 sin^2)
    p = 100 * a * _unit_vectors(50, seed=5)
    dv = _velocity(datasets._hill_velocity, p, a, speed) - [0, 0, speed]
    sin2 = (p[:, 0] ** 2 + p[:, 1] ** 2) / (100 * a) ** 2
    np.testing.assert_allclose(np.linalg.norm(dv, axis=1), 1e-6 * np.sqrt(1 - 0.75 * sin2))


# -- potential flow past a sphere ------------------------------------------------------------------


def test_sphere_flow_irrotational_and_divergence_free():
    a, speed = 0.25, 1.5
    rng = np.random.default_rng(6)
    p = rng.uniform(-1, 1, (800, 3))
    p = p[np.linalg.norm(p, axis=1) > 1.05 * a]
    curl, div = _curl_div(_jacobian(datasets._sphere_velocity, p, 1e-6, a, speed))
    np.testing.assert_allclose(curl, 0, atol=1e-7)
    np.testing.assert_allclose(div, 0, atol=1e-7)


def test_sphere_flow_surface_inside_and_far_field():
    a, speed = 0.4, 2.0
    n = _unit_vectors(300, seed=7)
    v = _velocity(datasets._sphere_velocity, a * (1 + 1e-12) * n, a, speed)  # not rounded inside
    # no flow through it (up to 3 U 1e-12 from the offset that keeps the points outside)
    np.testing.assert_allclose(np.sum(v * n, axis=1), 0, atol=1e-10)
    sin_t = np.hypot(n[:, 0], n[:, 1])
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.5 * speed * sin_t, atol=1e-10)
    inside = 0.99 * a * n * np.random.default_rng(8).uniform(0, 1, (300, 1))
    np.testing.assert_array_equal(_velocity(datasets._sphere_velocity, inside, a, speed), 0)
    r = 50 * a
    dv = _velocity(datasets._sphere_velocity, r * n, a, speed) - [0, 0, speed]
    expected = speed * a**3 / (2 * r**3) * np.sqrt(1 + 3 * n[:, 2] ** 2)
    np.testing.assert_allclose(np.linalg.norm(dv, axis=1), expected)
    f = datasets.sphere_potential_flow((3, 5, 7), radius=a, speed=speed)
    np.testing.assert_array_equal(f.data[1, 2, 3], 0)  # the centre node, in the solid
    corner = f.data[0, 0, 0] - [0, 0, speed]  # |p| = 4 sqrt(3) a
    assert np.linalg.norm(corner) <= speed / (4 * np.sqrt(3)) ** 3


# -- Benard rolls ----------------------------------------------------------------------------------


def test_benard_rolls_follow_the_stream_function():
    amp, k, h = 0.7, 2.0, 1e-6
    rng = np.random.default_rng(9)
    p = rng.uniform(0, 1, (200, 3)) * [3 * np.pi / k, 2 * np.pi / k, 1]
    x, z = p[:, 0], p[:, 2]

    def psi(x, z):
        return amp * np.sin(k * x) * np.sin(np.pi * z)

    v = _velocity(datasets._benard_velocity, p, amp, k)
    np.testing.assert_allclose(v[:, 0], (psi(x, z + h) - psi(x, z - h)) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(v[:, 2], -(psi(x + h, z) - psi(x - h, z)) / (2 * h), atol=1e-8)
    np.testing.assert_array_equal(v[:, 1], 0)


def test_benard_rolls_divergence_free_on_the_grid():
    amp, k = 1.0, np.pi / S2
    f = datasets.benard_rolls((33, 9, 65), amplitude=amp, wavenumber=k)
    d = _grid_derivatives(f)
    div = (d[0][0] + d[2][2])[INNER]
    hx, _, hz = f.spacing
    tol = amp * np.pi * k * abs(np.sin(k * hx) / (k * hx) - np.sin(np.pi * hz) / (np.pi * hz))
    tol += 8 * EPS32 * amp * np.pi / hz
    assert np.abs(div).max() <= tol


def test_benard_rolls_axes_and_walls():
    f = datasets.benard_rolls((33, 5, 33))  # rolls = 4: x nodes at i L / 32, L = 4 pi / k
    axes = f.data[16][:, [4, 12, 20, 28]]  # z = 1/2, x = (2m + 1) pi / (2k)
    assert np.abs(axes).max() < 1e-6
    assert np.abs(f.data[16][:, [2, 8, 14]]).max() > 1.0  # off the axes it moves
    assert np.abs(f.data[[0, -1], ..., 2]).max() < 1e-6  # w = 0 on the plates
    assert np.abs(f.data[:, :, [0, -1], 0]).max() < 1e-6  # u = 0 on the side walls
    assert np.all(f.data[..., 1] == 0)
    # neighbouring rolls turn in opposite senses: u at the top of rolls 1 and 2
    assert f.data[-1, 0, 4, 0] < -1 and f.data[-1, 0, 12, 0] > 1


# -- double gyre -----------------------------------------------------------------------------------


def test_double_gyre_time_dependence_and_walls():
    f0 = datasets.double_gyre((9, 9, 17))
    f1 = datasets.double_gyre((9, 9, 17), time=2.5)
    assert np.abs(f0.data - f1.data).max() > 0.05
    f10 = datasets.double_gyre((9, 9, 17), time=10.0)  # one period 2 pi / omega later
    np.testing.assert_allclose(f10.data, f0.data, atol=1e-6)
    for f in (f0, f1):
        assert np.abs(f.data[[0, -1], ..., 2]).max() < 1e-7  # z = 0, 1
        assert np.abs(f.data[:, :, [0, -1], 0]).max() < 1e-6  # x = 0, 2
        assert np.abs(f.data[:, [0, -1], :, 1]).max() < 1e-6  # y = 0, 1


def test_double_gyre_formula():
    amp, om, eps = 0.1, 2 * np.pi / 10, 0.25
    rng = np.random.default_rng(10)
    p = rng.uniform(0, 1, (200, 3)) * [2, 1, 1]
    x, y, z = p.T
    v = _velocity(datasets._double_gyre_velocity, p, 0.0, amp, om, eps)  # t = 0: f = x
    np.testing.assert_allclose(v[:, 0], -np.pi * amp * np.sin(np.pi * x) * np.cos(np.pi * y))
    np.testing.assert_allclose(v[:, 1], np.pi * amp * np.cos(np.pi * x) * np.sin(np.pi * y))
    np.testing.assert_allclose(v[:, 2], om / np.pi * z * (1 - z) * (z - 0.5))
    for t in (1.3, 4.0, 7.1):
        _, div = _curl_div(_jacobian(datasets._double_gyre_velocity, p, 1e-6, t, amp, om, eps))
        a = eps * np.sin(om * t)
        dwdz = om / np.pi * (-3 * z**2 + 2 * z - (0.5 + eps * np.sin(2 * om * t)) * (1 - 2 * z))
        np.testing.assert_allclose(div, dwdz, atol=1e-8)  # horizontal part divergence-free
        # the gyre boundary f(x) = 1 (u = 0 there) and the plane where w = 0
        b = 1 - 2 * a
        xs = (-b + np.sqrt(b**2 + 4 * a)) / (2 * a)
        zs = 0.5 + eps * np.sin(2 * om * t)
        q = np.stack([np.full_like(y, xs), y, np.full_like(y, zs)], axis=-1)
        vq = _velocity(datasets._double_gyre_velocity, q, t, amp, om, eps)
        np.testing.assert_allclose(vq[:, [0, 2]], 0, atol=1e-15)


# -- Lorenz ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("sigma", "rho", "beta"), [(10.0, 28.0, 8 / 3), (5.0, 15.0, 2.0)])
def test_lorenz_critical_points(sigma, rho, beta):
    c = np.sqrt(beta * (rho - 1))
    pts = [[0, 0, 0], [c, c, rho - 1], [-c, -c, rho - 1]]
    v = _velocity(datasets._lorenz_velocity, pts, sigma, rho, beta)
    np.testing.assert_allclose(v, 0, atol=1e-12)
    off = _velocity(datasets._lorenz_velocity, [[c, -c, rho - 1]], sigma, rho, beta)
    assert np.abs(off).max() > 1


def test_lorenz_grid_holds_the_classic_critical_points():
    f = datasets.lorenz(65)
    np.testing.assert_array_equal(f.data[0, 32, 32], 0)  # the origin is a node
    for s in (1, -1):
        p = np.array([s * 6 * S2, s * 6 * S2, 27.0])
        assert np.all(f.bounds[0] < p) and np.all(p < f.bounds[1])
    np.testing.assert_allclose(f.data[0, 0, 0], [10 * (-30 + 25), -25 * 28 + 30, 750])


# -- parameter validation --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "kwargs", "arg"),
    [
        ("taylor_green", {"amplitude": None}, "amplitude"),
        ("taylor_green", {"amplitude": np.inf}, "amplitude"),
        ("burgers_vortex", {"viscosity": 0.0}, "viscosity"),
        ("burgers_vortex", {"viscosity": -1.0}, "viscosity"),
        ("burgers_vortex", {"strain": 0.0}, "strain"),
        ("burgers_vortex", {"circulation": np.nan}, "circulation"),
        ("hill_vortex", {"radius": 0.0}, "radius"),
        ("hill_vortex", {"radius": -1.0}, "radius"),
        ("hill_vortex", {"speed": np.inf}, "speed"),
        ("sphere_potential_flow", {"radius": 0.0}, "radius"),
        ("sphere_potential_flow", {"speed": "fast"}, "speed"),
        ("benard_rolls", {"wavenumber": 0.0}, "wavenumber"),
        ("benard_rolls", {"rolls": 0}, "rolls"),
        ("benard_rolls", {"rolls": 2.5}, "rolls"),
        ("benard_rolls", {"amplitude": "1"}, "amplitude"),
        ("double_gyre", {"epsilon": 0.6}, "epsilon"),
        ("double_gyre", {"time": np.nan}, "time"),
        ("double_gyre", {"omega": np.inf}, "omega"),
        ("double_gyre", {"amplitude": True}, "amplitude"),
        ("lorenz", {"sigma": np.nan}, "sigma"),
        ("lorenz", {"rho": True}, "rho"),
        ("lorenz", {"beta": "x"}, "beta"),
    ],
)
def test_parameter_errors_name_the_argument(name, kwargs, arg):
    with pytest.raises(ValueError, match=rf"^{arg} must"):
        getattr(datasets, name)((3, 3, 3), **kwargs)
