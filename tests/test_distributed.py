"""lic3d.distributed: a sweep on a 2-worker LocalCluster (processes) equals the same sweep in
one process, pixel for pixel, and survives a worker that dies mid-sweep."""

from __future__ import annotations

import functools
import os
import sys
import time

import cloudpickle
import distributed
import numpy as np
import pytest

import lic3d
from lic3d import FieldSequence, TransferFunction, animation
from lic3d import distributed as ldist

FIELD = lic3d.datasets.tornado(16)
FAST = dict(lic_steps=6, noise_mode="fixed", background="black")

# the workers unpickle this module's functions by value (tests/ is not on their path)
cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


def test_frames_equal_one_process_pixel_for_pixel(client):
    cams = animation.orbit(FIELD, 4)
    phases = animation.phases(4)
    got = ldist.render_frames(FIELD, cameras=cams, phases=phases, client=client, size=24, **FAST)
    with lic3d.Renderer(size=24) as r:
        want = r.render_frames(FIELD, cameras=cams, phases=phases, **FAST)
    assert len(got) == 4
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a.pixels, b.pixels)


def test_a_sequence_equals_one_process(client):
    seq = FieldSequence([lic3d.datasets.tornado(16, time=t) for t in (0, 40, 80)])
    got = ldist.render_frames(seq, client=client, size=20, **FAST)
    with lic3d.Renderer(size=20) as r:
        want = r.render_frames(seq, **FAST)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a.pixels, b.pixels)


def _dies_once(t: float, marker: str):
    """Frame t = 2 kills the worker process that makes it, the first time only."""
    try:
        distributed.get_worker()
        on_worker = True
    except ValueError:
        on_worker = False
    if on_worker and t == 2.0 and not os.path.exists(marker):
        with open(marker, "w"):
            pass
        os._exit(1)
    return lic3d.datasets.tornado(16, time=int(10 * t))


def test_a_worker_that_dies_has_its_frames_rerun(client, tmp_path):
    marker = str(tmp_path / "died")
    seq = FieldSequence(functools.partial(_dies_once, marker=marker), times=range(5))
    tf = TransferFunction(value_range=(0.0, 0.5))  # no local pass over the frames
    got = ldist.render_frames(seq, client=client, size=16, transfer=tf, **FAST)
    assert os.path.exists(marker)  # a worker did die
    with lic3d.Renderer(size=16) as r:
        want = [r.render(seq[k], transfer=tf, **FAST) for k in range(5)]
    assert len(got) == 5
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a.pixels, b.pixels)


def test_bad_client():
    with pytest.raises(ValueError, match=r"client must be a dask\.distributed\.Client or None"):
        ldist.render_frames(FIELD, phases=[0.0], client="tcp://x:1")


def _tasks_left(client, timeout: float = 10.0) -> int:
    """Tasks (frames, scattered data) the scheduler still holds once they settle."""
    deadline = time.monotonic() + timeout
    while True:
        n = client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))
        if n == 0 or time.monotonic() > deadline:
            return n
        time.sleep(0.05)


def test_a_failed_sweep_leaves_nothing_on_the_given_cluster(client):
    assert _tasks_left(client) == 0

    def stop(done, total):  # the user gives up after the first frame (an error, ^C)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as info:  # its traceback keeps the call's locals
        ldist.render_frames(
            FIELD, phases=animation.phases(6), client=client, size=16, progress=stop, **FAST
        )
    assert _tasks_left(client) == 0  # the other frames were cancelled, the field released
    with pytest.raises(ValueError, match="progress must be None, True, False"):
        ldist.render_frames(FIELD, phases=[0.0], client=client, progress="yes")
    assert _tasks_left(client, timeout=0.5) == 0  # refused before anything was sent
    del info


def test_a_worker_thread_keeps_one_renderer_and_closes_the_last_size():
    a = ldist.worker_renderer((8, 8))
    assert ldist.worker_renderer((8, 8)) is a  # textures and shaders stay between frames
    b = ldist.worker_renderer((12, 10))  # a sweep of another size: the first is released
    assert a.session.closed and not b.session.closed
    b.close()  # closed by someone else: a fresh one next time
    c = ldist.worker_renderer((12, 10))
    assert c is not b and not c.session.closed
    c.close()


def test_options_common_to_every_frame_reach_each_worker_once(client):
    """The transfer function (and any array option) is sent once per worker, not pickled into
    every task: a worker's renderer uploads its tables for its first frame only."""
    cams = animation.orbit(FIELD, 6)
    tf = TransferFunction(value_range=(0.0, 0.5))
    got = ldist.render_frames(FIELD, cameras=cams, client=client, size=16, transfer=tf, **FAST)
    uploads = sum("transfer" in f.stats["uploads"] for f in got)
    assert uploads <= 2  # one per worker (2 single-threaded workers), not one per frame
