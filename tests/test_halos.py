"""Halos by limb darkening (TransferFunction.halo, paper sec. 5.3 and fig. 7)."""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import Camera, TransferFunction, transfer
from lic3d.transfer import LUT_SIZE, Z_RANGE


def _z() -> np.ndarray:
    return (np.linspace(0.0, 1.0, LUT_SIZE) - 0.5) * 2.0 * Z_RANGE


def test_halo_band_darkens_and_covers_the_edge():
    """The density tables: halo 0 is the plain transfer function; with a halo the band within
    halo_width / 2 of the edge (z = 0.3, where the default density opacity starts) is dark by
    the factor 1 - halo and at least halo times the opacity's maximum; a whole halo_width
    away on either side the tables are untouched."""
    plain = TransferFunction().tables()["density"]
    np.testing.assert_array_equal(TransferFunction(halo=0.0).tables()["density"], plain)
    halo = TransferFunction(halo=0.6, halo_width=0.4).tables()["density"]
    z = _z()
    edge = z[np.argmax(plain[:, 1] > 0)]  # the first table entry above 0: z = 0.3 + 1 entry
    assert 0.3 < edge < 0.3 + 2 * Z_RANGE / (LUT_SIZE - 1) + 1e-9
    band = np.abs(z - edge) <= 0.2 - 1e-9
    np.testing.assert_allclose(halo[band, 0], plain[band, 0] * 0.4, rtol=1e-6)
    assert np.all(halo[band, 1] >= 0.6 - 1e-6)
    far = np.abs(z - edge) >= 0.4
    np.testing.assert_array_equal(halo[far], plain[far])
    assert np.all(halo[:, 1] >= plain[:, 1]) and np.all(halo[:, 0] <= plain[:, 0])


def test_halo_bands_at_every_edge_of_the_density_opacity():
    """A density opacity that is opaque at both ends (dark and bright streaks) and clear in
    between, z in (-1, 1), has two edges: where it falls to 0 (its last positive entry below
    -1) and where it rises again (its first positive entry above 1). Each gets the band; the
    first table entry, positive but no edge, gets none. A table positive everywhere has no
    edge: the halo leaves it as it is."""
    both = transfer.z_table([(-1.2, 1.0), (-1.0, 0.0), (1.0, 0.0), (1.2, 1.0)])
    plain = TransferFunction(density_opacity=both).tables()["density"]
    halo = TransferFunction(density_opacity=both, halo=0.6, halo_width=0.4).tables()["density"]
    z = _z()
    positive = plain[:, 1] > 0
    falling = z[np.flatnonzero(positive[:-1] & ~positive[1:])[0]]
    rising = z[np.argmax(positive & (z > 0))]
    assert -1.2 < falling < -1.0 < 1.0 < rising < 1.2
    for edge in (falling, rising):
        band = np.abs(z - edge) <= 0.2 - 1e-9
        np.testing.assert_allclose(halo[band, 0], plain[band, 0] * 0.4, rtol=1e-6)
        assert np.all(halo[band, 1] >= 0.6 - 1e-6)
    far = (np.abs(z - falling) >= 0.4) & (np.abs(z - rising) >= 0.4)
    np.testing.assert_array_equal(halo[far], plain[far])
    assert far[0] and far[-1]
    fog = TransferFunction(density_opacity=[0.2, 1.0])
    np.testing.assert_array_equal(
        TransferFunction(density_opacity=[0.2, 1.0], halo=0.8).tables()["density"],
        fog.tables()["density"],
    )


def bundles(n: int = 40, near: bool = True, far: bool = True) -> lic3d.VectorField:
    """Two thin slabs of flow seen from above: in front (z near 0.7) along x, behind (z near
    0.3) along y, still (hence transparent) elsewhere (also benchmarks/halos.py's scene)."""
    v = np.zeros((n, n, n, 3), np.float32)
    z = np.arange(n) / (n - 1)
    if far:
        v[(z > 0.25) & (z < 0.35)] = (0.0, 1.0, 0.0)
    if near:
        v[(z > 0.65) & (z < 0.75)] = (1.0, 0.0, 0.0)
    return lic3d.VectorField(v, spacing=1 / (n - 1))


def bundle_options() -> dict:
    """The render options of the bundles' scene: an orthographic view from above, sparse
    noise (separate streaks), fixed noise, no jitter, a black background."""
    camera = Camera(
        (0.5, 0.5, 3.0), (0.5, 0.5, 0.5), view_up=(0, 1, 0),
        projection="orthographic", parallel_scale=0.35,
    )  # fmt: skip
    return dict(
        camera=camera, noise=lic3d.noise.sparse(96, points=60, rng=3), noise_scale=1 / 96,
        noise_mode="fixed", jitter=False, background="black",
    )  # fmt: skip


def bundle_masks(renderer: lic3d.Renderer) -> tuple[np.ndarray, np.ndarray]:
    """``(front, behind)``: where the front streaks are (alpha > 0.5 of the front slab alone,
    without halos) and where a streak lies behind (the back slab alone)."""
    opts = dict(bundle_options(), background=(0, 0, 0, 0))
    tf = TransferFunction(opacity=[0.0, 1.0])
    front = renderer.render(bundles(far=False), transfer=tf, **opts).pixels[..., 3] > 0.5
    behind = renderer.render(bundles(near=False), transfer=tf, **opts).pixels[..., 3] > 0.5
    return front, behind


@pytest.fixture(scope="module")
def bundle_renders():
    out = {}
    with lic3d.Renderer(size=160) as r:
        front, behind = bundle_masks(r)
        for halo in (0.0, 0.5):
            tf = TransferFunction(opacity=[0.0, 1.0], halo=halo)
            out[halo] = r.render(bundles(), transfer=tf, **bundle_options())
    return out, front, behind


def test_halos_separate_streaks_in_front_from_those_behind(bundle_renders):
    """Where a streak in front crosses one behind, the luminance dips at its edge: by 0.24 of
    its sides without a halo (the density luminance is darker at low density anyway) and by
    0.32 with halo 0.5 (measured; 0.62 with halo 1; docs/math.md section 5)."""
    frames, front, behind = bundle_renders
    assert (front & behind).any() and (~front & behind).any()
    plain = lic3d.metrics.edge_separation(frames[0.0], front, behind)
    halo = lic3d.metrics.edge_separation(frames[0.5], front, behind)
    assert 0.1 < plain < 0.3, plain
    assert halo > plain + 0.05, (plain, halo)


def test_edge_profile_of_a_drawn_outline():
    """The metric on an image drawn in the test: a grey disc with a black ring at its edge
    on a grey ground gives a dip of 1 at distance 1, none without the ring."""
    h = w = 41
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(yy - 20, xx - 20)
    img = np.ones((h, w, 4)) * 0.5
    img[..., 3] = 1.0
    front = r < 10
    assert lic3d.metrics.edge_separation(img, front) == pytest.approx(0.0, abs=1e-12)
    img[(r > 8.5) & (r < 11.5), :3] = 0.0
    assert lic3d.metrics.edge_separation(img, front) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="front must have the image's shape"):
        lic3d.metrics.edge_profile(img, front[:-1])
