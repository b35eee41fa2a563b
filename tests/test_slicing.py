"""The slicing renderer (method="slicing"): the same image as the ray caster where both take the
same samples, within a stated tolerance where they do not, and culling proved by counters."""

import numpy as np
import pytest

import lic3d
from lic3d import Camera, TransferFunction
from lic3d.gpu.programs import SlabMaskVariant, SlicingVariant
from lic3d.options import resolve_render

SLICING = dict(method="slicing", target_format="rgba32f")


def rgba(frame) -> np.ndarray:
    return np.asarray(frame.rgba, dtype=np.float64) / 255.0


def counts(frame) -> dict:
    return {k: frame.stats[k] for k in ("ray_samples", "lic_evaluations", "lic_steps")}


@pytest.fixture(scope="module")
def abc():
    return lic3d.datasets.abc(16)


@pytest.fixture(scope="module")
def face_on(abc):
    """Orthographic, straight at the box's y = 0 face: every ray enters at the same depth, so
    the slabs' samples are the ray caster's samples."""
    return Camera.orbit(abc, azimuth=0, elevation=0, projection="orthographic")


FEATURES = [
    {},
    {"noise_mode": "fixed"},
    {"culling": "ert"},
    {"culling": "none"},
    {"lighting": "gradient"},
    {"lighting": "banks"},
    {"color_by": "speed", "color_mode": "blend"},
    {"slices": [lic3d.Slice.axis("y", 0.6)]},
    {"clip_planes": [((0.5, 0.5, 0.5), (1.0, 0.0, 0.0))], "clip_caps": True},
    {"transfer": "opaque"},
    {"importance": "lambda2"},
]


@pytest.mark.parametrize("options", FEATURES, ids=lambda o: ",".join(o) or "default")
def test_face_on_slicing_is_the_ray_caster(renderer, abc, face_on, options):
    """Where the samples coincide, the images and every counter agree: the mask pass culls
    exactly the samples the ray caster's importance check and early termination skip."""
    kw = dict(camera=face_on, lic_steps=6, counters=True, **options)
    ray = renderer.render(abc, **kw)
    slab = renderer.render(abc, **kw, **SLICING)
    np.testing.assert_allclose(rgba(slab), rgba(ray), atol=1.5 / 255)
    assert counts(slab) == counts(ray)
    assert slab.stats["method"] == "slicing" and ray.stats["method"] == "raycast"


def test_obstacles_and_pathlines_face_on(renderer):
    field = lic3d.datasets.sphere_potential_flow((16, 16, 16), obstacle=True)
    cam = Camera.orbit(field, azimuth=0, elevation=0, projection="orthographic")
    kw = dict(camera=cam, lic_steps=6, obstacles="show", counters=True)
    ray, slab = renderer.render(field, **kw), renderer.render(field, **kw, **SLICING)
    np.testing.assert_allclose(rgba(slab), rgba(ray), atol=1.5 / 255)
    assert counts(slab) == counts(ray)
    base = lic3d.datasets.abc(12)
    # culling="none" has no mask: the LIC also behind the body (unseen), where rays stop
    kw["culling"] = "none"
    ray, slab = renderer.render(field, **kw), renderer.render(field, **kw, **SLICING)
    np.testing.assert_allclose(rgba(slab), rgba(ray), atol=1.5 / 255)
    assert slab.stats["lic_evaluations"] > ray.stats["lic_evaluations"]
    seq = lic3d.FieldSequence.from_array(
        np.stack([base.data * (1 + 0.3 * k) for k in range(3)]),
        times=[0.0, 0.5, 1.0],
        spacing=base.spacing,
    )
    cam = Camera.orbit(seq[0], azimuth=0, elevation=0, projection="orthographic")
    kw = dict(camera=cam, lic_steps=6, lines="pathline", frame=1)
    ray, slab = renderer.render(seq, **kw), renderer.render(seq, **kw, **SLICING)
    np.testing.assert_allclose(rgba(slab), rgba(ray), atol=1.5 / 255)


SCENES = {
    # (camera, transfer): perspective and orthographic; semi-transparent and opaque
    "perspective-semi": (dict(), "semi-transparent"),
    "orthographic-opaque": (dict(projection="orthographic", azimuth=35, elevation=25), "opaque"),
    "perspective-opaque": (dict(azimuth=-50, elevation=40), "opaque"),
}


def _mean_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max(axis=-1).mean())


