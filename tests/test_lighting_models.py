"""Lighting models: central differences, and line lighting after Zoeckler, Banks and Mallo.

The GPU against the reference for every model, the line models against their closed forms
and quadratures, the central differences against the LIC of the noise gradients, and counters
for what each model costs (docs/math.md section 6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

import lic3d
from lic3d import Camera, Light, TransferFunction
from lic3d.lighting import BANKS_EXPONENT, LINE_LIGHTINGS, mallo_table, shade_line

FIELD = lic3d.datasets.tornado(24)
MODELS = ["gradient", "central", "zoeckler", "banks", "mallo"]


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("model", MODELS)
def test_gpu_matches_the_reference(renderer, model, mode):
    camera = Camera.orbit(FIELD, distance=3.0 if mode == "fixed" else 6.0)
    opts = dict(camera=camera, lighting=model, lic_steps=6, noise_mode=mode)
    gpu = renderer.render(FIELD, **opts)
    ref = lic3d.reference.render(FIELD, size=(48, 48), **opts)
    assert gpu.rgba[..., 3].any()
    assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3  # measured 2.3e-4 (central)
    unlit = renderer.render(FIELD, camera=camera, lic_steps=6, noise_mode=mode)
    assert np.abs(gpu.pixels - unlit.pixels).max() > 0.05  # the light does something


def _one(vector) -> np.ndarray:
    return np.asarray([vector], dtype=np.float64)


@pytest.mark.parametrize("model", LINE_LIGHTINGS)
def test_line_models_across_and_along_the_view(model):
    """A headlight (L = V). A line across the view is lit fully, c (k_a + k_d) + k_s w, in
    every model (Mallo's terms are scaled to Zoeckler's there); a line pointing at the eye has
    no diffuse term and no highlight, c k_a."""
    light = Light(ambient=0.2, diffuse=0.5, specular=0.3, shininess=16)
    color, view = _one([0.5, 0.4, 0.3]), _one([0.0, 0.0, 1.0])
    across = shade_line(color, _one([2.0, 0.0, 0.0]), view, light, model, np.array([0.5]))
    np.testing.assert_allclose(across, color * 0.7 + 0.3 * 0.5, atol=1e-3)
    along = shade_line(color, _one([0.0, 0.0, -3.0]), view, light, model, np.array([0.5]))
    np.testing.assert_allclose(along, color * 0.2, atol=1e-6)
    still = shade_line(color, _one([0.0, 0.0, 0.0]), view, light, model, np.array([0.5]))
    np.testing.assert_array_equal(still, color)  # no direction: unlit
    tiny = shade_line(color, _one([1e-300, 0, 0]), view, light, model, np.array([0.5]))
    np.testing.assert_allclose(tiny, across)  # any speed, the same direction


def test_zoeckler_and_banks_closed_forms():
    """A line at angle g to a light from the side, seen from the front: D = sin g and R.V =
    D sqrt(1 - (V.T)^2) - (L.T)(V.T); Banks raises D to 4.8."""
    light = Light(ambient=0.1, diffuse=0.6, specular=0.4, shininess=8, direction=(1, 0, 0))
    g = 0.7
    t = _one([math.cos(g), math.sin(g), 0.0])
    view = _one([0.0, 0.0, 1.0])
    color = _one([0.6, 0.6, 0.6])
    d = math.sin(g)
    rv = d * 1.0 - math.cos(g) * 0.0
    for model, p in (("zoeckler", 1.0), ("banks", BANKS_EXPONENT)):
        got = shade_line(color, t, view, light, model, np.array([1.0]))
        want = 0.6 * (0.1 + 0.6 * d**p) + 0.4 * rv**8
        np.testing.assert_allclose(got, [[want] * 3], rtol=1e-12)


def test_mallo_terms_are_the_cylinder_averages():
    """Mallo's diffuse term is the mean of max(0, n.L) over the visible half of a cylinder,
    weighted by visible width (quadrature), scaled by 4 / pi; its specular table is the same
    average of max(0, cos(theta - beta))^e over its value head-on."""
    for alpha in (0.0, 0.4, 1.3, 2.5):

        def diffuse(theta, a=alpha):
            return max(0.0, math.cos(theta - a)) * math.cos(theta) / 2

        quad = integrate.quad(diffuse, -math.pi / 2, math.pi / 2, points=[alpha - math.pi / 2])[0]
        closed = (math.sin(alpha) + (math.pi - alpha) * math.cos(alpha)) / math.pi
        assert quad * 4 / math.pi == pytest.approx(closed, abs=1e-9)
    e = 24.0
    table = mallo_table(e)
    n = table.shape[0]

    def spec(alpha, beta):
        def f(theta):
            return max(0.0, math.cos(theta - beta)) ** e * math.cos(theta) / 2

        return integrate.quad(f, alpha - math.pi / 2, math.pi / 2, points=[beta])[0]

    head_on = spec(0.0, 0.0)
    for i, j in ((n - 1, n - 1), (40, 50), (20, 45), (30, 30)):
        cos_a, cos_b = 2 * i / (n - 1) - 1, 2 * j / (n - 1) - 1
        alpha = math.acos(cos_a)
        beta = min(math.acos(cos_b), alpha)
        assert table[j, i] == pytest.approx(spec(alpha, beta) / head_on, abs=2e-3)


def test_line_lighting_guards_parallel_light_and_half_vectors():
    """L or H parallel to T (|L.T| = 1, |H.T| = 1): finite, no highlight, no diffuse."""
    light = Light(direction=(0, 0, 1), specular=1.0)
    view = _one([0.0, 0.0, 1.0])
    for model in LINE_LIGHTINGS:
        out = shade_line(_one([0.5, 0.5, 0.5]), _one([0, 0, 1]), view, light, model, np.ones(1))
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out, 0.5 * light.ambient, atol=1e-6)


def test_illumination_table_weighs_the_highlight(renderer):
    """The transfer function's illumination table scales line lighting's specular term only:
    zero weight everywhere equals a light without a specular coefficient."""
    camera = Camera.orbit(FIELD, distance=3.0)
    light = Light(specular=0.8, direction=(1, 1, 1))
    opts = dict(camera=camera, lighting="zoeckler", lic_steps=6, noise_mode="fixed")
    dark = TransferFunction(illumination=[0.0, 0.0])
    full = TransferFunction(illumination=[1.0, 1.0])
    without = renderer.render(FIELD, transfer=dark, light=light, **opts).pixels
    dull = dict(light=Light(specular=0.0, direction=(1, 1, 1)))
    dull_frame = renderer.render(FIELD, transfer=dark, **dull, **opts)
    np.testing.assert_array_equal(without, dull_frame.pixels)
    shiny = renderer.render(FIELD, transfer=full, light=light, **opts).pixels
    assert (shiny[..., :3] - without[..., :3]).max() > 0.2
    assert np.all(shiny[..., :3] >= without[..., :3] - 1e-6)  # it only adds light


def test_central_differences_match_the_noise_gradients_for_straight_flow():
    """For straight streamlines LIC(grad N) = grad LIC(N): inside the box (streamlines not
    cut by its faces) the central differences of the ray caster (``_central_gradient``, which
    the GPU matches above) point the same way as the LIC of the noise gradients (median
    cosine measured 0.998) and have the same length (ratio 0.99: sin(x)/x of a quarter-voxel
    step). At the box's faces they differ: there rho changes as the faces cut streamlines,
    which the noise gradients do not see."""
    from lic3d.reference.lic import Scene
    from lic3d.reference.raycast import _central_gradient

    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0.4, 0.2))
    opts = lic3d.options.resolve_render(
        field, noise_scale=1 / 48, lic_steps=8, noise_mode="fixed", lighting="gradient"
    )
    scene = Scene(field, opts.lic)
    p = 0.3 + 0.4 * np.random.default_rng(0).random((300, 3))
    g = scene.lic(p, scene.field_at(p)[:, :3])[:, :3]
    plain = Scene(field, lic3d.options.resolve_render(field, noise_scale=1 / 48, lic_steps=8,
                                                      noise_mode="fixed").lic)  # fmt: skip
    c = _central_gradient(plain, p, np.ones(len(p)), None)
    cos = np.sum(g * c, axis=1) / np.linalg.norm(g, axis=1) / np.linalg.norm(c, axis=1)
    assert np.median(cos) > 0.99 and np.mean(cos > 0.9) > 0.98
    ratio = np.linalg.norm(c, axis=1) / np.linalg.norm(g, axis=1)
    assert np.median(ratio) == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("model", ["gradient", "central"])
def test_gradient_models_do_not_depend_on_the_noise_amplitude(renderer, model):
    """z = rho / rho_std, and so the unlit image, does not change when the noise is scaled;
    nor may the lit one: the threshold below which |G| counts as zero (the sample unlit)
    scales with the noise (for "central" it stayed 1e-6 per voxel: a noise of amplitude 1e-5
    left samples unlit, 0.09 off)."""
    noise = lic3d.noise.dense(32, rng=1)
    faint = lic3d.NoiseTemplate(noise.data * 1e-5)
    opts = dict(lic_steps=6, noise_mode="fixed", lighting=model)
    plain = renderer.render(FIELD, noise=noise, **opts)
    scaled = renderer.render(FIELD, noise=faint, **opts)
    assert plain.pixels[..., 3].mean() > 0.1
    np.testing.assert_allclose(scaled.pixels, plain.pixels, atol=1e-5)
    ref = lic3d.reference.render(FIELD, size=(24, 24), noise=faint, **opts)
    ref_plain = lic3d.reference.render(FIELD, size=(24, 24), noise=noise, **opts)
    np.testing.assert_allclose(ref.pixels, ref_plain.pixels, atol=1e-6)


def test_what_each_model_costs_by_counters(renderer):
    """central: seven LIC integrals per sample (six differences); gradient and the line
    models: one, like an unlit render."""
    opts = dict(lic_steps=5, counters=True, culling="none", noise_mode="fixed")
    base = renderer.render(FIELD, **opts).stats["lic_evaluations"]
    assert base > 0
    for model in ("gradient", *LINE_LIGHTINGS):
        assert renderer.render(FIELD, lighting=model, **opts).stats["lic_evaluations"] == base
    central = renderer.render(FIELD, lighting="central", **opts).stats
    assert central["lic_evaluations"] == 7 * base
    for model in ("central", *LINE_LIGHTINGS):  # one noise channel: no gradient texture
        assert not lic3d.options.resolve_render(FIELD, lighting=model).lic.gradient


def test_central_splits_rays_by_its_seven_integrals(tornado_small):
    """With a small loop budget the ray caster splits each ray into passes sized for 7 LIC
    integrals per sample: the image equals the single-pass one."""
    opts = dict(lighting="central", lic_steps=6, noise_mode="fixed")
    with lic3d.Renderer(size=24) as r:
        single = r.render(tornado_small, **opts)
        r.loop_budget = 1 + 7 * 2 * 6 + 5  # one sample per pass
        multi = r.render(tornado_small, **opts)
    assert multi.stats["passes"] > 10
    np.testing.assert_array_equal(multi.pixels, single.pixels)


def test_line_lighting_works_with_a_lic_volume(renderer, tornado_small):
    volume = renderer.lic_volume(tornado_small, lic_steps=5)
    frame = renderer.render(tornado_small, lic_volume=volume, lighting="mallo")
    plain = renderer.render(tornado_small, lic_volume=volume)
    assert np.abs(frame.pixels - plain.pixels).max() > 0.05
    with pytest.raises(ValueError, match="lic_volume holds rho only"):
        renderer.render(tornado_small, lic_volume=volume, lighting="central")


def test_reference_images_per_model(renderer, compare_reference):
    """One small image per lighting model (fixed noise, a light from the upper left)."""
    light = Light(direction=(-1, 1, 1), specular=0.5)
    for model in MODELS:
        frame = renderer.render(FIELD, lighting=model, light=light, lic_steps=8, noise_mode="fixed")
        compare_reference(f"lighting_{model}", frame.rgba)
