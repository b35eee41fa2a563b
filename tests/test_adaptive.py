"""noise_mode="adaptive": octave levels of the template chosen by the pixel footprint.

Level l reads N(2^-l (r + dr_l)); an evaluation with footprint ratio s = 2^(i + phi) blends
levels i and i + 1 with weights cos and sin of pi phi / 2 and takes LIC steps s times as long
(docs/math.md section 3). The GPU and the reference share the definition; "fixed" is untouched.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import lic3d
from lic3d import Camera
from lic3d.derived import LEVEL_SHIFTS, LEVEL_TILE_CUT, MIN_RAY_SAMPLES, Coverage, NoiseLevels

FIELD = lic3d.datasets.tornado(24)
POINTS = np.random.default_rng(1).random((300, 3)) * 0.9 + 0.05
OPTS = dict(lic_steps=10, noise_mode="adaptive")


def test_the_base_level_is_the_fixed_noise(renderer):
    """s <= 1 is level 0 with no shift and the base step: the fixed noise, bit for bit."""
    fixed = renderer.probe(FIELD, POINTS, lic_steps=10, noise_mode="fixed")
    for s in (None, 1.0, 0.25):
        np.testing.assert_array_equal(renderer.probe(FIELD, POINTS, s_depth=s, **OPTS), fixed)
    np.testing.assert_allclose(
        lic3d.reference.probe(FIELD, POINTS, s_depth=1.0, **OPTS),
        lic3d.reference.probe(FIELD, POINTS, lic_steps=10, noise_mode="fixed"),
        atol=1e-12,
    )


@pytest.mark.parametrize("s", [1.5, 2.0, 2 * math.sqrt(2), 7.3, 1000.0])
def test_probe_matches_the_reference(renderer, s):
    gpu = renderer.probe(FIELD, POINTS, s_depth=s, **OPTS)
    ref = lic3d.reference.probe(FIELD, POINTS, s_depth=s, **OPTS)
    assert np.abs(gpu - ref).max() < 1e-4  # measured 1.3e-5 (fixed: the same)
    level0 = renderer.probe(FIELD, POINTS, lic_steps=10, noise_mode="fixed")
    assert np.abs(gpu - level0).max() > 0.1  # not level 0


def test_probe_per_point_levels_and_gradient(renderer):
    """One footprint ratio per point; the gradient of level l carries its factor 2^-l."""
    s = np.geomspace(1.0, 50.0, len(POINTS))
    gpu = renderer.probe(FIELD, POINTS, s_depth=s, gradient=True, **OPTS)
    ref = lic3d.reference.probe(FIELD, POINTS, s_depth=s, gradient=True, **OPTS)
    scale = np.abs(ref[:, :3]).max()
    assert np.abs(gpu[:, :3] - ref[:, :3]).max() < 2e-3 * scale  # float32 traces
    assert np.abs(gpu[:, 3] - ref[:, 3]).max() < 1e-4
    one = lic3d.reference.probe(FIELD, POINTS[:5], s_depth=s[:5], gradient=True, **OPTS)
    np.testing.assert_allclose(one, ref[:5], atol=1e-12)  # per point, not per batch


def test_lic_step_scales_with_s(renderer):
    """The trace of one evaluation takes steps s times lic_step (straight flow: exact)."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    start = np.array([[0.1, 0.5, 0.5]])
    lic = lic3d.options.resolve_lic(field, noise_mode="adaptive", lic_steps=4, lic_step=0.02)
    scene = lic3d.reference.lic.Scene(field, lic)
    blend = scene.blend(np.array([3.0]))
    zero = np.zeros(1)
    end, steps = scene.side(start, np.array([[1.0, 0, 0]]), 1, zero, zero.copy(), blend)
    assert steps[0] == 4 and end[0, 0] == pytest.approx(0.1 + 4 * 3 * 0.02)


@pytest.mark.parametrize(
    ("projection", "lighting"),
    [("perspective", "none"), ("orthographic", "none"), ("perspective", "gradient")],
)
def test_render_matches_the_reference(renderer, projection, lighting):
    """Far (s about 3 to 5): levels, scaled steps and the unresolved layers, lit or not."""
    camera = Camera.orbit(FIELD, projection=projection, distance=6.0)
    opts = dict(noise_mode="adaptive", lic_steps=10, lighting=lighting)
    gpu = renderer.render(FIELD, camera=camera, **opts)
    ref = lic3d.reference.render(FIELD, camera=camera, size=(48, 48), **opts)
    assert gpu.rgba[..., 3].any()
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3  # measured 2e-5
    fixed = renderer.render(
        FIELD, camera=camera, lic_steps=10, lighting=lighting, noise_mode="fixed"
    )
    assert np.abs(gpu.pixels - fixed.pixels).max() > 0.1


