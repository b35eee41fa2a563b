"""Noise texture formats, gradient lighting and importance volumes through the real shaders."""

import tracemalloc

import numpy as np
import pytest

import lic3d
from lic3d import TransferFunction, VectorField, datasets
from lic3d.lighting import Light, shade

SINE_FREQ = np.array([1, 2, 1])  # cycles per 16-voxel tile along (x, y, z)


def sine_noise(n):
    """N = sin(2 pi (f . i) / n) at voxel indices i: one Fourier mode, exact spectral gradient."""
    k, j, i = np.meshgrid(*(np.arange(n),) * 3, indexing="ij")
    return lic3d.NoiseTemplate(
        np.sin(2 * np.pi * (SINE_FREQ[0] * i + SINE_FREQ[1] * j + SINE_FREQ[2] * k) / n)
    )


# -- noise storage --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fmt", "hardware_bound"), [("float32", 1e-4), ("float16", 2e-3), ("unorm8", 6e-2)]
)
def test_noise_formats_through_the_shader(renderer, tornado_small, fmt, hardware_bound):
    """GPU and reference read the same quantised noise texels, so with exact interpolation they
    agree to float32 rounding for every format. With the texture unit's filter, 8-bit textures
    get llvmpipe's reduced-precision weights (about 1.6% of a texel step): a looser bound."""
    points = np.random.default_rng(1).random((300, 3))
    opts = dict(lic_steps=8, lic_step=0.02, texture_format="rgba32f", noise_format=fmt)
    ref = lic3d.reference.probe(tornado_small, points, **opts)
    exact = renderer.probe(tornado_small, points, interpolation="exact", **opts)
    assert np.abs(exact - ref).max() < 1e-4
    assert np.abs(renderer.probe(tornado_small, points, **opts) - ref).max() < hardware_bound
    unquantised = lic3d.reference.probe(
        tornado_small, points, **{**opts, "noise_format": "float32"}
    )
    if fmt == "unorm8":  # 8 bits are visibly (but boundedly) different from float noise
        assert 1e-3 < np.abs(ref - unquantised).max() < 0.5 / 127 * 4.2


def test_noise_texture_has_one_channel_unless_lit(tornado_small):
    with lic3d.Renderer(size=(16, 16)) as r:
        r.render(tornado_small, lic_steps=4)
        (plain,) = r.resources._noises.values()
        assert plain.components == 1
        r.render(tornado_small, lic_steps=4)
        assert r.uploads["noise"] == 1  # unchanged scene: no re-upload
        r.render(tornado_small, lic_steps=4, lighting="gradient")
        lit = list(r.resources._noises.values())[-1]
        assert lit.components == 4 and r.uploads["noise"] == 2
        r.render(tornado_small, lic_steps=4, lighting="gradient")
        assert r.uploads["noise"] == 2


# -- gradients of the LIC -------------------------------------------------------------------------
def test_lic_of_noise_gradient_is_the_gradient_of_rho(renderer):
    """Uniform flow along d through sine noise N(x) = sin(k . x): rho = sum_j w_j N(r + s_j d)
    and LIC(grad N) = sum_j w_j k cos(k . (r + s_j d)) = grad rho (paper eq. 8). The GPU
    reconstructs the noise and its spectral gradient trilinearly from 32^3 texels, which is
    within (2 pi f)^2 / 8 = 2% of the continuous sine at f = 2/32 cycles per voxel."""
    n, scale = 32, 1 / 32
    field = datasets.uniform((9, 9, 9), direction=(1.0, 0.6, 0.3))
    d = np.array([1.0, 0.6, 0.3]) / np.linalg.norm([1.0, 0.6, 0.3])
    opts = dict(
        noise=sine_noise(n),
        noise_scale=scale,
        lic_steps=6,
        lic_step=1 / 64,
        texture_format="rgba32f",
    )
    points = 0.3 + 0.4 * np.random.default_rng(2).random((64, 3))
    g = renderer.probe(field, points, gradient=True, **opts)
    assert g.shape == (64, 4)
    np.testing.assert_allclose(g[:, 3], renderer.probe(field, points, **opts), atol=1e-6)
    ref = lic3d.reference.probe(field, points, gradient=True, **opts)
    k = 2 * np.pi * SINE_FREQ / (n * scale)  # radians per world length
    np.testing.assert_allclose(g, ref, atol=1e-4 * np.linalg.norm(k))
    w = lic3d.kernels.weights("gaussian", 6)
    s = (np.arange(13) - 6) / 64
    phase = (points[:, None, :] + s[None, :, None] * d - scale / 2) @ k  # voxel centres at +1/2
    rho = (w * np.sin(phase)).sum(axis=1)
    grad = (w * np.cos(phase)).sum(axis=1)[:, None] * k
    np.testing.assert_allclose(g[:, 3], rho, atol=0.03)
    np.testing.assert_allclose(g[:, :3], grad, atol=0.03 * np.linalg.norm(k))
    assert np.abs(grad).max() > 0.5 * np.abs(k).max()  # not a trivially small comparison


