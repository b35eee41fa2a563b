"""Culling modes and empty-space skipping, proved by counters."""

import zlib

import numpy as np
import pytest

import lic3d
from lic3d import Camera, TransferFunction, VectorField
from lic3d.gpu import current
from lic3d.importance import resolve_importance
from lic3d.passes.empty_space import brick_occupancy, brick_ranges, brick_shape, max_opacity
from lic3d.transfer import piecewise

OPAQUE = TransferFunction(opacity=[1.0, 1.0], density_opacity=[1.0, 1.0])
CLEAR = TransferFunction(opacity=[0.0, 0.0])
MODES = [
    ("none", "none"),
    ("ert", "none"),
    ("full", "none"),
    ("full", "bricks"),
    ("full", "layers"),
]


def counts(frame):
    return {k: frame.stats[k] for k in ("ray_samples", "lic_evaluations", "lic_steps")}


@pytest.fixture(scope="module")
def hand_scene():
    """4 x 4 orthographic rays straight down z through a unit box of +x flow, no jitter.

    Each ray enters at z = 1 and leaves at z = 0: with a ray step of 0.3 it has samples at
    t = 0, 0.3, 0.6, 0.9 (4 of them). The LIC (5 steps of 0.01 along x from x in
    [0.125, 0.875]) never leaves the domain, so every LIC takes exactly 2 * 5 steps. Fixed
    noise: the footprint (a quarter of the box per pixel) would make adaptive steps 5 times
    as long.
    """
    field = lic3d.datasets.uniform((5, 5, 5), direction=(1, 0, 0))
    cam = Camera(
        (0.5, 0.5, 3.0),
        (0.5, 0.5, 0.5),
        view_up=(0, 1, 0),
        projection="orthographic",
        parallel_scale=0.5,
    )
    opts = dict(
        camera=cam,
        ray_step=0.3,
        lic_steps=5,
        lic_step=0.01,
        jitter=False,
        counters=True,
        noise_scale=0.05,
        noise_mode="fixed",
    )
    with lic3d.Renderer(size=(4, 4)) as r:
        yield r, field, opts


@pytest.mark.parametrize(
    ("transfer", "culling", "expected"),
    [
        # transparent: only "none" and "ert" compute LICs (at all 4 samples of 16 rays)
        (CLEAR, "none", (64, 64, 640)),
        (CLEAR, "ert", (64, 64, 640)),
        (CLEAR, "full", (64, 0, 0)),
        # opaque: the first sample of each ray terminates it, except without culling
        (OPAQUE, "none", (64, 64, 640)),
        (OPAQUE, "ert", (16, 16, 160)),
        (OPAQUE, "full", (16, 16, 160)),
    ],
)
def test_counts_by_hand(hand_scene, transfer, culling, expected):
    r, field, opts = hand_scene
    frame = r.render(field, transfer=transfer, culling=culling, empty_space="none", **opts)
    assert tuple(counts(frame).values()) == expected


def test_empty_space_counts_by_hand(hand_scene):
    r, field, opts = hand_scene
    # all bricks empty: no sample is visited; each of the 16 rays jumps once (1 brick of 8 cells)
    bricks = r.render(field, transfer=CLEAR, empty_space="bricks", **opts)
    assert counts(bricks) == {"ray_samples": 0, "lic_evaluations": 0, "lic_steps": 0}
    assert bricks.stats["empty_space_work"] == 16
    # layers: the layer pass looks at all 4 samples of each ray, the LIC pass at none
    layers = r.render(field, transfer=CLEAR, empty_space="layers", **opts)
    assert layers.stats["ray_samples"] == 0 and layers.stats["empty_space_work"] == 64
    # opaque: the layer pass stops at the first sample, the LIC pass takes one per ray
    layers = r.render(field, transfer=OPAQUE, empty_space="layers", **opts)
    assert layers.stats["empty_space_work"] == 16 and layers.stats["ray_samples"] == 16


