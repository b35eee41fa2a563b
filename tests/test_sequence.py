"""lic3d.FieldSequence: time-dependent fields, rendered frame by frame with one value range."""

from __future__ import annotations

import numpy as np
import pytest

import lic3d
from lic3d import FieldSequence, TransferFunction, VectorField

BASE = lic3d.datasets.tornado(16)
FAST = dict(lic_steps=6, noise_mode="fixed", background="black")


def _scaled(k: int) -> VectorField:
    return VectorField(BASE.data * (1.0 + k))


def test_list_array_and_function_give_the_same_frames():
    fields = [_scaled(k) for k in range(3)]
    data = np.stack([f.data for f in fields])
    calls = []

    def make(t):
        calls.append(t)
        return _scaled(int(t))

    for seq in (
        FieldSequence(fields),
        FieldSequence.from_array(data),
        FieldSequence(make, times=[0, 1, 2]),
    ):
        assert len(seq) == 3 and seq.times.tolist() == [0.0, 1.0, 2.0]
        for k in (2, 0, -2):
            assert np.array_equal(seq[k].data, fields[k].data)
    assert calls == [2.0, 0.0, 1.0]  # lazily, once per frame while kept


def test_a_function_is_called_once_per_frame_while_the_frame_is_kept():
    calls = []
    seq = FieldSequence(lambda t: calls.append(t) or _scaled(0), times=[0.0, 0.5, 1.0])
    for k in (0, 0, 1, 0, 2, 0):
        seq[k]
    assert calls == [0.0, 0.5, 1.0]  # 0 kept throughout (the last two used are kept)


def test_every_frame_must_share_the_grid():
    other = VectorField(BASE.data, spacing=2.0)
    with pytest.raises(ValueError, match="frame 1 has"):
        FieldSequence([BASE, other])
    seq = FieldSequence(lambda t: BASE if t == 0 else other, times=[0, 1])
    seq[0]
    with pytest.raises(ValueError, match="every frame must be on frame 0's grid"):
        seq[1]


def test_value_range_covers_every_frame():
    seq = FieldSequence([_scaled(k) for k in range(3)])
    lo, hi = seq.value_range()
    assert lo == 0.0 and hi == pytest.approx(3.0 * BASE.max_magnitude, rel=1e-6)
    assert seq.value_range(frames=[0])[1] == pytest.approx(BASE.max_magnitude, rel=1e-6)
    hi2 = seq.value_range("lambda2")[1]
    one = lic3d.importance.resolve_importance(_scaled(2), "lambda2").default_range
    assert hi2 == pytest.approx(one[1], rel=1e-6)


def test_frames_share_one_value_range_so_colours_do_not_flicker():
    """Fields that differ by a factor: rendered alone each normalises to its own vmax and all
    look alike; in a sequence the slow frame is dimmer, as it should be."""
    seq = FieldSequence([_scaled(k) for k in range(3)])
    with lic3d.Renderer(size=24) as r:
        anim = r.render_frames(seq, **FAST)
        alone = [r.render(f, **FAST) for f in seq]
        shared = TransferFunction(value_range=seq.value_range())
        direct = [r.render(f, transfer=shared, **FAST) for f in seq]
    np.testing.assert_allclose(alone[0].pixels, alone[2].pixels, atol=1e-5)
    for a, b in zip(anim, direct, strict=True):
        np.testing.assert_array_equal(a.pixels, b.pixels)
    assert anim[0].pixels[..., :3].mean() < 0.8 * anim[2].pixels[..., :3].mean()


def test_a_sequence_uploads_each_frame_into_the_same_two_textures():
    seq = FieldSequence(lambda t: lic3d.datasets.tornado(16, time=int(t)), times=range(5))
    with lic3d.Renderer(size=16) as r:
        anim = r.render_frames(seq, progress=False, **FAST)
        assert r.uploads["field"] == 5 and r.allocations["field"] == 2
        assert r.uploads["noise"] == 1  # the noise stays fixed in object space
    assert not np.array_equal(anim[0].pixels, anim[4].pixels)


