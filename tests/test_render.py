"""Ray caster: agreement with the reference, relations, skipping, caching, reference images."""

import io

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import Camera, TransferFunction, VectorField

OPAQUE = TransferFunction(opacity=[1.0, 1.0], density_opacity=[1.0, 1.0])
EMPTY = TransferFunction(opacity=[0.0, 0.0])


def test_gpu_matches_reference_render(renderer, tornado_small):
    """Same rays, jitter, LUTs and compositing: pixels agree to float32 rounding.

    Bound: 99.5% of pixel channels within 1/255 and all within 0.1 (a sample whose trace
    crosses the domain boundary on one side of the rounding only may flip a streak).
    """
    opts = dict(texture_format="rgba32f", counters=True, lic_steps=12)
    gpu = renderer.render(tornado_small, **opts)
    ref = lic3d.reference.render(tornado_small, size=renderer.size, **opts)
    diff = np.abs(gpu.pixels - ref.pixels)
    assert np.mean(diff > 1 / 255) < 0.005
    assert diff.max() < 0.1
    assert gpu.pixels[..., 3].max() > 0.5  # not a trivially empty comparison
    for key in ("ray_samples", "lic_evaluations", "lic_steps"):
        assert gpu.stats[key] == pytest.approx(ref.stats[key], rel=1e-3), key


def test_exact_interpolation_render_matches_reference_for_rgba8(renderer, tornado_small):
    opts = dict(texture_format="rgba8", lic_steps=12)
    ref = lic3d.reference.render(tornado_small, size=renderer.size, **opts)
    exact = renderer.render(tornado_small, interpolation="exact", **opts)
    hardware = renderer.render(tornado_small, **opts)
    err_exact = np.abs(exact.pixels - ref.pixels)
    assert np.mean(err_exact > 1 / 255) < 0.005 and err_exact.max() < 0.1
    # the hardware filter's 8-bit weights are what the exact mode removes
    assert np.abs(hardware.pixels - ref.pixels).mean() > 3 * err_exact.mean()


def test_multi_pass_rays_equal_single_pass(renderer, tornado_small):
    """Splitting rays into segments (one pass each, continuing from the previous pass's
    accumulated colour) changes nothing, bit for bit."""
    budget = renderer.loop_budget
    try:
        renderer.loop_budget = None
        single = renderer.render(tornado_small, lic_steps=10, counters=True)
        renderer.loop_budget = 21 * 7  # 7 samples per pass
        multi = renderer.render(tornado_small, lic_steps=10, counters=True)
    finally:
        renderer.loop_budget = budget
    assert single.stats["passes"] == 1 and multi.stats["passes"] > 10
    assert multi.pixels.tobytes() == single.pixels.tobytes()
    for key in ("ray_samples", "lic_evaluations", "lic_steps"):
        assert multi.stats[key] == single.stats[key]


def test_long_rays_with_long_streaks_are_not_truncated(renderer):
    """llvmpipe silently ends every loop of a shader invocation after 65535 iterations in all;
    the renderer splits rays so that no sample is lost: here each of ~16000 samples takes a
    full 2 x 1000-step LIC, far beyond one invocation's budget."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0.3, 0.0))
    faint = TransferFunction(opacity=[1e-3, 1e-3], density_opacity=[1.0, 1.0])
    cam = Camera((0.5, 0.5, 3.0), (0.5, 0.5, 0.0), view_up=(0, 1, 0), fov=12)
    # the shortest lic_step allowed: 1000 steps stay within the pixels' part of the domain
    opts = dict(
        camera=cam,
        transfer=faint,
        ray_step=0.002,
        lic_step=1e-6,
        noise_scale=0.05,
        noise_mode="fixed",  # the fixed step: every ray takes its ~1000 samples
    )
    with lic3d.Renderer(size=(4, 4)) as r:
        frame = r.render(field, lic_steps=1000, counters=True, **opts)
    expected = lic3d.reference.render(field, size=(4, 4), lic_steps=0, **opts).stats
    s = frame.stats
    assert s["ray_samples"] == expected["ray_samples"] > 8000
    assert s["lic_evaluations"] == s["ray_samples"]
    assert s["lic_steps"] == 2000 * s["lic_evaluations"]


def _top_down(field):
    c = field.center
    return Camera(c + (0, 0, 3), c, view_up=(0, 1, 0), fov=25)


def _gradient_energy(frame):
    lum = frame.pixels[..., :3].mean(axis=-1) * frame.pixels[..., 3]
    inner = lum[8:-8, 8:-8]
    return np.mean(np.diff(inner, axis=1) ** 2), np.mean(np.diff(inner, axis=0) ** 2)


@pytest.mark.parametrize(("direction", "horizontal"), [((1, 0, 0), True), ((0, 1, 0), False)])
def test_streaks_follow_the_flow(renderer, direction, horizontal):
    """+x flow seen down the z axis gives horizontal streaks (little change along rows);
    +y flow gives vertical ones."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=direction)
    frame = renderer.render(field, camera=_top_down(field), transfer=OPAQUE, noise_scale=1 / 64)
    gx, gy = _gradient_energy(frame)
    ratio = gx / gy if horizontal else gy / gx
    assert ratio < 0.3, f"along-streak / across-streak gradient energy {ratio:.2f}"


