"""LIC on slices (lic3d.slices): the standalone slice image, opaque slices inside a volume
rendering and the caps of clipping planes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

import lic3d
from lic3d import Camera, Slice, VectorField, cli
from lic3d.derived import LocalLic
from lic3d.options import resolve_lic
from lic3d.slices import pixel_points, slice_view
from lic3d.transfer import Z_RANGE, sample_lut

FIELD = lic3d.datasets.tornado(24)
CAMERA = Camera.orbit(FIELD, distance=3.0)
#: a white colormap: a slice's colour is the density luminance of its z alone
WHITE = lic3d.TransferFunction(colormap=np.ones((2, 3)))


def _luminance(rho: np.ndarray, lic, std: float | None = None) -> np.ndarray:
    """The slice colour of rho under WHITE (density luminance at z = rho / rho_std)."""
    density = WHITE.tables()["density"]
    z = rho / (lic.rho_std if std is None else std)
    return sample_lut(density, z / (2.0 * Z_RANGE) + 0.5)[..., 0]


# -- the standalone slice ----------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("place", ["axis", "oblique"])
def test_a_volume_slice_equals_probe_at_its_points(renderer, place, mode):
    """Every pixel of a "volume" slice is the colour of probe's rho at its pixel_points (the
    footprint ratio of the slice's pixels with adaptive noise); outside the box transparent."""
    where = (
        dict(axis="y", position=0.4)
        if place == "axis"
        else dict(origin=(0.5, 0.45, 0.5), normal=(1, 2, 0.5))
    )
    opts = dict(lic_steps=6, noise_mode=mode)
    frame = renderer.slice(FIELD, size=40, transfer=WHITE, counters=True, **where, **opts)
    points = pixel_points(FIELD, size=40, **where)
    assert frame.rgba.shape[:2] == points.shape[:2]
    lic = resolve_lic(FIELD, **opts)
    s = std = None
    if mode == "adaptive":  # the orthographic footprint ratio of the slice's pixels
        view = slice_view(FIELD, size=40, **where)
        s = max(2.0 * view.half[1] / view.size[1] / lic.noise_scale, 1.0)
        levels = LocalLic.of(FIELD, lic).levels
        std = float(levels.rho_std(levels.blend(np.array([s]))[1])[0])  # rho_std at its phi
    rho = renderer.probe(FIELD, points.reshape(-1, 3), s_depth=s, **opts)
    expected = _luminance(rho, lic, std).reshape(points.shape[:2])
    inside = np.all((points >= 0.0) & (points <= 1.0), axis=-1)
    alpha = frame.pixels[..., 3]
    assert np.array_equal(alpha > 0, inside) or np.mean((alpha > 0) != inside) < 0.01
    both = inside & (alpha > 0)
    assert np.all(alpha[both] == 1.0)
    assert np.abs(frame.pixels[..., 0][both] - expected[both]).max() < 2e-3
    # one LIC per covered pixel and no volume sample
    assert frame.stats["lic_evaluations"] == int((alpha > 0).sum())
    assert frame.stats["ray_samples"] == 0
    if place == "axis":
        assert inside.all()


def test_slice_pixel_sizes_follow_the_aspect_ratio():
    box = VectorField(np.zeros((5, 9, 17, 3)), spacing=(1 / 16, 1 / 16, 1 / 16))  # 1 x 0.5 x 0.25
    assert slice_view(box, axis="z").size == (512, 256)
    assert slice_view(box, axis="x", size=100).size == (100, 50)  # y across, z up
    assert slice_view(box, axis="y", size=(30, 20)).size == (30, 20)
    points = pixel_points(box, axis="z", position=0.25, size=8)
    assert points.shape == (4, 8, 3)
    np.testing.assert_allclose(points[..., 2], 0.0625)
    np.testing.assert_allclose(points[0, :, 0], (np.arange(8) + 0.5) / 8)  # x to the right
    np.testing.assert_allclose(points[:, 0, 1], 0.5 - (np.arange(4) + 0.5) / 8)  # y up
    wide = pixel_points(box, axis="z", size=8, extent=(0.5, 0.5))
    np.testing.assert_allclose(wide[0, :, 0], 0.25 + (np.arange(8) + 0.5) / 16)


