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


# -- the closed-form eigenvalue solver ------------------------------------------------------------
EPS32 = float(np.finfo(np.float32).eps)


def with_eigenvalues(eigenvalues, rng):
    """Symmetric matrices ``Q diag(eigenvalues) Q^T`` with random rotations Q."""
    q, _ = np.linalg.qr(rng.standard_normal((len(eigenvalues), 3, 3)))
    return np.einsum("nij,nj,nkj->nik", q, eigenvalues, q)


def solver_cases(n=4000):
    rng = np.random.default_rng(20)
    a = rng.standard_normal((n, 3, 3))
    j2 = a @ a
    x, y = rng.standard_normal(n), 1.0 + np.abs(rng.standard_normal(n))
    zero = np.zeros(n)
    cases = {
        "random": 0.5 * (a + a.swapaxes(1, 2)),
        "S^2 + O^2 of a random J": 0.5 * (j2 + j2.swapaxes(1, 2)),
        "rank 1": with_eigenvalues(np.stack([zero, zero, x], 1), rng),
        "rank 2": with_eigenvalues(np.stack([zero, x, y], 1), rng),
        "rotation": with_eigenvalues(np.stack([-y, -y, zero], 1), rng),
        "integer diagonal": np.stack([np.diag(d) for d in rng.integers(-3, 4, (n, 3))]) * 1.0,
    }
    for gap in (0.0, 1e-6, 1e-12):  # a double eigenvalue (below or above) or a triple one
        cases[f"double low {gap:g}"] = with_eigenvalues(np.stack([x, x + gap, x + y], 1), rng)
        cases[f"double high {gap:g}"] = with_eigenvalues(np.stack([x - y, x, x + gap], 1), rng)
        spread = gap * rng.standard_normal((n, 2))
        triple = np.stack([x, x + spread[:, 0], x + spread[:, 1]], 1)
        cases[f"triple {gap:g}"] = with_eigenvalues(triple, rng)
    for scale in (1e-150, 1e150):
        cases[f"random x {scale:g}"] = cases["random"] * scale
        cases[f"double low 1e-12 x {scale:g}"] = cases["double low 1e-12"] * scale
    return cases


SOLVER_CASES = solver_cases()


@pytest.mark.parametrize("name", SOLVER_CASES)
def test_middle_eigenvalue_within_the_stated_precision(name):
    """|lambda2 - eigvalsh| <= 2 eps_32 ||M|| with ||M|| the spectral norm (docs/math.md
    section 7), also where eigenvalues coincide (a naive trigonometric solution loses half the
    digits there) and at huge and tiny scales."""
    m = SOLVER_CASES[name]
    expected = np.linalg.eigvalsh(m)
    norm = np.max(np.abs(expected), axis=-1)
    got = features._middle_eigenvalue(m)
    assert got.shape == (len(m),) and got.dtype == np.float64
    error = np.abs(got - expected[:, 1])
    assert np.all(error <= 2 * EPS32 * norm), f"max error {np.max(error / norm) / EPS32:.2f} eps"


def test_middle_eigenvalue_degenerate_ordered_and_scaled():
    rng = np.random.default_rng(21)
    q = rng.standard_normal(50) * 10.0 ** rng.integers(-100, 100, 50)
    # all three equal (the deviator vanishes up to the rounding of tr(M) / 3): q to float64
    # precision, and exactly 0 for the zero matrix
    got = features._middle_eigenvalue(q[:, None, None] * np.eye(3))
    np.testing.assert_allclose(got, q, rtol=4 * np.finfo(float).eps, atol=0)
    np.testing.assert_array_equal(features._middle_eigenvalue(np.zeros((4, 3, 3))), 0.0)
    # ascending order, not by magnitude: the sign is kept
    for diag, middle in (((-5.0, 1.0, 3.0), 1.0), ((-9.0, -1.0, 0.0), -1.0), ((4, -8, 1), 1)):
        for perm in ((0, 1, 2), (2, 0, 1), (1, 2, 0)):
            got = features._middle_eigenvalue(np.diag(np.take(diag, perm)).astype(float))
            assert abs(got - middle) <= 2 * EPS32 * np.max(np.abs(diag))
    # scaling by a power of two scales the result exactly, far beyond float32's range
    m = SOLVER_CASES["random"][:500]
    base = features._middle_eigenvalue(m)
    for k in (-400, -3, 7, 400):
        np.testing.assert_array_equal(features._middle_eigenvalue(m * 2.0**k), base * 2.0**k)
    # deviators so small that their squares underflow (then the result is q): finite, and off
    # by at most |D|; tiny matrices whose every product underflows
    q = rng.standard_normal(200)
    d = SOLVER_CASES["random"][:200] * 1e-163
    got = features._middle_eigenvalue(q[:, None, None] * np.eye(3) + d)
    np.testing.assert_allclose(got, q, rtol=4 * np.finfo(float).eps, atol=0)
    for scale in (1e-163, 1e-200, 1e-300):
        tiny = SOLVER_CASES["random"][:200] * scale
        expected = np.linalg.eigvalsh(tiny)
        norm = np.max(np.abs(expected), axis=-1)
        error = np.abs(features._middle_eigenvalue(tiny) - expected[:, 1])
        assert np.all(error <= norm), scale  # no NaN or Inf; below 1e-160, no precision
    # chunks of the solver's own loop do not change a result
    np.testing.assert_array_equal(features._middle_eigenvalue(m, chunk_size=7), base)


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
# (7, 9, 6): a layer is 54 nodes, a row 6; these chunk sizes give blocks of 1, 2 and 3 rows,
# 2 x 2 and 2 x 4 (rows x layers that divide neither axis), one and two layers, and the whole grid
CHUNKS = (1, 6, 12, 18, 24, 48, 54, 108, 200, None, 10**6)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_chunked_equals_unchunked(dtype):
    field = random_field((7, 9, 6), seed=6, dtype=dtype)
    whole_size = field.data[..., 0].size
    for fn in (features.lambda2, features.q_criterion, features.magnitude):
        whole = fn(field, chunk_size=whole_size)
        for chunk in CHUNKS:
            np.testing.assert_array_equal(fn(field, chunk_size=chunk), whole, err_msg=fn.__name__)
    whole = features.velocity_gradient(field, chunk_size=whole_size)
    for chunk in (1, 12, 24, 48, 54):
        np.testing.assert_array_equal(features.velocity_gradient(field, chunk_size=chunk), whole)
    for name in ("lambda2", "q"):
        values, exp = features.scaled_criterion(field, name, chunk_size=whole_size)
        for chunk in (1, 24, 48, None):
            again, exp_again = features.scaled_criterion(field, name, chunk_size=chunk)
            np.testing.assert_array_equal(again, values)
            assert exp_again == exp


