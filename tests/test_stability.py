"""Numerical-stability stress suite: degenerate data, grids, cameras and options.

Every case asserts: no exception other than a documented ValueError, no GL error (the
``renderer`` fixture checks the error flag after each test), every pixel finite and in [0, 1]
(so [0, 255] after conversion), and a sensible image (empty where it should be empty).
"""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lic3d
from lic3d import Camera, TransferFunction, VectorField
from lic3d.options import LENGTH_RANGE

OPAQUE = TransferFunction(opacity=[1.0, 1.0], density_opacity=[1.0, 1.0])
EMPTY = TransferFunction(opacity=[0.0, 0.0])
NOISE = dict(noise_scale=1 / 48)  # noise features of a few pixels at 48 x 48


def sane(frame, expect: str | None = None) -> np.ndarray:
    """Assert finite pixels in [0, 1]; ``expect`` 'empty' (all clear) or 'covered' (some
    opaque pixels and visible structure). Returns the alpha channel (uint8)."""
    px = frame.pixels
    assert np.all(np.isfinite(px)), "non-finite pixels"
    assert px.min() >= 0.0 and px.max() <= 1.0 + 1e-6
    alpha = frame.rgba[..., 3]
    if expect == "empty":
        assert alpha.max() == 0
    elif expect == "covered":
        assert np.count_nonzero(alpha) > 0.05 * alpha.size
        assert frame.rgba[..., :3].std() > 1.0  # not a flat colour
    return alpha


def end_on(field: VectorField) -> Camera:
    """Orthographic view along the axis whose cross-section is the squarest (a needle end-on,
    a plate face-on), zoomed to that cross-section."""
    ext = field.extent
    cross = [np.delete(ext, a) for a in range(3)]
    a = int(np.argmax([c.min() / c.max() for c in cross]))
    axis, up = np.eye(3)[a], np.eye(3)[(a + 1) % 3]
    c = field.center
    return Camera(
        c - 2 * ext[a] * axis,
        c,
        view_up=up,
        projection="orthographic",
        parallel_scale=0.6 * float(cross[a].max()),
    )


def scaled_tornado(scale: float, fmt: str = "rgba16f") -> VectorField:
    base = lic3d.datasets.tornado((16, 16, 16))
    return VectorField(base.data.astype(np.float64) * scale, spacing=base.spacing)


# -- data --------------------------------------------------------------------------------------
def test_all_zero_field(renderer):
    frame = renderer.render(VectorField(np.zeros((5, 5, 5, 3))), counters=True)
    sane(frame, "empty")
    assert frame.stats["lic_evaluations"] == 0


def test_all_zero_field_opaque(renderer):
    """Zero speed everywhere but an opaque transfer function: rho is the bare noise (white
    colormap, so the luminance pattern shows)."""
    white = TransferFunction(opacity=[1, 1], density_opacity=[1, 1], colormap=np.ones((2, 3)))
    field = VectorField(np.zeros((5, 5, 5, 3)))
    sane(renderer.render(field, transfer=white, **NOISE), "covered")


def test_nan_and_inf_entries(renderer):
    data = lic3d.datasets.tornado((12, 12, 12)).data.copy()
    data[::3, ::2, 1::2, 0] = np.nan
    data[1, :, :, 2] = np.inf
    data[2, 3, 4] = -np.inf
    with pytest.warns(lic3d.NonFiniteWarning):
        field = VectorField(data, spacing=1 / 11)
    sane(renderer.render(field, transfer=OPAQUE, **NOISE), "covered")


def test_all_nan_field(renderer):
    with pytest.warns(lic3d.NonFiniteWarning, match="64 of 64"):
        field = VectorField(np.full((4, 4, 4, 3), np.nan))
    sane(renderer.render(field), "empty")