@pytest.mark.parametrize(
    ("interpolation", "noise_format"), [("hardware", "float32"), ("exact", "unorm8")]
)
def test_gradient_probe_matches_reference_on_curved_flow(
    renderer, tornado_small, interpolation, noise_format
):
    points = np.random.default_rng(3).random((200, 3))
    opts = dict(
        lic_steps=10,
        lic_step=0.02,
        texture_format="rgba32f",
        interpolation=interpolation,
        noise_format=noise_format,
    )
    gpu = renderer.probe(tornado_small, points, gradient=True, **opts)
    ref = lic3d.reference.probe(tornado_small, points, gradient=True, **opts)
    scale = np.abs(ref).max(axis=0)
    assert np.percentile(np.abs(gpu - ref) / scale, 99) < 1e-4


# -- lighting -------------------------------------------------------------------------------------
def test_shade_analytic_cases():
    light = Light(ambient=0.2, diffuse=0.5, specular=0.3, shininess=8)
    c = np.array([[0.5, 0.5, 0.5]] * 4)
    view = np.array([[0, 0, 1.0]] * 4)
    grad = np.array([[0, 0, -2.0], [0, 0, 2.0], [-1.0, 0, 0], [0, 0, 0]])
    out = shade(c, grad, view, light, eps=1e-9)
    # normal toward the viewer (either sign of G: two-sided): full diffuse and specular
    np.testing.assert_allclose(out[0], 0.5 * 0.7 + 0.3)
    np.testing.assert_allclose(out[1], out[0])
    np.testing.assert_allclose(out[2], 0.5 * 0.2)  # normal perpendicular to the headlight
    np.testing.assert_allclose(out[3], c[3])  # |G| = 0: unlit
    side = Light(ambient=0.2, diffuse=0.5, specular=0.0, direction=(1, 0, 1))
    out = shade(c[:1], grad[:1], view[:1], side, eps=1e-9)
    np.testing.assert_allclose(out, 0.5 * (0.2 + 0.5 * np.sqrt(0.5)))


def test_gradient_lighting_render_matches_reference(renderer, tornado_small):
    opts = dict(texture_format="rgba32f", lic_steps=8, lighting="gradient", counters=True)
    gpu = renderer.render(tornado_small, **opts)
    ref = lic3d.reference.render(tornado_small, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 2 / 255) < 0.01 and diff.max() < 0.15
    unlit = renderer.render(tornado_small, texture_format="rgba32f", lic_steps=8)
    # lighting changes colours, never what is computed or where
    assert (
        gpu.stats["lic_evaluations"]
        == renderer.render(tornado_small, **{**opts, "lighting": "none"}).stats["lic_evaluations"]
    )
    np.testing.assert_allclose(gpu.pixels[..., 3], unlit.pixels[..., 3], atol=1e-6)
    assert np.abs(gpu.pixels[..., :3] - unlit.pixels[..., :3]).mean() > 0.01
    directional = renderer.render(tornado_small, **{**opts, "light": Light(direction=(1, 0, 0))})
    assert np.abs(directional.pixels - gpu.pixels).mean() > 0.005