def test_contrast_is_the_same_between_levels():
    """z = rho / rho_std has unit spread at phi = 0 and phi = 1/2 (weights cos, sin: disjoint
    bands are uncorrelated); the weights (1 - phi, phi) would lose 29% at phi = 1/2."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    rng = np.random.default_rng(0)
    pts = np.column_stack([0.45 + 0.1 * rng.random(6000), rng.random(6000), rng.random(6000)])
    opts = dict(noise_mode="adaptive", noise_scale=1 / 64, lic_steps=6, lic_step=1 / 256)
    lic = lic3d.options.resolve_lic(field, **opts)
    levels = NoiseLevels.of(field, lic)
    spread = {}
    for phi in (0.0, 0.5):
        s = 2.0 ** (1.0 + phi)
        rho = lic3d.reference.probe(field, pts, s_depth=s, **opts)
        spread[phi] = float(np.std(rho) / levels.rho_std(np.array([phi]))[0])
    assert spread[0.0] == pytest.approx(1.0, abs=0.1)
    assert spread[0.5] == pytest.approx(spread[0.0], rel=0.1), spread
    naive = (0.5**2 + 0.5**2) ** 0.5  # the variance the linear weights keep of disjoint bands
    assert abs(naive * spread[0.5] - spread[0.0]) > 0.2


def test_errors_of_s_depth(renderer):
    with pytest.raises(ValueError, match="s_depth sets the noise level of noise_mode='adaptive'"):
        renderer.probe(FIELD, POINTS, s_depth=2.0, noise_mode="fixed")
    with pytest.raises(ValueError, match="s_depth must be finite and > 0"):
        renderer.probe(FIELD, POINTS, s_depth=np.nan, noise_mode="adaptive")
    with pytest.raises(ValueError, match=r"s_depth must be a number or one per point \(300\)"):
        renderer.probe(FIELD, POINTS, s_depth=[1.0, 2.0], noise_mode="adaptive")


# -- the view: a large thin slab of uniform +x flow seen from above ------------------------------
#: Noise voxel of the slab scenes (a 3-unit box's default), world units.
VOXEL = 3.0 / 256


#: Base ray step of the slab scenes: adaptive ray steps grow with the footprint (4.5 times at
#: the farthest view here), and the slab is 0.04 thick; at the default step (one noise voxel)
#: far rays would hit it with 0 or 1 sample, a jitter pattern finer than the noise.
RAY_STEP = 0.005


def big_slab() -> lic3d.VectorField:
    """12 x 12 x 0.04 world units: it fills the view at every distance used here."""
    data = np.zeros((8, 64, 64, 3), dtype=np.float32)
    data[..., 0] = 1.0
    return lic3d.VectorField(data, spacing=(12.0 / 63, 12.0 / 63, 0.04 / 7))


def from_above(field, k: float, **kwargs) -> Camera:
    """Looking straight down from k times the distance at which 2.78 units fill the view."""
    c = field.center
    return Camera(c + (0.0, 0.0, k * 1.39 / math.tan(math.radians(15.0))), c, (0, 1, 0), **kwargs)


def luminance(frame) -> np.ndarray:
    px = frame.pixels.astype(np.float64)
    return (px[..., :3] * px[..., 3:]) @ [0.2126, 0.7152, 0.0722]


def centre(image: np.ndarray, n: int = 48) -> np.ndarray:
    h, w = image.shape
    return image[h // 2 - n : h // 2 + n, w // 2 - n : w // 2 + n]


def spectrum(image: np.ndarray):
    """(radial frequency in cycles per sample, power) of a Hann-windowed image, DC left out."""
    image = image - image.mean()
    h, w = image.shape
    power = np.abs(np.fft.fft2(image * np.outer(np.hanning(h), np.hanning(w)))) ** 2
    fy, fx = np.meshgrid(np.fft.fftfreq(h), np.fft.fftfreq(w), indexing="ij")
    f = np.hypot(fx, fy)
    keep = f > 0.02
    return f[keep], power[keep]


def dominant_frequency(image: np.ndarray) -> float:
    """Power-weighted mean of the radially averaged spectrum, cycles per pixel."""
    f, power = spectrum(image)
    return float((f * power).sum() / power.sum())


@pytest.fixture(scope="module")
def slab_renderer():
    with lic3d.Renderer(size=256) as r:
        yield r


def test_screen_frequency_is_invariant_under_dolly(slab_renderer):
    """At distances d, 2d, 4d (footprint ratios 1.1, 2.2, 4.5) the pattern keeps its screen
    frequency with adaptive noise (measured 0.157, 0.164, 0.175 cycles per pixel); fixed noise
    gets finer with distance until it aliases (0.168, 0.300, 0.271)."""
    field = big_slab()
    found = {}
    for mode in ("adaptive", "fixed"):
        for k in (1.2, 2.4, 4.8):
            frame = slab_renderer.render(
                field,
                camera=from_above(field, k),
                noise_mode=mode,
                noise_scale=VOXEL,
                ray_step=RAY_STEP,
            )
            found[mode, k] = dominant_frequency(centre(luminance(frame)))
    adaptive = [found["adaptive", k] for k in (1.2, 2.4, 4.8)]
    assert max(adaptive) < 1.15 * min(adaptive), found
    assert found["fixed", 2.4] > 1.5 * found["fixed", 1.2], found


def test_no_aliasing_far_away(renderer):
    """The LIC pattern of a far view (footprint 4.5 noise voxels), sampled 4 times finer than
    the pixels: with fixed noise most of its energy lies above the pixel Nyquist frequency
    (measured 0.61: it aliases), with adaptive noise almost none (measured 0.003)."""
    field = big_slab()
    s = 4.45
    pixel = s * VOXEL  # world length of a pixel at the slab
    n = 256  # samples, 4 per pixel: 64 pixels square
    x = field.center[0] + (np.arange(n) - n / 2) * pixel / 4
    y = field.center[1] + (np.arange(n) - n / 2) * pixel / 4
    gx, gy = np.meshgrid(x, y)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.02)])
    above = {}
    for mode, extra in (("fixed", {}), ("adaptive", {"s_depth": s})):
        rho = renderer.probe(field, points, noise_scale=VOXEL, noise_mode=mode, **extra)
        f, power = spectrum(rho.reshape(n, n))
        above[mode] = float(power[f * 4 > 0.5].sum() / power.sum())  # f * 4: cycles per pixel
    assert above["fixed"] > 0.5 and above["adaptive"] < 0.1, above


def test_a_dolly_has_no_jump_where_the_level_changes():
    """60 frames from distance 1.2 to 4.8 (footprint ratios 2.2 to 9 at 128 px: levels 1, 2
    and 3): the largest change between consecutive frames is within 2x the median (measured
    1.25); fixed noise flickers (every change as large as between unrelated images)."""
    field = big_slab()
    frames = []
    with lic3d.Renderer(size=128) as r:
        for k in np.geomspace(1.2, 4.8, 60):
            frame = r.render(
                field,
                camera=from_above(field, k),
                noise_mode="adaptive",
                noise_scale=VOXEL,
                ray_step=RAY_STEP,
            )
            frames.append(luminance(frame))
    steps = np.array([np.abs(a - b).mean() for a, b in itertools.pairwise(frames)])
    assert steps.max() < 2.0 * np.median(steps), steps


def project(camera: Camera, point: np.ndarray, size: int) -> np.ndarray:
    """Pixel (column, row from the top) of a world point for a perspective camera."""
    v = point - camera.position
    depth = v @ camera.forward
    scale = size / 2 / math.tan(math.radians(camera.fov) / 2)
    return np.array([size / 2 + scale * (v @ camera.right) / depth - 0.5,
                     size / 2 - scale * (v @ camera.up) / depth - 0.5])  # fmt: skip


def patch_shift(a: np.ndarray, b: np.ndarray, at: np.ndarray, half: int = 20, search: int = 8):
    """Where the patch of ``a`` around pixel ``at`` went in ``b``: (dx, dy), to a tenth of a
    pixel (normalised cross-correlation, parabolic peak)."""
    col, row = np.rint(at).astype(int)
    patch = a[row - half : row + half, col - half : col + half]
    patch = (patch - patch.mean()) / patch.std()
    score = np.zeros((2 * search + 1, 2 * search + 1))
    for dy in range(-search, search + 1):
        for dx in range(-search, search + 1):
            other = b[row + dy - half : row + dy + half, col + dx - half : col + dx + half]
            score[dy + search, dx + search] = np.mean(patch * (other - other.mean()) / other.std())
    iy, ix = np.unravel_index(np.argmax(score), score.shape)

    def peak(m, c, p):
        return 0.5 * (m - p) / (m - 2 * c + p)

    fx = peak(score[iy, ix - 1], score[iy, ix], score[iy, ix + 1])
    fy = peak(score[iy - 1, ix], score[iy, ix], score[iy + 1, ix])
    return np.array([ix - search + fx, iy - search + fy])


def test_the_pattern_moves_with_the_object(slab_renderer):
    """Turning the camera by 5 degrees about the vertical moves a patch of the image as far as
    the slab point under it moves in projection (4 to 4.5 pixels), within a pixel (measured
    0.3): the noise is attached to the object, its levels too (footprint ratio 2.2: levels 1
    and 2 blended). Short streaks (2 steps each way), so that the shift along them is
    measurable too."""
    field = big_slab()
    distance = from_above(field, 2.4).distance
    before = Camera.orbit(field, azimuth=0.0, elevation=90.0, distance=distance)
    centre_point = field.center
    tilted = Camera.orbit(field, azimuth=5.0, elevation=90.0, distance=distance)
    opts = dict(noise_mode="adaptive", noise_scale=VOXEL, lic_steps=2, ray_step=RAY_STEP)
    a = luminance(slab_renderer.render(field, camera=before, **opts))
    b = luminance(slab_renderer.render(field, camera=tilted, **opts))
    for offset in ((-1.0, 0.8), (1.2, -0.6), (0.9, 0.9)):
        point = centre_point + np.array([offset[0], offset[1], 0.0])
        at = project(before, point, 256)
        moved = project(tilted, point, 256) - at
        assert np.hypot(*moved) > 3.0
        assert np.abs(patch_shift(a, b, at) - moved).max() < 1.0, (offset, moved)


@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
def test_adaptive_schedule_counts_match_the_reference(renderer, empty_space):
    """The adaptive ray schedule (constant steps, then geometric) is the same on the GPU and in
    the reference: LIC evaluations and steps counted alike, with every empty-space structure
    (they walk the ray through the same schedule)."""
    camera = Camera.orbit(FIELD, distance=4.0)
    opts = dict(noise_mode="adaptive", lic_steps=10, counters=True, empty_space=empty_space)
    gpu = renderer.render(FIELD, camera=camera, **opts)
    ref = lic3d.reference.render(FIELD, camera=camera, size=(48, 48), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert abs(gpu.stats["lic_evaluations"] - ref.stats["lic_evaluations"]) <= 2  # float32 ties
    if empty_space != "layers":  # the layer pass skips leading empty samples uncounted
        assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]


def test_a_far_view_takes_fewer_samples(renderer):
    """Far away the footprint spans several noise voxels: adaptive steps take fewer ray
    samples and LIC steps than fixed ones (measured 0.036x and 0.027x at distance 12, 48 px)."""
    camera = Camera.orbit(FIELD, distance=12.0)
    fixed = renderer.render(FIELD, camera=camera, counters=True, noise_mode="fixed").stats
    adaptive = renderer.render(FIELD, camera=camera, counters=True, noise_mode="adaptive").stats
    assert adaptive["ray_samples"] < 0.5 * fixed["ray_samples"]
    assert adaptive["lic_steps"] < 0.5 * fixed["lic_steps"]


def test_opacity_and_colour_hold_under_dolly():
    """The summed opacity and colour of the image stay within 5% of fixed noise's at 2, 6 and
    16 box sizes away, 8% at 30 (128 px; measured opacity 1.00, 1.00, 1.04, 1.05 and colour
    1.00, 1.00, 1.00, 0.98). Each sample's opacity is corrected for its own (longer) step, and
    the unresolved layers make up for a coarse level's higher mean transmittance: without
    them the opacity was 0.99, 0.87, 0.85 and 0.74 of fixed noise's (docs/math.md section 3)."""
    field = lic3d.datasets.tornado(48)
    with lic3d.Renderer(size=128) as r:
        for distance, tol in ((2.0, 0.05), (6.0, 0.05), (16.0, 0.05), (30.0, 0.08)):
            camera = Camera.orbit(field, distance=distance)
            fixed = r.render(field, camera=camera, noise_mode="fixed").pixels
            adaptive = r.render(field, camera=camera, noise_mode="adaptive").pixels
            alpha = adaptive[..., 3].sum() / fixed[..., 3].sum()
            colour = adaptive[..., :3].sum() / fixed[..., :3].sum()
            assert abs(alpha - 1.0) < tol, (distance, alpha)
            assert abs(colour - 1.0) < tol, (distance, colour)