@pytest.mark.parametrize("scale", [1e-30, 1e30])
@pytest.mark.parametrize("fmt", ["rgba8", "rgba16f", "rgba32f"])
def test_extreme_speeds_give_the_unit_speed_image(renderer, scale, fmt):
    """Velocities are stored divided by vmax, so scaling the field changes nothing: 1e30 does
    not overflow float16 (65504) and 1e-30 does not underflow."""
    unit = renderer.render(scaled_tornado(1.0), texture_format=fmt, **NOISE)
    frame = renderer.render(scaled_tornado(scale), texture_format=fmt, **NOISE)
    sane(frame, "covered")
    np.testing.assert_allclose(frame.pixels, unit.pixels, atol=2e-3)


def test_float32_limit(renderer):
    data = lic3d.datasets.uniform((4, 4, 4)).data * np.float32(3e38)
    field = VectorField(data)
    assert math.isfinite(field.max_magnitude)
    sane(renderer.render(field, transfer=OPAQUE, **NOISE), "covered")


def test_mixed_magnitudes(renderer):
    """1e30 and 1e-30 in one field: the slow part is zero relative to vmax (flow stops)."""
    data = lic3d.datasets.uniform((6, 6, 6)).data.astype(np.float64)
    data[:3] *= 1e-30
    data[3:] *= 1e30
    sane(renderer.render(VectorField(data), transfer=OPAQUE, **NOISE), "covered")


def test_single_critical_point(renderer):
    """Zero velocity at one node on the tornado's core line; LIC through it stays finite."""
    field = lic3d.datasets.tornado((2, 11, 11))  # node (x, y) = (0.5, 0.6) at z = 0 is the core
    data = field.data.copy()
    data[0, 6, 5] = 0.0
    field = VectorField(data, spacing=field.spacing)
    rho = renderer.probe(field, [[0.5, 0.6, 0.0], [0.5, 0.6, 0.5], [0.51, 0.61, 0.2]])
    assert np.all(np.isfinite(rho))
    sane(renderer.render(field, transfer=OPAQUE, **NOISE), "covered")


def test_integer_dtype(renderer):
    data = np.full((3, 3, 3, 3), 100, dtype=np.int8)
    sane(renderer.render(VectorField(data), transfer=OPAQUE, **NOISE), "covered")


# -- grids -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "shape", [(2, 16, 16), (16, 2, 16), (16, 16, 2), (2, 2, 2), (4, 4, 256), (256, 4, 4)]
)
def test_small_and_extreme_aspect_grids(renderer, shape):
    field = VectorField(np.broadcast_to([0.3, 0.2, 0.9], (*shape, 3)), spacing=1 / max(shape))
    if max(shape) < 256:
        sane(renderer.render(field, transfer=OPAQUE), "covered")
    else:  # a needle, sub-pixel thin in the default view: finite; end-on, it fills the view
        sane(renderer.render(field, transfer=OPAQUE))
    sane(renderer.render(field, camera=end_on(field), transfer=OPAQUE), "covered")
    rho = renderer.probe(field, [field.center])
    assert np.isfinite(rho).all()


@pytest.mark.parametrize("spacing", [(1.0, 1.0, 1000.0), (1000.0, 1.0, 1.0), (1e-3, 1.0, 1.0)])
def test_anisotropic_spacing(renderer, spacing):
    field = lic3d.datasets.tornado((8, 8, 8))
    field = VectorField(field.data, spacing=spacing)
    sane(renderer.render(field, transfer=OPAQUE))  # 1:1000: sub-pixel thin in the default view
    sane(renderer.render(field, camera=end_on(field), transfer=OPAQUE), "covered")