@pytest.mark.parametrize("transfer", [None, OPAQUE, TransferFunction(opacity=[0.05, 0.05])])
def test_modes_are_ordered_and_agree(renderer, tornado_small, transfer):
    """none >= ert >= full in work; every mode gives the same image (up to what early ray
    termination leaves behind, < 1 - 0.99 in alpha); the empty-space variants of full are
    bit-identical to full without them."""
    kw = {} if transfer is None else {"transfer": transfer}
    frames = {
        m: renderer.render(tornado_small, culling=m[0], empty_space=m[1], counters=True, **kw)
        for m in MODES
    }
    evals = [frames[m].stats["lic_evaluations"] for m in MODES[:3]]
    samples = [frames[m].stats["ray_samples"] for m in MODES]
    assert evals[0] >= evals[1] >= evals[2]
    assert samples[0] >= samples[1] >= samples[2] >= max(samples[3], samples[4])
    full = frames[("full", "none")]
    for m in MODES[3:]:
        assert frames[m].pixels.tobytes() == full.pixels.tobytes(), m
        assert counts(frames[m])["lic_evaluations"] == full.stats["lic_evaluations"]
    for m in MODES[:2]:
        assert np.abs(frames[m].pixels - full.pixels).max() <= 0.0101


@pytest.mark.parametrize("culling", ["none", "ert", "full"])
def test_counts_match_the_reference(tornado_small, culling):
    with lic3d.Renderer(size=(20, 20)) as r:
        gpu = r.render(
            tornado_small, culling=culling, empty_space="none", counters=True, lic_steps=6
        )
    ref = lic3d.reference.render(tornado_small, size=(20, 20), culling=culling, lic_steps=6)
    for key, value in counts(gpu).items():
        assert value == pytest.approx(ref.stats[key], rel=2e-3), key
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3


def test_layer_pass_compiles_once_for_all_integrators(tornado_small):
    with lic3d.Renderer(size=8) as r:
        r.render(tornado_small, empty_space="layers")
        assert r.compiles == 3  # field encoding + layer pass + euler ray caster
        r.render(tornado_small, empty_space="layers", integrator="rk4")
        assert r.compiles == 4  # the rk4 ray caster; the layer pass is reused


def test_layers_with_multi_pass_rays(renderer, tornado_small):
    """Layer slabs and ray segments interleave: still bit-identical."""
    single = renderer.render(tornado_small, empty_space="layers")
    budget = renderer.loop_budget
    try:
        renderer.loop_budget = 61 * 5 + 3  # 5 samples per LIC pass, 4 slabs per layer draw
        multi = renderer.render(tornado_small, empty_space="layers", counters=True)
    finally:
        renderer.loop_budget = budget
    assert multi.stats["passes"] > 10
    assert multi.pixels.tobytes() == single.pixels.tobytes()


def test_skipping_saves_time_on_a_mostly_empty_scene():
    """A small opaque blob in a large empty box: bricks visit a small fraction of the samples
    (the counters prove the skipping; the time follows)."""
    n = 48
    data = np.zeros((n, n, n, 3), dtype=np.float32)
    data[20:28, 20:28, 20:28] = (0.0, 0.0, 1.0)
    field = VectorField(data, spacing=1 / (n - 1))
    blob = TransferFunction(opacity=piecewise([(0.0, 0.0), (0.5, 1.0)]), density_opacity=[1, 1])
    with lic3d.Renderer(size=(32, 32)) as r:
        plain = r.render(field, transfer=blob, empty_space="none", counters=True)
        bricks = r.render(field, transfer=blob, empty_space="bricks", counters=True)
    assert bricks.pixels.tobytes() == plain.pixels.tobytes()
    assert bricks.stats["ray_samples"] < 0.2 * plain.stats["ray_samples"]


# -- brick occupancy -----------------------------------------------------------------------------
def occupancy(renderer, field, fmt, tf, importance=None):
    importance = resolve_importance(field, importance)
    with current(renderer.ctx):
        lo, hi = brick_ranges(renderer.gpu, field, fmt, importance)
    return brick_occupancy(lo, hi, tf, importance)


