"""boundary="periodic" per axis (lic3d.boundary): the grid's n nodes sample one period of length
n * spacing, streamlines wrap around, the field and importance textures wrap, the ray caster
renders one period."""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import Camera, VectorField, cli
from lic3d.boundary import domain_extent
from lic3d.derived import LocalView
from lic3d.options import MAX_RAY_SAMPLES, resolve_lic, resolve_render
from lic3d.reference.lic import Scene

N = 24
PERIOD = float(N)  # spacing 1: the period of a periodic axis
FIXED = dict(lic_steps=6, lic_step=0.5, noise_mode="fixed")


def _uniform(direction, n: int = N) -> VectorField:
    v = np.zeros((n, n, n, 3), np.float32)
    v[...] = np.asarray(direction, np.float32) / np.linalg.norm(direction)
    return VectorField(v)


def _wavy(direction, n: int = N) -> VectorField:
    """A smooth periodic flow of period n along every axis (spacing 1, no repeated node): the
    direction plus sines, so that the interpolation across the seam matters."""
    i = np.arange(n) * (2 * np.pi / n)
    z, y, x = np.meshgrid(i, i, i, indexing="ij")
    d = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    v = np.stack([d[0] + 0.3 * np.sin(y), d[1] + 0.3 * np.sin(z), d[2] + 0.3 * np.sin(x)], -1)
    return VectorField(v.astype(np.float32))