def test_empty_scene_is_transparent_and_computes_no_lic(renderer, tornado_small):
    plain = renderer.render(tornado_small, transfer=EMPTY, counters=True, empty_space="none")
    assert plain.rgba[..., 3].max() == 0
    assert plain.stats["ray_samples"] > 0
    assert plain.stats["lic_evaluations"] == 0 and plain.stats["lic_steps"] == 0
    bricks = renderer.render(tornado_small, transfer=EMPTY, counters=True)  # default: bricks
    assert bricks.rgba[..., 3].max() == 0
    assert bricks.stats["ray_samples"] == 0 < bricks.stats["empty_space_work"]


def test_transparent_samples_cost_no_lic(renderer, tornado_small):
    frame = renderer.render(tornado_small, counters=True)
    s = frame.stats
    assert 0 < s["lic_evaluations"] < 0.9 * s["ray_samples"]


def test_opaque_scene_evaluates_one_lic_per_covered_pixel(renderer, tornado_small):
    """Opacity 1 stops each ray at its first sample (early ray termination on the accumulated
    opacity), so LIC evaluations equal the covered pixels exactly."""
    frame = renderer.render(tornado_small, transfer=OPAQUE, counters=True)
    covered = int(np.count_nonzero(frame.rgba[..., 3]))
    assert covered > 100
    assert frame.stats["lic_evaluations"] == covered
    assert frame.stats["ray_samples"] == covered
    full = renderer.render(tornado_small, transfer=OPAQUE, counters=True, early_termination=1.0)
    assert full.stats["lic_evaluations"] == covered  # alpha reaches exactly 1: stops too


def test_uploads_only_when_data_changed(renderer):
    field = lic3d.datasets.uniform((6, 6, 6))
    first = renderer.render(field)
    assert "field" in first.stats["uploads"]
    again = renderer.render(field)
    assert again.stats["uploads"] == []
    compiles = renderer.compiles
    renderer.render(field, lic_steps=5)  # new kernel table, same program
    assert renderer.compiles == compiles
    other = lic3d.datasets.uniform((6, 6, 6))
    assert renderer.render(other).stats["uploads"] == ["bricks", "field"]  # new occupancy too
    tf = TransferFunction(opacity=[0.2, 0.2])
    # a new transfer function: its tables (the unresolved layers' table of adaptive noise
    # depends on the density tables only, which tf shares with the default)
    uploads = renderer.render(other, transfer=tf).stats["uploads"]
    assert uploads == ["bricks", "transfer"]
    assert renderer.render(other, transfer=tf).stats["uploads"] == []


def test_deterministic(renderer, tornado_small):
    a = renderer.render(tornado_small)
    b = renderer.render(tornado_small)
    assert a.pixels.tobytes() == b.pixels.tobytes()


