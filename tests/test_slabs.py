"""The slab stack of method="slicing" (lic3d.slabs) and the slicing reference renderer:
face-on orthographic slicing IS ray casting, other views differ a little, the proxy polygons
cover every valid sample's pixel without much waste, the slab count."""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import Camera, reference
from lic3d.derived import MIN_RAY_SAMPLES, LocalView
from lic3d.options import jitter_offsets, resolve_render
from lic3d.slabs import SlabStack
from lic3d.slices import Slice

FIELD = lic3d.datasets.tornado(12)
ABC = lic3d.datasets.abc(12)
C = (0.5, 0.5, 0.5)
#: orthographic, straight at the z = 1 face: every ray enters at the same depth
FACE = Camera((0.5, 0.5, 3.0), C, view_up=(0, 1, 0), projection="orthographic")
PERSPECTIVE = Camera((2.0, -1.5, 1.4), C)
OBLIQUE = Camera((2.0, -1.5, 1.4), C, projection="orthographic")
INSIDE = Camera((0.5, 0.4, 0.45), (0.9, 0.9, 0.6), fov=60)


def _view(field, size, **options) -> tuple[LocalView, SlabStack]:
    view = LocalView.of(field, resolve_render(field, **options), size)
    return view, SlabStack.of(view)


def _jitter(width: int, height: int) -> np.ndarray:
    """The per-pixel jitter of the reference (rows from the bottom), flattened."""
    jit = jitter_offsets().astype(np.float64)
    ys, xs = np.mgrid[0:height, 0:width]
    return jit[ys % jit.shape[0], xs % jit.shape[1]].reshape(-1)


def _pixels(view, width, height):
    """The pixels' rays ``q, d``, intervals ``t0, t1``, jitter ``u`` and NDC centres (GL order,
    as the shader's make_ray)."""
    q, d, t_eye = view.rays(width, height)
    t0, t1 = view.interval(q, d, t_eye)
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = (np.arange(height) + 0.5) / height * 2.0 - 1.0
    centres = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    return q, d, t0, t1, _jitter(width, height), centres


@pytest.mark.parametrize("culling", ["full", "ert", "none"])
@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
def test_face_on_orthographic_slicing_is_ray_casting(culling, mode):
    """Straight at a box face every ray enters at w0: the slicing samples are the ray
    caster's (measured: identical, 0 difference, the same counts)."""
    opts = dict(camera=FACE, size=(20, 20), lic_steps=2, culling=culling, noise_mode=mode)
    opts["early_termination"] = 0.5  # rays do stop early
    ray = reference.render(FIELD, **opts)
    slab = reference.render(FIELD, method="slicing", **opts)
    assert (ray.pixels[..., 3] >= 0.5).mean() > 0.2  # terminated rays (with "ert", "full")
    assert np.abs(ray.pixels - slab.pixels).max() < 1e-12
    for key in ("ray_samples", "lic_evaluations", "lic_steps"):
        assert slab.stats[key] == ray.stats[key], key


#: a faint volume in front of the body
FAINT = lic3d.TransferFunction(opacity=[0.01, 0.01])