# -- importance -----------------------------------------------------------------------------------
def test_importance_volume_of_the_speed_equals_the_default(renderer, tornado_small):
    """The speed as an importance array (interpolated from its own texture) gives the image
    the speed channel of the field texture gives."""
    speed = np.linalg.norm(tornado_small.data.astype(np.float64), axis=-1)
    tf = TransferFunction(value_range=(0.0, float(speed.max())))
    opts = dict(texture_format="rgba32f", lic_steps=6, counters=True, transfer=tf)
    default = renderer.render(tornado_small, **opts)
    volume = renderer.render(tornado_small, importance=speed, **opts)
    assert np.abs(volume.pixels - default.pixels).max() < 2e-3
    assert volume.stats["lic_evaluations"] == pytest.approx(
        default.stats["lic_evaluations"], rel=1e-3
    )


def test_lambda2_focus_matches_reference_and_culls(renderer):
    field = datasets.taylor_green((17, 17, 9))
    tf = TransferFunction(opacity=[0.0, 0.0, 1.0, 1.0], colormap="viridis")
    opts = dict(
        importance="lambda2", transfer=tf, texture_format="rgba32f", lic_steps=6, counters=True
    )
    gpu = renderer.render(field, **opts)
    ref = lic3d.reference.render(field, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 2 / 255) < 0.01 and diff.max() < 0.15
    assert gpu.stats["lic_evaluations"] == pytest.approx(ref.stats["lic_evaluations"], rel=2e-3)
    # only samples in vortex cores (-lambda2 above a third of its maximum) pay for a LIC
    assert 0 < gpu.stats["lic_evaluations"] < 0.2 * gpu.stats["ray_samples"]


@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
def test_importance_volume_skips_empty_space(renderer, empty_space):
    """Importance only in one corner: empty-space skipping changes no pixel, and bricks skip."""
    field = datasets.abc((33, 33, 33))
    importance = np.zeros(field.shape, dtype=np.float32)
    importance[:10, :10, :10] = 1.0
    tf = TransferFunction(opacity=[0.0, 1.0])
    opts = dict(importance=importance, transfer=tf, lic_steps=4, counters=True)
    frame = renderer.render(field, empty_space=empty_space, **opts)
    base = renderer.render(field, empty_space="none", **opts)
    np.testing.assert_array_equal(frame.pixels, base.pixels)
    assert frame.pixels[..., 3].max() > 0.1
    if empty_space != "none":
        assert frame.stats["ray_samples"] < 0.5 * base.stats["ray_samples"]


def test_importance_uploads_only_when_values_change(tornado_small):
    values = np.random.default_rng(0).random(tornado_small.shape).astype(np.float32)
    with lic3d.Renderer(size=(8, 8)) as r:
        r.render(tornado_small, importance=values, lic_steps=2)
        r.render(tornado_small, importance=values.copy(), lic_steps=2)
        assert r.uploads["importance"] == 1 and r.uploads["bricks"] == 1
        resolve = lic3d.importance.resolve_importance
        assert resolve(tornado_small, values) is resolve(tornado_small, values.copy())
        values[0, 0, 0] += 1.0
        r.render(tornado_small, importance=values, lic_steps=2)
        assert r.uploads["importance"] == 2 and r.uploads["bricks"] == 2
        r.render(tornado_small, importance="lambda2", lic_steps=2)
        r.render(tornado_small, importance="lambda2", lic_steps=2)
        assert r.uploads["importance"] == 3
        r.render(tornado_small, lic_steps=2)
        assert r.uploads["importance"] == 3  # the speed needs no extra texture