@pytest.mark.parametrize("spacing", [1e-6, 1e6])
def test_domain_scale_invariance(renderer, spacing):
    """The same scene scaled by 1e-6 or 1e6 (camera and noise too) gives the same image."""
    base = lic3d.datasets.tornado((12, 12, 12))
    ref = renderer.render(base, **NOISE)
    scaled = VectorField(base.data, spacing=base.spacing * spacing)
    cam = Camera.orbit(scaled)
    frame = renderer.render(scaled, camera=cam, noise_scale=NOISE["noise_scale"] * spacing)
    sane(frame, "covered")
    assert np.mean(np.abs(frame.pixels - ref.pixels) > 2 / 255) < 0.01


def test_far_origin(renderer):
    """Origin at 1e6 (a whole number of noise tiles away): positions are local to the field,
    so float32 precision is not lost and the image equals the one at the origin."""
    base = lic3d.datasets.tornado((12, 12, 12))
    far = VectorField(base.data, spacing=base.spacing, origin=(1e6, -2e6, 3e6))
    opts = dict(noise_scale=1 / 64)  # tile = 64 voxels = 1 world unit
    ref = renderer.render(base, **opts)
    frame = renderer.render(far, camera=Camera.orbit(far), **opts)
    sane(frame, "covered")
    assert np.mean(np.abs(frame.pixels - ref.pixels) > 2 / 255) < 0.01


# -- cameras -----------------------------------------------------------------------------------
def test_camera_inside(renderer, tornado_small):
    cam = Camera((0.5, 0.5, 0.5), (0.5, 1.0, 0.5), fov=90)
    alpha = sane(renderer.render(tornado_small, camera=cam, transfer=OPAQUE), "covered")
    assert alpha.min() == 255


def test_orthographic_camera_inside(renderer, tornado_small):
    cam = Camera((0.5, 0.5, 0.5), (0.5, 1.0, 0.5), projection="orthographic", parallel_scale=0.3)
    alpha = sane(renderer.render(tornado_small, camera=cam, transfer=OPAQUE), "covered")
    assert alpha.min() == 255


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_camera_exactly_on_a_face(renderer, tornado_small, projection):
    cam = Camera(
        (0.5, 0.5, 1.0),
        (0.5, 0.5, 0.0),
        view_up=(0, 1, 0),
        fov=60,
        projection=projection,
        parallel_scale=0.4,
    )
    alpha = sane(renderer.render(tornado_small, camera=cam, transfer=OPAQUE), "covered")
    assert alpha.min() == 255


def test_axis_parallel_rays_grazing_faces(renderer):
    """Orthographic rays along z whose x or y lies exactly on a face plane (0 * inf traps)."""
    field = lic3d.datasets.uniform((5, 5, 5))
    cam = Camera(
        (0.5, 0.5, 3.0),
        (0.5, 0.5, 0.0),
        view_up=(0, 1, 0),
        projection="orthographic",
        parallel_scale=0.5 * 48 / 47,
    )
    sane(renderer.render(field, camera=cam, transfer=OPAQUE), "covered")


def test_behind_the_volume_looking_away(renderer, tornado_small):
    cam = Camera((0.5, -1.0, 0.5), (0.5, -3.0, 0.5))
    frame = renderer.render(tornado_small, camera=cam, transfer=OPAQUE, counters=True)
    sane(frame, "empty")
    assert frame.stats["ray_samples"] == 0


def test_very_far_camera(renderer, tornado_small):
    """1e6 units away: with the default fov the field covers about one pixel; with a tiny
    fov it fills the view and equals the orthographic image from the same direction."""
    direction = np.array([0.3, -1.0, 0.4]) / np.linalg.norm([0.3, -1.0, 0.4])
    c = tornado_small.center
    sane(renderer.render(tornado_small, camera=Camera(c + 1e6 * direction, c)))
    half = 0.9
    fov = math.degrees(2 * math.atan(half / 1e6))
    tele = Camera(c + 1e6 * direction, c, fov=fov)
    ortho = Camera(c + 2 * direction, c, projection="orthographic", parallel_scale=half)
    a = renderer.render(tornado_small, camera=tele, transfer=OPAQUE, **NOISE)
    b = renderer.render(tornado_small, camera=ortho, transfer=OPAQUE, **NOISE)
    sane(a, "covered")
    assert np.mean(np.abs(a.pixels - b.pixels) > 2 / 255) < 0.02