def _uniform(direction, n=24) -> VectorField:
    return lic3d.datasets.uniform((n, n, n), direction=direction)


def test_a_surface_slice_of_in_plane_flow_is_the_line_sum_of_the_noise(renderer):
    """Uniform flow along (1, 1, 0) / sqrt 2 in a z slice: the "surface" slice's streaks run
    along the flow (autocorrelation along it far above across it), and each pixel whose streak
    stays in the box is the kernel-weighted sum of the noise along the in-plane line through
    it, computed here from the noise values (probe with lic_steps=0 is N itself)."""
    field = _uniform((1.0, 1.0, 0.0))
    steps = 8
    opts = dict(lic_steps=steps, noise_mode="fixed", texture_format="rgba32f", noise_scale=0.03,
                lic_step=0.015)  # fmt: skip
    frame = renderer.slice(field, axis="z", position=0.5, size=48, mode="surface",
                           transfer=WHITE, **opts)  # fmt: skip
    points = pixel_points(field, axis="z", position=0.5, size=48).reshape(-1, 3)
    lic = resolve_lic(field, **opts)
    e = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    j = np.arange(-steps, steps + 1)
    line = points[:, None, :] + (j[None, :, None] * lic.lic_step) * e
    noise = renderer.probe(field, line.reshape(-1, 3), lic_steps=0, noise_mode="fixed",
                           noise_scale=0.03)  # fmt: skip
    rho = noise.reshape(len(points), -1) @ lic.weights / lic.weights.sum()
    full = np.all((line >= 0.0) & (line <= 1.0), axis=(1, 2))
    expected = _luminance(rho, lic)
    got = frame.pixels[..., 0].reshape(-1)
    assert full.sum() > 500
    assert np.abs(got[full] - expected[full]).max() < 3e-3
    # streaks along the flow: pixels 3 diagonal steps apart along x + y (row - 3, col + 3:
    # image rows run down) agree, across it (row + 3, col + 3) far less
    img = frame.pixels[..., 0] - frame.pixels[..., 0].mean()
    along = np.mean(img[3:, :-3] * img[:-3, 3:])
    across = np.mean(img[3:, 3:] * img[:-3, :-3])
    assert along > 0.2 * np.mean(img * img) and across < 0.25 * along, (along, across)


def test_a_surface_slice_ignores_the_normal_component(renderer):
    """The tornado plus a constant flow along the slice's normal gives the same "surface"
    slice as the tornado less its normal component (the projection v - (v . n) n)."""
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    v = FIELD.data.astype(np.float64)
    plane = v - (v @ n)[..., None] * n
    lifted = plane + 0.7 * np.abs(v).max() * n
    where = dict(origin=(0.5, 0.5, 0.5), normal=tuple(n), size=40, mode="surface")
    opts = dict(lic_steps=8, noise_mode="fixed", texture_format="rgba32f", transfer=WHITE)
    a = renderer.slice(VectorField(plane, spacing=FIELD.spacing), **where, **opts)
    b = renderer.slice(VectorField(lifted, spacing=FIELD.spacing), **where, **opts)
    assert np.abs(a.pixels - b.pixels).max() < 2e-3
    volume = renderer.slice(VectorField(lifted, spacing=FIELD.spacing),
                            **{**where, "mode": "volume"}, **opts)  # fmt: skip
    assert np.abs(volume.pixels - b.pixels).max() > 0.1  # the volume mode does see it


