"""Any unit scale renders the same image: the GPU and the reference work in box-local units.

A field with spacing ``s`` and origin ``o`` (and a camera scaled alike, or the default camera)
must give the same image for every ``s`` from 1e-30 to 1e30 (astrophysics in cm, microfluidics
in m) and origin offsets up to 1e6 box sizes. The noise tiles world space (its default tile
covers the box), so origin offsets are whole noise tiles here (other offsets shift the noise
pattern, by design). Lengths that float32 box-local coordinates cannot resolve are refused with
the limit in the message.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lic3d
from lic3d import Camera, TransferFunction, VectorField
from lic3d.options import LENGTH_RANGE

BASE = lic3d.datasets.tornado((14, 14, 14))
DATA = np.asarray(BASE.data)
SPACING = np.array([1.0, 0.75, 0.5])  # anisotropic: the unit must not be per axis
SCALES = [1e-30, 1e-20, 1e-15, 1e-6, 1e6, 1e18, 3.1e21, 1e30]
SEMI = TransferFunction(opacity=[0.0, 0.6], density_opacity=[0.2, 1.0])


def field_at(scale: float, tiles: float = 0.0, noise_scale: float | None = None) -> VectorField:
    """The base field with lengths times ``scale``, moved by ``tiles`` periods of its default
    noise template (the one that covers the box, :func:`lic3d.noise.for_domain`) with the
    default noise scale or ``noise_scale`` times ``scale``: ``tiles`` along x, ``-2 tiles``
    along y."""
    spacing = SPACING * scale
    extent = (np.array(DATA.shape[2::-1]) - 1) * spacing
    voxel = float(np.max(extent)) / 256 if noise_scale is None else noise_scale * scale
    tile = np.array(lic3d.noise.domain_size(extent, voxel)) * voxel
    return VectorField(DATA, spacing=spacing, origin=(tiles * tile[0], -2 * tiles * tile[1], 0.0))


def scaled_camera(field: VectorField, scale: float, **kwargs) -> Camera:
    """A camera fixed relative to the box, in the field's units."""
    c = field.center
    ext = field.extent
    position = c + scale * np.array([0.9, -1.7, 1.1]) * float(ext.max() / scale)
    return Camera(position, c, **kwargs)


def assert_same(a: lic3d.Frame, b: lic3d.Frame, what: str) -> None:
    diff = np.abs(a.rgba.astype(np.int16) - b.rgba.astype(np.int16))
    assert np.all(np.isfinite(a.pixels)), what
    assert b.rgba[..., 3].any(), f"{what}: the image is empty"
    # measured: bit-identical; allow one level on a few pixels for float32 rounding flips
    assert diff.max() <= 1 and np.mean(diff.max(axis=-1) > 0) <= 0.005, (
        f"{what}: max |diff| {diff.max()}, {np.mean(diff.max(axis=-1) > 0):.2%} of pixels differ"
    )


@pytest.fixture(scope="module")
def base_frame(renderer):
    return renderer.render(field_at(1.0))


@pytest.mark.parametrize("scale", SCALES, ids=lambda s: f"{s:g}")
def test_default_camera_any_scale(renderer, base_frame, scale):
    assert_same(renderer.render(field_at(scale)), base_frame, f"spacing x {scale:g}")


OPTION_SETS = {
    "steps and noise scaled": dict(noise_scale=0.05, lic_step=0.03, ray_step=0.04),
    "lit, lambda2, layers": dict(lighting="gradient", importance="lambda2", empty_space="layers"),
    "exact, rk4, no culling": dict(interpolation="exact", integrator="rk4", culling="none"),
}


@pytest.mark.parametrize(
    ("name", "scale"),
    [(name, scale) for name in OPTION_SETS for scale in (1e-30, 3.1e21, 1e30)
     if not (name.startswith("exact") and scale != 1e30)],  # the slow set at one scale
    ids=lambda v: v if isinstance(v, str) else f"{v:g}",
)  # fmt: skip
def test_scaled_camera_and_options(renderer, name, scale):
    """Explicit cameras (perspective and orthographic) and length options scaled alike."""
    options = OPTION_SETS[name]
    lengths = {"noise_scale", "lic_step", "ray_step"}
    for projection in ("perspective", "orthographic"):
        frames = []
        for s in (1.0, scale):
            field = field_at(s)
            cam = scaled_camera(field, s, projection=projection)
            if projection == "orthographic":
                cam = dataclasses.replace(cam, parallel_scale=0.8 * float(field.extent.max()))
            opts = {k: v * s if k in lengths else v for k, v in options.items()}
            frames.append(renderer.render(field, camera=cam, transfer=SEMI, **opts))
        assert_same(frames[1], frames[0], f"{name}, {projection}, x {scale:g}")


