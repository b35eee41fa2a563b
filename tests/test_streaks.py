"""Kernels, speed steps and line orientation through the GPU and the reference: the streak a
single noise impulse draws (head downstream, length proportional to speed), bit identity of an
array equal to a named kernel, unsigned fields, and GPU against the reference for each option.
"""

import numpy as np
import pytest

import lic3d
from _kernels import example_kernel
from lic3d import NoiseTemplate, VectorField, kernels

VOXEL = 1 / 64
#: the impulse at voxel (32, 32, 32) of a 64^3 template of voxel 1/64: its centre in world units
CENTRE = 32.5 * VOXEL


def impulse_template(*voxels) -> NoiseTemplate:
    data = np.zeros((64, 64, 64), dtype=np.float32)
    for i, j, k in voxels:
        data[k, j, i] = 1.0
    return NoiseTemplate(data)


def profile(probe, field, y, t, **opts):
    """rho at x = CENTRE + t voxels along the line (y, z = CENTRE) through an impulse."""
    pts = np.column_stack([CENTRE + t * VOXEL, np.full(t.size, y), np.full(t.size, CENTRE)])
    return probe(field, pts, noise_scale=VOXEL, noise_mode="fixed", **opts)


def probes(renderer):
    return {"gpu": renderer.probe, "reference": lic3d.reference.probe}


# -- kernels ----------------------------------------------------------------------------------
@pytest.mark.parametrize("impl", ["gpu", "reference"])
@pytest.mark.parametrize("sign", [1, -1])
def test_asymmetric_streak_has_its_head_downstream(renderer, impl, sign):
    """The streak of one noise impulse in uniform flow is the kernel mirrored: upstream of the
    impulse it has the forward half (long, the tail), downstream the backward half (short and
    steep, the head). Reversing the flow mirrors the streak: downstream is along +v."""
    n = 12
    kernel = kernels.asymmetric(forward=1 / 3, backward=1 / 12)
    field = lic3d.datasets.uniform((9, 9, 9), direction=(sign, 0, 0))
    t = np.arange(-16, 17)
    rho = profile(
        probes(renderer)[impl], field, CENTRE, t,
        noise=impulse_template((32, 32, 32)), lic_steps=n, lic_step=VOXEL, kernel=kernel,
        texture_format="rgba32f",
    )  # fmt: skip
    w = kernels.weights(kernel, n)
    expected = np.zeros(t.size)
    # the point x = b - j h v sees the impulse through its sample j
    expected[4:-4] = w[::-1] if sign == 1 else w
    np.testing.assert_allclose(rho, expected, atol=2e-5)
    downstream = rho[t * sign > 0]
    upstream = rho[t * sign < 0]
    assert np.argmax(rho) == 16  # the head: the impulse itself
    assert upstream.sum() > 3 * downstream.sum()
    # 3 steps downstream the streak has ended (1% of its peak); 3 upstream it is at 75%
    assert rho[16 + 3 * sign] < 0.012 * rho[16] and rho[16 - 3 * sign] > 0.7 * rho[16]


def test_user_array_equal_to_gaussian_renders_bit_for_bit(renderer, tornado_small):
    w = kernels.weights("gaussian", 12)
    assert renderer.render(tornado_small, kernel=w, lic_steps=12).pixels.tobytes() == (
        renderer.render(tornado_small, lic_steps=12).pixels.tobytes()
    )
    pts = np.random.default_rng(3).random((200, 3))
    np.testing.assert_array_equal(
        renderer.probe(tornado_small, pts, kernel=list(w), lic_steps=12),
        renderer.probe(tornado_small, pts, lic_steps=12),
    )


def test_kernel_uniform_block_is_cached_by_content(tornado_small):
    pts = np.random.default_rng(4).random((10, 3))
    ramp = np.arange(1.0, 10.0)
    with lic3d.Renderer(size=(4, 4)) as r:
        r.probe(tornado_small, pts, lic_steps=4, kernel=ramp)
        r.probe(tornado_small, pts, lic_steps=4, kernel=ramp.copy())
        assert r.uploads["kernel"] == 1
        first = r.probe(tornado_small, pts, lic_steps=4, kernel=ramp[::-1].copy())
        assert r.uploads["kernel"] == 2
        again = r.probe(tornado_small, pts, lic_steps=4, kernel=ramp)
        assert r.uploads["kernel"] == 2  # still cached
    assert np.abs(first - again).max() > 0.05