def test_cameras_and_phases_go_with_the_time_steps():
    seq = FieldSequence([BASE, BASE])
    cams = lic3d.animation.orbit(BASE, 2)
    with lic3d.Renderer(size=16) as r:
        anim = r.render_frames(seq, cameras=cams, **FAST)
        with pytest.raises(ValueError, match="got 2 time steps and 3 phases"):
            r.render_frames(seq, phases=[0, 1, 2], **FAST)
    assert not np.array_equal(anim[0].pixels, anim[1].pixels)


def test_from_xarray_reads_one_step_at_a_time():
    import xarray as xr

    steps = [lic3d.datasets.tornado(12, time=t) for t in (0, 20, 40)]
    nz, ny, nx = steps[0].shape
    coords = {d: np.arange(n) / (n - 1) for d, n in zip("zyx", (nz, ny, nx), strict=True)}
    when = np.array(["2026-01-01T00:00", "2026-01-01T00:10", "2026-01-01T01:00"], "datetime64[s]")
    da = xr.DataArray(
        np.stack([s.data for s in steps]),
        dims=("time", "z", "y", "x", "c"),
        coords={"time": when, **coords},
    )
    read = []

    class Counting:  # what the sequence reads of the data: one step per frame made
        def __init__(self, da):
            self.da, self.dims, self.sizes, self.coords = da, da.dims, da.sizes, da.coords

        def isel(self, sel):
            read.append(sel["time"])
            return self.da.isel(sel)

    seq = FieldSequence.from_xarray(Counting(da))
    assert seq.times.tolist() == [0.0, 600.0, 3600.0] and read == []
    np.testing.assert_array_equal(seq[2].data, steps[2].data)
    assert read == [2] and seq.made_by_function
    np.testing.assert_array_equal(seq[0].data, steps[0].data)
    with pytest.raises(ValueError, match="time must name a dimension of the data"):
        FieldSequence.from_xarray(da, time="t")


@pytest.mark.parametrize("color_by", ["x", "lambda2"])
def test_every_colour_scalar_shares_one_range_over_the_sequence(color_by):
    """Not only the speed: a component's or a feature's default colour range differs per frame
    too (it scales with the field), so a sequence colours every frame with their union."""
    seq = FieldSequence([_scaled(k) for k in range(2)])
    ranges = [lic3d.importance.resolve_color(f, color_by).value_range for f in seq]
    union = (min(r[0] for r in ranges), max(r[1] for r in ranges))
    assert ranges[0] != ranges[1]
    assert seq.color_range(color_by) == pytest.approx(union)
    shared = TransferFunction(value_range=seq.value_range())
    with lic3d.Renderer(size=24) as r:
        anim = r.render_frames(seq, color_by=color_by, **FAST)
        direct = [
            r.render(f, transfer=shared, color_by=color_by, color_range=union, **FAST) for f in seq
        ]
    for a, b in zip(anim, direct, strict=True):
        np.testing.assert_array_equal(a.pixels, b.pixels)


def test_threads_asking_for_one_frame_make_it_once():
    """A viewer's worker and the notebook thread, or the threads of one dask worker sharing a
    broadcast sequence, index it at once: the kept frames are guarded, so each is made once."""
    import pickle
    import threading
    import time

    calls = []

    def make(t):
        calls.append(t)
        time.sleep(0.2)  # both threads arrive while the frame is being made
        return _scaled(int(t))

    seq = FieldSequence(make, times=[0.0, 1.0])
    got = []
    threads = [threading.Thread(target=lambda: got.append(seq[1])) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert calls == [1.0] and got[0] is got[1]
    copy = pickle.loads(pickle.dumps(FieldSequence([BASE, BASE])))  # the lock is not pickled
    assert copy[1] is not None and len(copy) == 2