@pytest.mark.parametrize("tiles", [1, 1000, 4_000_000])  # 4e6 tiles = 1e6 box sizes
def test_origin_offsets(renderer, base_frame, tiles):
    assert_same(renderer.render(field_at(1.0, tiles)), base_frame, f"{tiles} tiles away")


@settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(exponent=st.floats(-30.0, 30.0), tiles=st.integers(0, 4_000_000))
def test_property_any_scale_and_offset(renderer, base_frame, exponent, tiles):
    scale = 10.0**exponent
    assert_same(renderer.render(field_at(scale, tiles)), base_frame, f"x {scale:g}, {tiles} tiles")


@pytest.mark.parametrize("scale", [1e-30, 3.1e21, 1e30], ids=lambda s: f"{s:g}")
def test_probe_trace_and_gradient_scale(renderer, scale):
    """rho is unitless (the same); trace end points scale with the field; the noise gradient
    (per world length) scales as 1 / scale."""
    rng = np.random.default_rng(5)
    base, field = field_at(1.0), field_at(scale, tiles=3, noise_scale=0.05)
    points = base.origin + rng.random((200, 3)) * base.extent
    moved = field.origin + (points - base.origin) * scale
    kw = dict(noise_scale=0.05, lic_step=0.04)
    scaled_kw = {k: v * scale for k, v in kw.items()}
    np.testing.assert_allclose(
        renderer.probe(field, moved, **scaled_kw), renderer.probe(base, points, **kw), atol=1e-5
    )
    g1 = renderer.probe(base, points, gradient=True, **kw)
    gs = renderer.probe(field, moved, gradient=True, **scaled_kw)
    np.testing.assert_allclose(gs[:, :3] * scale, g1[:, :3], rtol=1e-4, atol=1e-4)
    end1, steps1 = renderer.trace(base, points, **kw)
    ends, steps = renderer.trace(field, moved, **scaled_kw)
    np.testing.assert_array_equal(steps, steps1)
    np.testing.assert_allclose((ends - field.origin) / scale, end1 - base.origin, atol=1e-5)


@pytest.mark.parametrize("scale", [1e-30, 3.1e21, 1e30], ids=lambda s: f"{s:g}")
def test_reference_any_scale(scale):
    base, field = field_at(1.0), field_at(scale, tiles=2)
    a = lic3d.reference.render(base, size=(12, 12), transfer=SEMI)
    b = lic3d.reference.render(field, size=(12, 12), transfer=SEMI)
    assert a.rgba[..., 3].any()
    np.testing.assert_allclose(b.pixels, a.pixels, atol=1e-6)
    points = base.origin + np.random.default_rng(2).random((50, 3)) * base.extent
    moved = field.origin + (points - base.origin) * scale
    np.testing.assert_allclose(
        lic3d.reference.probe(field, moved, gradient=True)[:, 3],
        lic3d.reference.probe(base, points, gradient=True)[:, 3],
        atol=1e-9,
    )


def test_gpu_matches_reference_at_a_huge_scale(renderer):
    field = field_at(3.1e21, tiles=5)
    points = field.origin + np.random.default_rng(4).random((100, 3)) * field.extent
    np.testing.assert_allclose(
        renderer.probe(field, points, interpolation="exact", texture_format="rgba32f"),
        lic3d.reference.probe(field, points, texture_format="rgba32f"),
        atol=2e-4,
    )