@pytest.mark.parametrize("shape", [(2, 4, 3), (4, 2, 5), (2, 5, 2), (3, 2, 2)])
def test_chunked_grids_with_two_node_axes(shape):
    field = random_field(shape, seed=7)
    layer = shape[1] * shape[2]
    for fn in (features.lambda2, features.q_criterion, features.velocity_gradient):
        whole = fn(field, chunk_size=layer * shape[0])
        for chunk in (1, shape[2], 2 * shape[2], layer):
            np.testing.assert_array_equal(fn(field, chunk_size=chunk), whole, err_msg=fn.__name__)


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
    small = peak_bytes(features.lambda2, field, chunk_size=2 * n * n)
    whole = peak_bytes(features.lambda2, field, chunk_size=n**3)
    # chunks of 2 layers: ~270 bytes per node of 2 * 64^2 nodes (2.2 MB) besides the output
    assert small < output + 3 * 2**20
    assert whole > 10 * small  # the unchunked window, J, M and solver buffers: ~70 MB
    small_q = peak_bytes(features.q_criterion, field, chunk_size=2 * n * n)
    assert small_q < output + 3 * 2**20
    # the default chunk size follows CHUNK_NODES
    monkeypatch.setattr(features, "CHUNK_NODES", 2 * n * n)
    assert peak_bytes(features.lambda2, field) < output + 3 * 2**20
    assert peak_bytes(features.scaled_criterion, field, "lambda2") < output + 3 * 2**20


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
    # the closed-form solver's stated precision (2 float32 eps of ||M||) plus the float32 rounding
    norm = np.max(np.abs(eig), axis=-1)
    error = np.abs(features.lambda2(field).astype(np.float64) - eig[..., 1])
    assert np.all(error <= 2.5 * EPS32 * norm)
    np.testing.assert_allclose(features.q_criterion(field), q, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(q, -0.5 * np.trace(jac @ jac, axis1=-2, axis2=-1), atol=1e-12)
    np.testing.assert_allclose(q, -0.5 * eig.sum(axis=-1), atol=1e-12)  # tr M = -2 Q


def test_scaled_criterion_across_chunks_of_very_different_size():
    """Chunks whose criteria differ by 2**80 are brought to one power of two exactly (but for
    values that end up below the float32 normal range)."""
    data = np.random.default_rng(12).standard_normal((6, 8, 8, 3))
    data[3:] *= 2.0**-40  # the criteria go as v^2: 2**-80 of the others in the upper half
    field = VectorField(data, spacing=SPACING)
    for name, fn in (("lambda2", features.lambda2), ("q", features.q_criterion)):
        values, exp = features.scaled_criterion(field, name, chunk_size=64)
        assert values.dtype == np.float32 and 0.5 <= np.max(np.abs(values)) <= 1.0
        expected = fn(field).astype(np.float64)
        assert np.max(np.abs(expected[4:])) < 2.0**-70 * np.max(np.abs(expected))  # 3 mixes
        normal = np.abs(values) >= np.finfo(np.float32).tiny
        assert normal[4:].mean() > 0.9  # most of the weak half, too
        got = np.ldexp(values.astype(np.float64), exp)
        np.testing.assert_array_equal(got[normal], expected[normal])
        assert np.all(np.abs(got - expected)[~normal] <= np.ldexp(2.0**-149, exp))
        again, exp_again = features.scaled_criterion(field, name, chunk_size=10**6)
        np.testing.assert_array_equal(again, values)
        assert exp_again == exp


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
