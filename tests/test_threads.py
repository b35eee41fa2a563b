"""The thread rule: a Renderer belongs to one thread at a time.

Calls from several threads are serialised (each makes the context current on its own thread for
the call and releases it after), a progress callback may not call back into the renderer that is
calling it, and a renderer leaves the context of another renderer it runs inside current. The
module caches (noise templates, importance volumes and features) are shared safely by threads.
"""

from __future__ import annotations

import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import lic3d
from lic3d import Camera, importance, noise

SIZE = (24, 24)
OPTS = {"lic_steps": 4}


@pytest.fixture(scope="module")
def scene():
    field = lic3d.datasets.tornado((12, 12, 12))
    cameras = [Camera.orbit(field, azimuth=30.0 * k, elevation=10.0 + k) for k in range(12)]
    with lic3d.Renderer(size=SIZE) as r:
        frames = [r.render(field, camera=c, **OPTS).rgba for c in cameras]
    return field, cameras, frames


def _run(threads):
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
        assert not t.is_alive()


def _hammer(work, threads=6):
    """``work(me)`` on ``threads`` threads at once, switching between them every microsecond
    (not every 5 ms) so that races in a few lines of Python show; returns their results."""
    barrier = threading.Barrier(threads)
    results: list = [None] * threads
    errors: list = []

    def run(me):
        try:
            barrier.wait(timeout=60)
            results[me] = work(me)
        except Exception as exc:
            errors.append(exc)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        _run([threading.Thread(target=run, args=(me,)) for me in range(threads)])
    finally:
        sys.setswitchinterval(interval)
    assert not errors, errors
    return results


def _render_in_threads(r, field, cameras, schedule):
    """Render frame k on thread schedule[k] (two threads); returns frames and errors."""
    out: list = [None] * len(cameras)
    errors: list = []

    def work(me):
        try:
            for k, who in enumerate(schedule):
                if who == me:
                    out[k] = r.render(field, camera=cameras[k], **OPTS).rgba
        except Exception as exc:  # reported by the assertion below
            errors.append(exc)

    _run([threading.Thread(target=work, args=(me,)) for me in (0, 1)])
    return out, errors


def _assert_same(out, errors, frames):
    assert not errors, errors
    wrong = [
        k for k, (a, b) in enumerate(zip(out, frames, strict=True)) if not np.array_equal(a, b)
    ]
    assert wrong == [], f"frames {wrong} differ from the single-thread render"


@pytest.mark.parametrize("first_use", ["creator", "other thread"])
def test_two_threads_render_the_frames_of_one_thread(scene, first_use):
    """12 frames rendered concurrently by 2 threads equal the same frames from one thread, bit
    for bit, whether or not the creating thread used the renderer first."""
    field, cameras, frames = scene
    with lic3d.Renderer(size=SIZE) as r:
        if first_use == "creator":
            assert np.array_equal(r.render(field, camera=cameras[0], **OPTS).rgba, frames[0])
        out, errors = _render_in_threads(r, field, cameras, [k % 2 for k in range(12)])
        _assert_same(out, errors, frames)
        # and the creating thread can use it again afterwards
        assert np.array_equal(r.render(field, camera=cameras[5], **OPTS).rgba, frames[5])


def test_threads_taking_turns(scene):
    """Strictly alternating threads (each waits for the other's frame) give the same frames."""
    field, cameras, frames = scene
    out: list = [None] * 12
    errors: list = []
    turn = threading.Condition()
    state = {"next": 0}

    def work(me):
        try:
            for k in range(me, 12, 2):
                with turn:
                    assert turn.wait_for(lambda k=k: state["next"] == k, timeout=60)
                out[k] = r.render(field, camera=cameras[k], **OPTS).rgba
                with turn:
                    state["next"] = k + 1
                    turn.notify_all()
        except Exception as exc:
            errors.append(exc)

    with lic3d.Renderer(size=SIZE) as r:
        _run([threading.Thread(target=work, args=(me,)) for me in (0, 1)])
    _assert_same(out, errors, frames)


def test_renderer_made_on_one_thread_used_on_another(scene):
    field, cameras, frames = scene
    made: list = []
    _run([threading.Thread(target=lambda: made.append(lic3d.Renderer(size=SIZE)))])
    with made[0] as r:
        assert np.array_equal(r.render(field, camera=cameras[3], **OPTS).rgba, frames[3])


def test_probes_from_two_threads(scene):
    field = scene[0]
    rng = np.random.default_rng(4)
    points = [rng.random((300, 3)) * 11 for _ in range(8)]
    with lic3d.Renderer(size=4) as r:
        expected = [r.probe(field, p, **OPTS) for p in points]
        got = _hammer(lambda me: [r.probe(field, p, **OPTS) for p in points[me::2]], threads=2)
    for me in (0, 1):
        for a, b in zip(got[me], expected[me::2], strict=True):
            np.testing.assert_array_equal(a, b)


