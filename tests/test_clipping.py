"""Clipping planes and the clipping box (lic3d.clipping): applied to each ray's interval."""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import Camera, VectorField

FIELD = lic3d.datasets.tornado(24)
CAMERA = Camera.orbit(FIELD, distance=3.0)
CASES = {
    "plane": dict(clip_planes=[((0.5, 0.5, 0.5), (1, 0, 0))]),
    "box": dict(clip_box=((0.2, 0.1, 0.0), (0.8, 0.7, 0.6))),
    "both": dict(
        clip_planes=[((0.5, 0.5, 0.5), (1, 1, 0)), ((0.5, 0.5, 0.3), (0, 0, -1))],
        clip_box=((0.0, 0.0, 0.0), (1.0, 1.0, 0.9)),
    ),
}


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
@pytest.mark.parametrize("case", list(CASES))
def test_gpu_matches_the_reference(case, empty_space, mode):
    opts = dict(camera=CAMERA, lic_steps=6, noise_mode=mode, empty_space=empty_space)
    with lic3d.Renderer(size=40) as r:
        gpu = r.render(FIELD, counters=True, **CASES[case], **opts)
        whole = r.render(FIELD, counters=True, **opts)
    ref = lic3d.reference.render(FIELD, size=(40, 40), **CASES[case], **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3  # measured 2.8e-5
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
    assert gpu.stats["lic_evaluations"] < 0.8 * whole.stats["lic_evaluations"]
    if empty_space != "layers":  # the layer pass skips leading empty samples uncounted
        assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]
    assert np.abs(gpu.pixels - whole.pixels).max() > 0.1