def test_importance_defaults_and_huge_units(renderer, tornado_small):
    imp = lic3d.importance.resolve_importance(tornado_small, "lambda2")
    lam = lic3d.features.lambda2(tornado_small).astype(np.float64)
    np.testing.assert_allclose(imp.values * imp.scale, -lam, atol=1e-5 * np.abs(lam).max())
    assert np.abs(imp.values).max() == 1.0
    assert imp.default_range == (0.0, pytest.approx(float(-lam.min()), rel=1e-5))
    # huge speeds and tiny cells: lambda2 ~ (v / h)^2 = 1e80 overflows float32, not the volume
    big = VectorField(tornado_small.data * 1e20, spacing=tornado_small.spacing * 1e-20)
    imp_big = lic3d.importance.resolve_importance(big, "lambda2")
    np.testing.assert_allclose(imp_big.values, imp.values, atol=1e-5)
    assert imp_big.scale == pytest.approx(imp.scale * 1e80, rel=1e-5)
    huge = np.linspace(0, 3e38, tornado_small.data[..., 0].size, dtype=np.float32).reshape(
        tornado_small.shape
    )
    frame = renderer.render(tornado_small, importance=huge, lic_steps=2)
    tiny = renderer.render(tornado_small, importance=huge.astype(np.float64) * 1e-60, lic_steps=2)
    assert np.all(np.isfinite(frame.pixels)) and frame.pixels[..., 3].max() > 0.1
    np.testing.assert_allclose(frame.pixels, tiny.pixels, atol=1e-5)


def peak_bytes(fn, *args):
    tracemalloc.start()
    try:
        fn(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_importance_volumes_are_computed_in_float32_chunks(monkeypatch):
    """Feature and array importances make no full-size array besides the stored float32
    volume (no float64 copies), and an array is stored as float32(float64(a) / max |a|)."""
    resolve = lic3d.importance.resolve_importance
    monkeypatch.setattr(lic3d.features, "CHUNK_NODES", 4096, raising=False)
    n = 64
    field = datasets.tornado((n,) * 3)
    volume = 4 * n**3  # 1 MiB
    for name in ("lambda2", "q"):
        fresh = VectorField(field.data, spacing=field.spacing)  # the cache is per field object
        assert peak_bytes(resolve, fresh, name) < volume + 1.5 * 2**20, name
    rng = np.random.default_rng(3)
    for dtype in (np.float32, np.float64, np.int16):
        arr = (rng.standard_normal(field.shape) * 1e3).astype(dtype)
        peak = peak_bytes(resolve, field, arr)
        assert peak < volume + 1.5 * 2**20, dtype
        values = arr.astype(np.float64)
        top = np.abs(values).max()
        imp = resolve(field, arr)
        np.testing.assert_array_equal(imp.values, (values / top).astype(np.float32))
        assert imp.scale == top and imp.default_range == (values.min(), values.max())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"importance": "vorticity"}, r"importance must be one of 'magnitude', 'lambda2', 'q'"),
        ({"importance": np.zeros((2, 2, 2))}, r"importance array must have the field's shape"),
        ({"importance": np.full((24, 24, 24), np.nan)}, r"importance array must be finite"),
        ({"lighting": "phong"}, r"lighting must be one of 'none', 'gradient'"),
        ({"light": (1, 0, 0)}, r"light must be a lic3d.Light"),
    ],
)
def test_render_option_errors(tornado_small, kwargs, match):
    with pytest.raises(ValueError, match=match):
        lic3d.options.resolve_render(tornado_small, **kwargs)


def test_light_errors_and_lic_volume_needs_no_lighting(renderer, tornado_small):
    with pytest.raises(ValueError, match=r"ambient must be"):
        Light(ambient=2)
    with pytest.raises(ValueError, match=r"direction must be a non-zero vector"):
        Light(direction=(0, 0, 0))
    for scale in (1e-300, 1e200):  # normalised without overflow or underflow
        assert Light(direction=(3 * scale, 0, 4 * scale)).direction == pytest.approx((0.6, 0, 0.8))
    with pytest.raises(ValueError, match=r"value_range must satisfy lo < hi \(finite, hi - lo"):
        TransferFunction(value_range=(-1e308, 1e308))
    with pytest.raises(ValueError, match=r"lic_volume holds rho only"):
        renderer.render(
            tornado_small, lic_volume=np.zeros(tornado_small.shape), lighting="gradient"
        )
    with pytest.raises(ValueError, match=r"gradient must be True or False"):
        renderer.probe(tornado_small, np.zeros((1, 3)), gradient=1)