REENTRY = r"called from inside a progress callback of the same Renderer"


@pytest.mark.parametrize("call", ["render", "probe", "lic_volume", "check_error", "close"])
def test_progress_callback_may_not_use_its_renderer(scene, call):
    field, cameras, frames = scene
    seen: list = []

    def progress(done, total):
        with pytest.raises(RuntimeError, match=REENTRY) as info:
            if call == "render":
                r.render(field)
            elif call == "probe":
                r.probe(field, np.zeros((2, 3)))
            elif call == "lic_volume":
                r.lic_volume(field)
            elif call == "check_error":
                r.check_error()
            else:
                r.close()
        seen.append(str(info.value))

    with lic3d.Renderer(size=SIZE) as r:
        frame = r.render(field, camera=cameras[2], progress=progress, **OPTS)
        assert seen and f"Renderer.{call}" in seen[0]
        np.testing.assert_array_equal(frame.rgba, frames[2])
        # the renderer is intact afterwards
        np.testing.assert_array_equal(r.render(field, camera=cameras[4], **OPTS).rgba, frames[4])


def test_progress_callback_may_use_another_renderer(scene):
    """Another renderer used inside the callback leaves the outer renderer's context current."""
    field, cameras, frames = scene
    inner_frames = []
    with lic3d.Renderer(size=SIZE) as outer, lic3d.Renderer(size=SIZE) as inner:
        frame = outer.render(
            field,
            camera=cameras[1],
            progress=lambda done, total: inner_frames.append(
                inner.render(field, camera=cameras[7], **OPTS).rgba
            ),
            **OPTS,
        )
        made = []

        def make_renderer(done, total):
            with lic3d.Renderer(size=4) as extra:  # creating and closing one inside, too
                made.append(extra.probe(field, np.zeros((1, 3)), **OPTS))

        frame2 = outer.render(field, camera=cameras[8], progress=make_renderer, **OPTS)
    np.testing.assert_array_equal(frame.rgba, frames[1])
    np.testing.assert_array_equal(frame2.rgba, frames[8])
    assert inner_frames and made
    for rgba in inner_frames:
        np.testing.assert_array_equal(rgba, frames[7])


def test_close_from_another_thread_waits_for_the_running_render(scene):
    field, cameras, frames = scene
    started = threading.Event()
    events: list = []
    result: dict = {}
    r = lic3d.Renderer(size=SIZE)

    def progress(done, total):
        started.set()
        time.sleep(0.02)

    def work():
        try:
            result["frame"] = r.render(field, camera=cameras[6], progress=progress, **OPTS)
        except Exception as exc:
            result["error"] = exc
        events.append("render returned")

    thread = threading.Thread(target=work)
    thread.start()
    assert started.wait(timeout=60)
    r.close()
    events.append("close returned")
    thread.join(timeout=60)
    assert "error" not in result, result
    assert events == ["render returned", "close returned"]
    np.testing.assert_array_equal(result["frame"].rgba, frames[6])
    with pytest.raises(RuntimeError, match="this Renderer is closed"):
        r.render(field)
    r.close()  # still idempotent


def test_collected_renderer_does_not_disturb_a_running_one(scene):
    """A renderer garbage-collected (``__del__``) inside another's call keeps that one's context."""
    field, cameras, frames = scene
    doomed = [lic3d.Renderer(size=4)]

    def progress(done, total):
        if doomed:
            doomed.pop().__del__()  # what the collector does when the last reference goes

    with lic3d.Renderer(size=SIZE) as r:
        frame = r.render(field, camera=cameras[9], progress=progress, **OPTS)
    np.testing.assert_array_equal(frame.rgba, frames[9])


# -- module caches --------------------------------------------------------------------------
def test_noise_cache_from_threads_returns_one_template_per_seed(tmp_path, monkeypatch):
    monkeypatch.setattr(noise, "_MEMORY", type(noise._MEMORY)())
    calls = []
    real = noise._band_mask
    monkeypatch.setattr(noise, "_band_mask", lambda *a: calls.append(a) or real(*a))

    def work(me):
        return [noise.dense(16, rng=100 + (k + me) % 3, cache_dir=tmp_path) for k in range(12)]

    results = _hammer(work)
    by_seed: dict = {}
    for templates in results:
        for t in templates:
            by_seed.setdefault(t.seed, set()).add(id(t))
    assert sorted(by_seed) == [100, 101, 102]
    assert all(len(ids) == 1 for ids in by_seed.values()), "one template object per seed"
    assert len(calls) == 3, "each template is generated once"
    assert len(list(tmp_path.glob("*.npy"))) == 3
    assert not list(tmp_path.glob("*.tmp"))
    for t in results[0]:
        np.testing.assert_array_equal(t.data, noise.dense(16, rng=t.seed).data)