def test_a_thin_slab_keeps_its_opacity_far_away():
    """A slab 4 noise voxels thick seen face-on from 8 slab widths (footprint ratio about 10):
    the adaptive steps stop growing where a ray would take fewer than MIN_RAY_SAMPLES samples
    through the box, so the slab keeps its opacity (measured 0.97 of fixed noise's; with
    steps of the full ratio most rays held 0 or 1 jittered sample, 0.90)."""
    noise_scale = 1 / 128
    field = _slab(4, noise_scale)
    camera = Camera((0.5, 0.5, 8.0), (0.5, 0.5, 0.0), view_up=(0, 1, 0), fov=20)
    with lic3d.Renderer(size=128) as r:
        alpha = {
            mode: r.render(field, camera=camera, noise_scale=noise_scale, noise_mode=mode)
            .pixels[..., 3]
            .sum()
            for mode in ("fixed", "adaptive")
        }
    assert alpha["adaptive"] / alpha["fixed"] == pytest.approx(1.0, abs=0.06), alpha


def _slab(thickness_voxels: int, noise_scale: float) -> lic3d.VectorField:
    """Uniform flow along x in a box 1 x 1 x thickness (noise voxels)."""
    nz = 8
    data = np.zeros((nz, 16, 16, 3), np.float32)
    data[..., 0] = 1.0
    return lic3d.VectorField(
        data, spacing=(1 / 15, 1 / 15, thickness_voxels * noise_scale / (nz - 1))
    )