def test_occupancy_is_conservative(renderer):
    """Every point whose importance opacity is > 0 lies in an occupied brick."""
    rng = np.random.default_rng(3)
    data = rng.normal(size=(19, 23, 29, 3)) * (rng.random((19, 23, 29, 1)) > 0.7)
    data[:, :, 12:] = 0.0  # no flow beyond x = 12 cells: those bricks must come out empty
    field = VectorField(data, spacing=(0.3, 0.2, 0.1))
    tf = TransferFunction(opacity=piecewise([(0, 0), (0.55, 0), (0.6, 1), (0.7, 0)]))
    occ = occupancy(renderer, field, "rgba16f", tf)
    assert occ.shape == brick_shape(field) == (3, 3, 4)
    assert 0 < occ.sum() < occ.size  # neither trivially full nor empty
    pts = rng.random((20000, 3)) * field.extent
    from lic3d.options import resolve_lic
    from lic3d.reference.lic import Scene as _Scene

    scene = _Scene(field, resolve_lic(field, texture_format="rgba16f"))
    a, b = resolve_importance(field, None).value_map(tf.value_range)
    t = np.clip(a * scene.field_at(pts / field.length_unit)[:, 3] + b, 0, 1)
    visible = lic3d.transfer.sample_lut(tf.tables()["opacity"], t) > 0
    brick = np.minimum((pts / (8 * field.spacing)).astype(int), np.array(occ.shape[::-1]) - 1)
    assert visible.any()
    assert np.all(occ[brick[visible, 2], brick[visible, 1], brick[visible, 0]] == 1)


def test_occupancy_marks_empty_regions(renderer):
    n = 33
    data = np.zeros((n, n, n, 3))
    data[:, :, 20:] = (1.0, 0.0, 0.0)  # flow only for x >= 20 cells
    field = VectorField(data)
    occ = occupancy(renderer, field, "rgba32f", TransferFunction())
    assert occ.shape == (4, 4, 4)
    np.testing.assert_array_equal(occ[:, :, :2], 0)  # cells 0..15 plus apron: still empty
    np.testing.assert_array_equal(occ[:, :, 2:], 1)


