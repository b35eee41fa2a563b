"""Feature functions: |v|, velocity gradient, lambda2 and Q (``docs/math.md`` section 7; no GL)."""

import tracemalloc

import numpy as np
import pytest

from lic3d import VectorField, features

SHAPE = (5, 6, 7)  # (nz, ny, nx): no two axes alike
SPACING = (0.5, 2.0, 0.25)  # (dx, dy, dz): no two alike
ORIGIN = (1.0, -2.0, 3.0)


def positions(shape, spacing, origin):
    """Node positions (nz, ny, nx, 3) in (x, y, z) order: origin + (i, j, k) * spacing."""
    k, j, i = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    return np.asarray(origin) + np.stack([i, j, k], axis=-1) * np.asarray(spacing)


def linear_field(a, shape=SHAPE, spacing=SPACING, origin=ORIGIN, offset=(0.0, 0.0, 0.0)):
    """The float64 field v(r) = a @ r + offset, whose velocity gradient is ``a`` everywhere."""
    r = positions(shape, spacing, origin)
    data = r @ np.asarray(a, dtype=np.float64).T + offset
    return VectorField(data, spacing=spacing, origin=origin)


def cross_matrix(axis, rate):
    """[rate * n]_x: v = rate * n x r is a rigid rotation at angular velocity ``rate`` about n."""
    n = np.eye(3)[axis] * rate
    return np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])


def random_field(shape, seed, dtype=np.float64, spacing=SPACING):
    data = np.random.default_rng(seed).standard_normal((*shape, 3)).astype(dtype)
    return VectorField(data, spacing=spacing, origin=ORIGIN)


# -- velocity gradient ---------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [SHAPE, (2, 3, 4), (3, 2, 2), (4, 5, 2)])
def test_gradient_is_np_gradient_with_axes_mapped(shape):
    field = random_field(shape, seed=1)
    jac = features.velocity_gradient(field)
    assert jac.shape == (*shape, 3, 3) and jac.dtype == np.float64
    dx, dy, dz = SPACING
    for i in range(3):
        u = field.data[..., i]
        # d/dx runs along array axis 2, d/dy along 1, d/dz along 0
        for j, (axis, h) in enumerate([(2, dx), (1, dy), (0, dz)]):
            edge_order = 2 if shape[axis] >= 3 else 1
            expected = np.gradient(u, h, axis=axis, edge_order=edge_order)
            np.testing.assert_array_equal(jac[..., i, j], expected, err_msg=f"J[{i}, {j}]")


@pytest.mark.parametrize("shape", [SHAPE, (2, 2, 2), (2, 6, 3), (4, 2, 3), (3, 3, 2)])
def test_gradient_of_linear_field_is_exact(shape):
    a = np.random.default_rng(2).standard_normal((3, 3))
    field = linear_field(a, shape=shape, offset=(0.3, -1.0, 2.0))
    jac = features.velocity_gradient(field)
    np.testing.assert_allclose(jac, np.broadcast_to(a, jac.shape), rtol=0, atol=1e-12)


def test_gradient_is_second_order_accurate_including_boundaries():
    def max_error(n):
        x = np.linspace(0.0, 1.0, n)
        z, y, x = np.meshgrid(x, x, x, indexing="ij")
        data = np.stack([np.sin(2 * x) * y, np.cos(y + z), x * np.exp(z)], axis=-1)
        exact = np.zeros((n, n, n, 3, 3))
        exact[..., 0, 0] = 2 * np.cos(2 * x) * y
        exact[..., 0, 1] = np.sin(2 * x)
        exact[..., 1, 1] = exact[..., 1, 2] = -np.sin(y + z)
        exact[..., 2, 0] = np.exp(z)
        exact[..., 2, 2] = x * np.exp(z)
        field = VectorField(data, spacing=1.0 / (n - 1))
        return np.max(np.abs(features.velocity_gradient(field) - exact))

    ratio = max_error(9) / max_error(17)
    assert 3.5 < ratio < 4.5  # halving h divides the error by 4