def _sphere() -> lic3d.VectorField:
    """Uniform flow +x on the unit cube around a solid sphere (a user mask)."""
    n = 12
    data = np.zeros((n, n, n, 3), np.float32)
    data[..., 0] = 1.0
    x = np.linspace(0.0, 1.0, n)
    z, y, x = np.meshgrid(x, x, x, indexing="ij")
    mask = (x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2 < 0.2**2
    return lic3d.VectorField(data, spacing=1.0 / (n - 1), obstacles=mask)


@pytest.mark.parametrize(
    "scene",
    [
        dict(field=_sphere(), obstacles="show", transfer=FAINT),
        dict(field=_sphere(), obstacles="show", transfer=FAINT, noise_mode="fixed"),
        dict(slices=[Slice((0.5, 0.5, 0.5), (1, 1, 0.3), "surface"), Slice.axis("z", 0.3)]),
        dict(clip_planes=[((0.5, 0.5, 0.5), (1, 0.3, 0.2))], clip_caps=True, noise_mode="fixed"),
        dict(lighting="central", orientation="line", color_by="speed"),
    ],
)
def test_face_on_slicing_is_ray_casting_with_bodies_and_slices(scene):
    """The body between two samples, the opaque slices and caps behind them, lighting and
    colour: the same as the ray caster's where the samples are the same (measured: identical)."""
    scene = dict(scene)
    field = scene.pop("field", FIELD)
    opts = dict(camera=FACE, size=(16, 16), lic_steps=2, **scene)
    ray = reference.render(field, **opts)
    slab = reference.render(field, method="slicing", **opts)
    assert ray.pixels[..., 3].mean() > 0.2
    assert np.abs(ray.pixels - slab.pixels).max() < 1e-12
    for key in ("ray_samples", "lic_evaluations", "lic_steps"):
        assert slab.stats[key] == ray.stats[key], key


@pytest.mark.parametrize(
    ("field", "camera", "mode", "bound"),
    [
        (FIELD, PERSPECTIVE, "adaptive", 0.01),  # measured 0.0054 (32 x 32, lic_steps 3)
        (FIELD, OBLIQUE, "fixed", 0.01),  # measured 0.0019
        (ABC, PERSPECTIVE, "fixed", 0.03),  # measured 0.017 (dense: alpha 0.9)
        (FIELD, INSIDE, "fixed", 0.01),  # measured 0.0026
    ],
)
def test_other_views_differ_a_little(field, camera, mode, bound):
    """Oblique and perspective rays enter at other depths than the slabs' w0: other sample
    positions, the same volume. The mean absolute RGBA difference stays small (the noise
    sampled elsewhere; the bounds are about 1.5 - 2x the measured values), while the images do
    differ."""
    opts = dict(camera=camera, size=(32, 32), lic_steps=3, noise_mode=mode)
    ray = reference.render(field, **opts)
    slab = reference.render(field, method="slicing", **opts)
    diff = np.abs(ray.pixels - slab.pixels)
    assert ray.pixels[..., 3].mean() > 0.3
    assert diff.max() > 1e-3  # not the same samples
    assert diff.mean() < bound
    # measured 0.90 - 1.0 of the ray caster's samples
    assert slab.stats["ray_samples"] == pytest.approx(ray.stats["ray_samples"], rel=0.15)


def _inside(points, triangles) -> np.ndarray:
    """Which points (M, 2) lie in (or on) any of the triangles (T, 3, 2)."""
    if len(triangles) == 0:
        return np.zeros(len(points), dtype=bool)
    p = points[:, None, :]
    a, b, c = (triangles[None, :, i] for i in range(3))

    def side(o, e):
        return (e[..., 0] - o[..., 0]) * (p[..., 1] - o[..., 1]) - (e[..., 1] - o[..., 1]) * (
            p[..., 0] - o[..., 0]
        )

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    pos = (s1 >= 0) & (s2 >= 0) & (s3 >= 0)
    neg = (s1 <= 0) & (s2 <= 0) & (s3 <= 0)
    return (pos | neg).any(axis=1)


def _area(triangles) -> float:
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    return float(np.abs(cross).sum() / 2.0)


def _random_views():
    """Seeded cameras around the box (both projections, some zoomed in), an eye inside, an
    eye inside a clip box, a clip box seen from outside."""
    rng = np.random.default_rng(0x51AB)
    views = []
    for i in range(6):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        distance = rng.uniform(1.5, 4.0)
        focal = np.array(C) + rng.uniform(-0.3, 0.3, size=3)
        projection = "perspective" if i % 2 == 0 else "orthographic"
        fov = rng.uniform(10.0, 50.0) if i < 4 else 8.0  # the last two zoomed in
        camera = Camera(focal + distance * direction, focal, fov=fov, projection=projection)
        views.append(dict(camera=camera))
    views.append(dict(camera=INSIDE))
    views.append(dict(camera=INSIDE, clip_box=((0.2, 0.1, 0.3), (0.95, 0.9, 0.8))))
    views.append(dict(camera=PERSPECTIVE, clip_box=((0.2, 0.1, 0.3), (0.7, 0.9, 0.8))))
    return views


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("case", range(9))
def test_polygons_cover_every_valid_sample_and_little_more(case, mode):
    """Each pixel whose sample k is valid has its centre in one of slab k's triangles, for
    every k; the triangles lie in [-1, 1]^2; and their total area is at most 1.5x the area of
    the pixels with a valid sample (measured 1.01 - 1.10 at 40 x 30, 1.26 and 1.39 for the
    small clip box: the half-pixel dilation and the slab's thickness)."""
    width, height = 40, 30
    view, stack = _view(FIELD, (width, height), noise_mode=mode, **_random_views()[case])
    vertices, first, count = stack.polygons(view, width, height)
    assert stack.count > 0
    assert vertices.dtype == np.float32 and vertices.shape[1] == 2
    assert first.dtype == count.dtype == np.int64 and first.shape == count.shape == (stack.count,)
    assert np.all(count % 3 == 0) and np.array_equal(first, np.cumsum(count) - count)
    assert len(vertices) == count.sum() and np.abs(vertices).max() <= 1.0
    q, d, t0, t1, u, centres = _pixels(view, width, height)
    area = 0.0
    valid_pixels = 0
    for k in range(stack.count):
        valid = stack.samples(q, d, t0, t1, u, k).valid
        triangles = vertices[first[k] : first[k] + count[k]].astype(np.float64).reshape(-1, 3, 2)
        assert _inside(centres[valid], triangles).all(), k
        area += _area(triangles)
        valid_pixels += int(valid.sum())
    assert valid_pixels > 0
    ratio = area / (valid_pixels * (2.0 / width) * (2.0 / height))
    assert ratio < 1.5, ratio
    if case in (4, 5):  # zoomed in: some slabs lie off screen
        assert (count == 0).any()


def test_polygons_of_a_face_on_box_are_its_face():
    """Orthographic, straight at a face: every slab's polygon is the face's rectangle grown by
    half a pixel (the hull of 4 corners; the box is wider than the view, so clipped)."""
    size = (16, 16)
    view, stack = _view(FIELD, size, camera=FACE)
    vertices, _, count = stack.polygons(view, *size)
    half = np.abs(view.half_right).max()
    edge = min(0.5 / half + 1.0 / 16, 1.0)  # the face's half width in NDC, dilated, clipped
    tri = vertices.reshape(stack.count, -1, 2)  # every slab the same number of vertices
    np.testing.assert_allclose(np.abs(tri).max(axis=1), edge, rtol=1e-6)
    assert np.all(count == 6)  # a rectangle: 2 triangles


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
def test_slab_count(mode):
    """K is the sample count of a ray through the box along the view axis (face on: the
    centre ray, jitter off), each slab's boundary depths bracket the box's depth range, and K
    is at most schedule.max_samples."""
    size = (9, 9)
    view, stack = _view(FIELD, size, camera=FACE, noise_mode=mode)
    q, d, t_eye = view.rays(*size)
    t0, t1 = view.interval(q, d, t_eye)
    centre = np.array([40])  # pixel (4, 4)
    shape = view.schedule.along(d[centre], t_eye[centre], t0[centre], t1[centre])
    n = view.schedule.count(t0[centre], t1[centre], np.zeros(1), shape)
    assert stack.count == n[0] >= (MIN_RAY_SAMPLES if mode == "adaptive" else 200)
    assert stack.w0 == pytest.approx(t0[centre][0]) and stack.w1 == pytest.approx(t1[centre][0])
    for case in _random_views():
        view, stack = _view(FIELD, (20, 20), noise_mode=mode, **case)
        bounds = stack.bounds()
        assert bounds.shape == (stack.count + 1,) and bounds.dtype == np.float64
        assert np.all(np.diff(bounds) >= view.schedule.step * (1 - 1e-9))
        assert bounds[0] == stack.w0 and bounds[-2] <= stack.w1 < bounds[-1]
        assert 0 < stack.count <= view.schedule.max_samples


def test_adaptive_slabs_grow_with_depth():
    """noise_mode="adaptive" (the default) in perspective: the slabs thicken with depth once
    the footprint passes a noise voxel (measured: 1 to 16 steps); fixed noise keeps one step.
    The uniforms give the schedule's depths back (the shader's formula)."""
    adaptive = _view(FIELD, (16, 16), camera=INSIDE)[1]  # s = 1 just past the eye, 16 at w1
    fixed = _view(FIELD, (16, 16), camera=INSIDE, noise_mode="fixed")[1]
    widths = np.diff(adaptive.bounds())
    assert widths[-1] > 2.0 * widths[0] and np.all(np.diff(widths) >= -1e-12)
    assert adaptive.count < fixed.count
    np.testing.assert_allclose(np.diff(fixed.bounds()), fixed.schedule.step, rtol=1e-9)
    for stack in (adaptive, fixed):  # the uniforms give the depths back (the shader's formula)
        g = stack.axis_uniforms()
        assert set(g) == {
            "w0",
            "w1",
            "step",
            "a",
            "kb",
            "t_s",
            "tau_s",
            "cap",
            "kc",
            "t_c",
            "t_eye",
        }
        x = np.arange(stack.count + 1, dtype=np.float64)
        with np.errstate(over="ignore"):
            middle = g["t_s"] + g["tau_s"] * np.expm1((x - g["kb"]) * g["a"] * g["step"])
        w = np.where(
            x <= g["kb"],
            g["w0"] + x * g["step"],
            np.where(x <= g["kc"], middle, g["t_c"] + (x - g["kc"]) * g["step"] * g["cap"]),
        )
        np.testing.assert_allclose(w, stack.bounds(), rtol=1e-12, atol=1e-12)
    assert fixed.axis_uniforms()["kb"] == 1e30 and fixed.axis_uniforms()["a"] == 0.0


@pytest.mark.parametrize(
    "case",
    [
        dict(clip_box=((2.0, 2.0, 2.0), (3.0, 3.0, 3.0))),  # misses the domain
        dict(camera=Camera((0.5, 0.5, 3.0), (0.5, 0.5, 4.0), view_up=(0, 1, 0))),  # behind the eye
    ],
)
def test_no_slabs(case):
    """An empty box, or one behind the eye: K = 0, no polygons, an empty slicing image."""
    view, stack = _view(FIELD, (8, 8), **case)
    assert stack.count == 0 and len(stack.bounds()) == 1
    vertices, first, count = stack.polygons(view, 8, 8)
    assert vertices.shape == (0, 2) and first.shape == count.shape == (0,)
    frame = reference.render(FIELD, size=(8, 8), method="slicing", lic_steps=1, **case)
    assert frame.stats["ray_samples"] == 0 and frame.pixels[..., 3].max() == 0.0


def test_polygons_are_fast():
    """500 slabs at 512 x 512 (measured about 7 ms on one core; the bound leaves room for a
    busy machine)."""
    import time

    view, stack = _view(FIELD, (512, 512), camera=PERSPECTIVE, ray_step=1.65 / 500)
    assert 450 <= stack.count <= 550
    stack.polygons(view, 512, 512)
    start = time.perf_counter()
    stack.polygons(view, 512, 512)
    assert time.perf_counter() - start < 0.2


def test_opacity_is_corrected_by_the_ray_length_between_slices():
    """A uniform medium of opacity a0 per noise voxel: a pixel's optical depth is ``(t1 - t0) /
    noise_scale (-ln(1 - a0))`` along its ray, at any angle to the slices, because each sample
    stands for ``step / cos`` of its ray (measured on average over the oblique pixels, cos <
    0.9: 1.0003 of that; without the 1 / cos 0.88)."""
    field = lic3d.datasets.uniform((6, 6, 6), direction=(1.0, 1.0, 0.0))
    a0, ns = 0.02, 1.0 / 32.0
    flat = lic3d.TransferFunction(opacity=[a0, a0], density_opacity=[1.0, 1.0])
    camera = Camera((0.5, 0.5, 1.6), C, view_up=(0, 1, 0), fov=70)
    opts = dict(camera=camera, transfer=flat, noise_scale=ns, ray_step=ns, noise_mode="fixed")
    size = (24, 24)
    frame = reference.render(field, size=size, lic_steps=1, method="slicing", **opts)
    view, stack = _view(field, size, **opts)
    q, d, t_eye = view.rays(*size)
    t0, t1 = view.interval(q, d, t_eye)
    length = np.maximum(t1 - t0, 0.0).reshape(size[::-1])[::-1]
    expected = length / ns * -np.log1p(-a0)
    depth = -np.log1p(-frame.pixels[..., 3].astype(np.float64))
    cos = stack.cosines(d).reshape(size[::-1])[::-1]
    oblique = (cos < 0.9) & (length > 0.5)  # long rays at an angle to the slices
    assert oblique.sum() > 30
    assert depth[oblique].mean() == pytest.approx(expected[oblique].mean(), rel=0.02)


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize(
    "eye, focal",
    [((1.0, 1.0, 1.0), C), ((1.0, -0.3, 1.2), (0.7, 0.5, 0.2))],
    ids=["eye-on-a-corner", "eye-on-a-face-plane"],
)
def test_polygons_cover_the_slabs_with_the_eye_on_a_face_plane(eye, focal, mode):
    """A face whose plane holds the eye projects to a line: its corners' projections are
    collinear only to rounding. Every slab whose samples are valid still gets its polygon
    (the dilation starts from the hull's lowest vertex, not from the edge of least rounded
    angle, which put whole slabs off screen)."""
    width, height = 24, 20
    view, stack = _view(FIELD, (width, height), camera=Camera(eye, focal), noise_mode=mode)
    vertices, first, count = stack.polygons(view, width, height)
    q, d, t0, t1, u, centres = _pixels(view, width, height)
    for k in range(stack.count):
        valid = stack.samples(q, d, t0, t1, u, k).valid
        triangles = vertices[first[k] : first[k] + count[k]].astype(np.float64).reshape(-1, 3, 2)
        assert _inside(centres[valid], triangles).all(), k


def test_polygons_of_an_eye_on_a_face_looking_out():
    """The eye on a face, looking away from the box: its depths end at the eye's, so the one
    slab there has nothing in front of the eye to draw, and no NumPy warning (the polygons of
    empty slabs and of corners at the eye are masked, not computed from inf - inf, 0 inf)."""
    camera = Camera((0.5, 0.0, 0.5), (0.5, -1.0, 0.5), view_up=(0, 0, 1))
    view, stack = _view(FIELD, (8, 8), camera=camera)
    vertices, _, count = stack.polygons(view, 8, 8)  # warnings are errors here
    assert len(vertices) == 0 and not count.any()
    corner = Camera((1.0, 1.0, 1.0), C)  # a corner at the eye's depth
    view, stack = _view(FIELD, (8, 8), camera=corner)
    assert stack.polygons(view, 8, 8)[2].all()