def test_very_near_camera(renderer, tornado_small):
    c = tornado_small.center
    cam = Camera(c + (0, -1e-6, 0), c)
    alpha = sane(renderer.render(tornado_small, camera=cam, transfer=OPAQUE), "covered")
    assert alpha.min() == 255


@pytest.mark.parametrize("fov", [1e-4, 120.0, 179.0])
def test_extreme_field_of_view(renderer, tornado_small, fov):
    cam = Camera.orbit(tornado_small, fov=fov)
    frame = renderer.render(tornado_small, camera=cam, transfer=OPAQUE)
    sane(frame, "covered" if fov < 150 else None)  # at 179 degrees the field is about a pixel


def test_view_up_parallel_is_a_clear_error():
    with pytest.raises(ValueError, match=r"view_up .* is parallel to the view direction"):
        Camera((0, 0, 5), (0, 0, 0), view_up=(0, 0, 1))


def test_non_finite_camera_is_a_clear_error():
    with pytest.raises(ValueError, match="focal_point must be finite"):
        Camera((0, 0, 5), (0, np.nan, 0))


# -- LIC and ray options -------------------------------------------------------------------------
@pytest.mark.parametrize("steps", [0, 1, 1000])
def test_lic_steps_extremes(renderer, tornado_small, steps):
    sane(renderer.render(tornado_small, lic_steps=steps, transfer=OPAQUE, **NOISE), "covered")


def test_shortest_lic_step_gives_the_noise(renderer, tornado_small):
    """The shortest lic_step allowed (1e-6 of the extent; shorter is refused) stays within a
    tiny fraction of a noise voxel in 10 steps: every sample is about the centre's noise."""
    points = np.random.default_rng(0).random((100, 3)) * 0.8 + 0.1
    h = LENGTH_RANGE[0] * tornado_small.length_unit
    rho = renderer.probe(tornado_small, points, lic_step=h, lic_steps=10, **NOISE)
    still = renderer.probe(tornado_small, points, lic_steps=0, **NOISE)
    np.testing.assert_allclose(rho, still, atol=2e-2)
    sane(renderer.render(tornado_small, lic_step=h, transfer=OPAQUE, **NOISE), "covered")
    with pytest.raises(ValueError, match="lic_step must be between"):
        renderer.probe(tornado_small, points, lic_step=h / 2)


def test_lic_step_larger_than_domain(renderer, tornado_small):
    points = np.random.default_rng(1).random((100, 3))
    rho = renderer.probe(tornado_small, points, lic_step=5.0)
    still = renderer.probe(tornado_small, points, lic_steps=0)
    np.testing.assert_allclose(rho, still, atol=1e-6)  # every step leaves the domain


def test_ray_step_larger_than_domain(renderer, tornado_small):
    frame = renderer.render(tornado_small, ray_step=10.0, transfer=OPAQUE, counters=True)
    sane(frame)
    assert frame.stats["ray_samples"] <= 48 * 48


def test_tiny_early_termination(renderer, tornado_small):
    sane(renderer.render(tornado_small, early_termination=1e-6, **NOISE), "covered")


def test_value_range_above_the_data_is_empty(renderer, tornado_small):
    tf = TransferFunction(value_range=(10.0, 20.0))
    sane(renderer.render(tornado_small, transfer=tf), "empty")


def test_opaque_and_transparent_transfer_functions(renderer, tornado_small):
    sane(renderer.render(tornado_small, transfer=OPAQUE), "covered")
    sane(renderer.render(tornado_small, transfer=EMPTY), "empty")


