"""Colour by any scalar (``color_by``, ``color_range``), blend modes (``color_mode``,
``color_weight``) and transfer-function presets, through the real shaders and the reference."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import Camera, TransferFunction, cli, datasets
from lic3d.gpu.programs import RaycastVariant
from lic3d.options import resolve_render
from lic3d.transfer import PRESETS, sample_lut

#: Small, coarse scenes: a reference render of 32^2 pixels takes a fraction of a second.
COARSE = dict(lic_steps=6, noise_scale=1 / 96, texture_format="rgba32f")
#: A front view of the unit box along +y, orthographic: every ray crosses the whole box, and
#: image x runs along world x.
FRONT = Camera((0.5, -3.0, 0.5), (0.5, 0.5, 0.5), projection="orthographic", parallel_scale=0.45)


@pytest.fixture(scope="module")
def tornado():
    return datasets.tornado((24, 24, 24))


@pytest.fixture(scope="module")
def small():
    """A 32 x 32 renderer for the comparisons with the reference (GL errors checked)."""
    with lic3d.Renderer(size=(32, 32)) as r:
        yield r
        r.check_error()


def _sources(field):
    """Every kind of colour source: texel channels, feature volumes (own texture, or the
    importance's), an array."""
    speed = np.asarray(field.magnitude())
    return {
        "speed": dict(color_by="speed", color_range=(0.05, 0.2)),
        "x": dict(color_by="x"),
        "z-range": dict(color_by="z", color_range=(-0.5, 1.5)),
        "lambda2": dict(color_by="lambda2"),
        "q-as-importance": dict(color_by="q", importance="q", color_range=(-5.0, 40.0)),
        "array": dict(color_by=np.sin(7 * speed)),
    }


SOURCES = ("speed", "x", "z-range", "lambda2", "q-as-importance", "array")
MODES = {
    "multiply": dict(),
    "blend": dict(color_mode="blend", color_weight=0.3),
}


# -- GPU against the reference ---------------------------------------------------------------
@pytest.mark.parametrize("noise_mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("source", SOURCES)
def test_colour_sources_match_reference(small, tornado, source, mode, noise_mode):
    """Each colour source and blend mode: the GPU and the reference agree to float32 rounding
    (adaptive noise: the unresolved layers get the sample's colour too, in both)."""
    opts = dict(**COARSE, **_sources(tornado)[source], **MODES[mode], noise_mode=noise_mode)
    gpu = small.render(tornado, **opts)
    ref = lic3d.reference.render(tornado, size=small.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.01 and diff.max() < 0.1
    assert gpu.pixels[..., 3].max() > 0.5
    plain = {**opts, "color_by": "importance"}
    plain.pop("color_range", None)
    # the colour did change (not a comparison of two default images)
    assert np.abs(gpu.pixels - small.render(tornado, **plain).pixels).max() > 0.05


def test_lit_blended_colour_matches_reference(small, tornado):
    """Lighting shades the blended colour of the sample and of its unresolved layers alike."""
    opts = dict(**COARSE, color_by="x", color_mode="blend", color_weight=0.6, lighting="gradient")
    gpu = small.render(tornado, **opts)
    ref = lic3d.reference.render(tornado, size=small.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.01 and diff.max() < 0.1


# -- oracles -------------------------------------------------------------------------------------
def test_array_equal_to_the_speed_colours_like_the_speed(renderer, tornado):
    """The speed as an array (its own texture) colours like ``"speed"`` (the texel's alpha)."""
    vmax = tornado.max_magnitude
    opts = dict(**COARSE, transfer=TransferFunction(colormap="viridis"))
    speed = renderer.render(tornado, color_by="speed", **opts)
    array = renderer.render(tornado, color_by=tornado.magnitude(), color_range=(0.0, vmax), **opts)
    plain = renderer.render(tornado, color_by="speed", color_range=(0.0, 2 * vmax), **opts)
    diff = np.abs(array.pixels - speed.pixels)
    assert diff.max() < 2e-3
    assert np.abs(plain.pixels - speed.pixels).max() > 0.1  # the range matters


@pytest.mark.parametrize("noise_mode", ["fixed", "adaptive"])
def test_component_of_uniform_flow_gives_the_colormap_value(renderer, noise_mode):
    """Uniform flow v = 2 (0.6, 0.8, 0): colour by x over (-2, 2) is t = (1.2 + 2) / 4 = 0.8.
    With ``color_mode="blend"`` and weight 0 every sample (and every unresolved layer) has the
    colour colormap(0.8), so every covered pixel has it; with ``"multiply"`` every pixel is
    that colour times a luminance in [0.3, 1]. Default ranges: x maps to t = 1 (its largest
    value), -0.8 of z to t = 0."""
    field = datasets.uniform((9, 9, 9), direction=(0.6, 0.8, 0.0), speed=2.0)
    tf = TransferFunction(colormap="viridis")
    colors = tf.tables()["colors"]
    opts = dict(camera=FRONT, transfer=tf, lic_steps=6, noise_mode=noise_mode)
    flat = dict(color_mode="blend", color_weight=0.0)
    cases = [
        (dict(color_by="x", color_range=(-2.0, 2.0)), 0.8),
        (dict(color_by="x"), 1.0),
        (dict(color_by="y", color_range=(0.0, 4.0)), 0.4),
    ]
    for option, t in cases:
        expected = sample_lut(colors, t)
        frame = renderer.render(field, **opts, **option, **flat)
        covered = frame.pixels[..., 3] > 0.05
        assert covered.mean() > 0.5
        rgb = frame.pixels[covered][:, :3]
        np.testing.assert_allclose(rgb, np.broadcast_to(expected, rgb.shape), atol=2e-3)
        shaded = renderer.render(field, **opts, **option)
        rgb = shaded.pixels[covered][:, :3]
        k = rgb @ expected / (expected @ expected)  # the luminance factor of each pixel
        np.testing.assert_allclose(rgb, k[:, None] * expected[None], atol=3e-3)
        assert 0.29 < k.min() and k.max() < 1.0 + 1e-3 and k.std() > 0.02
    negative = datasets.uniform((9, 9, 9), direction=(0.6, 0.0, -0.8), speed=2.0)
    frame = renderer.render(negative, **opts, color_by="z", **flat)
    covered = frame.pixels[..., 3] > 0.05
    rgb = frame.pixels[covered][:, :3]
    np.testing.assert_allclose(rgb, np.broadcast_to(colors[0], rgb.shape), atol=2e-3)


def test_blend_weight_one_is_the_grey_lic(renderer, tornado):
    """``color_weight=1``: the LIC luminance alone, grey, whatever the colour scalar."""
    frame = renderer.render(tornado, **COARSE, color_by="x", color_mode="blend", color_weight=1)
    covered = frame.pixels[..., 3] > 0.05
    rgb = frame.pixels[covered][:, :3]
    assert np.abs(rgb - rgb.mean(axis=1, keepdims=True)).max() < 1e-5
    assert rgb.std() > 0.02  # the streaks are there


# -- what colour options do not change --------------------------------------------------------
@pytest.mark.parametrize("noise_mode", ["fixed", "adaptive"])
def test_colour_options_change_colour_only(renderer, tornado, noise_mode):
    """Opacity, culling and the LIC work do not depend on how samples are coloured: alpha
    bit for bit, and the same counts of samples, LIC integrals and steps."""
    opts = dict(lic_steps=6, counters=True, noise_mode=noise_mode)
    base = renderer.render(tornado, **opts)
    for source in SOURCES:
        option = _sources(tornado)[source]
        if "importance" in option:  # another importance: other opacities, of course
            continue
        for mode in MODES.values():
            frame = renderer.render(tornado, **opts, **option, **mode)
            assert frame.pixels[..., 3].tobytes() == base.pixels[..., 3].tobytes(), source
            for key in ("ray_samples", "lic_evaluations", "lic_steps"):
                assert frame.stats[key] == base.stats[key], (source, key)


def test_colour_by_importance_is_the_default_bit_for_bit(renderer, tornado):
    opts = dict(lic_steps=6)
    base = renderer.render(tornado, **opts)
    compiles = renderer.compiles
    same = renderer.render(tornado, color_by="importance", color_mode="multiply", **opts)
    assert same.pixels.tobytes() == base.pixels.tobytes()
    assert renderer.compiles == compiles  # the same program
    lit = dict(lic_steps=6, lighting="zoeckler", importance="lambda2")
    assert (
        renderer.render(tornado, color_by="importance", **lit).pixels.tobytes()
        == renderer.render(tornado, **lit).pixels.tobytes()
    )


def _defines(field, **options):
    opts = resolve_render(field, lic_steps=2, **options)
    defines = RaycastVariant.of(opts, lic_volume=False).defines()
    return {
        k: v
        for k, v in defines.items()
        if k.startswith("COLOR") and v is not False and v is not None  # 0 is a value
    }


def test_what_a_colour_source_compiles_in(tornado):
    """Nothing for the importance; a texel channel for the speed and the components; the
    importance's own value where the colour is the importance volume; a texture of its own
    only for another volume."""
    assert _defines(tornado) == {}
    assert _defines(tornado, color_by="speed") == {"COLOR_SCALAR": True, "COLOR_SPEED": True}
    assert _defines(tornado, color_by="x") == {"COLOR_SCALAR": True, "COLOR_COMPONENT": 0}
    assert _defines(tornado, color_by="z")["COLOR_COMPONENT"] == 2
    assert _defines(tornado, color_by="lambda2", importance="lambda2") == {
        "COLOR_SCALAR": True,
        "COLOR_IMPORTANCE_VALUE": True,
    }
    assert _defines(tornado, color_by="q", importance="lambda2") == {
        "COLOR_SCALAR": True,
        "COLOR_VOLUME": True,
    }
    assert _defines(tornado, color_mode="blend") == {"COLOR_BLEND": True}


def test_colour_volumes_upload_once_and_texel_scalars_never(tornado):
    with lic3d.Renderer(size=(8, 8)) as r:
        r.render(tornado, lic_steps=2, color_by="z")
        r.render(tornado, lic_steps=2, color_by="speed")
        assert r.uploads["color"] == 0 and r.uploads["importance"] == 0
        r.render(tornado, lic_steps=2, color_by="lambda2")
        r.render(tornado, lic_steps=2, color_by="lambda2", color_range=(0.0, 10.0))
        assert r.uploads["color"] == 1 and r.uploads["importance"] == 0
        r.render(tornado, lic_steps=2, color_by="lambda2", importance="lambda2")
        assert r.uploads["color"] == 1 and r.uploads["importance"] == 0  # the same texture
        values = np.random.default_rng(4).random(tornado.shape)
        r.render(tornado, lic_steps=2, color_by=values)
        r.render(tornado, lic_steps=2, color_by=values.copy())
        assert r.uploads["color"] == 2


def test_colour_volume_follows_the_exact_interpolation(small, tornado):
    opts = dict(**COARSE, color_by="q", interpolation="exact")
    gpu = small.render(tornado, **opts)
    ref = lic3d.reference.render(tornado, size=small.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.01 and diff.max() < 0.1


def test_default_colour_ranges(tornado):
    """The speed as the importance; percentiles of the rest (99.5th of |component|, of the
    positive feature values; 0.5th to 99.5th of an array), so one extreme node does not wash
    the colours out."""
    resolve = lic3d.importance.resolve_color
    vmax = tornado.max_magnitude
    assert resolve(tornado, "speed").value_range == (0.0, vmax)
    assert resolve(tornado, "magnitude").value_range == (0.0, vmax)
    top = np.percentile(np.abs(tornado.data[..., 1].astype(np.float64)), 99.5)
    assert resolve(tornado, "y").value_range == pytest.approx((-top, top), rel=1e-12)
    lambda2 = lic3d.importance.resolve_importance(tornado, "lambda2")
    color = resolve(tornado, "lambda2")
    positive = lambda2.values[lambda2.values > 0].astype(np.float64)
    expected = np.percentile(positive, 99.5) * lambda2.scale
    assert color.volume is lambda2 and color.value_range == pytest.approx((0.0, expected))
    assert expected < 0.9 * lambda2.default_range[1]  # not the maximum
    values = np.linspace(-3.0, 5.0, np.prod(tornado.shape)).reshape(tornado.shape)
    values[0, 0, 0] = 1e6  # one outlier
    lo, hi = resolve(tornado, values).value_range
    assert lo == pytest.approx(-3.0 + 0.005 * 8, abs=1e-3) and hi == pytest.approx(4.96, abs=1e-2)
    still = datasets.uniform((4, 4, 4), direction=(1.0, 0.0, 0.0), speed=3.0)
    assert resolve(still, "z").value_range == (-3.0, 3.0)  # 0 everywhere: +-vmax
    assert resolve(still, "x").value_range == pytest.approx((-3.0, 3.0))
    mask = np.zeros(tornado.shape)
    mask[0, 0, :3] = 1.0  # percentiles that meet: the extremes
    assert resolve(tornado, mask).value_range == (0.0, 1.0)


def test_automatic_ranges_sample_large_volumes(monkeypatch, tornado):
    """Above RANGE_SAMPLE nodes the percentiles are those of every k-th node."""
    monkeypatch.setattr(lic3d.importance, "RANGE_SAMPLE", 1000)
    values = np.random.default_rng(5).random(tornado.shape)
    k = -(-values.size // 1000)
    expected = np.percentile(values.reshape(-1)[::k].astype(np.float32), [0.5, 99.5])
    got = lic3d.importance.resolve_color(tornado, values).value_range
    assert got == pytest.approx(tuple(expected), rel=1e-6)
    everything = np.percentile(values, [0.5, 99.5])
    assert got != pytest.approx(tuple(everything), rel=1e-6)  # a sample, not all nodes


# -- presets ---------------------------------------------------------------------------------------
def _halves(field):
    """Importance 0 where x < 0.5, 1 where x > 0.5 (nodes at x = i / 16)."""
    values = np.zeros(field.shape)
    values[:, :, 9:] = 1.0
    return values


@pytest.mark.parametrize("noise_mode", ["fixed", "adaptive"])
def test_presets_do_what_their_table_says(renderer, noise_mode):
    """Flow through the unit box (256 noise voxels deep), importance 0 on the left half of the
    image and 1 on the right; each preset as its docstring promises."""
    field = datasets.uniform((17, 17, 17), direction=(0.0, 0.3, 1.0))
    opts = dict(camera=FRONT, importance=_halves(field), lic_steps=6, noise_mode=noise_mode)
    alpha = {}
    for name in PRESETS:
        frame = renderer.render(field, transfer=name, **opts)
        a = frame.pixels[..., 3]
        alpha[name] = (a[:, :16], a[:, -16:])  # left (t = 0) and right (t = 1) of the image
        assert a.mean() > 0.1, name
    low, high = alpha["context-focus"]
    assert low.mean() < 0.6 and high.min() >= 0.98  # faint context, opaque focus
    low, high = alpha["opaque"]
    assert low.min() >= 0.98 and high.min() >= 0.98
    low, high = alpha["semi-transparent"]
    assert 0.1 < low.mean() < 0.4 and 0.6 < high.mean() < 0.95 and high.min() < 0.99
    low, high = alpha["default"]
    assert low.max() == 0.0 and high.min() >= 0.98


def test_context_focus_colours_context_and_focus_apart(renderer):
    field = datasets.uniform((17, 17, 17), direction=(0.0, 0.3, 1.0))
    opts = dict(camera=FRONT, importance=_halves(field), lic_steps=6, noise_mode="fixed")
    frame = renderer.render(field, transfer="context-focus", **opts)
    left, right = frame.pixels[:, :16, :3], frame.pixels[:, -16:, :3]
    assert left[..., 2].mean() > left[..., 0].mean()  # blue context
    assert right[..., 0].mean() > 2 * right[..., 2].mean()  # red focus


def test_preset_names_and_objects(renderer, tornado):
    default = TransferFunction()
    for key, table in TransferFunction.preset("default").tables().items():
        np.testing.assert_array_equal(table, default.tables()[key])
    assert TransferFunction.preset("opaque") is TransferFunction.preset("opaque")  # one upload
    by_name = renderer.render(tornado, lic_steps=4, transfer="semi-transparent")
    by_object = renderer.render(
        tornado, lic_steps=4, transfer=TransferFunction.preset("semi-transparent")
    )
    assert by_name.pixels.tobytes() == by_object.pixels.tobytes()
    recoloured = TransferFunction.preset("opaque", colormap="gray")
    assert np.allclose(recoloured.colors[:, 0], recoloured.colors[:, 2])
    np.testing.assert_array_equal(recoloured.opacity, TransferFunction.preset("opaque").opacity)
    shortcut = resolve_render(tornado, transfer="opaque", colormap="gray").transfer
    assert shortcut is TransferFunction.preset("opaque", colormap="gray")
    table = np.linspace(0, 1, 12).reshape(4, 3)
    arrays = TransferFunction.preset("context-focus", colormap=table)
    np.testing.assert_array_equal(arrays.colormap, table)
    assert dataclasses.replace(arrays, colormap="magma").opacity is not None


# -- the command line ------------------------------------------------------------------------------
def test_cli_colour_options(tmp_path, capsys):
    out = tmp_path / "x.png"
    command = ["render", "tornado", "--shape", "16", "--size", "24", "--lic-steps", "3"]
    command += ["--out", str(out), "--quiet"]
    colour = ["--color-by", "x", "--color-range=-1,1", "--color-mode", "blend"]
    colour += ["--color-weight", "0.2", "--transfer", "context-focus"]
    assert cli.main(command + colour) == 0, capsys.readouterr().err
    with Image.open(out) as image:
        assert np.asarray(image).max() > 0
    assert cli.main(command + ["--color-range", "1,1", "--color-by", "y"]) == 2
    assert "--color-range must satisfy lo < hi" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--color-weight", "0.5"], "--color-weight is a parameter of --color-mode blend; got "),
        (["--color-range", "0,1"], "--color-range is the range of a --color-by scalar; got "),
        (["--color-mode", "blend", "--color-weight", "2"], "--color-weight must be"),
        (["--transfer", "glass"], "argument --transfer: invalid choice: 'glass'"),
    ],
)
def test_cli_colour_messages(tmp_path, capsys, options, message):
    out = str(tmp_path / "x.png")
    status = cli.main(["render", "tornado", "--out", out, "--shape", "8", *options])
    assert status == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_cli_help_names_the_colour_options(capsys):
    assert cli.main(["render", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--color-by SCALAR", "--color-range LO,HI", "--color-mode", "--transfer PRESET"):
        assert option in text
    assert "context-focus" in text and "lambda2" in text