def _seam_pairs(rng, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Points just below x = PERIOD and just above x = 0 at the same (y, z)."""
    yz = rng.uniform(2.0, N - 3.0, size=(8, 2))
    below = np.column_stack([np.full(8, PERIOD - eps), yz])
    above = np.column_stack([np.full(8, eps), yz])
    return below, above


def test_probe_agrees_on_both_sides_of_the_seam(renderer):
    field = _uniform((1.0, 0.0, 0.0))
    below, above = _seam_pairs(np.random.default_rng(1), 1e-4)
    for probe in (renderer.probe, lic3d.reference.probe):
        periodic = [probe(field, p, boundary="periodic", **FIXED) for p in (below, above)]
        clamp = [probe(field, p, boundary="clamp", **FIXED) for p in (below, above)]
        assert np.abs(periodic[0] - periodic[1]).max() < 2e-3
        assert np.abs(clamp[0] - clamp[1]).mean() > 0.05


@pytest.mark.parametrize("interpolation", ["hardware", "exact"])
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize(
    "direction", [(1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.7, 0.6, 0.0), (-0.5, 0.4, -0.7)]
)
def test_gpu_probe_matches_the_reference(renderer, direction, integrator, interpolation):
    """Random points (some near the faces) of a flow that crosses the periodic faces (the
    diagonals cross two or three): the streaks wrap, on the GPU as in the reference."""
    field = _wavy(direction)
    rng = np.random.default_rng(2)
    points = np.concatenate(
        [rng.uniform(0.0, PERIOD, size=(48, 3)), rng.uniform(PERIOD - 0.6, PERIOD, size=(16, 3))]
    )
    opts = dict(boundary="periodic", integrator=integrator, interpolation=interpolation)
    opts.update(lic_steps=8, lic_step=0.7, noise_mode="fixed")
    gpu = renderer.probe(field, points, **opts)
    ref = lic3d.reference.probe(field, points, **opts)
    assert np.abs(gpu - ref).max() < 2e-3
    # the streaks did wrap: the clamped ones are different near the faces
    clamp = lic3d.reference.probe(field, points, **{**opts, "boundary": "clamp"})
    assert np.abs(clamp - ref).max() > 0.05


@pytest.mark.parametrize("orientation", ["vector", "line"])
def test_gpu_probe_matches_the_reference_adaptive(renderer, orientation):
    field = _wavy((0.5, 0.6, -0.6))
    points = np.random.default_rng(3).uniform(0.0, PERIOD, size=(64, 3))
    opts = dict(boundary="periodic", lic_steps=6, orientation=orientation, noise_mode="adaptive")
    s = np.linspace(1.0, 3.0, len(points))
    gpu = renderer.probe(field, points, s_depth=s, **opts)
    ref = lic3d.reference.probe(field, points, s_depth=s, **opts)
    assert np.abs(gpu - ref).max() < 2e-3


def test_field_interpolates_node_0_past_the_last_node():
    """Between node n - 1 and the period's end the field blends node n - 1 and node 0; a
    position a period away reads the same."""
    field = _wavy((1.0, 0.3, 0.2))
    scene = Scene(field, resolve_lic(field, boundary="periodic", texture_format="rgba32f"))
    texels = field.decoded("rgba32f")
    p = np.array([[N - 0.75, 3.0, 5.0], [-0.75, 3.0, 5.0], [N + 2.0, 3.0, 5.0]])
    got = scene.field_at(p / field.length_unit)  # local units
    expect = 0.75 * texels[5, 3, N - 1] + 0.25 * texels[5, 3, 0]
    np.testing.assert_allclose(got[0], expect, rtol=1e-6)
    np.testing.assert_allclose(got[1], expect, rtol=1e-6)
    np.testing.assert_allclose(got[2], texels[5, 3, 2], rtol=1e-6)


@pytest.mark.parametrize("boundary", ["clamp", "periodic"])
def test_trace_wraps_across_the_seam(renderer, boundary):
    """Forward traces that cross x = period: periodic ones take every step and end wrapped in
    the box; clamped ones stop at the face."""
    field = _uniform((1.0, 0.0, 0.0))
    start = np.array([[N - 2.2, 5.5, 7.25], [N - 1.4, 11.0, 3.0], [PERIOD - 0.2, 8.0, 9.0]])
    opts = dict(boundary=boundary, **FIXED)
    for trace in (renderer.trace, lic3d.reference.trace):
        end, steps = trace(field, start, **opts)
        if boundary == "periodic":
            np.testing.assert_array_equal(steps, [6, 6, 6])
            expect = np.mod(start[:, 0] + 6 * 0.5, PERIOD)
            np.testing.assert_allclose(end[:, 0], expect, atol=1e-4)
            np.testing.assert_allclose(end[:, 1:], start[:, 1:], atol=1e-4)
            assert np.all((end >= 0) & (end < PERIOD))
        else:
            np.testing.assert_array_equal(steps, [2, 0, 0])  # x stops at n - 1 = 23


def test_periodic_in_x_only_leaves_y_and_z_clamped(renderer):
    """boundary=("periodic", "clamp", "clamp"): a diagonal trace wraps in x and stops at the y
    face; the y-periodic one stops at the x face instead."""
    field = _uniform((1.0, 1.0, 0.0))
    start = np.array([[N - 1.5, N - 2.5, 6.0]])
    h = 0.5 / np.sqrt(2.0)  # per axis and step
    for trace in (renderer.trace, lic3d.reference.trace):
        end, steps = trace(field, start, boundary=("periodic", "clamp", "clamp"), **FIXED)
        assert steps[0] == 4  # y = 21.5 + k h <= 23 for k <= 4.2
        np.testing.assert_allclose(end[0, :2], [np.mod(N - 1.5 + 4 * h, N), N - 2.5 + 4 * h], 1e-4)
        _, steps = trace(field, start, boundary=("clamp", "periodic", "clamp"), **FIXED)
        assert steps[0] == 1  # x = 22.5 + k h <= 23 for k <= 1.4
    # the box of a render: one period along x only
    opts = resolve_render(field, boundary=("periodic", "clamp", "clamp"))
    np.testing.assert_allclose(
        LocalView.of(field, opts, (8, 8)).box[1] * field.length_unit, [N, N - 1, N - 1]
    )


def _abc(shape=N) -> VectorField:
    return lic3d.datasets.abc(shape, endpoint=False)


def test_abc_endpoint_false_samples_one_period():
    field = _abc(16)
    np.testing.assert_allclose(field.spacing, 2 * np.pi / 16)
    np.testing.assert_allclose(domain_extent(field, (True, True, True)), 2 * np.pi)
    default = lic3d.datasets.abc(16)
    np.testing.assert_allclose(default.extent, 2 * np.pi)  # unchanged: the last node on 2 pi
    # the node past the last one is node 0
    ahead = lic3d.datasets.abc(17)  # nodes 0 .. 2 pi, spacing 2 pi / 16
    np.testing.assert_allclose(ahead.data[:16, :16, :16], field.data, atol=1e-6)
    tg = lic3d.datasets.taylor_green(16, endpoint=False)
    np.testing.assert_allclose(tg.spacing, 2 * np.pi / 16)


def test_abc_rho_is_continuous_across_the_seam():
    """rho along lines crossing the x seam of the periodic ABC flow: the jump between the two
    points next to the seam is no larger than the largest jump between interior neighbours.
    Clamped (the last node on 2 pi, the same spacing and noise), the one-sided streaks near
    the faces jump there."""
    period = 2 * np.pi
    fields = {"periodic": _abc(), "clamp": lic3d.datasets.abc(N + 1)}
    d = fields["periodic"].spacing[0] / 64  # a sixth of a noise voxel
    x = np.mod((np.arange(-24, 24) + 0.5) * d, period)  # the seam between entries 23 and 24
    rng = np.random.default_rng(4)
    opts = dict(lic_steps=10, noise_mode="fixed")
    ratios = {}
    for boundary, field in fields.items():
        assert field.spacing[0] == pytest.approx(period / N)
        jumps = []
        for y, z in rng.uniform(0.5, 5.5, size=(6, 2)):
            pts = np.column_stack([x, np.full_like(x, y), np.full_like(x, z)])
            rho = lic3d.reference.probe(field, pts, boundary=boundary, **opts)
            step = np.abs(np.diff(rho))
            jumps.append(step[23] / np.delete(step, 23).max())
        ratios[boundary] = max(jumps)
    assert ratios["periodic"] <= 1.0
    assert ratios["clamp"] > 2.0


CAMERA_ABC = Camera.orbit(_abc(), distance=3.5 * 2 * np.pi, azimuth=35.0, elevation=25.0)


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
def test_abc_render_matches_the_reference(mode, empty_space):
    field = _abc()
    opts = dict(camera=CAMERA_ABC, lic_steps=6, noise_mode=mode, empty_space=empty_space)
    opts.update(boundary="periodic")
    with lic3d.Renderer(size=40) as r:
        gpu = r.render(field, counters=True, **opts)
        clamp = r.render(field, counters=True, **{**opts, "boundary": "clamp"})
    ref = lic3d.reference.render(field, size=(40, 40), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
    if empty_space != "layers":  # the layer pass skips leading empty samples uncounted
        assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]
        # one period: the box is one spacing longer per axis than the clamped one
        assert gpu.stats["ray_samples"] > clamp.stats["ray_samples"]
    assert np.abs(gpu.pixels - clamp.pixels).max() > 0.05


@pytest.mark.parametrize(("lighting", "orientation"), [("central", "line"), ("gradient", "vector")])
def test_abc_lit_render_matches_the_reference(lighting, orientation):
    """Lighting reads rho (central differences, positions wrapped by the LIC) or LIC(grad N)
    across the seam; orientation="line" wraps its node fetches."""
    field = _abc()
    opts = dict(camera=CAMERA_ABC, lic_steps=6, boundary="periodic", noise_mode="fixed")
    opts.update(lighting=lighting, orientation=orientation)
    with lic3d.Renderer(size=40) as r:
        gpu = r.render(field, **opts)
    ref = lic3d.reference.render(field, size=(40, 40), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3


def test_rendered_box_is_one_period():
    field = _abc(16)
    for boundary, side in (("periodic", 2 * np.pi), ("clamp", 2 * np.pi * 15 / 16)):
        opts = resolve_render(field, camera=Camera.orbit(field), boundary=boundary)
        view = LocalView.of(field, opts, (8, 8))
        np.testing.assert_allclose(view.box[1] * field.length_unit, side)
        # a ray along x through the box: from one face to the other
        q = np.array([[-1.0, 0.5, 0.5]]) / field.length_unit
        t0, t1 = view.interval(q, np.array([[1.0, 0.0, 0.0]]), np.array([-np.inf]))
        np.testing.assert_allclose((t1 - t0) * field.length_unit, side)
        assert view.schedule.max_samples == int(np.ceil(np.sqrt(3) * side / opts.ray_step)) + 2


@pytest.mark.parametrize("n", [17, 20])
def test_bricks_keep_the_seam_cells(renderer, n):
    """Flow only in the nodes of x = 0: with periodic x the seam cell (between node n - 1 and
    node 0) is visible too; bricks must not skip it, whether it lies in the last brick (n = 20)
    or past it (n = 17, n - 1 a multiple of 8)."""
    v = np.zeros((n, n, n, 3), np.float32)
    v[:, :, 0] = (0.0, 1.0, 0.0)
    field = VectorField(v)
    camera = Camera.orbit(field, distance=3.0 * n, azimuth=80.0, elevation=10.0)
    opts = dict(camera=camera, lic_steps=4, boundary="periodic", noise_mode="fixed")
    full = renderer.render(field, empty_space="none", **opts)
    bricks = renderer.render(field, empty_space="bricks", **opts)
    assert full.rgba[..., 3].max() > 0
    assert np.abs(full.pixels - bricks.pixels).max() < 1e-6
    # the seam cell is visible: more coverage than the clamped field, where only x in [0, 1]
    clamped = renderer.render(field, empty_space="bricks", **{**opts, "boundary": "clamp"})
    assert full.rgba[..., 3].astype(float).sum() > 1.3 * clamped.rgba[..., 3].astype(float).sum()


def test_importance_volume_wraps(renderer):
    """An importance volume reads node 0 in the seam cells (the texture repeats on periodic
    axes, exact interpolation wraps): GPU matches the reference."""
    field = _abc()
    values = np.random.default_rng(5).random(field.shape).astype(np.float32)
    opts = dict(camera=CAMERA_ABC, lic_steps=4, boundary="periodic", noise_mode="fixed")
    for interpolation in ("hardware", "exact"):
        opts["interpolation"] = interpolation
        gpu = renderer.render(field, importance=values, **opts)
        ref = lic3d.reference.render(field, size=(48, 48), importance=values, **opts)
        assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3


def test_colour_volume_wraps(renderer):
    field = _abc()
    values = np.random.default_rng(6).random(field.shape).astype(np.float32)
    opts = dict(camera=CAMERA_ABC, lic_steps=4, boundary="periodic", noise_mode="fixed")
    gpu = renderer.render(field, color_by=values, **opts)
    ref = lic3d.reference.render(field, size=(48, 48), color_by=values, **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 2e-3


def test_lic_volume_wraps(renderer):
    """The two-step pipeline: rho at the nodes of a periodic field (the probe's), rendered
    with the texture repeating on the periodic axes: the hardware filter and the exact one
    agree in the seam cells too."""
    field = _abc()
    opts = dict(lic_steps=4, boundary="periodic", noise_mode="fixed")
    rho = renderer.lic_volume(field, **opts)
    nodes = np.stack(np.meshgrid(*[np.arange(N)] * 3, indexing="ij")[::-1], -1).reshape(-1, 3)
    probe = renderer.probe(field, nodes * field.spacing, **opts).reshape(field.shape)
    np.testing.assert_allclose(rho, probe, atol=1e-6)
    frames = [
        renderer.render(field, camera=CAMERA_ABC, lic_volume=rho, interpolation=i, **opts)
        for i in ("hardware", "exact")
    ]
    assert np.abs(frames[0].pixels - frames[1].pixels).max() < 2e-3


def test_default_noise_covers_the_period():
    """A periodic cube's default noise tiles the period exactly (seamless noise)."""
    field = _abc(16)
    lic = resolve_lic(field, boundary="periodic")
    tile = lic.noise_scale * np.array(lic.noise.size)
    np.testing.assert_allclose(tile, 2 * np.pi)
    assert resolve_lic(field).noise_scale == pytest.approx(2 * np.pi * 15 / 16 / 256)


def test_default_boundary_is_clamp():
    field = _abc(16)
    assert resolve_lic(field).boundary == ("clamp", "clamp", "clamp")
    assert resolve_lic(field, boundary=["periodic", "clamp", "periodic"]).periodic == (
        True,
        False,
        True,
    )


def test_cli_boundary_flag(tmp_path, capsys):
    out = tmp_path / "abc.png"
    argv = ["render", "abc", "--shape", "16", "--size", "24", "--lic-steps", "4", "-q"]
    assert cli.main([*argv, "--boundary", "periodic,periodic,clamp", "-o", str(out)]) == 0
    assert out.exists()
    capsys.readouterr()
    assert cli.main([*argv, "--boundary", "wrap", "-o", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--boundary" in lines[0] and "'wrap'" in lines[0], lines


def test_ray_sample_bound_uses_the_periodic_diagonal():
    """MAX_RAY_SAMPLES bounds the samples along the diagonal of the box rendered: a step that
    a clamped 2^3 grid allows is too small for its period, twice as long per axis."""
    field = VectorField(np.ones((2, 2, 2, 3), np.float32))
    step = 1.5 * np.sqrt(3.0) / MAX_RAY_SAMPLES
    resolve_render(field, ray_step=step)
    with pytest.raises(ValueError, match=r"ray_step must be >= 3\.46e-05 for this field"):
        resolve_render(field, ray_step=step, boundary="periodic")


def test_switching_boundaries_reuses_the_field_texture():
    """The wrap mode is set on every bind: one upload of the field serves both boundaries, and
    a clamped render after a periodic one is the clamped render again."""
    field = _wavy((1.0, 0.5, 0.2), n=12)
    camera = Camera.orbit(field, distance=40.0)
    opts = dict(camera=camera, lic_steps=4, noise_mode="fixed", integrator="rk4")
    with lic3d.Renderer(size=32) as r:
        first = r.render(field, **opts)
        periodic = r.render(field, boundary="periodic", **opts)
        texture = r.gpu.resources.field(field, "rgba16f")
        assert (texture.repeat_x, texture.repeat_y, texture.repeat_z) == (True, True, True)
        again = r.render(field, **opts)
        assert (texture.repeat_x, texture.repeat_y, texture.repeat_z) == (False, False, False)
        assert r.uploads["field"] == 1
    np.testing.assert_array_equal(first.rgba, again.rgba)
    assert np.abs(first.pixels - periodic.pixels).max() > 0.05


def test_default_camera_frames_the_period():
    field = _abc(16)
    for boundary, side in (("clamp", 2 * np.pi * 15 / 16), ("periodic", 2 * np.pi)):
        camera = resolve_render(field, boundary=boundary).camera
        np.testing.assert_allclose(camera.focal_point, [side / 2] * 3)
        np.testing.assert_allclose(camera.position, Camera.orbit([[0] * 3, [side] * 3]).position)
    channel = resolve_render(field, boundary=("periodic", "clamp", "periodic")).camera
    np.testing.assert_allclose(channel.focal_point, [np.pi, np.pi * 15 / 16, np.pi])
