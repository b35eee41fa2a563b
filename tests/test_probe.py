"""GPU probe and trace against analytic oracles and the NumPy reference."""

import numpy as np
import pytest

import lic3d
from lic3d import VectorField, noise

DIRECTION = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
ORIGIN = np.array([0.3, -1.2, 5.0])


def trilinear_periodic(tpl, scale, x):
    """The noise at world points x (M, 3): voxel i centred at (i + 0.5) * scale, periodic."""
    data = tpl.data.astype(np.float64)
    n = tpl.size
    u = x / scale - 0.5
    i0 = np.floor(u).astype(np.int64)
    f = u - i0
    out = np.zeros(len(x))
    for corner in np.ndindex(2, 2, 2):
        c = np.array(corner)
        idx = np.mod(i0 + c, n)
        weight = np.prod(np.where(c == 1, f, 1.0 - f), axis=1)
        out += weight * data[idx[:, 2], idx[:, 1], idx[:, 0]]  # data is [z, y, x]
    return out


@pytest.fixture(scope="module")
def oblique():
    data = np.broadcast_to(DIRECTION * 2.5, (9, 9, 9, 3))
    field = VectorField(data, spacing=1 / 8, origin=ORIGIN)
    rng = np.random.default_rng(11)
    points = ORIGIN + 0.15 + 0.7 * rng.random((500, 3))
    return field, points


# Tolerances (noise std = 1) for straight streaks of 12 steps of 0.01 (0.4 noise voxels):
# rgba32f is exact up to float32 rounding (measured 4e-6); rgba16f stores the direction with
# 2**-11 relative error per component (here 1.6e-4 rad; measured 2.5e-4); rgba8 stores
# round(127 d) (here 4.9e-3 rad, up to 6.8e-3 for other directions; measured 7.2e-3).
TOLERANCE = {"rgba32f": 1e-3, "rgba16f": 1e-3, "rgba8": 2e-2}


ORACLE = dict(noise=noise.dense(32, rng=4), noise_scale=1 / 40, lic_steps=12, lic_step=0.01)


def oracle(points, kernel, template=ORACLE["noise"]):
    """sum_j w_j N(r + j h d) for the straight streamlines of the oblique uniform flow."""
    n, h = ORACLE["lic_steps"], ORACLE["lic_step"]
    w = lic3d.kernels.weights(kernel, n)
    return sum(
        w[j + n] * trilinear_periodic(template, ORACLE["noise_scale"], points + j * h * DIRECTION)
        for j in range(-n, n + 1)
    )


@pytest.mark.parametrize("fmt", ["rgba32f", "rgba16f", "rgba8"])
@pytest.mark.parametrize("kernel", ["gaussian", "box"])
def test_uniform_flow_oracle(renderer, oblique, fmt, kernel):
    field, points = oblique
    rho = renderer.probe(field, points, kernel=kernel, texture_format=fmt, **ORACLE)
    err = np.abs(rho - oracle(points, kernel))
    assert err.max() < TOLERANCE[fmt], f"{fmt}: max error {err.max():.2e}"
    if fmt != "rgba32f":  # the tolerance is not so loose that it hides the format's real error
        assert err.max() > TOLERANCE[fmt] / 20


def test_uniform_flow_oracle_reference(oblique):
    field, points = oblique
    rho = lic3d.reference.probe(field, points, texture_format="rgba32f", **ORACLE)
    np.testing.assert_allclose(rho, oracle(points, "gaussian"), atol=1e-6)


@pytest.mark.parametrize("integrator", ["euler", "midpoint", "rk4"])
def test_probe_matches_reference_on_tornado(renderer, tornado_small, integrator):
    """rgba32f: the GPU and float64 reference agree to ~1e-5 (float32 rounding of positions).

    The bound 1e-3 on the max leaves room for the rare sample whose trace crosses the domain
    boundary or the zero-speed threshold on one side of the rounding and not on the other.
    """
    rng = np.random.default_rng(5)
    points = rng.random((400, 3))
    opts = dict(lic_steps=16, lic_step=0.02, integrator=integrator, texture_format="rgba32f")
    gpu = renderer.probe(tornado_small, points, **opts)
    ref = lic3d.reference.probe(tornado_small, points, **opts)
    err = np.abs(gpu - ref)
    assert err.max() < 1e-3
    assert np.percentile(err, 99) < 1e-4