@pytest.mark.parametrize("name", ["tent", "asymmetric", "one-sided", "hat", "odd", "hole"])
def test_kernels_gpu_match_reference(renderer, tornado_small, name):
    """Probes on the tornado (streaks truncated at the walls and the core included): the GPU and
    the float64 reference agree for every kind of kernel, signed ones (renormalised by
    sum |w| / sum_taken |w|) and one with a zero centre included."""
    n = 12
    kernel = example_kernel(name, n)
    rng = np.random.default_rng(8)
    pts = np.concatenate([rng.random((400, 3)), rng.random((20, 3)) * 3 - 1])  # some outside
    opts = dict(lic_steps=n, lic_step=0.02, kernel=kernel, texture_format="rgba32f")
    gpu = renderer.probe(tornado_small, pts, **opts)
    ref = lic3d.reference.probe(tornado_small, pts, **opts)
    assert np.all(np.isfinite(gpu))
    scale = np.std(ref)
    err = np.abs(gpu - ref) / scale
    assert err.max() < 1e-3 and np.percentile(err, 99) < 1e-4


def test_signed_kernel_outside_and_truncated():
    """Where the trace stops, a signed kernel's sum is scaled by sum |w| / sum_taken |w|: outside
    the domain rho is sign(w_0) sum|w| N(x); a zero centre weight with nothing taken gives 0."""
    field = lic3d.datasets.uniform((5, 5, 5))
    outside = np.array([[1.5, 0.5, 0.5], [-0.5, 0.2, 0.7]])
    base = dict(lic_steps=2, lic_step=0.05, noise_scale=VOXEL, texture_format="rgba32f")
    noise_only = lic3d.reference.probe(field, outside, lic_steps=0, **{
        k: v for k, v in base.items() if k != "lic_steps"})  # fmt: skip
    hat = np.array([-1.0, 2.0, 5.0, 2.0, -1.0])
    w = kernels.weights(hat, 2)
    with lic3d.Renderer(size=(4, 4)) as r:
        for probe in (r.probe, lic3d.reference.probe):
            rho = probe(field, outside, kernel=hat, **base)
            np.testing.assert_allclose(rho, np.abs(w).sum() * noise_only, rtol=1e-5)
            hole = probe(field, outside, kernel=[1.0, 1.0, 0.0, 1.0, 1.0], **base)
            np.testing.assert_array_equal(hole, 0.0)


# -- speed steps ------------------------------------------------------------------------------
def two_speeds(slow=0.5) -> VectorField:
    """Flow along +x on [0, 1]^3 (17 nodes per axis): speed 1 for y <= 7/16, ``slow`` from
    y = 1/2 on."""
    data = np.zeros((17, 17, 17, 3))
    data[:, :8, :, 0] = 1.0
    data[:, 8:, :, 0] = slow
    return VectorField(data, spacing=1 / 16)


@pytest.mark.parametrize("impl", ["gpu", "reference"])
def test_speed_steps_draw_longer_streaks_where_the_flow_is_faster(renderer, impl):
    """normalize=False: steps of lic_step |v| / vmax. The streak of one impulse (box kernel of
    2n + 1 samples, spacing h c) has the second moment (h c)^2 n (n + 1) / 3 plus the trilinear
    hat's 1/6 voxel^2: its length is proportional to the speed c. normalize=True: one length."""
    n = 12
    # one impulse in each half: at y = CENTRE - 16 voxels (speed 1) and CENTRE + 16 (speed 1/2)
    tpl = impulse_template((32, 16, 32), (32, 48, 32))
    t = np.arange(-64, 65) / 4  # quarter voxels
    lengths = {}
    for normalize in (True, False):
        for y, c in ((16.5 * VOXEL, 1.0), (48.5 * VOXEL, 0.5)):
            rho = profile(
                probes(renderer)[impl], two_speeds(), y, t, noise=tpl, lic_steps=n,
                lic_step=VOXEL, kernel="box", normalize=normalize, texture_format="rgba32f",
            )  # fmt: skip
            mass = rho.sum()
            mean = (rho * t).sum() / mass
            lengths[normalize, c] = np.sqrt((rho * (t - mean) ** 2).sum() / mass)
            assert abs(mean) < 0.05  # centred on the impulse (symmetric kernel)
    for c in (1.0, 0.5):
        predicted = np.sqrt((c * 1.0) ** 2 * n * (n + 1) / 3 + 1 / 6)
        assert lengths[False, c] == pytest.approx(predicted, rel=0.02)
        assert lengths[True, c] == pytest.approx(lengths[True, 1.0], rel=1e-3)
    assert lengths[False, 1.0] / lengths[False, 0.5] == pytest.approx(2.0, rel=0.02)