@pytest.mark.parametrize("a", [1.0, 0.4])
def test_unresolved_rate_is_the_rendered_base_level_rate(a):
    """The table's rate at exponent 1 across the flow (class q = 0) is how fast the mean
    transmittance of fixed noise falls with depth: rendered through slabs of uniform flow 6
    and 18 noise voxels thick, viewed across the flow, with a constant importance opacity a
    (measured -0.181 and -0.087 per voxel; the table has -0.175 and -0.086)."""
    noise_scale = 1 / 128
    opts = dict(noise_scale=noise_scale, transfer=lic3d.TransferFunction(opacity=[a, a]))
    transmittance = []
    with lic3d.Renderer(size=192) as r:
        for voxels in (6, 18):
            field = _slab(voxels, noise_scale)
            camera = Camera(
                position=(0.5, 0.5, 5.0),
                focal_point=(0.5, 0.5, 0.0),
                view_up=(0, 1, 0),
                projection="orthographic",
                parallel_scale=0.45,
            )
            alpha = r.render(field, camera=camera, jitter=False, **opts).pixels[..., 3]
            transmittance.append(1.0 - alpha.mean())
    measured = math.log(transmittance[1] / transmittance[0]) / 12
    resolved = lic3d.options.resolve_render(_slab(12, noise_scale), noise_mode="adaptive", **opts)
    coverage = Coverage.of(resolved.lic, resolved.transfer)
    predicted = coverage.rate(np.array([a]), np.array([1.0]), np.array([0.0]))[0]
    assert predicted == pytest.approx(measured, rel=0.15), (predicted, measured, transmittance)