def _streak_angle(image: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    """Streak orientation (radians mod pi) from the structure tensor: perpendicular to the
    dominant gradient."""
    gy, gx = np.gradient(image)
    jxx = ndimage.gaussian_filter(gx * gx, sigma)
    jyy = ndimage.gaussian_filter(gy * gy, sigma)
    jxy = ndimage.gaussian_filter(gx * gy, sigma)
    return np.mod(0.5 * np.arctan2(2.0 * jxy, jxx - jyy) + 0.5 * np.pi, np.pi)


def test_an_oblique_slice_is_the_axis_slice_of_a_rotated_field(renderer):
    """A swirl in planes z = const, sliced at z = 1/2, and the same swirl rotated 45 degrees
    about x (slice normal R e_z): the streak orientation (structure tensor, independent of the
    world-fixed noise, which differs between the two) agrees pixel by pixel. The oblique
    slice's image axes are R e_x and R e_y (lic3d.slices: z up where possible)."""
    n = 32
    c = np.full(3, 0.5)
    grid = np.stack(np.meshgrid(*[np.linspace(0, 1, n)] * 3, indexing="ij")[::-1], axis=-1)

    def swirl(p):  # (x, y, z) -> flow: around the z axis through c, spiralling out
        r = p - c
        return np.stack([-r[..., 1] + 0.4 * r[..., 0], r[..., 0] + 0.4 * r[..., 1],
                         np.zeros(r.shape[:-1])], axis=-1)  # fmt: skip

    a = np.radians(45.0)
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    upright = VectorField(swirl(grid), spacing=1 / (n - 1))
    turned = VectorField(swirl((grid - c) @ rot + c) @ rot.T, spacing=1 / (n - 1))
    opts = dict(lic_steps=12, noise_mode="fixed", noise_scale=0.01, size=64, extent=(0.6, 0.6),
                transfer=WHITE)  # fmt: skip
    one = renderer.slice(upright, axis="z", position=0.5, **opts)
    two = renderer.slice(turned, origin=c, normal=rot @ [0, 0, 1], **opts)
    np.testing.assert_allclose(
        slice_view(turned, origin=c, normal=rot @ [0, 0, 1]).up, rot @ [0, 1, 0], atol=1e-12
    )
    assert np.abs(one.pixels - two.pixels).mean() > 0.05  # other noise
    d = np.abs(_streak_angle(one.pixels[..., 0]) - _streak_angle(two.pixels[..., 0]))
    d = np.minimum(d, np.pi - d)[8:-8, 8:-8]
    assert np.degrees(np.median(d)) < 8.0
    # and the streaks follow the flow: at pixel (row, col), y up, the swirl's angle
    ys, xs = np.mgrid[0:64, 0:64]
    u = (xs + 0.5) / 64 * 0.6 - 0.3
    v = 0.3 - (ys + 0.5) / 64 * 0.6
    flow = np.mod(np.arctan2(-(u + 0.4 * v), -v + 0.4 * u), np.pi)  # image rows point down
    e = np.abs(_streak_angle(one.pixels[..., 0]) - flow)
    e = np.minimum(e, np.pi - e)[8:-8, 8:-8]
    assert np.degrees(np.median(e)) < 8.0


def test_lic3d_slice_sizes_its_own_renderer():
    frame = lic3d.slice(FIELD, axis="x", size=(20, 12), lic_steps=4, background="black")
    assert frame.rgba.shape == (12, 20, 4)
    with lic3d.Renderer(size=16) as r:
        again = r.slice(FIELD, axis="x", size=(20, 12), lic_steps=4, background="black")
        twice = r.slice(FIELD, axis="x", size=(20, 12), lic_steps=4, background="black")
        assert np.array_equal(again.rgba, twice.rgba)
    assert np.abs(frame.pixels - again.pixels).max() < 1e-6


# -- slices in a volume rendering ---------------------------------------------------------------
SCENES = {
    "slices": dict(slices=[Slice((0.5, 0.5, 0.5), (1, 1, 0.3), "surface"), Slice.axis("z", 0.3)]),
    "cap": dict(clip_planes=[((0.5, 0.5, 0.5), (1, 0.3, 0.2))], clip_caps=True),
    "surface cap": dict(
        clip_planes=[((0.5, 0.5, 0.5), (0.3, -1, 0.2))], clip_caps=True, cap_mode="surface"
    ),
}


@pytest.mark.parametrize(
    ("scene", "empty_space", "mode"),
    [
        (scene, empty_space, mode)
        for scene in ("slices", "cap")
        for empty_space in ("none", "bricks", "layers")
        for mode in ("fixed", "adaptive")
    ]
    + [("surface cap", "none", "fixed"), ("surface cap", "bricks", "adaptive")],
)
def test_gpu_matches_the_reference(scene, empty_space, mode):
    opts = dict(camera=CAMERA, lic_steps=6, noise_mode=mode, empty_space=empty_space)
    cut = {k: v for k, v in SCENES[scene].items() if k == "clip_planes"}  # no slice, no cap
    with lic3d.Renderer(size=40) as r:
        gpu = r.render(FIELD, counters=True, **SCENES[scene], **opts)
        open_ = r.render(FIELD, counters=True, **cut, **opts)
    ref = lic3d.reference.render(FIELD, size=(40, 40), **SCENES[scene], **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
    if empty_space != "layers":  # the layer pass skips leading empty samples uncounted
        assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]
        assert gpu.stats["ray_samples"] < 0.9 * open_.stats["ray_samples"]
    assert gpu.stats["lic_evaluations"] < open_.stats["lic_evaluations"]
    assert np.abs(gpu.pixels - open_.pixels).max() > 0.3


def _down_z(parallel_scale=0.45) -> Camera:
    return Camera((0.5, 0.5, 3.0), (0.5, 0.5, 0.5), view_up=(0, 1, 0),
                  projection="orthographic", parallel_scale=parallel_scale)  # fmt: skip


def test_a_slice_in_front_hides_the_volume_and_one_behind_shows_through(renderer):
    """Looking down z: a slice at z = 0.9 (near the eye) stops the rays after a tenth of the
    box, one at z = 0.1 after nine tenths; both make every pixel opaque. The samples before the
    slice are the only ones taken (counted exactly as in the reference), and the image with
    the slice behind keeps the volume's look."""
    field = lic3d.datasets.tornado(16)
    opts = dict(camera=_down_z(), lic_steps=4, noise_mode="fixed", culling="none",
                counters=True, background="black")  # fmt: skip
    whole = renderer.render(field, **opts)
    front = renderer.render(field, slices=[Slice.axis("z", 0.9)], **opts)
    back = renderer.render(field, slices=[{"axis": "z", "position": 0.1}], **opts)
    for frame in (front, back):
        assert frame.rgba[..., 3].min() == 255
    n = whole.stats["ray_samples"]
    assert front.stats["ray_samples"] < 0.15 * n < 0.85 * n < back.stats["ray_samples"] < n
    assert front.stats["lic_evaluations"] == front.stats["ray_samples"] + 48 * 48
    ref = lic3d.reference.render(field, size=(48, 48), slices=[Slice.axis("z", 0.9)], **opts)
    assert ref.stats["ray_samples"] == front.stats["ray_samples"]
    assert ref.stats["lic_evaluations"] == front.stats["lic_evaluations"]
    assert np.abs(back.pixels - whole.pixels).mean() < np.abs(front.pixels - whole.pixels).mean()


def test_a_slice_outside_the_box_changes_nothing(renderer):
    opts = dict(camera=CAMERA, lic_steps=4, counters=True)
    whole = renderer.render(FIELD, **opts)
    beside = renderer.render(FIELD, slices=[((2.0, 0.5, 0.5), (1, 0, 0))], **opts)
    assert np.abs(beside.pixels - whole.pixels).max() < 1e-6
    for key in ("ray_samples", "lic_evaluations", "lic_steps"):
        assert beside.stats[key] == whole.stats[key]


def test_slices_compile_nothing_by_default():
    from lic3d.gpu.programs import RaycastVariant

    plain = RaycastVariant.of(lic3d.options.resolve_render(FIELD), lic_volume=False).defines()
    assert not any("SLICE" in k for k, v in plain.items() if v not in (None, False))
    sliced = lic3d.options.resolve_render(FIELD, slices=[Slice.axis("x")]).slices
    assert len(sliced) == 1 and not sliced.surface
    both = lic3d.options.resolve_render(
        FIELD, slices=[Slice.axis("x", mode="surface")], clip_caps=True,
        clip_planes=[((0.5, 0.5, 0.5), (0, 0, 1))],
    )  # fmt: skip
    defines = RaycastVariant.of(both, lic_volume=False).defines()
    assert defines["SLICES"] == 2 and defines["SURFACE_SLICES"] and not defines["SLICES_ONLY"]
    assert both.slices.caps == (False, True)


# -- caps ----------------------------------------------------------------------------------------
def test_a_capped_cut_is_an_opaque_face_with_no_samples_behind_it(renderer):
    """The half x > 0.5 removed, seen orthographically from +x: every ray enters through the
    cut, so with clip_caps every pixel is opaque and no volume sample is taken; left open, the
    cut shows the semi-transparent interior."""
    camera = Camera((3.0, 0.5, 0.5), (0.5, 0.5, 0.5), projection="orthographic",
                    parallel_scale=0.45)  # fmt: skip
    cut = dict(clip_planes=[((0.5, 0.5, 0.5), (1, 0, 0))])
    opts = dict(camera=camera, lic_steps=4, counters=True, **cut)
    capped = renderer.render(FIELD, clip_caps=True, **opts)
    open_ = renderer.render(FIELD, **opts)
    assert capped.rgba[..., 3].min() == 255 and open_.rgba[..., 3].min() < 255
    assert capped.stats["ray_samples"] == 0 < open_.stats["ray_samples"]
    assert capped.stats["lic_evaluations"] == 48 * 48
    # the cap is the standalone slice of that plane (the same colour definition)
    face = renderer.slice(FIELD, axis="x", position=0.5, size=(48, 48), lic_steps=4,
                          extent=(0.9, 0.9))  # fmt: skip
    assert np.abs(face.pixels - capped.pixels).max() < 2e-3


def test_a_cap_is_never_lost_to_rounding(renderer):
    """Oblique cuts under a perspective orbit: every ray that enters the kept part through the
    cut (its interval starts on the plane) ends there opaque, with no sample taken."""
    from lic3d.derived import LocalView

    for normal in [(1, 0.3, 0.2), (0.5, -1, 0.3), (0.2, -0.4, 1)]:  # facing the camera
        plane = [((0.47, 0.53, 0.51), normal)]
        opts = dict(camera=CAMERA, lic_steps=2, clip_planes=plane, noise_mode="fixed")
        capped = renderer.render(FIELD, clip_caps=True, transfer=WHITE, **opts)
        resolved = lic3d.options.resolve_render(FIELD, **opts)
        view = LocalView.of(FIELD, resolved, (48, 48))
        q, d, t_eye = view.rays(48, 48)
        t0, t1 = view.interval(q, d, t_eye)
        n = view.clip_planes[0]
        on_cut = (t0 <= t1) & (np.abs(q @ n[:3] + t0 * (d @ n[:3]) - n[3]) < 1e-12)
        on_cut &= d @ n[:3] < -1e-3
        alpha = capped.pixels[::-1, :, 3].reshape(-1)
        assert on_cut.sum() > 100
        assert np.all(alpha[on_cut] == 1.0)


def test_a_clip_box_is_capped_on_the_faces_that_cut_the_domain(renderer):
    """A clip box keeping x < 0.5 (its other faces outside the box) seen from +x: the face
    x = 0.5 is the only cap, every ray enters through it, so every pixel is opaque with no
    volume sample, as the same cut by a clipping plane; a box face beyond the domain is none."""
    camera = Camera((3.0, 0.5, 0.5), (0.5, 0.5, 0.5), projection="orthographic",
                    parallel_scale=0.45)  # fmt: skip
    box = dict(clip_box=((-1.0, -1.0, -1.0), (0.5, 2.0, 2.0)))
    opts = dict(camera=camera, lic_steps=4, counters=True)
    capped = renderer.render(FIELD, clip_caps=True, **box, **opts)
    assert len(lic3d.options.resolve_render(FIELD, clip_caps=True, **box).slices) == 1
    assert capped.rgba[..., 3].min() == 255 and capped.stats["ray_samples"] == 0
    plane = renderer.render(
        FIELD, clip_caps=True, clip_planes=[((0.5, 0.5, 0.5), (1, 0, 0))], **opts
    )
    assert np.abs(plane.pixels - capped.pixels).max() < 2e-3


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
def test_box_caps_match_the_reference_from_an_orbit(renderer, mode):
    box = dict(clip_box=((0.2, 0.1, 0.0), (0.8, 0.7, 0.6)), clip_caps=True)
    opts = dict(camera=CAMERA, lic_steps=4, counters=True, noise_mode=mode, **box)
    gpu = renderer.render(FIELD, **opts)
    assert len(lic3d.options.resolve_render(FIELD, **box).slices) == 5  # z = 0 is the domain's
    ref = lic3d.reference.render(FIELD, size=(48, 48), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
    open_ = renderer.render(FIELD, **dict(opts, clip_caps=False))
    covered = gpu.rgba[..., 3] == 255
    assert covered.sum() > open_.rgba[..., 3].__eq__(255).sum() + 100  # the faces show


def test_a_camera_inside_the_clipped_region_sees_the_cap(renderer):
    """The eye at x = 0.85 inside the box, in the removed part x > 0.6, looking along -x: the
    cap fills the view, no sample is taken."""
    camera = Camera((0.85, 0.5, 0.5), (0.0, 0.5, 0.5), fov=40)
    opts = dict(camera=camera, lic_steps=4, counters=True,
                clip_planes=[((0.6, 0.5, 0.5), (1, 0, 0))])  # fmt: skip
    capped = renderer.render(FIELD, clip_caps=True, **opts)
    assert capped.rgba[..., 3].min() == 255
    assert capped.stats["ray_samples"] == 0
    ref = lic3d.reference.render(FIELD, size=(48, 48), clip_caps=True, **opts)
    assert np.abs(capped.pixels - ref.pixels).max() < 1e-3


def test_slices_need_the_inline_lic(renderer):
    rho = np.zeros(FIELD.shape)
    with pytest.raises(ValueError, match="slices and clip_caps need the inline LIC"):
        renderer.render(FIELD, lic_volume=rho, slices=[Slice.axis("z")])


# -- the command line ----------------------------------------------------------------------------
def test_cli_slice_is_the_librarys_image(tmp_path):
    from PIL import Image

    from lic3d import cli

    out = tmp_path / "slice.png"
    argv = ["slice", "tornado", "--shape", "12", "--axis", "y", "--position", "0.4", "--size",
            "24", "--lic-steps", "4", "--mode", "surface", "--out", str(out), "-q"]  # fmt: skip
    assert cli.main(argv) == 0
    field = lic3d.datasets.tornado((12, 12, 12))
    frame = lic3d.slice(field, axis="y", position=0.4, size=24, lic_steps=4, mode="surface",
                        background="black")  # fmt: skip
    np.testing.assert_array_equal(np.asarray(Image.open(out).convert("RGB")), frame.rgba[..., :3])
    oblique = ["slice", "tornado", "--shape", "12", "--point", "0.5,0.5,0.5", "--normal",
               "1,1,0", "--size", "20x16", "--extent", "1,0.8", "--lic-steps", "2",
               "--out", str(out), "-q"]  # fmt: skip
    assert cli.main(oblique) == 0
    with Image.open(out) as image:
        assert image.size == (20, 16)


def test_cli_render_slice_and_cap_flags(tmp_path):
    from PIL import Image

    from lic3d import cli

    out = tmp_path / "scene.png"
    common = ["render", "tornado", "--shape", "12", "--size", "24", "--lic-steps", "4"]
    flags = ["--slice", "z=0.3", "--slice", "0.5,0.5,0.5,1,1,0:surface", "--clip-plane",
             "0.6,0.5,0.5,1,0,0", "--clip-cap", "--cap-mode", "surface"]  # fmt: skip
    assert cli.main([*common, *flags, "--out", str(out), "-q"]) == 0
    frame = lic3d.render(
        lic3d.datasets.tornado((12, 12, 12)), size=24, lic_steps=4, background="black",
        slices=[Slice.axis("z", 0.3), Slice((0.5, 0.5, 0.5), (1, 1, 0), "surface")],
        clip_planes=[((0.6, 0.5, 0.5), (1, 0, 0))], clip_caps=True, cap_mode="surface",
    )  # fmt: skip
    np.testing.assert_array_equal(np.asarray(Image.open(out).convert("RGB")), frame.rgba[..., :3])


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["render", "tornado", "--slice", "w=0.5"],
         "argument --slice: expected AXIS=F with AXIS x, y or z and F in [0, 1]; got 'w=0.5'"),
        (["render", "tornado", "--slice", "z=0.5:flat"],
         "argument --slice: the mode after ':' must be one of volume, surface; got 'z=0.5:flat'"),
        (["render", "tornado", *["--slice", "z=0.5"] * 5],
         "lic3d: error: --slice takes at most 4 slices; got 5"),
        (["slice", "tornado", "--axis", "z", "--normal", "1,0,0"],
         "lic3d: error: give either --axis (with --position) or --point and --normal, not both"),
        (["slice", "tornado", "--normal", "1,0,0", "--position", "0.5"],
         "lic3d: error: --position is the fraction of the box along --axis; got --position 0.5 "
         "without --axis"),
        (["slice", "tornado"],
         "lic3d: error: a slice needs --axis (with --position) or --normal (with --point); got "
         "neither"),
        (["slice", "tornado", "--axis", "z", "--position", "2"],
         "lic3d: error: --position must be <= 1; got 2"),
        (["slice", "tornado", "--axis", "z", "--extent", "1,0"],
         "lic3d: error: --extent[1] must be > 0; got 0"),
        (["slice", "tornado", "--axis", "z", "--size", "0"],
         "argument --size: size must be N or WxH with positive N; got '0'"),
    ],
)  # fmt: skip
def test_cli_slice_errors_are_one_line(tmp_path, capsys, argv, expected):
    from lic3d import cli

    assert cli.main([*argv, "--shape", "6", "--out", str(tmp_path / "x.png")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1, err
    assert expected in err, err


@pytest.mark.parametrize("scene", ["slices", "cap"])
def test_rays_split_into_passes_composite_the_slice_once(renderer, scene):
    """Where the driver caps the loop iterations each ray is drawn in passes of a few
    samples: the slice is composited once, in the pass that holds the ray's last sample (or
    the last pass), and the image is that of one pass."""
    opts = dict(camera=CAMERA, lic_steps=4, noise_mode="fixed", counters=True, **SCENES[scene])
    one = renderer.render(FIELD, **opts)
    budget = renderer.loop_budget
    try:
        renderer.loop_budget = 9 * 3  # 3 samples per pass
        split = renderer.render(FIELD, **opts)
    finally:
        renderer.loop_budget = budget
    assert split.stats["passes"] > 10 * one.stats["passes"]
    assert np.abs(split.pixels - one.pixels).max() < 1e-5
    assert split.stats["lic_evaluations"] == one.stats["lic_evaluations"]


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("slice_mode", ["volume", "surface"])
def test_the_standalone_slice_matches_the_reference(renderer, mode, slice_mode):
    where = dict(origin=(0.5, 0.4, 0.5), normal=(0.3, 1, 0.6), size=24, mode=slice_mode)
    opts = dict(lic_steps=6, noise_mode=mode, counters=True, color_by="z")
    gpu = renderer.slice(FIELD, **where, **opts)
    ref = lic3d.reference.slice(FIELD, **where, **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"] > 300
    assert ref.stats["ray_samples"] == 0


def test_the_accepted_forms_of_a_slice():
    """lic3d.Slice, (point, normal), {"axis", "position", "mode"} and {"point", "normal",
    "mode"}: positions are fractions of the box (here 2 x 1 x 1, from x = -1)."""
    box = VectorField(np.zeros((3, 3, 5, 3)), spacing=0.5, origin=(-1.0, 0.0, 0.0))
    given = [
        Slice((0, 0.5, 0.5), (0, 0, 3), "surface"),
        ((0.2, 0.5, 0.5), (2, 0, 0)),
        {"axis": "x", "position": 0.25, "mode": "surface"},
        {"point": (0, 0, 0.1), "normal": (0, 1, 1)},
    ]
    resolved = lic3d.options.resolve_render(box, slices=given).slices
    assert resolved.modes == ("surface", "volume", "surface", "volume")
    np.testing.assert_allclose(resolved.planes[:, 1], [[0, 0, 1], [1, 0, 0], [1, 0, 0],
                                                       [0, 2**-0.5, 2**-0.5]])  # fmt: skip
    np.testing.assert_allclose(resolved.planes[2, 0], (-0.5, 0.5, 0.5))


def test_cli_slice_takes_the_obstacle_option(tmp_path):
    out = tmp_path / "s.png"
    argv = ["slice", "sphere_potential_flow", "--shape", "12", "--axis", "z", "--size", "24"]
    assert cli.main([*argv, "--obstacles", "flow-stops", "-o", str(out), "-q"]) == 0
    assert out.exists()