def test_speed_steps_rho_std_follows_the_speed():
    """With normalize=False the std of rho depends on the speed (shorter streaks average less);
    LicOptions.speed_rho_std predicts it from the table of Var(rho) over the step (the
    measured std of the reference LIC in each half of the two-speed field, within 3%), and at
    speed 0 it is the noise's own std sqrt(R~(0)) (rho = N there)."""
    field = two_speeds(slow=0.3)
    tpl = lic3d.noise.dense(32, rng=2)
    opts = dict(noise=tpl, noise_scale=VOXEL, lic_steps=10, lic_step=VOXEL, normalize=False)
    lic = lic3d.options.resolve_lic(field, **opts)
    rng = np.random.default_rng(0)
    for (y0, y1), c in (((0.05, 0.4), 1.0), ((0.55, 0.95), 0.3)):
        m = 8000
        pts = np.column_stack([0.2 + 0.6 * rng.random(m), rng.uniform(y0, y1, m), rng.random(m)])
        rho = lic3d.reference.probe(field, pts, **opts)
        predicted = lic.speed_rho_std(np.array([c]))[0]
        exact = lic3d.noise.lic_std(tpl, lic.weights, c)
        assert predicted == pytest.approx(exact, rel=2e-3)  # the table's interpolation
        assert np.std(rho) == pytest.approx(predicted, rel=0.03)
    assert lic.speed_rho_std(np.array([1.0]))[0] == pytest.approx(lic.rho_std, rel=1e-12)
    r0 = tpl.autocorrelation(np.array([0.0]))[0]
    assert lic.speed_rho_std(np.array([0.0]))[0] == pytest.approx(np.sqrt(r0), rel=1e-9)
    # zero speed: the trace stops, rho is the noise (no division anywhere)
    zero = VectorField(np.zeros((5, 5, 5, 3)))
    pts = rng.random((50, 3)) * 4
    still = lic3d.reference.probe(zero, pts, noise=tpl, normalize=False, lic_steps=5)
    np.testing.assert_array_equal(still, lic3d.reference.probe(zero, pts, noise=tpl, lic_steps=0))


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_speed_steps_probe_gpu_matches_reference(renderer, tornado_small, integrator):
    pts = np.random.default_rng(9).random((400, 3))
    opts = dict(
        lic_steps=16, lic_step=0.03, integrator=integrator, texture_format="rgba32f",
        normalize=False,
    )  # fmt: skip
    gpu = renderer.probe(tornado_small, pts, **opts)
    ref = lic3d.reference.probe(tornado_small, pts, **opts)
    err = np.abs(gpu - ref)
    assert err.max() < 1e-3 and np.percentile(err, 99) < 1e-4
    end, steps = renderer.trace(tornado_small, pts[:50], **opts)
    end_ref, steps_ref = lic3d.reference.trace(tornado_small, pts[:50], **opts)
    assert np.mean(steps == steps_ref) > 0.95
    same = steps == steps_ref
    np.testing.assert_allclose(end[same], end_ref[same], atol=1e-4)
    # one step moves lic_step |v| / vmax: 1/2 of it where the flow is half as fast
    start = np.array([[0.5, 0.2, 0.5], [0.5, 0.8, 0.5]])
    for trace in (renderer.trace, lic3d.reference.trace):
        end, steps = trace(two_speeds(), start, lic_steps=1, lic_step=0.1, normalize=False,
                           integrator=integrator)  # fmt: skip
        np.testing.assert_allclose(end - start, [[0.1, 0, 0], [0.05, 0, 0]], atol=1e-6)