@pytest.mark.parametrize("name", ["noise_scale", "lic_step", "ray_step"])
@pytest.mark.parametrize("scale", [1e-30, 1.0, 1e30], ids=lambda s: f"{s:g}")
def test_unresolvable_lengths_are_refused_with_the_limit(name, scale):
    """Today's NaN source: noise_scale 1e-38 on a unit box overflowed 1 / tile in float32."""
    field = field_at(scale)
    unit = field.length_unit
    lo, hi = LENGTH_RANGE
    for bad in (lo * unit / 2, hi * unit * 2) if name != "ray_step" else (hi * unit * 2,):
        with pytest.raises(ValueError, match=rf"{name} must be between .* times the field's"):
            lic3d.options.resolve_render(field, **{name: bad})
    with pytest.raises(ValueError, match="noise_scale must be between"):
        lic3d.options.resolve_lic(field, noise_scale=1e-38 * scale)


@pytest.mark.parametrize("scale", [1e-30, 1e30], ids=lambda s: f"{s:g}")
def test_limits_render_finite_images(renderer, scale):
    """The extreme lengths still allowed give finite pixels."""
    field = field_at(scale)
    unit = field.length_unit
    for opts in (
        dict(noise_scale=LENGTH_RANGE[0] * unit, ray_step=unit / 50),
        dict(noise_scale=LENGTH_RANGE[1] * unit, lic_step=LENGTH_RANGE[1] * unit),
        dict(ray_step=LENGTH_RANGE[1] * unit, noise_scale=LENGTH_RANGE[0] * unit),
    ):
        frame = renderer.render(field, **opts)
        assert np.all(np.isfinite(frame.pixels)), opts


def test_camera_tolerance_is_relative():
    """A camera 5e-30 from its focal point is fine in a 1e-30 world; one that float64 cannot
    resolve is refused for that reason, not as 'the same point'."""
    cam = Camera((0.0, -5e-30, 1e-30), (0.0, 0.0, 0.0))
    assert cam.distance == pytest.approx(np.hypot(5e-30, 1e-30))
    Camera((1e6, -5.0, 0.0), (1e6, 0.0, 0.0))  # 1e6 box sizes away: fine
    with pytest.raises(ValueError, match=r"5 apart at coordinates of magnitude 1e\+15"):
        Camera((1e15, -5.0, 0.0), (1e15, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"both are \[1e-30, 0.0, 0.0\]"):
        Camera((1e-30, 0.0, 0.0), (1e-30, 0.0, 0.0))


def test_length_unit():
    assert field_at(1e-30).length_unit == pytest.approx(13e-30)
    assert field_at(1.0).length_unit == 13.0


@pytest.mark.parametrize("distance", [1e-9, 1e-5])
def test_camera_very_close_to_its_focal_point(distance):
    """Ray directions come from the camera's basis, not from the difference of two nearly equal
    float32 positions: a camera 1e-9 of the box from its focal point (inside the box) sees
    what the reference sees."""
    field = field_at(1.0)
    cam = Camera.orbit(field, distance=distance * float(field.extent.max()))
    with lic3d.Renderer(size=(16, 16)) as r:
        gpu = r.render(field, camera=cam, transfer=SEMI)
    ref = lic3d.reference.render(field, camera=cam, size=(16, 16), transfer=SEMI)
    assert ref.pixels[..., 3].mean() > 0.2
    np.testing.assert_allclose(gpu.pixels, ref.pixels, atol=0.02)


@pytest.mark.parametrize("scale", [1e-299, 1e-200, 1e150, 1e299], ids=lambda s: f"{s:g}")
def test_extreme_spacings_render_the_same_image(renderer, base_frame, scale):
    """Beyond the tested 1e-30..1e30, up to the spacing limits (1e-300..1e300): lengths are
    normed without squaring (1e200 squared overflows float64, 1e-200 squared underflows)."""
    assert_same(renderer.render(field_at(scale)), base_frame, f"spacing x {scale:g}")


def test_camera_norms_do_not_overflow():
    assert Camera((1e155, 0.0, 0.0), (1e155, 5e145, 0.0)).distance == pytest.approx(5e145)
    assert Camera((2.1e-199, 0.0, 0.0), (0.0, 0.0, 0.0)).distance == pytest.approx(2.1e-199)
    cam = Camera((1e307, 0.0, 0.0), (-1e307, 0.0, 0.0), view_up=(0, 0, 1e300))
    assert cam.distance == pytest.approx(2e307)
    np.testing.assert_allclose(cam.up, [0, 0, 1])
    box = np.array([[0.0, 0.0, 0.0], [3e200, 3e200, 3e200]])
    assert np.all(np.isfinite(Camera.orbit(box).position))