@pytest.mark.parametrize(("fmt", "bound"), [("rgba16f", 1e-3), ("rgba8", 0.3)])
def test_probe_matches_reference_quantised(renderer, tornado_small, fmt, bound):
    """Both read the same quantised texels; what is left is the texture unit's filtering
    precision (reduced-precision weights for 8-bit textures), amplified along the trace."""
    points = np.random.default_rng(6).random((400, 3))
    opts = dict(lic_steps=16, lic_step=0.02, texture_format=fmt)
    err = np.abs(
        renderer.probe(tornado_small, points, **opts)
        - lic3d.reference.probe(tornado_small, points, **opts)
    )
    assert err.max() < bound
    assert np.median(err) < bound / 10


@pytest.mark.parametrize(
    ("integrator", "q", "per_step"),
    [
        ("euler", 0.1, lambda q: q**2 / 2),
        ("midpoint", 0.2, lambda q: q**4 / 16),
        ("rk4", 0.4, lambda q: -5 * q**6 / 1152),
    ],
)
@pytest.mark.parametrize("impl", ["gpu", "reference"])
def test_radius_drift_on_solid_body_rotation(renderer, integrator, q, per_step, impl):
    """One step of arc length q R on a circle of radius R changes the radius by the factor of
    ``docs/math.md`` section 2 (leading order in q: within 5% at these q). Trilinear interpolation
    is exact for the linear rotation field, so this isolates the integrator."""
    field = lic3d.datasets.rotation((9, 9, 9))
    radius = 0.3
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    points = np.column_stack(
        [0.5 + radius * np.cos(angles), 0.5 + radius * np.sin(angles), np.full(24, 0.5)]
    )
    opts = dict(lic_steps=1, lic_step=q * radius, integrator=integrator, texture_format="rgba32f")
    trace = renderer.trace if impl == "gpu" else lambda *a, **k: lic3d.reference.trace(*a, **k)
    end, steps = trace(field, points, **opts)
    np.testing.assert_array_equal(steps, 1)
    drift = np.linalg.norm(end[:, :2] - 0.5, axis=1) / radius - 1.0
    assert np.mean(drift) == pytest.approx(per_step(q), rel=0.05)
    assert np.std(drift) < 0.02 * abs(per_step(q))
    np.testing.assert_allclose(end[:, 2], 0.5, atol=1e-6)


def test_trace_stops_at_domain_and_zero_speed(renderer):
    field = lic3d.datasets.uniform((5, 5, 5), direction=(1, 0, 0))
    pts = np.array([[0.5, 0.5, 0.5], [0.95, 0.5, 0.5], [2.0, 0.5, 0.5]])
    for trace in (renderer.trace, lic3d.reference.trace):
        end, steps = trace(field, pts, lic_steps=10, lic_step=0.02)
        np.testing.assert_array_equal(steps, [10, 2, 0])
        np.testing.assert_allclose(end[:, 0], [0.7, 0.99, 2.0], atol=1e-6)
    still = VectorField(np.zeros((3, 3, 3, 3)))
    for trace in (renderer.trace, lic3d.reference.trace):
        _, steps = trace(still, pts[:1], lic_steps=10, lic_step=0.02)
        np.testing.assert_array_equal(steps, [0])


def test_zero_field_probe_is_the_noise(renderer):
    """Where the flow stops at once, rho is the centre sample: the noise itself."""
    tpl = noise.dense(16, rng=1)
    still = VectorField(np.zeros((3, 3, 3, 3)))
    pts = np.random.default_rng(0).random((50, 3))
    rho = renderer.probe(still, pts, noise=tpl, noise_scale=0.05)
    np.testing.assert_allclose(rho, trilinear_periodic(tpl, 0.05, pts), atol=1e-5)