def test_unresolved_layer_is_empty_at_the_base_level_and_grows_with_s():
    field = lic3d.datasets.tornado(16)
    for noise in ("dense", "sparse"):
        opts = lic3d.options.resolve_render(field, noise=noise, noise_mode="adaptive")
        coverage = Coverage.of(opts.lic, opts.transfer)
        assert np.all(np.isfinite(coverage.table)) and np.all(coverage.table <= 0.0)
        a = np.repeat([0.0, 0.3, 1.0], 3)
        cos = np.tile([0.0, 0.7, 1.0], 3)
        assert np.all(coverage.layer(a, cos, np.ones(9), 1.0) == 0.0)  # s = 1: nothing
        layers = [coverage.layer(a, cos, np.full(9, s), 1.0) for s in (1.5, 4.0, 64.0, 1e9)]
        assert np.all(layers[0][:3] == 0.0)  # a = 0: clear at every s
        assert np.all(np.diff(layers, axis=0)[:, 3:] >= -1e-6)  # more layers further away
        assert np.all((layers[-1] >= 0.0) & (layers[-1] <= 1.0))
        assert layers[1][3] > 0.05  # a real layer where a > 0 (measured 0.12 dense)
    for flat in (0.5, 1.0):  # opacity independent of the noise: no layer is missing
        coverage = Coverage.of(opts.lic, lic3d.TransferFunction(density_opacity=[flat, flat]))
        assert np.all(np.isfinite(coverage.table))
        assert np.abs(coverage.layer(a, cos, np.full(9, 4.0), 1.0)).max() < 1e-3


def test_the_coverage_cache_keeps_little_memory():
    """What Coverage.of keeps per LIC setting (for the tables of further transfer functions)
    is the z bin of each simulated ray sample, about 1.6 MB: dense (rays, bins) histograms
    took 160 MiB per setting, 32 settings at most (a sweep over lic_steps held gigabytes)."""
    import tracemalloc

    noise = lic3d.noise.NoiseTemplate(np.random.default_rng(7).standard_normal((16, 16, 16)))
    field = lic3d.datasets.tornado(8)
    opts = lic3d.options.resolve_render(field, noise=noise, noise_mode="adaptive", lic_steps=7)
    _ = opts.lic.rho_std, noise.autocorrelation([0.0])  # the template's own caches
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        coverage = Coverage.of(opts.lic, opts.transfer)
        kept = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert np.all(np.isfinite(coverage.table)) and coverage.table.min() < -0.01
    assert kept < 8 * 2**20, kept / 2**20


def test_the_unresolved_layers_follow_the_density_tables_only(renderer):
    """The rate table depends on the transfer function's density tables alone: a transfer
    function that differs in its colours or importance opacity (a colormap array passed with
    each frame makes a new one every time) reuses the table and its texture, which took 0.1 to
    0.2 s of CPU per new TransferFunction; a new density opacity makes a new table."""
    camera = Camera.orbit(FIELD, distance=6.0)
    opts = dict(noise_mode="adaptive", lic_steps=4, camera=camera)
    rng = np.random.default_rng(5)
    density = dict(density_opacity=np.sort(rng.random(8)))
    first = renderer.render(FIELD, transfer=lic3d.TransferFunction(**density), **opts)
    assert "coverage" in first.stats["uploads"]
    recoloured = lic3d.TransferFunction(colormap=rng.random((16, 3)), opacity=[0.2, 0.9], **density)
    again = renderer.render(FIELD, transfer=recoloured, **opts)
    assert "coverage" not in again.stats["uploads"] and "transfer" in again.stats["uploads"]
    other = lic3d.TransferFunction(density_opacity=np.sort(rng.random(8)))
    assert "coverage" in renderer.render(FIELD, transfer=other, **opts).stats["uploads"]


def test_the_unresolved_layers_ignore_the_illumination_table(renderer):
    """The density texture's third column, line lighting's specular weight, plays no part in
    the rate table (its luminance and opacity do): a transfer function that differs in it
    alone reuses the table and its texture."""
    camera = Camera.orbit(FIELD, distance=6.0)
    opts = dict(noise_mode="adaptive", lic_steps=4, camera=camera, lighting="zoeckler")
    density = dict(density_opacity=np.sort(np.random.default_rng(6).random(8)))
    first = renderer.render(FIELD, transfer=lic3d.TransferFunction(**density), **opts)
    assert "coverage" in first.stats["uploads"]
    shiny = lic3d.TransferFunction(illumination=[1.0, 1.0], **density)
    again = renderer.render(FIELD, transfer=shiny, **opts)
    assert "coverage" not in again.stats["uploads"] and "transfer" in again.stats["uploads"]
    assert np.abs(again.pixels - first.pixels).max() > 0.01  # the highlights did change


def test_the_rate_table_counts_among_the_preparation_steps(renderer):
    """The first adaptive render of a LIC setting measures the rate table (0.1 to 1 s on the
    CPU, the largest step before its first draw): ``prepare_ms["coverage"]`` reports it, with
    the texture's upload; a cached render and fixed noise do not have the step."""
    noise = lic3d.noise.NoiseTemplate(np.random.default_rng(8).standard_normal((16, 16, 16)))
    opts = dict(camera=Camera.orbit(FIELD, distance=6.0), noise=noise, lic_steps=4)
    first = renderer.render(FIELD, noise_mode="adaptive", **opts).stats
    assert "coverage" in first["uploads"]
    assert first["prepare_ms"].get("coverage", 0.0) > 5.0, first["prepare_ms"]
    cached = renderer.render(FIELD, noise_mode="adaptive", **opts).stats["prepare_ms"]
    assert "coverage" not in cached
    fixed = renderer.render(FIELD, noise_mode="fixed", **{**opts, "lic_steps": 3})
    assert "coverage" not in fixed.stats["prepare_ms"]