@pytest.mark.parametrize("noise_mode", ["fixed", "adaptive"])
def test_speed_steps_render_gpu_matches_reference(renderer, tornado_small, noise_mode):
    """The render divides rho by its std at each sample's speed (speed_rho_std) on both."""
    opts = dict(
        texture_format="rgba32f", lic_steps=12, normalize=False, noise_mode=noise_mode,
        counters=True,
    )  # fmt: skip
    gpu = renderer.render(tornado_small, **opts)
    ref = lic3d.reference.render(tornado_small, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.005 and diff.max() < 0.1
    assert gpu.pixels[..., 3].max() > 0.5
    normalised = renderer.render(tornado_small, **{**opts, "normalize": True})
    assert np.mean(np.abs(normalised.pixels - gpu.pixels) > 1 / 255) > 0.1  # it changes the image


# -- line orientation -------------------------------------------------------------------------
def random_signs(field: VectorField, seed: int = 5) -> VectorField:
    flips = np.random.default_rng(seed).choice([-1.0, 1.0], size=field.shape)
    return VectorField(field.data * flips[..., None], spacing=field.spacing, origin=field.origin)


@pytest.mark.parametrize("impl", ["gpu", "reference"])
def test_line_orientation_ignores_the_sign_of_the_nodes(renderer, tornado_small, impl):
    """A field whose node vectors have random signs gives, with orientation="line", the rho of
    the consistently signed field (the same streamlines, traced both ways), and with "vector"
    something else (opposite corners cancel, steps reverse)."""
    flipped = random_signs(tornado_small)
    probe = probes(renderer)[impl]
    pts = np.random.default_rng(10).random((300, 3))
    opts = dict(lic_steps=12, lic_step=0.02, texture_format="rgba32f")
    line = probe(tornado_small, pts, orientation="line", **opts)
    line_flipped = probe(flipped, pts, orientation="line", **opts)
    vector = probe(tornado_small, pts, interpolation="exact", **opts)
    vector_flipped = probe(flipped, pts, interpolation="exact", **opts)
    scale = np.std(line)
    err = np.abs(line_flipped - line) / scale
    assert np.percentile(err, 98) < 1e-4 and err.max() < 0.5
    assert np.mean(np.abs(vector_flipped - vector)) > 0.3 * scale
    # where the field's nodes agree, "line" is the plain interpolation of "vector"
    agree = np.abs(line - vector) / scale < 1e-4
    assert agree.mean() > 0.8


def test_line_orientation_render_of_random_signs(renderer, tornado_small):
    flipped = random_signs(tornado_small)
    opts = dict(lic_steps=12, noise_mode="fixed", texture_format="rgba32f")
    line = renderer.render(tornado_small, orientation="line", **opts).pixels
    line_flipped = renderer.render(flipped, orientation="line", **opts).pixels
    vector_flipped = renderer.render(flipped, **opts).pixels
    diff = np.abs(line_flipped - line)
    assert np.mean(diff > 1 / 255) < 0.01 and line[..., 3].max() > 0.5
    assert np.abs(vector_flipped - line).mean() > 10 * diff.mean()


@pytest.mark.parametrize(
    ("integrator", "fmt", "normalize"),
    [("euler", "rgba32f", True), ("rk4", "rgba8", False), ("midpoint", "rgba16f", True)],
)
def test_line_orientation_gpu_matches_reference(
    renderer, tornado_small, integrator, fmt, normalize
):
    flipped = random_signs(tornado_small, seed=6)
    pts = np.random.default_rng(11).random((400, 3))
    opts = dict(
        lic_steps=12, lic_step=0.02, integrator=integrator, texture_format=fmt,
        normalize=normalize, orientation="line",
    )  # fmt: skip
    gpu = renderer.probe(flipped, pts, **opts)
    ref = lic3d.reference.probe(flipped, pts, **opts)
    err = np.abs(gpu - ref)
    assert np.percentile(err, 98) < 1e-4 and np.median(err) < 1e-5
    end, steps = renderer.trace(flipped, pts[:100], **opts)
    end_ref, steps_ref = lic3d.reference.trace(flipped, pts[:100], **opts)
    same = steps == steps_ref
    assert same.mean() > 0.95
    close = np.linalg.norm(end[same] - end_ref[same], axis=1) < 1e-4
    assert close.mean() > 0.95


def test_line_orientation_render_gpu_matches_reference(renderer, tornado_small):
    flipped = random_signs(tornado_small, seed=7)
    opts = dict(texture_format="rgba32f", lic_steps=12, orientation="line", counters=True)
    gpu = renderer.render(flipped, **opts)
    ref = lic3d.reference.render(flipped, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.005 and diff.max() < 0.1
    assert gpu.stats["lic_steps"] == pytest.approx(ref.stats["lic_steps"], rel=1e-3)


@pytest.mark.parametrize("impl", ["gpu", "reference"])
@pytest.mark.parametrize(
    ("lighting", "noise_mode"), [("zoeckler", "fixed"), ("mallo", "fixed"), ("none", "adaptive")]
)
def test_line_orientation_lights_and_layers_ignore_the_sign_of_the_nodes(
    renderer, tornado_small, impl, lighting, noise_mode
):
    """What reads the field's direction besides the LIC, line lighting's tangent and the flow
    of the unresolved layers (adaptive noise, a view from afar), takes it from the aligned
    nodes too: the image of a field with random node signs is that of the signed field (the
    plain blend of opposite nodes cancels between them: differences up to 0.36 here)."""
    flipped = random_signs(tornado_small)
    opts = dict(
        lic_steps=6, texture_format="rgba32f", orientation="line", lighting=lighting,
        light=lic3d.Light(direction=(1, 1, 1), specular=0.5), noise_mode=noise_mode,
        camera=lic3d.Camera.orbit(tornado_small, distance=3.0 if noise_mode == "fixed" else 4.0),
        transfer=lic3d.TransferFunction(opacity=[0.6, 0.6]),
    )  # fmt: skip
    if impl == "gpu":
        signed, unsigned = (renderer.render(f, **opts) for f in (tornado_small, flipped))
    else:
        signed, unsigned = (
            lic3d.reference.render(f, size=(32, 32), **opts) for f in (tornado_small, flipped)
        )
    assert signed.pixels[..., 3].mean() > 0.2
    np.testing.assert_allclose(unsigned.pixels, signed.pixels, atol=1e-4)


def test_line_orientation_lit_adaptive_render_gpu_matches_reference(renderer, tornado_small):
    flipped = random_signs(tornado_small, seed=8)
    opts = dict(
        lic_steps=6, texture_format="rgba32f", orientation="line", lighting="mallo",
        camera=lic3d.Camera.orbit(tornado_small, distance=4.0),
        transfer=lic3d.TransferFunction(opacity=[0.6, 0.6]),
    )  # fmt: skip
    gpu = renderer.render(flipped, **opts)
    ref = lic3d.reference.render(flipped, size=renderer.size, **opts)
    assert gpu.pixels[..., 3].mean() > 0.2
    assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3


def test_new_options_compile_out_of_the_default_variant(tornado_small):
    from lic3d.gpu import programs
    from lic3d.options import resolve_render

    default = programs.RaycastVariant.of(resolve_render(tornado_small), lic_volume=False)
    on = programs.RaycastVariant.of(
        resolve_render(tornado_small, normalize=False, orientation="line", kernel=[-1, 3, -1],
                       lic_steps=1),
        lic_volume=False,
    )  # fmt: skip
    names = ("KERNEL_SIGNED", "SPEED_STEPS", "ORIENT_LINE")
    assert not any(default.defines()[k] for k in names)
    assert all(on.defines()[k] for k in names)
    source = programs.preprocess("raycast.frag", default.defines())
    assert "#define ORIENT_LINE" not in source and "#define SPEED_STEPS" not in source
