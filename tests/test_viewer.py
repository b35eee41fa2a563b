"""The notebook viewer's logic (lic3d.viewing), driven directly, and renders smaller than the
renderer (its previews)."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import Camera, FieldSequence

FIELD = lic3d.datasets.tornado(16)
FAST = dict(lic_steps=6, noise_mode="fixed", background="black")


@pytest.mark.parametrize("empty_space", ["bricks", "layers"])
def test_a_smaller_render_equals_a_renderer_of_that_size(empty_space):
    opts = dict(FAST, empty_space=empty_space)
    with lic3d.Renderer(size=(40, 32)) as big:
        small = big.render(FIELD, size=(20, 12), **opts)
        whole = big.render(FIELD, **opts)  # the whole targets again afterwards
    with lic3d.Renderer(size=(20, 12)) as r:
        want = r.render(FIELD, **opts)
    assert small.size == (20, 12)
    np.testing.assert_array_equal(small.pixels, want.pixels)
    np.testing.assert_array_equal(whole.pixels, lic3d.render(FIELD, size=(40, 32), **opts).pixels)
    with lic3d.Renderer(size=(40, 32)) as big, pytest.raises(ValueError, match="must fit within"):
        big.render(FIELD, size=(41, 8))


def _direct(state, size=64, **opts):
    cam = Camera.orbit(
        FIELD,
        azimuth=state["azimuth"],
        elevation=state["elevation"],
        distance=state["distance"] * Camera.orbit(FIELD).distance,
    )
    return lic3d.render(FIELD, camera=cam, size=size, **FAST, **opts)


def test_a_burst_renders_the_last_state_once_coarse_then_full():
    shown = []
    with lic3d.viewer(FIELD, size=64, threaded=False, **FAST) as v:
        v.on_image = lambda image, kind: shown.append((kind, image.size))
        v.wait()  # the first image
        shown.clear()
        before = v.renderer.uploads.copy()
        for az in range(0, 100, 10):  # a drag: ten changes before the viewer gets to them
            v.set(azimuth=az)
        v.wait()
        assert v.renderer.uploads == before  # only the first update uploaded anything
        assert shown == [("coarse", (64, 64)), ("full", (64, 64))]
        assert v.stats["dropped"] == 9 and v.stats["full"] == 2 and v.stats["coarse"] == 2
        np.testing.assert_array_equal(v.frame.pixels, _direct(v.state).pixels)
        assert v.state["azimuth"] == 90.0


def test_the_worker_thread_drops_stale_states_and_shows_the_final_camera():
    with lic3d.viewer(FIELD, size=128, settle=0.1, **FAST) as v:
        assert v.wait(60)
        for az in range(0, 200, 5):  # a drag: a change every ~2 ms, faster than a preview
            v.set(azimuth=az, elevation=az / 10)
            time.sleep(0.002)
        assert v.wait(60)
        stats = v.stats
        assert stats["requests"] == 41  # the first image's and the drag's 40
        # every state was either previewed or dropped unseen; some were dropped
        assert stats["coarse"] + stats["dropped"] == stats["requests"] and stats["dropped"] > 0
        # full images shown: the first and the final one (any started meanwhile were aborted)
        assert stats["images"] == 2
        np.testing.assert_array_equal(v.frame.pixels, _direct(v.state, size=128).pixels)


def test_a_change_during_the_full_image_aborts_it():
    with lic3d.viewer(FIELD, size=256, threaded=False, coarse=1, **FAST) as v:
        original = v.renderer.render

        def render(field, **opts):  # a change arrives as the full image starts drawing
            progress = opts.get("progress")
            if progress is not None:
                v.set(azimuth=45)
            return original(field, **opts)

        v.renderer.render = render
        v.process()
        assert v.stats["aborted"] == 1 and v.frame is None
        v.renderer.render = original
        v.wait()
        np.testing.assert_array_equal(v.frame.pixels, _direct(v.state, size=256).pixels)


def test_clip_and_time_sliders():
    seq = FieldSequence([lic3d.datasets.tornado(16, time=t) for t in (0, 60)])
    with lic3d.viewer(seq, size=48, threaded=False, **FAST) as v:
        v.set(clip=0.5, time=1)
        v.wait()
        opts = v.render_options()
        assert len(opts["clip_planes"]) == 1
        want = lic3d.render(seq[1], size=48, **opts)
        np.testing.assert_array_equal(v.frame.pixels, want.pixels)
        v.set(clip=0.0)
        assert "clip_planes" not in v.render_options()


def test_the_widget_shows_the_image_and_its_sliders_drive_the_view():
    with lic3d.viewer(FIELD, size=48, threaded=False, **FAST) as v:
        box = v.widget
        image, *sliders = box.children
        assert [s.description for s in sliders] == ["azimuth", "elevation", "distance", "clip"]
        sliders[0].value = 100.0  # as a browser would
        v.wait()
        assert v.state["azimuth"] == 100.0
        got = np.asarray(Image.open(io.BytesIO(image.value)).convert("RGBA"))
        np.testing.assert_array_equal(got, v.frame.rgba)


def test_a_state_set_during_a_failing_render_is_still_rendered():
    with lic3d.viewer(FIELD, size=32, coarse=1, settle=0.0, **FAST) as v:
        assert v.wait(60)
        original = v.renderer.render
        failed = []

        def render(field, **opts):  # the render of azimuth 10 fails; 45 arrives meanwhile
            if not failed:
                failed.append(True)
                v.set(azimuth=45)
                raise RuntimeError("driver lost")
            return original(field, **opts)

        v.renderer.render = render
        v.set(azimuth=10)
        assert v.wait(60)
        assert v.stats["errors"] == 1 and isinstance(v.error, RuntimeError)
        assert v.state["azimuth"] == 45.0 and v.frame is not None
        np.testing.assert_array_equal(v.frame.pixels, _direct(v.state, size=32).pixels)


def test_close_aborts_the_full_image_being_drawn():
    v = lic3d.viewer(FIELD, size=256, coarse=1, **FAST)
    assert v.wait(60)
    original = v.renderer.render
    drawing = __import__("threading").Event()

    def render(field, progress=None, **opts):
        def slow(done, total):  # hold the draw at its first band until close() has begun
            drawing.set()
            while not v._closed:
                time.sleep(0.001)
            progress(done, total)

        return original(field, progress=slow, **opts)

    v.renderer.render = render
    v.set(azimuth=80)
    assert drawing.wait(60)
    v.close()
    assert v.stats["aborted"] == 1 and v.stats["images"] == 1  # the first image only


def test_bad_render_options_are_refused_at_once_not_on_the_worker():
    with pytest.raises(ValueError, match="lic_steps"):
        lic3d.viewer(FIELD, size=16, lic_steps=-1)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'lic_stpes'"):
        lic3d.viewer(FIELD, size=16, lic_stpes=4)
    with pytest.raises(TypeError, match="'progress'"):  # the viewer's own, for its bands
        lic3d.viewer(FIELD, size=16, progress=print)


@pytest.mark.parametrize("threaded", [True, False])
def test_wait_after_close_says_nothing_more_will_show(threaded):
    v = lic3d.viewer(FIELD, size=16, threaded=threaded, **FAST)
    assert v.wait(60)
    v.close()
    v.set(azimuth=50)
    start = time.monotonic()
    assert v.wait(30) is False  # at once: a closed viewer renders nothing
    assert time.monotonic() - start < 5


def test_close_from_the_image_callback_on_the_worker_thread():
    v = lic3d.viewer(FIELD, size=16, **FAST)
    assert v.wait(60)
    v.on_image = lambda image, kind: v.close()  # e.g. a notebook's "done" hook
    v.set(azimuth=5)
    v._thread.join(60)
    assert not v._thread.is_alive() and v.stats["errors"] == 0, v.error
    with pytest.raises(RuntimeError):
        _ = v.renderer.ctx  # released


def test_a_periodic_view_frames_the_period():
    """With boundary="periodic" the renderer draws one spacing more per axis; the viewer's and
    the orbit's cameras frame that box, as render's default camera does."""
    field = lic3d.datasets.abc(12, endpoint=False)
    want = lic3d.options.resolve_render(field, boundary="periodic").camera
    with lic3d.viewer(field, size=16, threaded=False, boundary="periodic", **FAST) as v:
        cam = v.camera()
    np.testing.assert_allclose(cam.focal_point, want.focal_point)
    np.testing.assert_allclose(cam.position, want.position)
    orbit = lic3d.animation.orbit(field, 1, boundary="periodic")[0]
    np.testing.assert_allclose(orbit.position, want.position)
    assert not np.allclose(lic3d.animation.orbit(field, 1)[0].position, want.position)