def test_debug_levels_colour_the_samples_by_level(renderer):
    """debug="levels": the GPU and the reference colour samples alike; a view whose footprint
    spans levels 1 to 3 shows more than one palette colour; fixed noise refuses it."""
    camera = Camera.orbit(FIELD, distance=5.0)
    opts = dict(noise_mode="adaptive", debug="levels", lic_steps=8)
    gpu = renderer.render(FIELD, camera=camera, **opts)
    ref = lic3d.reference.render(FIELD, camera=camera, size=(48, 48), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    rgb = gpu.pixels[gpu.pixels[..., 3] > 0.3][:, :3]
    hue = rgb / rgb.sum(axis=1, keepdims=True)
    assert np.ptp(hue, axis=0).max() > 0.08  # several colours, not one (measured 0.14)
    with pytest.raises(ValueError, match="debug='levels' shows the levels of noise_mode"):
        renderer.render(FIELD, debug="levels", noise_mode="fixed")


@pytest.mark.parametrize("empty_space", ["none", "bricks"])
def test_a_far_telephoto_view_matches_the_reference(renderer, empty_space):
    """1e4 box sizes away with a 0.02 degree field of view the box fills the view as it does
    from nearby (footprint ratio about 19). The float32 schedule must not take a sample's
    distance as ``t_eye + tau`` (both about 1e4, their difference about 1: it kept 3 digits,
    a tenth of a step; measured 2e-2 off the reference, fixed noise 4e-5): it goes from the
    box entry (``expm1``, ``log1p``)."""
    camera = Camera.orbit(FIELD, distance=1e4, fov=0.02)
    opts = dict(noise_mode="adaptive", lic_steps=8, counters=True, empty_space=empty_space)
    gpu = renderer.render(FIELD, camera=camera, **opts)
    ref = lic3d.reference.render(FIELD, camera=camera, size=(48, 48), **opts)
    assert gpu.rgba[..., 3].any()
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]


@pytest.mark.parametrize("empty_space", ["none", "bricks"])
def test_the_cap_binding_mid_ray_on_a_far_view_matches_the_reference(renderer, empty_space):
    """A slab 1 x 1 x 1/6 seen face-on from 1e5 away through a telephoto lens that makes the
    footprint ratio reach the cap (5.33: 8 samples through the slab) in the slab's mid-plane:
    every ray switches from the geometric piece to the constant capped one inside the box,
    where ``s`` grows by only 2e-6 relative. The switch (``kc``, ``t_c``) is taken relative to
    the box entry, so the GPU's float32 schedule is the reference's (measured 1.3e-5 off, fixed
    noise 1e-5; the same sample count)."""
    noise_scale = ray_step = 1 / 256
    thickness = 1 / 6
    data = np.zeros((6, 16, 16, 3), np.float32)
    data[..., 0], data[..., 1] = 1.0, 0.3
    field = lic3d.VectorField(data, spacing=(1 / 15, 1 / 15, thickness / 5))
    distance = 1e5
    cap = thickness / (MIN_RAY_SAMPLES * ray_step)
    half = cap * 48 * noise_scale / (2 * distance)  # tan(fov / 2): s = cap at the mid-plane
    camera = Camera(
        (0.5, 0.5, thickness / 2 + distance), (0.5, 0.5, thickness / 2), view_up=(0, 1, 0),
        fov=2 * math.degrees(math.atan(half)),
    )  # fmt: skip
    opts = dict(
        noise_mode="adaptive", noise_scale=noise_scale, ray_step=ray_step, lic_steps=8,
        transfer=lic3d.TransferFunction(opacity=[0.1, 0.1]), counters=True,
        empty_space=empty_space,
    )  # fmt: skip
    resolved = lic3d.options.resolve_render(field, camera=camera, **opts)
    view = lic3d.derived.LocalView.of(field, resolved, (48, 48))
    q, d, t_eye = view.rays(48, 48)
    t0, t1 = view.interval(q, d, t_eye)
    assert np.all(t0 < t1)  # the slab fills the view
    shape = view.schedule.along(d, t_eye, t0, t1)
    s_in, s_out = shape.a * (t0 - t_eye), shape.a * (t1 - t_eye)
    assert np.all((s_in < shape.cap) & (shape.cap < s_out))  # the cap binds inside the box
    gpu = renderer.render(field, camera=camera, **opts)
    ref = lic3d.reference.render(field, camera=camera, size=(48, 48), **opts)
    assert 0.3 < gpu.pixels[..., 3].mean() < 0.9
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-4
    assert gpu.stats["ray_samples"] == ref.stats["ray_samples"] == MIN_RAY_SAMPLES * 48 * 48