def _cpu_value_ranges(values, cells=8):
    """The brick ranges as the previous release computed them (full-resolution filters): the
    oracle of the GPU reduction."""
    from scipy import ndimage

    nz, ny, nx = values.shape
    corners = [
        values[dz : nz - 1 + dz, dy : ny - 1 + dy, dx : nx - 1 + dx]
        for dz in (0, 1)
        for dy in (0, 1)
        for dx in (0, 1)
    ]
    lo = ndimage.minimum_filter(np.minimum.reduce(corners), size=3, mode="nearest")
    hi = ndimage.maximum_filter(np.maximum.reduce(corners), size=3, mode="nearest")

    def block(a, reduce):
        a = np.pad(a, [(0, -s % cells) for s in a.shape], mode="edge")
        nb = [s // cells for s in a.shape]
        return reduce(a.reshape(nb[0], cells, nb[1], cells, nb[2], cells), axis=(1, 3, 5))

    return block(lo, np.min), block(hi, np.max)


@pytest.mark.parametrize("fmt", ["rgba8", "rgba16f", "rgba32f"])
@pytest.mark.parametrize("shape", [(2, 3, 2), (9, 17, 33), (12, 20, 27)])
@pytest.mark.parametrize("kind", ["magnitude", "array", "lambda2"])
def test_occupancy_equals_the_full_resolution_filters(renderer, fmt, shape, kind):
    """The GPU's brick ranges are those of the previous release's full-resolution filters on
    the stored values, to the bit, so the occupancy (classified from them by the same code as
    before) is identical under every transfer function."""
    rng = np.random.default_rng(zlib.crc32(repr((fmt, shape, kind)).encode()))
    data = rng.normal(size=(*shape, 3)) * (rng.random((*shape, 1)) > 0.6)
    field = VectorField(data, spacing=(0.5, 0.25, 1.0))
    importance = {"magnitude": None, "array": rng.normal(size=shape), "lambda2": "lambda2"}[kind]
    resolved = resolve_importance(field, importance)
    stored = (
        field.decoded(fmt)[..., 3] if resolved.values is None else resolved.values.astype(float)
    )
    lo, hi = _cpu_value_ranges(stored)
    with current(renderer.ctx):
        got_lo, got_hi = brick_ranges(renderer.gpu, field, fmt, resolved)
    np.testing.assert_array_equal(got_lo, lo)
    np.testing.assert_array_equal(got_hi, hi)


def test_max_opacity_of_a_peaked_table():
    table = np.zeros(256)
    table[100] = 0.5  # a spike strictly inside a range whose end values are 0
    lo, hi = np.array([0.2, 0.2, 0.5]), np.array([0.5, 0.3, 0.9])
    np.testing.assert_allclose(max_opacity(table, lo, hi), [0.5, 0.0, 0.0])


def test_empty_space_option_errors(renderer, tornado_small):
    with pytest.raises(
        ValueError, match=r"empty_space='bricks' needs culling='full'; got culling='ert'"
    ):
        renderer.render(tornado_small, culling="ert", empty_space="bricks")
    with pytest.raises(ValueError, match="culling must be one of 'none', 'ert', 'full'; got 'all'"):
        renderer.render(tornado_small, culling="all")
    with pytest.raises(ValueError, match="empty_space must be one of 'none', 'bricks', 'layers'"):
        renderer.render(tornado_small, empty_space="octree")


def test_bricks_conservative_at_an_opacity_step(renderer):
    """Importance values just below a step of the opacity table (0 -> 1 between two entries):
    the shader's float32 t may round past the step, so the occupancy must allow for it."""
    field = lic3d.datasets.tornado((17, 17, 17))
    cam = Camera.orbit(field, azimuth=40, elevation=25)
    opacity = np.zeros(256)
    opacity[103:] = 1.0
    rng = np.random.default_rng(5)
    for _ in range(6):
        lo = -3 * rng.random()
        hi = lo + 0.1 + 5 * rng.random()
        edge = np.nextafter(lo + 102 / 255 * (hi - lo), -np.inf)
        values = np.full(field.shape, lo - 1.0)
        values[4:13, 4:13, 4:13] = edge
        values[0, 0, 0] = lo - 2.0
        tf = TransferFunction(value_range=(lo, hi), opacity=opacity, density_opacity=np.ones(16))
        opts = dict(camera=cam, importance=values, transfer=tf, lic_steps=4, ray_step=0.02)
        skipped = renderer.render(field, empty_space="bricks", **opts)
        full = renderer.render(field, empty_space="none", **opts)
        np.testing.assert_array_equal(skipped.pixels, full.pixels)


@pytest.mark.parametrize("storage_nodes", [1, 40 * 24, 3 * 40 * 24])
def test_brick_ranges_in_slabs_of_bricks(renderer, monkeypatch, storage_nodes):
    """A grid whose first run would exceed a storage block is reduced in slabs of bricks along
    z (one brick layer per slab, or a few); the ranges are the same as in one piece."""
    rng = np.random.default_rng(21)
    field = VectorField(rng.normal(size=(37, 24, 40, 3)) * (rng.random((37, 24, 40, 1)) > 0.5))
    importance = resolve_importance(field, None)
    with current(renderer.ctx):
        whole = brick_ranges(renderer.gpu, field, "rgba16f", importance)
        monkeypatch.setattr(
            lic3d.gpu.resources.Resources, "storage_nodes", lambda self, b: storage_nodes
        )
        sliced = brick_ranges(renderer.gpu, field, "rgba16f", importance)
    lo, hi = _cpu_value_ranges(field.decoded("rgba16f")[..., 3])
    for got in (whole, sliced):
        np.testing.assert_array_equal(got[0], lo)
        np.testing.assert_array_equal(got[1], hi)