# -- viewports, determinism, resources -----------------------------------------------------------
@pytest.mark.parametrize("size", [(1, 1), (4096, 16), (16, 4096)])
def test_extreme_viewports(tornado_small, size):
    with lic3d.Renderer(size=size) as r:
        frame = r.render(tornado_small, transfer=OPAQUE, **NOISE)
        assert frame.rgba.shape == (size[1], size[0], 4)
        sane(frame)
        if size != (1, 1):
            assert frame.rgba[..., 3].max() == 255
        r.check_error()


def test_repeated_renders_are_bit_identical(renderer, tornado_small):
    frames = [renderer.render(tornado_small, integrator="rk4", **NOISE) for _ in range(3)]
    assert len({f.pixels.tobytes() for f in frames}) == 1
    probes = [renderer.probe(tornado_small, [[0.3, 0.4, 0.5]]) for _ in range(3)]
    assert len({p.tobytes() for p in probes}) == 1


def _rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096


def test_200_renders_do_not_grow_memory(tornado_small):
    """GPU objects are cached, not recreated: Python objects and process memory (llvmpipe keeps
    its 'GPU' memory in the process) stay flat over 200 renders and 200 probes."""
    points = np.random.default_rng(0).random((64, 3))
    with lic3d.Renderer(size=(16, 16)) as r:
        for _ in range(20):  # warm-up: compiles, uploads, allocator pools
            r.render(tornado_small)
            r.probe(tornado_small, points)
        gc.collect()
        objects, rss = len(gc.get_objects()), _rss_bytes()
        for i in range(200):
            r.render(tornado_small, camera=Camera.orbit(tornado_small, azimuth=i))
            r.probe(tornado_small, points)
        gc.collect()
        assert len(gc.get_objects()) - objects < 200
        assert _rss_bytes() - rss < 8 * 2**20
        assert r.uploads["field"] == 1
        r.check_error()


# -- property-based ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny():
    with lic3d.Renderer(size=(20, 20)) as r:
        yield r


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    lic_steps=st.integers(0, 40),
    lic_step=st.floats(1e-4, 0.5),
    ray_step=st.floats(0.01, 0.5),
    integrator=st.sampled_from(["euler", "midpoint", "rk4"]),
    kernel=st.sampled_from(["gaussian", "box"]),
    fmt=st.sampled_from(["rgba8", "rgba16f", "rgba32f"]),
    azimuth=st.floats(-360, 360),
    elevation=st.floats(-90, 90),
    distance=st.floats(0.01, 100.0),
    projection=st.sampled_from(["perspective", "orthographic"]),
    noise_scale=st.floats(1e-3, 0.5),
    early=st.floats(0.01, 1.0),
    noise_format=st.sampled_from(["float32", "float16", "unorm8"]),
    lighting=st.sampled_from(["none", "gradient"]),
    importance=st.sampled_from(["magnitude", "lambda2", "q"]),
)
def test_random_valid_parameters(
    tiny,
    tornado_small,
    lic_steps,
    lic_step,
    ray_step,
    integrator,
    kernel,
    fmt,
    azimuth,
    elevation,
    distance,
    projection,
    noise_scale,
    early,
    noise_format,
    lighting,
    importance,
):
    cam = Camera.orbit(
        tornado_small,
        azimuth=azimuth,
        elevation=elevation,
        distance=distance,
        projection=projection,
    )
    frame = tiny.render(
        tornado_small,
        camera=cam,
        lic_steps=lic_steps,
        lic_step=lic_step,
        ray_step=ray_step,
        integrator=integrator,
        kernel=kernel,
        texture_format=fmt,
        noise_scale=noise_scale,
        early_termination=early,
        noise_format=noise_format,
        lighting=lighting,
        importance=importance,
    )
    sane(frame)
    tiny.check_error()


# -- lighting, importance volumes and sparse noise on degenerate input ----------------------------
def _nan_corner() -> VectorField:
    data = lic3d.datasets.tornado((12, 12, 12)).data.copy()
    data[:4, :4, :4] = np.nan
    with pytest.warns(lic3d.NonFiniteWarning):
        return VectorField(data)