@pytest.mark.parametrize(("i", "phi"), [(2, 0.5), (9, 0.25)])
def test_levels_are_the_base_noise_scaled_and_shifted(renderer, i, phi):
    """The oracle of the definition (docs/math.md section 3), for straight flow: LIC is linear
    in the noise and shift-invariant, so at ``s = 2^(i + phi)``

        rho(r) = cos(pi phi / 2) rho_0(m_i(r), 2^phi h) + sin(pi phi / 2) rho_0(m_i+1(r),
        2^(phi - 1) h),   m_l(r) = 2^-l (r - k + dr_l)   (world, modulo the tile)

    with ``rho_0(r, h)`` the fixed noise's rho at step ``h`` and ``dr_l`` level l's seeded
    fraction of its tile (2^l tiles), ``k`` the whole tiles of the field's origin, counted
    from LEVEL_TILE_CUT (moving a field by whole tiles changes nothing); the gradient of level
    l carries 2^-l. Checked on the GPU and in the reference, in a box away from the origin (the
    phases include it) tiled by a 1-unit template: every mapped point has a copy well inside
    the box. The box is 8 streak half-lengths wide (400 units at level 9)."""
    half = 5 * 2.0 ** (i + phi) / 32  # streak half-length, world units
    size = max(8.0, 8 * half)
    data = np.asarray(lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0)).data)
    field = lic3d.VectorField(data, spacing=size / 7, origin=(0.3, -2.7, 5.1))
    tile = 1.0
    base = dict(noise=lic3d.noise.dense(32), noise_scale=tile / 32, lic_steps=5)
    shifts = LEVEL_SHIFTS
    r = field.origin + size / 8 + 0.75 * size * np.random.default_rng(3).random((500, 3))
    weights = (math.cos(math.pi * phi / 2), math.sin(math.pi * phi / 2))
    steps = (2.0**phi * tile / 32, 2.0 ** (phi - 1) * tile / 32)
    for probe in (renderer.probe, lic3d.reference.probe):
        got = probe(
            field, r, s_depth=2.0 ** (i + phi), gradient=True, noise_mode="adaptive", **base
        )
        want = 0.0
        for w, h, level in zip(weights, steps, (i, i + 1), strict=True):
            whole = np.floor(field.origin / tile + 1.0 - LEVEL_TILE_CUT) * tile
            m = 2.0**-level * (r - whole + shifts[level] * 2.0**level * tile)
            m = field.origin + 3.0 + np.mod(m - field.origin, tile)  # the same noise
            rho = probe(field, m, gradient=True, noise_mode="fixed", **{**base, "lic_step": h})
            want = want + w * rho * [2.0**-level, 2.0**-level, 2.0**-level, 1.0]
        assert np.abs(got[:, 3] - want[:, 3]).max() < 1e-4
        scale = np.abs(want[:, :3]).max()
        assert np.abs(got[:, :3] - want[:, :3]).max() < 1e-3 * scale


@pytest.mark.parametrize("origin", [0.0, 0.5, -1.0, 0.25, 3.0])
def test_an_origin_off_by_rounding_renders_the_same_levels(renderer, origin):
    """The levels' phases drop the origin's whole tiles, and where they are cut is a fraction
    of the tile no usual origin is near: an origin of 0 (the default) or any whole or half
    tile, off by float rounding (1e-12 of the tile), reads the same coarse levels (footprint
    ratio 8). With the cut at the whole tiles, origin 0 and -1e-12 read unrelated patterns
    (mean |rho| difference 0.72, rho's spread 0.46); fixed noise has no cut."""
    data = np.asarray(lic3d.datasets.uniform((8, 8, 8), direction=(1, 0.2, 0.1)).data)
    opts = dict(noise=lic3d.noise.dense(32), noise_scale=1 / 32, lic_steps=4)  # tile 1
    points = 0.5 + 3.0 * np.random.default_rng(4).random((300, 3))
    values = []
    for o in (origin, origin - 1e-12):
        field = lic3d.VectorField(data, spacing=4.0 / 7, origin=(o, o, o))
        for probe in (renderer.probe, lic3d.reference.probe):
            values.append(probe(field, points, s_depth=8.0, noise_mode="adaptive", **opts))
    assert np.abs(values[0] - values[2]).max() < 1e-4  # GPU
    assert np.abs(values[1] - values[3]).max() < 1e-6  # reference
    assert np.abs(values[0] - values[1]).max() < 1e-4


def test_z_has_unit_spread_at_every_blend_fraction():
    """The table Var(rho)(phi) normalises z at every phi, not only where the two levels weigh
    alike: with a step of one noise voxel (the step in level i + 1's voxels is half the step
    in level i's, so their rho spreads differ) z's spread is within 10% of 1 at phi = 0, 1/4,
    1/2, 3/4 (measured 0.97 to 1.06; a table that took level i + 1's step as level i's gives
    1.32 at 3/4)."""
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    rng = np.random.default_rng(0)
    pts = np.column_stack([0.45 + 0.1 * rng.random(6000), rng.random(6000), rng.random(6000)])
    opts = dict(noise_mode="adaptive", noise_scale=1 / 64, lic_steps=6, lic_step=1 / 64)
    levels = NoiseLevels.of(field, lic3d.options.resolve_lic(field, **opts))
    for phi in (0.0, 0.25, 0.5, 0.75):
        rho = lic3d.reference.probe(field, pts, s_depth=2.0 ** (1.0 + phi), **opts)
        spread = float(np.std(rho) / levels.rho_std(np.array([phi]))[0])
        assert spread == pytest.approx(1.0, abs=0.1), (phi, spread)