@pytest.mark.parametrize("scene", SCENES)
def test_slicing_matches_ray_casting_as_closely_as_resampling(scene):
    """Slabs sample planes of equal eye depth, the ray caster equal steps from each ray's
    entry: both sample the same volume at points up to a step apart (each jittered per pixel),
    so they differ as a sampling of it does. Stated tolerance: the mean over pixels of the
    largest channel difference is at most 1.5x what the ray caster itself changes by with
    another jitter pattern (jitter=False), and it shrinks with the step (below 0.6x at a
    quarter of the step). Measured: 1.0-1.3x, and 0.2-0.45x at a quarter step."""
    field = lic3d.datasets.tornado((24, 24, 24))
    orbit, transfer = SCENES[scene]
    cam = Camera.orbit(field, **orbit)
    step = resolve_render(field).ray_step
    diffs = []
    with lic3d.Renderer(size=(64, 64)) as r:
        for ray_step in (step, step / 4):
            kw = dict(camera=cam, transfer=transfer, lic_steps=8, ray_step=ray_step)
            ray = rgba(r.render(field, **kw))
            resampled = rgba(r.render(field, **kw, jitter=False))
            slab = rgba(r.render(field, **kw, method="slicing"))
            assert ray[..., 3].mean() > 0.1  # the scene covers the image
            diffs.append(_mean_diff(slab, ray))
            assert diffs[-1] <= 1.5 * _mean_diff(resampled, ray) + 1e-3
    assert diffs[1] < 0.6 * diffs[0]


def test_target_formats(renderer, abc):
    """16-bit float blends like 32-bit to its precision; 8-bit fixed point (the paper's
    standard framebuffer) is coarser."""
    kw = dict(lic_steps=6, method="slicing")
    exact = rgba(renderer.render(abc, **kw, target_format="rgba32f"))
    half = rgba(renderer.render(abc, **kw))
    byte = rgba(renderer.render(abc, **kw, target_format="rgba8"))
    err_half, err_byte = np.abs(half - exact).mean(), np.abs(byte - exact).mean()
    assert err_half < 1.5e-3
    assert err_byte > err_half and err_byte < 0.03
    assert renderer.render(abc, **kw).stats["target_format"] == "rgba16f"


def test_mask_culls_and_early_z_skips_the_colour_pass(renderer, abc):
    """LIC evaluations: every sample without a mask, those the mask keeps with one; the
    culled fragments add up with the kept ones to the mask's fragments."""
    kw = dict(lic_steps=6, counters=True, method="slicing", transfer="opaque")
    brute = renderer.render(abc, **kw, culling="none")
    ert = renderer.render(abc, **kw, culling="ert")
    full = renderer.render(abc, **kw, culling="full")
    assert brute.stats["lic_evaluations"] == brute.stats["ray_samples"]
    assert brute.stats["culled_fragments"] == 0
    assert ert.stats["lic_evaluations"] < 0.5 * brute.stats["lic_evaluations"]
    assert full.stats["lic_evaluations"] <= ert.stats["lic_evaluations"]
    assert full.stats["culled_fragments"] > 0
    np.testing.assert_allclose(rgba(full), rgba(brute), atol=0.02)


def test_transparent_everywhere_runs_no_lic(renderer, abc):
    clear = TransferFunction(opacity=[0.0, 0.0])
    frame = renderer.render(abc, transfer=clear, counters=True, lic_steps=6, method="slicing")
    assert frame.stats["lic_evaluations"] == 0
    assert frame.stats["culled_fragments"] > 0
    assert not np.asarray(frame.rgba)[..., 3].any()


def test_variants_compile_out_what_the_scene_does_not_use(abc):
    plain = resolve_render(abc, method="slicing", culling="none")
    full = resolve_render(abc, method="slicing")
    colour = SlicingVariant.of(full).defines()
    assert not colour["CULL_ERT"] and not colour["CULL_IMPORTANCE"]  # the mask's job
    assert colour["MASKED"] and not SlicingVariant.of(plain).defines()["MASKED"]
    mask = SlabMaskVariant.of(full).defines()
    assert mask["MASK_ERT"] and mask["MASK_IMPORTANCE"] and not mask.get("SLICES")
    assert not SlabMaskVariant.of(resolve_render(abc, method="slicing", culling="ert")).defines()[
        "MASK_IMPORTANCE"
    ]


def test_no_reupload_smaller_size_and_progress(renderer, abc):
    kw = dict(lic_steps=6, method="slicing")
    renderer.render(abc, **kw)
    seen = []
    again = renderer.render(abc, **kw, progress=lambda done, total: seen.append((done, total)))
    assert again.stats["uploads"] == []
    assert seen and seen[-1][0] == seen[-1][1] == again.stats["passes"]
    small = renderer.render(abc, **kw, size=(24, 16))
    assert np.asarray(small.rgba).shape == (16, 24, 4)
    ray_small = renderer.render(abc, lic_steps=6, size=(24, 16))
    assert _mean_diff(rgba(small), rgba(ray_small)) < 0.05


def test_degenerate_views_are_finite(renderer, abc):
    inside = Camera((3.0, 3.0, 3.0), (3.0, 4.0, 3.0), view_up=(0, 0, 1))
    frame = renderer.render(abc, camera=inside, lic_steps=4, method="slicing")
    ray = renderer.render(abc, camera=inside, lic_steps=4)
    assert np.asarray(frame.rgba)[..., 3].mean() > 100  # the box surrounds the eye
    assert _mean_diff(rgba(frame), rgba(ray)) < 0.05
    empty = renderer.render(
        abc, clip_box=((10, 10, 10), (11, 11, 11)), method="slicing", counters=True
    )
    assert empty.stats["slabs"] == 0 and empty.stats["lic_evaluations"] == 0
    assert not np.asarray(empty.rgba)[..., 3].any()
    behind = Camera((3.0, -1.0, 3.0), (3.0, -2.0, 3.0), view_up=(0, 0, 1))  # looking away
    assert not np.asarray(renderer.render(abc, camera=behind, method="slicing").rgba)[..., 3].any()