def test_probe_input_errors(renderer, tornado_small):
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\)"):
        renderer.probe(tornado_small, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points must be finite"):
        renderer.probe(tornado_small, np.array([[0.5, np.nan, 0.5]]))
    assert renderer.probe(tornado_small, np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match="integrator must be one of 'euler', 'midpoint', 'rk4'"):
        renderer.probe(tornado_small, np.zeros((1, 3)), integrator="rk2")
    with pytest.raises(ValueError, match="lic_steps must be an integer in \\[0, 4096\\]"):
        renderer.probe(tornado_small, np.zeros((1, 3)), lic_steps=5000)
    with pytest.raises(ValueError, match="lic_step must be > 0"):
        renderer.probe(tornado_small, np.zeros((1, 3)), lic_step=0)
    with pytest.raises(ValueError, match="noise_scale must be finite"):
        renderer.probe(tornado_small, np.zeros((1, 3)), noise_scale=np.inf)
    with pytest.raises(
        ValueError, match=r"noise must be .dense., .sparse. or a lic3d\.noise\.NoiseTemplate"
    ):
        renderer.probe(tornado_small, np.zeros((1, 3)), noise=np.zeros((4, 4, 4)))
    with pytest.raises(ValueError, match=r"field must be a lic3d\.VectorField"):
        renderer.probe(np.zeros((4, 4, 4, 3)), np.zeros((1, 3)))


@pytest.mark.parametrize("fmt", ["rgba8", "rgba16f", "rgba32f"])
def test_exact_interpolation_matches_reference(renderer, tornado_small, fmt):
    """interpolation="exact" blends 8 texelFetch in float32: the GPU then reads exactly what the
    reference reads, even for 8-bit textures whose hardware filter uses coarse weights (there
    the hardware path differs by up to ~0.3)."""
    points = np.random.default_rng(6).random((400, 3))
    opts = dict(lic_steps=16, lic_step=0.02, texture_format=fmt)
    ref = lic3d.reference.probe(tornado_small, points, **opts)
    exact = renderer.probe(tornado_small, points, interpolation="exact", **opts)
    assert np.abs(exact - ref).max() < 1e-4


def test_exact_interpolation_wraps_the_noise(renderer, oblique):
    """Negative and far noise coordinates (origin (0.3, -1.2, 5)) wrap periodically."""
    field, points = oblique
    rho = renderer.probe(field, points, interpolation="exact", texture_format="rgba32f", **ORACLE)
    assert np.abs(rho - oracle(points, "gaussian")).max() < 1e-4


@pytest.mark.parametrize("interpolation", ["hardware", "exact"])
def test_box_shaped_template_oracle(renderer, oblique, interpolation):
    """A template of different edges per axis (24 x 16 x 40 voxels: tiles 0.6, 0.4 and 1.0)
    tiles each axis with its own period, on the GPU and in the reference; the points span
    more than a tile along y, so a period taken from the wrong axis would show."""
    field, points = oblique
    template = noise.dense((24, 16, 40), rng=4)
    opts = {**ORACLE, "noise": template, "texture_format": "rgba32f"}
    expected = oracle(points, "gaussian", template)
    rho = renderer.probe(field, points, interpolation=interpolation, **opts)
    assert np.abs(rho - expected).max() < {"hardware": 1e-3, "exact": 1e-4}[interpolation]
    np.testing.assert_allclose(lic3d.reference.probe(field, points, **opts), expected, atol=1e-6)
    swapped = lic3d.NoiseTemplate(template.data.transpose(2, 1, 0))  # x and z exchanged
    assert np.abs(oracle(points, "gaussian", swapped) - expected).max() > 0.5


def test_kernel_in_a_texture_equals_the_uniform_block(monkeypatch, tornado_small):
    """Kernel weights live in a uniform block up to 4 KERNEL_VEC4 weights and in a texture
    beyond: the two storages give the same rho, bit for bit (a block of 4 vec4 here, so that
    lic_steps = 12 takes the texture)."""
    from lic3d.gpu import programs

    points = np.random.default_rng(11).random((200, 3)) * 0.8 + 0.1
    opts = dict(lic_steps=12, integrator="rk4")
    with lic3d.Renderer(size=4) as r:
        block = r.probe(tornado_small, points, **opts)
        frame = r.render(tornado_small, **opts)
    monkeypatch.setattr(programs, "KERNEL_VEC4", 4)
    assert not programs.kernel_in_block(12)
    with lic3d.Renderer(size=4) as r:
        texture = r.probe(tornado_small, points, **opts)
        assert r.render(tornado_small, **opts).pixels.tobytes() == frame.pixels.tobytes()
    np.testing.assert_array_equal(texture, block)


def test_longest_kernels_match_the_reference(tornado_small):
    """4096 LIC steps per direction (the limit; read from the texture) against the reference,
    within float32 position drift over 4096 steps."""
    points = np.random.default_rng(12).random((10, 3)) * 0.6 + 0.2
    opts = dict(lic_steps=4096, lic_step=2e-5, texture_format="rgba32f")
    with lic3d.Renderer(size=4) as r:
        gpu = r.probe(tornado_small, points, interpolation="exact", **opts)
    np.testing.assert_allclose(gpu, lic3d.reference.probe(tornado_small, points, **opts), atol=5e-3)