@pytest.mark.parametrize("noise_scale", [1 / 24, 1 / 48])
def test_the_schedule_steps_follow_the_footprint(noise_scale):
    """Along perspective rays on which s reaches 1 inside the box (noise voxel 1/24) or before
    it (1/48), consecutive samples of the reference schedule are ray_step * s apart (s between
    its values at the two samples; s = 1 before it reaches 1), never closer than ray_step; the
    count is the samples before the exit."""
    field = lic3d.datasets.tornado(8)
    camera = Camera.orbit(field, distance=1.5)
    opts = lic3d.options.resolve_render(
        field, camera=camera, noise_mode="adaptive", noise_scale=noise_scale
    )
    view = lic3d.derived.LocalView.of(field, opts, (16, 16))
    schedule = view.schedule
    q, d, t_eye = view.rays(16, 16)
    t0, t1 = view.interval(q, d, t_eye)
    hit = t0 < t1
    q, d, t_eye, t0, t1 = q[hit], d[hit], t_eye[hit], t0[hit], t1[hit]
    u = np.random.default_rng(0).random(len(t0))
    shape = schedule.along(d, t_eye, t0, t1)
    raw_in, raw_out = shape.a * (t0 - t_eye), shape.a * (t1 - t_eye)  # s before the max(1, .)
    if noise_scale == 1 / 24:
        assert raw_in.max() < 1.0 and raw_out.min() > 1.2  # s = 1 inside the box
    else:
        assert raw_in.min() > 1.1
    count = schedule.count(t0, t1, u, shape)
    t = np.stack([schedule.t(t0, u, i, shape) for i in range(count.max() + 1)], axis=1)
    last = t[np.arange(len(t)), count - 1]
    assert np.all(last <= t1 + 1e-12) and np.all(t[np.arange(len(t)), count] > t1)
    dt = np.diff(t, axis=1) / schedule.step
    ratio = np.stack([schedule.step_ratio(column, shape) for column in t.T], axis=1)
    s_at = np.stack([schedule.s(column, shape) for column in t.T], axis=1)
    np.testing.assert_array_equal(ratio, np.minimum(s_at, shape.cap[:, None]))
    assert np.all(t[:, 0] >= t0) and np.all(t[:, 0] - t0 <= schedule.step * ratio[:, 0])
    assert np.all(dt >= 1.0 - 1e-9)
    assert np.all(dt >= ratio[:, :-1] * (1 - 1e-9)) and np.all(dt <= ratio[:, 1:] * (1 + 1e-9))
    # the cap: MIN_RAY_SAMPLES samples at least through the box (short rays: every step)
    assert np.all(count >= np.minimum(MIN_RAY_SAMPLES, (t1 - t0) / schedule.step))
    assert np.any(s_at > shape.cap[:, None])  # the cap binds on some rays here


def test_a_close_view_is_the_fixed_noise(renderer):
    """Where every sample's footprint ratio is below 1 (noise voxels 1/24 of the box, 48
    pixels, the camera 2 boxes away: s <= 0.8) adaptive noise is the fixed noise: the same
    samples, level 0, the same opacity (the exponent is not scaled by an s below 1)."""
    camera = Camera.orbit(FIELD, distance=2.0)
    opts = dict(camera=camera, lic_steps=8, noise_scale=1 / 24)
    fixed = renderer.render(FIELD, noise_mode="fixed", **opts)
    adaptive = renderer.render(FIELD, noise_mode="adaptive", **opts)
    assert fixed.rgba[..., 3].any()
    assert np.abs(adaptive.pixels - fixed.pixels).max() < 1e-4
    ref = dict(size=(48, 48), **opts)
    np.testing.assert_allclose(
        lic3d.reference.render(FIELD, noise_mode="adaptive", **ref).pixels,
        lic3d.reference.render(FIELD, noise_mode="fixed", **ref).pixels,
        atol=1e-6,
    )


def test_orthographic_steps_are_scaled_by_the_one_footprint(renderer):
    """An orthographic view has one footprint ratio (here 3): its ray steps are 3 times
    longer than fixed noise's, so it takes a third of the samples."""
    base = Camera.orbit(FIELD, distance=3.0)
    ratio = 3.0
    scale = ratio * 48 * (1 / 256) / 2  # footprint 2 scale / 48 = 3 noise voxels
    camera = Camera(
        base.position, base.focal_point, base.view_up, projection="orthographic",
        parallel_scale=scale,
    )  # fmt: skip
    opts = dict(camera=camera, lic_steps=4, counters=True, culling="none")
    fixed = renderer.render(FIELD, noise_mode="fixed", **opts).stats["ray_samples"]
    adaptive = renderer.render(FIELD, noise_mode="adaptive", **opts).stats["ray_samples"]
    assert adaptive == pytest.approx(fixed / ratio, rel=0.05), (fixed, adaptive)


def test_a_lic_volume_refuses_the_level_colours(renderer):
    """A precomputed LIC volume holds rho at the base level only: debug="levels" would colour
    levels it never read, so it is refused."""
    volume = np.zeros(FIELD.shape)
    with pytest.raises(ValueError, match="a lic_volume holds rho at the base level only"):
        renderer.render(FIELD, lic_volume=volume, noise_mode="adaptive", debug="levels")