def test_bad_combinations(renderer, abc):
    with pytest.raises(ValueError, match="lic_volume is the ray caster's"):
        renderer.render(abc, method="slicing", lic_volume=np.zeros(abc.shape, np.float32))


REFERENCE_CASES = {
    "perspective-adaptive": dict(),
    "orthographic-oblique": dict(camera="ortho"),
    "fixed-gradient-lit": dict(noise_mode="fixed", lighting="gradient"),
    "clip-cap-slice": dict(
        clip_planes=[((3.0, 3.0, 3.0), (1.0, 0.4, 0.2))],
        clip_caps=True,
        slices=[lic3d.Slice.axis("z", 0.3)],
    ),
    "ert-semi": dict(culling="ert", transfer="semi-transparent"),
}


@pytest.mark.parametrize("case", REFERENCE_CASES)
def test_gpu_slicing_matches_the_reference(renderer, abc, case):
    """Where the samples do not coincide with the ray caster's (any oblique view), the GPU's
    slicing renderer draws the float64 reference's slabs: the same samples, the same image to
    float32 precision, the same counts (measured: equal; float32 ties at an interval's end
    could move one)."""
    opts = dict(REFERENCE_CASES[case])
    camera = Camera.orbit(abc, azimuth=40, elevation=25)
    if opts.pop("camera", None) == "ortho":
        camera = Camera.orbit(abc, azimuth=-30, elevation=50, projection="orthographic")
    opts.update(camera=camera, lic_steps=6, counters=True, method="slicing")
    gpu = renderer.render(abc, **opts, target_format="rgba32f")
    ref = lic3d.reference.render(abc, size=(48, 48), **opts)
    assert gpu.rgba[..., 3].any()
    assert np.abs(gpu.pixels - ref.pixels).max() < 5e-4  # measured 1e-5 to 7e-5
    for key in ("ray_samples", "lic_evaluations"):
        assert abs(gpu.stats[key] - ref.stats[key]) <= 2 + 1e-4 * ref.stats[key], key


def test_eye_on_a_box_corner_draws_every_slab(renderer, abc):
    """The eye on a corner of the box (three face planes through it): every slab is drawn, as
    the reference draws it (its polygons were lost to rounding: whole slabs missing)."""
    corner = np.array(abc.origin) + (np.array(abc.shape[:3]) - 1) * np.array(abc.spacing)
    camera = Camera(tuple(corner), tuple(corner / 2.0), view_up=(0, 0, 1))
    opts = dict(camera=camera, lic_steps=2, counters=True, method="slicing")
    gpu = renderer.render(abc, **opts, target_format="rgba32f", size=(24, 20))
    ref = lic3d.reference.render(abc, size=(24, 20), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 5e-4
    assert abs(gpu.stats["ray_samples"] - ref.stats["ray_samples"]) <= 2


def test_a_smaller_render_and_the_viewer_abort():
    """``size=`` smaller than the renderer (the viewer's preview) draws the same slabs as a
    renderer of that size, and the viewer's progress callback stops a slicing render at a
    group of slabs, after which the next render is whole."""
    field = lic3d.datasets.tornado(16)
    kw = dict(lic_steps=4, noise_mode="fixed", method="slicing", counters=True)
    with lic3d.Renderer(size=(40, 32)) as big:
        whole = big.render(field, **kw)
        small = big.render(field, size=(20, 12), **kw)
        again = big.render(field, **kw)
    with lic3d.Renderer(size=(20, 12)) as r:
        want = r.render(field, **kw)
    np.testing.assert_array_equal(small.pixels, want.pixels)
    assert small.stats["lic_evaluations"] == want.stats["lic_evaluations"]
    np.testing.assert_array_equal(again.pixels, whole.pixels)
    with lic3d.viewer(field, size=64, threaded=False, coarse=1, **kw) as v:
        original, calls = v.renderer.render, []

        def render(f, progress=None, **opts):  # a change arrives as the full image starts
            v.set(azimuth=45)

            def counted(done, total):
                calls.append((done, total))
                progress(done, total)

            return original(f, progress=counted, **opts)

        v.renderer.render = render
        v.process()
        assert v.stats["aborted"] == 1 and v.frame is None
        assert len(calls) == 1 and calls[0][0] < calls[0][1]  # stopped at the first group
        v.renderer.render = original
        v.wait()
        cam = v.camera()
        np.testing.assert_array_equal(
            v.frame.pixels, lic3d.render(field, camera=cam, size=64, **kw).pixels
        )