@pytest.mark.parametrize(
    "make",
    [
        lambda: VectorField(np.zeros((8, 8, 8, 3))),
        lambda: lic3d.datasets.tornado((2, 2, 2)),
        lambda: lic3d.datasets.tornado((24, 4, 4)),
        lambda: VectorField(lic3d.datasets.abc((10, 10, 10)).data * 1e30),
        _nan_corner,
    ],
    ids=["zero", "2-node", "needle", "1e30", "nan-corner"],
)
@pytest.mark.parametrize("importance", ["magnitude", "lambda2", "q"])
def test_lighting_and_feature_importance_stay_finite(renderer, make, importance):
    field = make()
    opaque = TransferFunction(opacity=[1.0, 1.0], density_opacity=[1.0, 1.0])
    for transfer in (None, opaque):
        frame = renderer.render(
            field, importance=importance, lighting="gradient", transfer=transfer, lic_steps=4
        )
        sane(frame)
    values = lic3d.importance.resolve_importance(field, importance).values
    assert values is None or np.all(np.isfinite(values))


def test_constant_importance_array_and_sparse_noise(renderer, tornado_small):
    flat = np.full(tornado_small.shape, 5.0)
    sane(renderer.render(tornado_small, importance=flat), "empty")  # t = 0 everywhere
    tf = TransferFunction(value_range=(0.0, 5.0))
    sane(renderer.render(tornado_small, importance=flat, transfer=tf), "covered")
    one_blob = lic3d.noise.sparse(16, points=1, sigma=4.0)
    sane(renderer.render(tornado_small, noise=one_blob, lighting="gradient"))


# -- adaptive noise under the same stresses ------------------------------------------------------
def _adaptive_cases():
    base = lic3d.datasets.tornado((16, 16, 16))
    c = base.center
    zero = VectorField(np.zeros((6, 6, 6, 3)))
    return {
        "zero field": (zero, {}),
        "2-node grid": (VectorField(np.ones((2, 2, 2, 3))), {}),
        "needle 256x4x4": (VectorField(np.ones((4, 4, 256, 3))), {}),
        "spacing 1e-30": (VectorField(base.data, spacing=1e-30), {}),
        "spacing 1e30": (VectorField(base.data, spacing=1e30), {}),
        "camera 1e6 away": (base, {"camera": Camera(c + (0, -1e6, 0), c)}),
        "camera 1e-6 from the focus": (base, {"camera": Camera(c + (0, -1e-6, 0), c)}),
        "camera inside, fov 179": (base, {"camera": Camera(c, c + (0, 1, 0), fov=179.0)}),
        "fov 1e-4": (base, {"camera": Camera.orbit(base, fov=1e-4)}),
        "orthographic, far": (
            base,
            {"camera": Camera.orbit(base, projection="orthographic", distance=1e4)},
        ),
        "1000 LIC steps": (base, {"lic_steps": 1000}),
        "lit, lambda2": (base, {"lighting": "gradient", "importance": "lambda2"}),
    }


@pytest.mark.parametrize("case", list(_adaptive_cases()))
def test_adaptive_noise_stays_finite(renderer, case):
    """noise_mode="adaptive" (levels, scaled LIC and ray steps) under the stresses above:
    finite pixels in [0, 1], no GL error, whatever the footprint ratio (1 to far beyond the
    level cap)."""
    field, options = _adaptive_cases()[case]
    frame = renderer.render(field, noise_mode="adaptive", **options)
    sane(frame)
    points = field.origin + np.random.default_rng(0).random((50, 3)) * field.extent
    for s in (1.0, 3.3, 1e9):
        rho = renderer.probe(field, points, noise_mode="adaptive", s_depth=s)
        assert np.all(np.isfinite(rho)), (case, s)