def test_noise_cache_eviction_from_threads(monkeypatch):
    monkeypatch.setattr(noise, "_MEMORY", type(noise._MEMORY)())
    monkeypatch.setattr(noise, "_MEMORY_SIZE", 2)

    def work(me):
        out = []
        for k in range(20):
            t = noise.dense(8, rng=(k * 7 + me) % 5)
            t.gradient()  # fills the template's own cache while others count its bytes
            out.append((t.seed, float(t.data[1, 2, 3])))
        return out

    results = _hammer(work)
    expected = {s: float(noise.dense(8, rng=s).data[1, 2, 3]) for s in range(5)}
    assert all(value == expected[seed] for res in results for seed, value in res)
    assert len(noise._MEMORY) <= 2


def test_importance_array_cache_from_threads(monkeypatch):
    monkeypatch.setattr(importance, "_ARRAYS", type(importance._ARRAYS)())
    field = lic3d.datasets.uniform((4, 4, 4))
    rng = np.random.default_rng(9)
    arrays = [rng.random(field.shape) for _ in range(4)]

    def work(me):
        out = []
        for k in range(300):
            a = arrays[(k + me) % 4]
            imp = importance.resolve_importance(field, a.copy())
            out.append((imp.key, float(imp.values[1, 2, 3] * imp.scale), a[1, 2, 3]))
        return out

    for res in _hammer(work):
        for key, value, expected in res:
            assert key[0] == "array"
            assert value == pytest.approx(expected, rel=1e-6)
    assert len(importance._ARRAYS) <= 2


def test_feature_volume_from_threads_is_computed_once(monkeypatch):
    from lic3d import features

    field = lic3d.datasets.tornado((10, 10, 10))
    calls = []
    real = features.scaled_criterion

    def counting(f, name):
        if name == "lambda2":
            calls.append(1)
        time.sleep(0.05)  # widen the window in which a second thread could start it too
        return real(f, name)

    monkeypatch.setattr(features, "scaled_criterion", counting)
    results = _hammer(lambda me: importance.resolve_importance(field, "lambda2"))
    assert len(calls) == 1
    assert len({id(r) for r in results}) == 1
    q = _hammer(lambda me: importance.resolve_importance(field, "q" if me % 2 else "lambda2"))
    assert {r.name for r in q} == {"q", "lambda2"} and len(calls) == 1


def test_interpreter_exit_with_renderers_open_and_one_busy(run_python):
    """``__del__`` at exit never blocks: not on a renderer whose daemon thread is frozen inside
    a render (it holds the lock), nor on renderers never closed or held by a cycle."""
    script = textwrap.dedent(
        """
        import threading, time
        import lic3d
        field = lic3d.datasets.tornado((8, 8, 8))
        used = lic3d.Renderer(size=16)
        used.render(field, lic_steps=2)
        unused = lic3d.Renderer(size=16)
        busy = lic3d.Renderer(size=16)
        started = threading.Event()

        def progress(done, total):
            started.set()
            time.sleep(1000)

        threading.Thread(
            target=lambda: busy.render(field, lic_steps=2, progress=progress), daemon=True
        ).start()
        assert started.wait(30)
        cycle = [lic3d.Renderer(size=8)]
        cycle.append(cycle)
        print("exiting")
        """
    )
    out = run_python(script, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "exiting" and out.stderr == ""


def test_a_forked_child_gets_an_error_not_a_hang(run_python):
    """EGL state does not survive fork: after the parent used a Renderer, a forked child that
    renders would hang in the driver. It gets a RuntimeError saying to use 'spawn' instead,
    for a new Renderer and for one inherited from the parent; 'spawn' workers render."""
    script = textwrap.dedent(
        """
        import multiprocessing as mp
        import lic3d

        def child(kind):
            try:
                if kind == "new":
                    lic3d.Renderer(size=8).render(lic3d.datasets.uniform((4, 4, 4)), lic_steps=1)
                else:
                    inherited.render(lic3d.datasets.uniform((4, 4, 4)), lic_steps=1)
                return "rendered"
            except RuntimeError as exc:
                return str(exc)

        def spawned(_):
            with lic3d.Renderer(size=8) as r:
                return r.render(lic3d.datasets.uniform((4, 4, 4)), lic_steps=1).rgba.shape

        if __name__ == "__main__":
            inherited = lic3d.Renderer(size=8)
            inherited.render(lic3d.datasets.uniform((4, 4, 4)), lic_steps=1)
            with mp.get_context("fork").Pool(1) as pool:
                print(pool.map(child, ["new", "inherited"]))
            with mp.get_context("spawn").Pool(1) as pool:
                print(pool.map(spawned, [0]))
            inherited.close()
        """
    )
    out = run_python(script, timeout=120, as_file=True)
    assert out.returncode == 0, out.stderr
    forked, spawned = out.stdout.strip().splitlines()
    assert forked.count("forked from a process that used EGL") == 2, forked
    assert "multiprocessing.get_context('spawn')" in forked
    assert spawned == "[(8, 8, 4)]"