def _half_field() -> VectorField:
    """Uniform flow along y where x < 0.5, still (transparent) elsewhere."""
    n = 16
    v = np.zeros((n, n, n, 3), np.float32)
    v[:, :, : n // 2] = (0.0, 1.0, 0.0)
    return VectorField(v, spacing=1 / (n - 1))


def test_clipping_away_all_visible_flow_costs_nothing(renderer):
    """The plane x = 0.55 removing x < 0.55, where all the flow is: an empty image and no LIC
    (what is kept is still and transparent)."""
    field = _half_field()
    plane = dict(clip_planes=[((0.55, 0.0, 0.0), (-1.0, 0.0, 0.0))])  # flow fades by 8/15
    frame = renderer.render(field, counters=True, **plane)
    assert frame.rgba[..., 3].max() == 0
    assert frame.stats["lic_evaluations"] == 0
    assert renderer.render(field, counters=True).stats["lic_evaluations"] > 0
    # without any culling every kept sample costs a LIC: only those of the kept half
    kept = renderer.render(field, counters=True, culling="none", **plane).stats
    whole = renderer.render(field, counters=True, culling="none").stats
    assert kept["lic_evaluations"] == kept["ray_samples"] < 0.6 * whole["ray_samples"]


def test_a_plane_through_the_middle_halves_the_samples(renderer):
    """Orthographic rays straight down z through the unit box; the plane z = 0.5 keeps the
    lower half: each ray's interval halves, and so do its samples (within one per ray)."""
    field = lic3d.datasets.uniform((9, 9, 9), direction=(1, 0, 0))
    camera = Camera(
        (0.5, 0.5, 3.0), (0.5, 0.5, 0.5), view_up=(0, 1, 0),
        projection="orthographic", parallel_scale=0.45,
    )  # fmt: skip
    opts = dict(camera=camera, counters=True, culling="none", noise_mode="fixed", lic_steps=3)
    whole = renderer.render(field, **opts).stats["ray_samples"]
    half = renderer.render(field, clip_planes=[((0.0, 0.0, 0.5), (0.0, 0.0, 1.0))], **opts).stats[
        "ray_samples"
    ]
    rays = 48 * 48
    assert abs(half - whole / 2) <= rays, (whole, half)


def test_a_camera_inside_a_clipped_region_sees_the_cut_face(renderer):
    """The eye inside the box at x = 0.2 looking along +x, the plane x = 0.4 removing the
    eye's side: rays start on the cut, so the image shows the volume from the cut on. A clip
    box keeping x >= 0.4 (the other mechanism) gives the same image, the unclipped view from
    inside another one."""
    field = lic3d.datasets.uniform((16, 16, 16), direction=(0, 1, 0.3))
    camera = Camera((0.2, 0.5, 0.5), (0.9, 0.5, 0.5), fov=50)
    transfer = lic3d.TransferFunction(opacity=[0.3, 0.3])
    opts = dict(camera=camera, noise_mode="fixed", transfer=transfer)
    clipped = renderer.render(field, clip_planes=[((0.4, 0.5, 0.5), (-1.0, 0.0, 0.0))], **opts)
    assert clipped.rgba[..., 3].mean() > 100
    boxed = renderer.render(field, clip_box=((0.4, -1.0, -1.0), (2.0, 2.0, 2.0)), **opts)
    assert np.abs(boxed.pixels - clipped.pixels).max() < 2e-3
    ref = lic3d.reference.render(
        field, size=(48, 48), clip_planes=[((0.4, 0.5, 0.5), (-1.0, 0.0, 0.0))], **opts
    )
    assert np.abs(clipped.pixels - ref.pixels).max() < 1e-3
    inside = renderer.render(field, **opts)
    assert np.abs(inside.pixels - clipped.pixels).max() > 0.1


def test_clipping_defaults_compile_nothing():
    """No plane, no plane code; a clip box is only other values of the ray box's uniforms."""
    from lic3d.gpu.programs import RaycastVariant

    opts = lic3d.options.resolve_render(FIELD)
    assert RaycastVariant.of(opts, lic_volume=False).defines()["CLIP_PLANES"] == 0
    clipped = lic3d.options.resolve_render(FIELD, **CASES["both"])
    assert RaycastVariant.of(clipped, lic_volume=False).defines()["CLIP_PLANES"] == 2
    boxed = lic3d.options.resolve_render(FIELD, **CASES["box"])
    assert RaycastVariant.of(boxed, lic_volume=False) == RaycastVariant.of(opts, lic_volume=False)


def test_cli_clip_flags(tmp_path, capsys):
    """--clip-plane (repeatable) and --clip-box reach the renderer: the library's image."""
    from PIL import Image

    from lic3d import cli

    out = tmp_path / "cut.png"
    common = ["render", "tornado", "--shape", "12", "--size", "24", "--lic-steps", "4"]
    flags = ["--clip-plane", "0.5,0.5,0.5,1,0,0", "--clip-plane", "0.5,0.5,0.2,0,0,-1"]
    flags += ["--clip-box", "0,0,0,1,1,0.8"]
    assert cli.main([*common, *flags, "--out", str(out), "-q"]) == 0
    frame = lic3d.render(
        lic3d.datasets.tornado((12, 12, 12)), size=24, lic_steps=4, background="black",
        clip_planes=[((0.5, 0.5, 0.5), (1, 0, 0)), ((0.5, 0.5, 0.2), (0, 0, -1))],
        clip_box=((0, 0, 0), (1, 1, 0.8)),
    )  # fmt: skip
    np.testing.assert_array_equal(np.asarray(Image.open(out).convert("RGB")), frame.rgba[..., :3])
    bad = [*common, "--clip-plane", "0,0,0,0,0,0", "--out", str(out), "-q"]
    assert cli.main(bad) == 2
    assert "--clip-plane[0] normal must be a non-zero vector" in capsys.readouterr().err


def test_a_clip_box_that_misses_the_field_keeps_nothing(renderer):
    """A clip box beside the domain (its part in the domain is empty, lo > hi on x) renders
    nothing, on the GPU and in the reference; one that holds the domain changes nothing."""
    opts = dict(camera=CAMERA, lic_steps=4, counters=True)
    beside = dict(clip_box=((1.5, 0.0, 0.0), (2.5, 1.0, 1.0)))
    frame = renderer.render(FIELD, **beside, **opts)
    assert frame.rgba[..., 3].max() == 0 and frame.stats["ray_samples"] == 0
    ref = lic3d.reference.render(FIELD, size=(12, 12), **beside, **opts)
    assert ref.pixels[..., 3].max() == 0 and ref.stats["ray_samples"] == 0
    around = renderer.render(FIELD, clip_box=((-1, -1, -1), (2, 2, 2)), **opts)
    assert np.abs(around.pixels - renderer.render(FIELD, **opts).pixels).max() < 1e-6