def test_row_zero_is_the_top(renderer):
    """A box in the upper half of the view lands in the first rows of Frame.rgba."""
    field = lic3d.datasets.uniform((6, 6, 6))
    c = field.center
    cam = Camera(c + (0, -4, -0.9), c + (0, 0, -0.9), view_up=(0, 0, 1), fov=40)
    alpha = renderer.render(field, camera=cam, transfer=OPAQUE).rgba[..., 3]
    h = alpha.shape[0]
    assert alpha[: h // 2].mean() > 10 * max(alpha[h // 2 :].mean(), 1e-3)


def test_camera_inside_volume(renderer, tornado_small):
    cam = Camera((0.5, 0.3, 0.5), (0.5, 0.9, 0.5), view_up=(0, 0, 1), fov=60)
    frame = renderer.render(tornado_small, camera=cam, transfer=OPAQUE)
    assert np.all(np.isfinite(frame.pixels))
    assert frame.rgba[..., 3].min() == 255  # every ray starts inside the volume


def test_nan_field_renders_finite(renderer):
    data = lic3d.datasets.tornado((12, 12, 12)).data.copy()
    data[3:6, 2:9, 4:7] = np.nan
    data[0, 0, 0, 2] = np.inf
    with pytest.warns(lic3d.NonFiniteWarning):
        field = VectorField(data, spacing=1 / 11)
    frame = renderer.render(field, transfer=OPAQUE)
    assert np.all(np.isfinite(frame.pixels))
    assert frame.rgba[..., 3].max() == 255


def test_zero_field_renders_transparent(renderer):
    field = VectorField(np.zeros((4, 4, 4, 3)))
    frame = renderer.render(field, counters=True)
    assert np.all(np.isfinite(frame.pixels)) and frame.rgba[..., 3].max() == 0
    assert frame.stats["lic_evaluations"] == 0


def test_background(renderer):
    field = lic3d.datasets.uniform((4, 4, 4))
    frame = renderer.render(field, transfer=EMPTY, background="#ff8000")
    np.testing.assert_array_equal(frame.rgba.reshape(-1, 4), [[255, 128, 0, 255]] * 48 * 48)


def test_progress_reports_bands(renderer, tornado_small):
    calls = []
    frame = renderer.render(tornado_small, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (48, 48) and len(calls) == 1  # 48 rows: one band of at most 64
    plain = renderer.render(tornado_small)
    assert frame.pixels.tobytes() == plain.pixels.tobytes()


def test_frame_outputs(renderer, tornado_small, tmp_path):
    frame = renderer.render(tornado_small)
    assert frame.rgba.shape == (48, 48, 4) and frame.rgba.dtype == np.uint8
    assert frame.stats["gl_renderer"] and frame.stats["render_ms"] > 0
    path = tmp_path / "x.png"
    frame.save(path)
    for source in (path, io.BytesIO(frame._repr_png_())):
        with Image.open(source) as image:
            np.testing.assert_array_equal(np.asarray(image), frame.rgba)


def test_montage_lays_out_frames():
    red = np.zeros((6, 4, 4), np.float32)
    red[..., 0] = red[..., 3] = 1.0
    clear = np.zeros((6, 4, 4), np.float32)
    frames = [lic3d.Frame(red), lic3d.Frame(clear), lic3d.Frame(red)]
    sheet = np.asarray(lic3d.frame.montage(frames, columns=2, gap=2, background="white"))
    assert sheet.shape == (6 * 2 + 2, 4 * 2 + 2, 4)
    assert (sheet[:6, :4] == [255, 0, 0, 255]).all()  # first tile
    assert (sheet[:6, 6:] == [255, 255, 255, 255]).all()  # clear over white
    assert (sheet[8:, :4] == [255, 0, 0, 255]).all()  # third tile, second row
    assert (sheet[8:, 6:] == [255, 255, 255, 255]).all()  # empty cell: the gap
    labelled = np.asarray(lic3d.frame.montage([lic3d.Frame(np.zeros((20, 60, 4)))], labels=["x"]))
    assert labelled[..., 0].max() > 128  # the caption is drawn (anti-aliased)
    with pytest.raises(ValueError, match="frames must all have one size"):
        lic3d.frame.montage([lic3d.Frame(red), lic3d.Frame(np.zeros((2, 2, 4)))])
    with pytest.raises(ValueError, match="labels must have one entry per frame"):
        lic3d.frame.montage(frames, labels=["a"])


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"ray_step": 0}, "ray_step must be > 0"),
        ({"ray_step": 1e-9}, "ray_step must be >= .* samples along its diagonal.*; got 1e-09$"),
        ({"noise_scale": 2e-6}, r"ray_step must be >= .*; got 2e-06 \(noise_scale, the default"),
        ({"early_termination": 0}, "early_termination must be >= 1e-06"),
        ({"early_termination": 1.5}, "early_termination must be <= 1"),
        ({"background": "no-such-colour"}, "background must be None, a colour name"),
        ({"background": (1, 2, 3)}, r"background must be None, a colour name, or 3-4 floats"),
        ({"transfer": "magma"}, "transfer must be a lic3d.TransferFunction"),
        ({"transfer": OPAQUE, "colormap": "magma"}, "give either transfer or colormap"),
        ({"colormap": "no-such-map"}, "colormap must be one of magma, inferno"),
        ({"camera": (0, 0, 1)}, "camera must be a lic3d.Camera"),
        ({"jitter": 1}, "jitter must be True or False"),
        ({"counters": "yes"}, "counters must be True or False"),
        ({"kernel": "triangle"}, "kernel must be one of 'gaussian', 'box', 'tent'"),
        ({"texture_format": "u1"}, "texture_format must be one of 'rgba8', 'rgba16f', 'rgba32f'"),
    ],
)
def test_render_option_errors(renderer, tornado_small, options, match):
    with pytest.raises(ValueError, match=match):
        renderer.render(tornado_small, **options)


