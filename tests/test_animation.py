"""lic3d.animation: sweeps over cameras and ripple phases, seamless loops, animation files."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import Camera, animation, kernels

FIELD = lic3d.datasets.tornado(16)
FAST = dict(lic_steps=8, noise_mode="fixed", background="black")


def test_ripple_is_periodic_in_its_phase_and_keeps_a_positive_centre():
    for phase in np.linspace(0.0, 2.0 * np.pi, 13):
        w = kernels.weights(kernels.ripple(phase), 10)
        again = kernels.weights(kernels.ripple(phase + 2.0 * np.pi), 10)
        np.testing.assert_allclose(w, again, atol=1e-12)
        assert not kernels.is_signed(w)  # one normalisation of truncated streaks in every frame
    flat = kernels.weights(kernels.ripple(0.0, waves=0.0), 4)
    hann = 0.5 * (1 + np.cos(np.pi * np.arange(-4, 5) / 4))
    np.testing.assert_allclose(flat, hann / hann.sum())


def test_the_ripple_moves_the_pattern_downstream():
    """Along a uniform +x flow, rho of phase p + d is rho of phase p moved downstream by
    L d / (pi W) (kernels.Ripple): the cross-correlation peaks there."""
    field = lic3d.datasets.uniform((8, 8, 160), direction=(1, 0, 0))
    h = lic3d.options.default_noise_scale(field)
    n, waves, d = 16, 2.0, 2.0 * np.pi / 8
    x = np.arange(800) * (h / 4) + 0.1  # inside the unit box, clear of its faces
    pts = np.column_stack([x, np.full_like(x, 0.5), np.full_like(x, 0.5)])
    opts = dict(lic_steps=n, noise_mode="fixed")
    with lic3d.Renderer(size=8) as r:
        a = r.probe(field, pts, kernel=kernels.ripple(1.0, waves=waves), **opts)
        b = r.probe(field, pts, kernel=kernels.ripple(1.0 + d, waves=waves), **opts)
    a, b = a - a.mean(), b - b.mean()
    lags = np.arange(-40, 41)
    corr = [
        np.dot(a[max(0, -k) : len(a) - max(0, k)], b[max(0, k) : len(b) - max(0, -k)]) for k in lags
    ]
    shift = lags[int(np.argmax(corr))] * (h / 4)  # b(x + shift) ~ a(x)
    # for white noise the correlation is that of the weights, sum_j w_j(p) w_{j - m}(p + d):
    # its peak (m steps of h) is where the pattern went; the ripple alone (no window) would
    # move it by L d / (pi W) = 2 h, the fixed window holds it back
    wa = kernels.weights(kernels.ripple(1.0, waves=waves), n)
    wb = kernels.weights(kernels.ripple(1.0 + d, waves=waves), n)
    m = np.arange(-4, 5)
    cw = [
        np.dot(wa[max(0, k) :], wb[: len(wb) - max(0, k)])
        if k >= 0
        else np.dot(wa[: len(wa) + k], wb[-k:])
        for k in m
    ]
    peak = m[int(np.argmax(cw))] * h
    assert shift > 0.5 * h  # downstream
    assert shift == pytest.approx(peak, abs=0.6 * h)
    assert shift < n * h * d / (np.pi * waves)


def test_phases_loop_seamlessly():
    n = 8
    with lic3d.Renderer(size=32) as r:
        anim = r.render_frames(FIELD, phases=animation.phases(n), **FAST)
        wrapped = r.render(FIELD, kernel=kernels.ripple(2.0 * np.pi), **FAST)
    assert len(anim) == n
    np.testing.assert_allclose(wrapped.pixels, anim[0].pixels, atol=1e-6)  # frame n is frame 0
    step, wrap = animation.loop_step(anim)
    assert step > 0.003  # the frames do move
    assert 0.6 * step < wrap < 1.5 * step  # the last frame flows into the first like any other


def test_orbit_frames_are_the_renders_of_their_cameras_and_upload_once():
    cams = animation.orbit(FIELD, 4, elevation=10)
    assert [round(Camera.orbit_angles(c.position - FIELD.center)[0]) for c in cams] == [
        30,
        120,
        -150,
        -60,
    ]
    with lic3d.Renderer(size=24) as r:
        anim = r.render_frames(FIELD, cameras=cams, progress=False, **FAST)
        direct = [r.render(FIELD, camera=c, **FAST) for c in cams]
    for a, b in zip(anim, direct, strict=True):
        assert np.array_equal(a.pixels, b.pixels)
    assert anim[0].stats["uploads"] and not any(f.stats["uploads"] for f in anim[1:])


def test_progress_is_called_per_frame():
    calls = []
    with lic3d.Renderer(size=16) as r:
        r.render_frames(
            FIELD, phases=[0.0, 1.0, 2.0], progress=lambda d, t: calls.append((d, t)), **FAST
        )
    assert calls == [(1, 3), (2, 3), (3, 3)]


@pytest.fixture(scope="module")
def anim():
    with lic3d.Renderer(size=(24, 16)) as r:
        return r.render_frames(FIELD, phases=animation.phases(4), fps=5, **FAST)


def _read(path):
    """(size, info of the first frame, frames as RGBA arrays) of an image file."""
    with Image.open(path) as im:
        info = dict(im.info)
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGBA")))
            info.setdefault("duration", im.info.get("duration"))  # WebP: per frame
        return im.size, info, frames


@pytest.mark.parametrize("suffix", [".png", ".apng", ".webp"])
def test_lossless_formats_hold_every_frame(anim, tmp_path, suffix):
    path = tmp_path / f"a{suffix}"
    anim.save(path)
    size, info, frames = _read(path)
    assert len(frames) == 4 and size == (24, 16)
    for got, frame in zip(frames, anim, strict=True):
        assert np.array_equal(got, frame.rgba)
    assert info.get("duration") == 200  # 5 fps


def test_gif_is_close_to_the_frames(anim, tmp_path):
    path = tmp_path / "a.gif"
    animation.save(anim.frames, path, fps=10)
    _, info, frames = _read(path)
    assert len(frames) == 4 and info["duration"] == 100 and info["loop"] == 0
    for got, frame in zip(frames, anim, strict=True):
        assert np.abs(got[..., :3].astype(int) - frame.rgba[..., :3]).mean() < 4.0


def test_repr_png_is_an_animated_png(anim, tmp_path):
    data = anim._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and b"acTL" in data  # the APNG animation chunk
    (tmp_path / "r.png").write_bytes(data)
    assert len(_read(tmp_path / "r.png")[2]) == 4


def test_mp4_without_imageio_says_what_to_install(anim, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    with pytest.raises(ImportError, match=r"pip install 'lic3d\[video\]'"):
        anim.save(tmp_path / "a.mp4")
    assert not (tmp_path / "a.mp4").exists()


def test_animate_writes_the_file_and_checks_the_path_first(tmp_path):
    with pytest.raises(ValueError, match="path must end in one of"):
        lic3d.animate(FIELD, tmp_path / "a.jpg", frames=2, size=8, **FAST)
    path = tmp_path / "a.gif"
    anim = lic3d.animate(FIELD, path, frames=3, motion="both", size=16, **FAST)
    assert len(_read(path)[2]) == 3 and len(anim) == 3
    assert repr(anim) == "Animation(3 frames, 16x16, 12 fps)"


def test_every_phase_shares_one_unresolved_layer_table():
    """Adaptive noise: the layers' table (lic3d.derived.Coverage) is measured once for a ripple
    of any phase, so flow frames pay for it once and their fog does not flicker."""
    from lic3d.derived import Coverage
    from lic3d.options import resolve_render

    keys = {
        Coverage.key_of(o.lic, o.transfer)
        for o in (
            resolve_render(FIELD, kernel=kernels.ripple(p), lic_steps=8) for p in (0.0, 1.0, 4.0)
        )
    }
    assert len(keys) == 1
    other = resolve_render(FIELD, kernel=kernels.ripple(1.0, waves=3.0), lic_steps=8)
    assert Coverage.key_of(other.lic, other.transfer) not in keys
    with lic3d.Renderer(size=16) as r:
        r.render(FIELD, kernel=kernels.ripple(0.5), lic_steps=8)
        again = r.render(FIELD, kernel=kernels.ripple(2.5), lic_steps=8)
    assert "coverage" not in again.stats["prepare_ms"]


@pytest.mark.parametrize("suffix", [".gif", ".png", ".webp"])
def test_loop_false_plays_once_in_every_format(anim, tmp_path, suffix):
    path = tmp_path / f"once{suffix}"
    anim.save(path, loop=False)  # GIF: no loop extension; APNG/WebP: a play count of 1
    assert _read(path)[1].get("loop") == (None if suffix == ".gif" else 1)
    anim.save(path)
    assert _read(path)[1].get("loop") == 0  # forever


def test_save_of_an_animation_takes_the_fps_given(anim, tmp_path):
    animation.save(anim, tmp_path / "a.png", fps=10)  # anim has 5 fps
    assert _read(tmp_path / "a.png")[1]["duration"] == 100
    animation.save(anim, tmp_path / "b.png")  # by default its own
    assert _read(tmp_path / "b.png")[1]["duration"] == 200


def test_animate_checks_what_the_file_needs_before_rendering(tmp_path, monkeypatch):
    rendered = []
    monkeypatch.setattr(animation, "render_frames", lambda *a, **k: rendered.append(1))
    with pytest.raises(ValueError, match="background must be an opaque colour"):
        lic3d.animate(FIELD, tmp_path / "a.gif", frames=2, size=8, background=(1, 1, 1, 0.5))
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    with pytest.raises(ImportError, match=r"pip install 'lic3d\[video\]'"):
        lic3d.animate(FIELD, tmp_path / "a.mp4", frames=2, size=8)
    assert not rendered


def test_phases_that_could_not_move_anything_are_refused():
    """With 0 or 1 LIC steps (the Hann window is 0 at the ends) or waves=0 every phase gives
    the same weights: the 'flow' would be a still image."""
    for lic_steps, waves in ((0, 2.0), (1, 2.0), (8, 0.0)):
        w0 = kernels.weights(kernels.Ripple(0.0, waves), lic_steps)
        w1 = kernels.weights(kernels.Ripple(2.0, waves), lic_steps)
        np.testing.assert_allclose(w0 / w0.sum(), w1 / w1.sum(), atol=1e-12)  # all alike
        with lic3d.Renderer(size=8) as r, pytest.raises(ValueError, match="for phases to move"):
            r.render_frames(
                FIELD, phases=[0.0, 2.0], lic_steps=lic_steps, kernel=kernels.ripple(waves=waves)
            )