# -- analytic cases (linear fields: exact differences) --------------------------------------------
ANALYTIC = {
    # name: (velocity gradient, lambda2, Q)
    "rotation about z": (cross_matrix(2, 1.5), -(1.5**2), 1.5**2),
    "rotation about x": (cross_matrix(0, -0.7), -(0.7**2), 0.7**2),
    "rotation about y": (cross_matrix(1, 3.0), -9.0, 9.0),
    "shear vx = g y": (np.array([[0, 2.0, 0], [0, 0, 0], [0, 0, 0]]), 0.0, 0.0),
    "shear vz = g x": (np.array([[0, 0, 0], [0, 0, 0], [-1.5, 0, 0]]), 0.0, 0.0),
    "shear vy = g z": (np.array([[0, 0, 0], [0, 0, 0.5], [0, 0, 0]]), 0.0, 0.0),
    "strain diag(1, -2, 1)": (np.diag([1.0, -2.0, 1.0]), 1.0, -3.0),
    "strain diag(-2, 1, 1)": (np.diag([-2.0, 1.0, 1.0]), 1.0, -3.0),
    "strain diag(3, -1, -2)": (np.diag([3.0, -1.0, -2.0]), 4.0, -7.0),
}


@pytest.mark.parametrize("name", ANALYTIC)
@pytest.mark.parametrize("shape", [SHAPE, (2, 3, 4), (6, 2, 2)])
def test_analytic_linear_fields(name, shape):
    a, expected_l2, expected_q = ANALYTIC[name]
    field = linear_field(a, shape=shape)
    scale = np.max(np.abs(a)) ** 2
    l2 = features.lambda2(field)
    q = features.q_criterion(field)
    for value in (l2, q):
        assert value.shape == shape and value.dtype == np.float32
    np.testing.assert_allclose(l2, expected_l2, rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(q, expected_q, rtol=1e-6, atol=1e-7 * scale)


def test_rotation_plus_uniform_flow_and_float32_data():
    rate = 2.0
    field64 = linear_field(cross_matrix(2, rate), offset=(1.0, 2.0, -3.0))
    field32 = VectorField(field64.data.astype(np.float32), spacing=SPACING, origin=ORIGIN)
    for field, rtol in ((field64, 1e-6), (field32, 1e-5)):
        np.testing.assert_allclose(features.lambda2(field), -(rate**2), rtol=rtol)
        np.testing.assert_allclose(features.q_criterion(field), rate**2, rtol=rtol)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_irrotational_linear_flow_is_no_vortex(seed):
    b = np.random.default_rng(seed).standard_normal((3, 3))
    field = linear_field(b + b.T)  # symmetric gradient: potential flow
    assert np.all(features.lambda2(field) >= -1e-6)
    assert np.all(features.q_criterion(field) <= 1e-6)


def test_harmonic_potential_flow():
    # v = grad(x^3 - 3 x y^2) = (3 x^2 - 3 y^2, -6 x y, 0): quadratic, so the differences are
    # exact, and irrotational: M = S^2 has eigenvalues 0, 36 r^2, 36 r^2 (r^2 = x^2 + y^2)
    r = positions(SHAPE, SPACING, ORIGIN)
    x, y = r[..., 0], r[..., 1]
    data = np.stack([3 * x**2 - 3 * y**2, -6 * x * y, np.zeros_like(x)], axis=-1)
    field = VectorField(data, spacing=SPACING, origin=ORIGIN)
    r2 = x**2 + y**2
    np.testing.assert_allclose(features.lambda2(field), 36 * r2, rtol=1e-5)
    np.testing.assert_allclose(features.q_criterion(field), -36 * r2, rtol=1e-5)


# -- Taylor-Green vortex (docs/math.md section 9) -------------------------------------------------
def taylor_green(n, speed):
    t = np.linspace(0.0, 2 * np.pi, n)
    z, y, x = np.meshgrid(t, t, t, indexing="ij")
    data = np.stack(
        [
            speed * np.sin(x) * np.cos(y) * np.cos(z),
            -speed * np.cos(x) * np.sin(y) * np.cos(z),
            np.zeros_like(x),
        ],
        axis=-1,
    )
    return VectorField(data, spacing=t[1]), t


def test_taylor_green_vortex_columns():
    speed = 2.0
    errors = []
    for n in (33, 65):
        field, t = taylor_green(n, speed)
        l2 = features.lambda2(field)
        q = features.q_criterion(field)
        h = t[1]
        # column centres (pi/2 + m pi, pi/2 + n pi): nodes (n - 1)/4 * (1, 3)
        centres = [(n - 1) // 4, 3 * (n - 1) // 4]
        cz = np.cos(t)[:, None, None]
        l2c = l2[:, centres][:, :, centres].astype(np.float64)
        qc = q[:, centres][:, :, centres].astype(np.float64)
        # there J is a rigid rotation at rate V cos z; the central differences of sin give
        # exactly sin(h)/h times the derivative
        discrete = -((speed * cz * np.sin(h) / h) ** 2)
        np.testing.assert_allclose(l2c, np.broadcast_to(discrete, l2c.shape), atol=1e-5)
        np.testing.assert_allclose(qc, np.broadcast_to(-discrete, qc.shape), atol=1e-5)
        exact = -((speed * cz) ** 2)
        error = np.max(np.abs(l2c - exact))
        assert error <= speed**2 * h**2 / 3 * 1.01 + 1e-5  # O(h^2)
        errors.append(error)
        vortex = np.abs(cz[:, 0, 0]) > 0.2
        assert np.all(l2c[vortex] < 0)
        assert np.all(qc[vortex] > 0)
    assert 3.8 < errors[0] / errors[1] < 4.2


# -- chunking ----------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_chunked_equals_unchunked(dtype):
    field = random_field((7, 5, 6), seed=6, dtype=dtype)
    nz = field.shape[0]
    for fn in (features.lambda2, features.q_criterion, features.magnitude):
        whole = fn(field, chunk_size=nz)
        for chunk in (1, 2, 3, 4, None, 1000):
            np.testing.assert_array_equal(fn(field, chunk_size=chunk), whole, err_msg=fn.__name__)
    whole = features.velocity_gradient(field, chunk_size=nz)
    for chunk in (1, 2, 3):
        np.testing.assert_array_equal(features.velocity_gradient(field, chunk_size=chunk), whole)


def test_chunked_two_layer_grid():
    field = random_field((2, 4, 3), seed=7)
    for fn in (features.lambda2, features.q_criterion):
        np.testing.assert_array_equal(fn(field, chunk_size=1), fn(field, chunk_size=2))


def peak_bytes(fn, *args, **kwargs):
    tracemalloc.start()
    try:
        fn(*args, **kwargs)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_chunks_bound_the_temporaries(monkeypatch):
    n = 64
    field = random_field((n, n, n), seed=8, dtype=np.float32)
    output = n**3 * 4  # the float32 result, 1 MiB
    small = peak_bytes(features.lambda2, field, chunk_size=2)
    whole = peak_bytes(features.lambda2, field, chunk_size=n)
    # one slab of 2 layers: ~300 bytes per node of 2 * 64^2 nodes (2.4 MB) besides the output
    assert small < output + 4 * 2**20
    assert whole > 10 * small  # the unchunked J, S, O and M of 64^3 nodes: ~75 MB
    small_q = peak_bytes(features.q_criterion, field, chunk_size=2)
    assert small_q < output + 4 * 2**20
    # the default chunk size follows SLAB_NODES
    monkeypatch.setattr(features, "SLAB_NODES", 2 * n * n)
    assert peak_bytes(features.q_criterion, field) < output + 4 * 2**20


# -- magnitude ---------------------------------------------------------------------------------
def test_magnitude_matches_field_method():
    field = random_field(SHAPE, seed=9, dtype=np.float32)
    speed = features.magnitude(field)
    assert speed.shape == SHAPE and speed.dtype == np.float32
    np.testing.assert_array_equal(speed, field.magnitude().astype(np.float32))
    np.testing.assert_allclose(speed, np.linalg.norm(field.data.astype(np.float64), axis=-1), 1e-6)


def test_magnitude_of_huge_values_does_not_overflow():
    data = np.zeros((2, 3, 4, 3), dtype=np.float32)
    data[..., 0] = 3e30
    data[..., 2] = -4e30  # the squares (1e61) overflow float32 and float64 would be needed
    speed = features.magnitude(VectorField(data))
    np.testing.assert_allclose(speed, 5e30, rtol=1e-6)
    data = np.zeros((2, 2, 2, 3))
    data[..., 1] = 3e200
    data[..., 2] = 4e200  # squares overflow float64 too; the float32 result saturates
    assert np.all(features.magnitude(VectorField(data)) == np.inf)


# -- range, degenerate and bad input ---------------------------------------------------------------
def test_zero_field_gives_zeros():
    field = VectorField(np.zeros((3, 2, 4, 3), dtype=np.float32))
    for fn in (features.magnitude, features.lambda2, features.q_criterion):
        value = fn(field)
        assert value.dtype == np.float32 and value.shape == (3, 2, 4)
        assert np.all(value == 0.0)
    assert np.all(features.velocity_gradient(field) == 0.0)


def test_extreme_values_do_not_overflow_intermediates():
    # nodes at -s, 0, s with s = 1e298; v = W (-y, x, 0) reaches 1e308, so the central
    # difference v[2] - v[0] = 2e308 would overflow float64 without the power-of-two scaling
    rate, s = 1e10, 1e298
    field = linear_field(cross_matrix(2, rate), shape=(3, 3, 3), spacing=s, origin=-s)
    np.testing.assert_allclose(features.lambda2(field), -(rate**2), rtol=1e-6)
    np.testing.assert_allclose(features.q_criterion(field), rate**2, rtol=1e-6)
    np.testing.assert_allclose(features.velocity_gradient(field)[..., 1, 0], rate, rtol=1e-12)
    # results beyond the float32 range saturate (no warning)
    big = linear_field(cross_matrix(2, 1e20), shape=(2, 2, 2))
    assert np.all(features.lambda2(big) == -np.inf)
    assert np.all(features.q_criterion(big) == np.inf)


def test_criteria_agree_with_their_definitions_on_a_random_field():
    field = random_field((4, 5, 6), seed=10)
    jac = features.velocity_gradient(field)
    s = 0.5 * (jac + jac.swapaxes(-1, -2))
    o = 0.5 * (jac - jac.swapaxes(-1, -2))
    m = s @ s + o @ o
    eig = np.linalg.eigvalsh(m)
    q = 0.5 * (np.sum(o**2, axis=(-2, -1)) - np.sum(s**2, axis=(-2, -1)))
    np.testing.assert_allclose(features.lambda2(field), eig[..., 1], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(features.q_criterion(field), q, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(q, -0.5 * np.trace(jac @ jac, axis1=-2, axis2=-1), atol=1e-12)
    np.testing.assert_allclose(q, -0.5 * eig.sum(axis=-1), atol=1e-12)  # tr M = -2 Q


@pytest.mark.parametrize(
    "fn",
    [features.magnitude, features.velocity_gradient, features.lambda2, features.q_criterion],
)
def test_bad_arguments(fn):
    field = random_field((2, 2, 2), seed=11)
    for bad in (0, -1, 1.5, True, "2", np.float64(2.0)):
        with pytest.raises(ValueError, match="chunk_size"):
            fn(field, chunk_size=bad)
    fn(field, chunk_size=np.int64(1))  # numpy integers are fine
    with pytest.raises(ValueError, match=r"field must be a lic3d\.VectorField"):
        fn(np.zeros((2, 2, 2, 3)))