def test_size_errors():
    with pytest.raises(ValueError, match=r"size\[0\] \(width\) must be an integer in \[1, 16384\]"):
        lic3d.Renderer(size=(0, 10))
    with pytest.raises(ValueError, match=r"size must be \(width, height\)"):
        lic3d.Renderer(size="big")


def test_transfer_function_errors():
    with pytest.raises(ValueError, match=r"opacity values must be in \[0, 1\]"):
        TransferFunction(opacity=[0, 2])
    with pytest.raises(ValueError, match="density_opacity must be a 1D table"):
        TransferFunction(density_opacity=[[0, 1]])
    with pytest.raises(ValueError, match="value_range must satisfy lo < hi"):
        TransferFunction(value_range=(1, 1))
    with pytest.raises(ValueError, match=r"colormap array must have shape \(m, 3\)"):
        TransferFunction(colormap=np.zeros((4, 2)))


def test_reference_images(renderer, compare_reference):
    """Three small scenes covering both projections, every format, integrator and kernel."""
    tornado = lic3d.datasets.tornado((32, 32, 32))
    compare_reference("tornado_default", renderer.render(tornado).rgba)
    rotation = lic3d.datasets.rotation((16, 16, 16), axis=(1, 1, 0))
    cam = Camera.orbit(rotation, azimuth=-40, elevation=35, projection="orthographic")
    frame = renderer.render(
        rotation,
        camera=cam,
        integrator="rk4",
        texture_format="rgba8",
        background="white",
        noise_scale=1 / 40,
        transfer=TransferFunction(
            colormap="viridis", opacity=lic3d.transfer.piecewise([(0.2, 0), (0.7, 0.8)])
        ),
    )
    compare_reference("rotation_ortho_rk4_rgba8", frame.rgba)
    uniform = lic3d.datasets.uniform((8, 8, 8), direction=(1, 1, 0.3))
    inside = Camera((0.5, 0.1, 0.4), (0.6, 0.9, 0.5), fov=70)
    frame = renderer.render(
        uniform,
        camera=inside,
        kernel="box",
        integrator="midpoint",
        texture_format="rgba32f",
        transfer=TransferFunction(opacity=[0.3, 0.3]),
        noise_scale=1 / 80,
    )
    compare_reference("uniform_inside_box_midpoint", frame.rgba)


def test_two_step_pipeline_matches_on_the_fly(renderer):
    """rho precomputed at every node (the two-step pipeline) and then interpolated gives nearly
    the on-the-fly image when the grid resolves the noise, without a single LIC at render time;
    its cost is one LIC per node."""
    field = lic3d.datasets.tornado((40, 40, 40))
    opts = dict(noise_scale=3 / 39, lic_steps=8)  # 3 grid cells per noise voxel
    volume = renderer.lic_volume(field, **opts)
    assert volume.shape == field.shape
    two_step = renderer.render(field, lic_volume=volume, counters=True, **opts)
    on_the_fly = renderer.render(field, counters=True, **opts)
    assert two_step.stats["lic_evaluations"] == 0 < on_the_fly.stats["lic_evaluations"]
    assert lic3d.metrics.ssim(two_step, on_the_fly) > 0.9
    with pytest.raises(ValueError, match=r"lic_volume must be finite with the field's shape"):
        renderer.render(field, lic_volume=volume[:-1])


def test_gpu_time_is_a_time_or_none():
    """moderngl reads a timer query's result in 32 bits: a saturated value (4.29 s; llvmpipe
    gives it for the first query of a context) is no time at all, so it is reported as None."""
    field = lic3d.datasets.abc(8)
    with lic3d.Renderer(size=(16, 16)) as r:
        for method in ("raycast", "slicing", "raycast"):
            ms = r.render(field, lic_steps=2, method=method).stats["gpu_time_ms"]
            assert ms is None or 0.0 <= ms < 4294.0
