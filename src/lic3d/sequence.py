"""Time-dependent fields: a sequence of :class:`~lic3d.VectorField` on one grid, with times.

:class:`FieldSequence` holds a list of fields, an array with a leading time axis
``(nt, nz, ny, nx, 3)``, or a function ``t -> VectorField`` (e.g. ``lambda t:
lic3d.datasets.tornado(64, time=t)``), and makes each frame's field only when it is asked for
(the last few are kept). :meth:`lic3d.Renderer.render_frames` renders one frame per time step
with one value range for the importance and one for the ``color_by`` scalar across the whole
sequence (:meth:`FieldSequence.value_range`, :meth:`FieldSequence.color_range`), so colours do
not flicker from frame to frame. The renderer
writes each new field into the texture of an evicted one of the same shape (no reallocation:
``lic3d.gpu.resources``), and the noise stays fixed in object space, so consecutive frames are
coherent.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import _validate
from .field import VectorField

__all__ = ["FieldSequence", "PathlineFrames"]

#: Fields a sequence keeps made (a pathline frame reads three: the step and its neighbours).
KEEP = 3


class FieldSequence(Sequence):
    """Vector fields at increasing times, all on one grid.

    Parameters
    ----------
    fields : sequence of VectorField, or callable(t) -> VectorField
        The frames, or a function making the frame of time t (called lazily, once per frame
        while it is kept).
    times : array_like (nt,), optional
        Strictly increasing times, any units; default ``0, 1, ..., nt - 1`` for a list
        (required with a function).

    Notes
    -----
    Every frame must have frame 0's shape, spacing and origin (checked as each is made, with a
    ``ValueError`` naming the frame). Threads may share a sequence: a frame asked for by two
    at once is made once (frames are made one at a time).
    """

    def __init__(self, fields, times=None) -> None:
        if callable(fields) and not isinstance(fields, VectorField):
            if times is None:
                raise ValueError(
                    "times must be given with a function of t: the times to call it at"
                )
            t = self._times(times, None)
            self._setup(_FunctionStep(fields, t), t, lazy=True)
            return
        items = list(fields) if not isinstance(fields, VectorField) else [fields]
        if not items or not all(isinstance(f, VectorField) for f in items):
            raise ValueError(
                f"fields must be a non-empty sequence of lic3d.VectorField or a function "
                f"t -> VectorField; got {_validate._show(fields)}"
            )
        self._setup(items.__getitem__, self._times(times, len(items)), lazy=False)
        for k, f in enumerate(items):
            self._check(k, f)

    def _setup(self, make, times: np.ndarray, *, lazy: bool) -> None:
        """The state of every sequence: ``make(k)`` the field of step k (list, array, function
        or xarray step), its times, and whether the steps are made on demand."""
        self._make_step = make
        self.times = times
        self.made_by_function = lazy
        self._kept: OrderedDict[int, VectorField] = OrderedDict()
        self._lock = threading.RLock()
        self._grid = None

    def _make(self, k: int) -> VectorField:
        field = self._make_step(k)
        if not isinstance(field, VectorField):
            raise ValueError(
                f"the function must return a lic3d.VectorField; at t = {self.times[k]:g} it "
                f"returned {type(field).__name__}"
            )
        return field

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_kept"] = OrderedDict()  # made frames stay here: a copy makes its own
        del state["_lock"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()

    @staticmethod
    def _times(times, n: int | None) -> np.ndarray:
        if times is None:
            return np.arange(n, dtype=np.float64)
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or (n is not None and t.size != n):
            want = "one per field" if n is not None else "at least one"
            raise ValueError(
                f"times must be a 1-D sequence ({want}{f', {n}' if n is not None else ''}); "
                f"got shape {t.shape}"
            )
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise ValueError(
                f"times must be finite and strictly increasing; got {_validate._show(times)}"
            )
        return t

    @classmethod
    def from_array(cls, data, *, times=None, spacing=1.0, origin=0.0) -> FieldSequence:
        """A sequence of the frames of ``data`` (nt, nz, ny, nx, 3), each one
        :class:`~lic3d.VectorField` (made when asked for) with ``spacing`` and ``origin``.
        ``data`` may be any array-like that slices lazily along its first axis (a memory map,
        a zarr or dask array)."""
        shape = getattr(data, "shape", None)
        if shape is None:
            data = np.asarray(data)
            shape = data.shape
        if len(shape) != 5 or shape[-1] != 3:
            raise ValueError(
                f"data must have shape (nt, nz, ny, nx, 3), a leading time axis; got shape "
                f"{tuple(shape)}"
            )
        seq = cls.__new__(cls)
        seq._setup(_ArrayStep(data, spacing, origin), cls._times(times, int(shape[0])), lazy=False)
        return seq

    @classmethod
    def from_xarray(cls, data, *, time: str = "time", vectors=None, dims=None) -> FieldSequence:
        """A sequence of the steps of an xarray ``DataArray`` or ``Dataset`` along its
        dimension ``time``, each read when asked for through :func:`lic3d.interop.from_xarray`
        (``vectors``, ``dims`` as there) of ``data.isel({time: k})``: a dask- or zarr-backed
        dataset (``xarray.open_zarr``, ``open_dataset(chunks=...)``) loads one step at a time.
        Times come from the ``time`` coordinate (numbers, or datetimes as seconds since the
        first), else ``0, 1, ...``."""
        dims_present = list(getattr(data, "dims", ()))
        if time not in dims_present:
            raise ValueError(
                f"time must name a dimension of the data (its dimensions: "
                f"{', '.join(map(repr, dims_present)) or 'none'}); got {time!r}"
            )
        n = int(dict(data.sizes)[time])
        times = None
        if time in data.coords:
            t = np.asarray(data.coords[time].values)
            if np.issubdtype(t.dtype, np.datetime64) or np.issubdtype(t.dtype, np.timedelta64):
                t = (t - t[0]) / np.timedelta64(1, "s")
            times = t.astype(np.float64)
        seq = cls.__new__(cls)
        seq._setup(_XarrayStep(data, time, vectors, dims), cls._times(times, n), lazy=True)
        return seq

    def __len__(self) -> int:
        return int(self.times.size)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        n = len(self)
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"frame indices must be integers or slices; got {_validate._show(k)}")
        if not -n <= k < n:
            raise IndexError(f"frame {k} is out of range for a sequence of {n} frames")
        k = int(k) % n
        with self._lock:
            if k in self._kept:
                self._kept.move_to_end(k)
                return self._kept[k]
            field = self._make(k)
            self._check(k, field)
            self._kept[k] = field
            while len(self._kept) > KEEP:
                self._kept.popitem(last=False)
            return field

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    def _check(self, k: int, field: VectorField) -> None:
        grid = (field.shape, tuple(field.spacing), tuple(field.origin))
        if self._grid is None:
            self._grid = grid
        elif grid != self._grid:
            raise ValueError(
                f"every frame must be on frame 0's grid (shape, spacing, origin) {self._grid}; "
                f"frame {k} has {grid}"
            )

    def value_range(self, importance="magnitude", frames=None) -> tuple[float, float]:
        """One ``(lo, hi)`` for the importance over ``frames`` (indices, default all): the
        union of each frame's default range (``(0, vmax)`` for the speed, world units), the
        value range a render of every frame then shares. Visits each frame once."""
        from .importance import resolve_importance

        indices = range(len(self)) if frames is None else list(frames)
        lo, hi = np.inf, -np.inf
        for k in indices:
            field = self[k]
            if isinstance(importance, str) and importance == "magnitude":
                a, b = 0.0, field.max_magnitude
            else:
                a, b = resolve_importance(field, importance).default_range
            lo, hi = min(lo, a), max(hi, b)
        if not hi > lo:
            hi = lo + max(1.0, abs(lo))  # all still: any range shows nothing
        return float(lo), float(hi)

    def color_range(self, color_by, frames=None) -> tuple[float, float] | None:
        """One ``(lo, hi)`` for ``color_by`` over ``frames`` (indices, default all): the union
        of each frame's default colour range (:func:`lic3d.importance.resolve_color`: the
        speed's ``(0, vmax)``, a component's ``(-m, m)``, a feature's ``(0, p)``), in the
        scalar's units; None where every frame has the same range anyway (``"importance"``,
        which follows the transfer function's ``value_range``, or an array). Visits each frame
        once."""
        from .importance import _by_importance, resolve_color

        if _by_importance(color_by) or not isinstance(color_by, str):
            return None
        indices = range(len(self)) if frames is None else list(frames)
        lo, hi = np.inf, -np.inf
        for k in indices:
            a, b = resolve_color(self[k], color_by).value_range
            lo, hi = min(lo, a), max(hi, b)
        return float(lo), float(hi)

    def __repr__(self) -> str:
        grid = "" if self._grid is None else f", shape {self._grid[0]}"
        return (
            f"FieldSequence({len(self)} frames, t = {self.times[0]:g} .. {self.times[-1]:g}{grid})"
        )


@dataclass(frozen=True, eq=False)
class PathlineFrames:
    """What a pathline LIC through the time of step k reads (``lines="pathline"``).

    Attributes
    ----------
    previous, field, next : VectorField
        Steps k - 1, k, k + 1 (at the ends of the sequence, step k itself).
    scale : (float, float)
        Texel of ``previous`` and of ``next`` -> texel units of ``field`` (the ratio of their
        velocity scales: every texture stores ``v / vmax`` of its own field).
    speed : (float, float)
        ``c``: box-local length per interval (``t_k - t_{k-1}``, ``t_{k+1} - t_k``) at texel
        speed 1 (``vmax_k * interval / length_unit``), so that a step of local length ``l`` at
        texel speed ``|u|`` takes ``l / (|u| c)`` of the interval. 1 where there is no
        neighbour (nothing changes there).
    """

    previous: VectorField
    field: VectorField
    next: VectorField
    scale: tuple[float, float]
    speed: tuple[float, float]

    @classmethod
    def of(cls, sequence: FieldSequence, k: int, unit: float) -> PathlineFrames:
        """Step ``k`` of ``sequence``; ``unit`` is the world length of a local unit."""
        n = len(sequence)
        field = sequence[k]
        vmax = field.velocity_scale
        prev = sequence[k - 1] if k > 0 else field
        nxt = sequence[k + 1] if k < n - 1 else field
        t = sequence.times
        gaps = (t[k] - t[k - 1] if k > 0 else 0.0, t[k + 1] - t[k] if k < n - 1 else 0.0)
        speed = tuple(vmax * g / unit if g > 0 else 1.0 for g in gaps)
        scale = (prev.velocity_scale / vmax, nxt.velocity_scale / vmax)
        return cls(prev, field, nxt, scale, speed)  # type: ignore[arg-type]


def time_step(field, frame) -> tuple[VectorField, FieldSequence | None, int | None]:
    """``(the field to draw, the sequence or None, the step or None)`` of the ``field`` (a
    VectorField, or a FieldSequence and the index ``frame`` of one of its steps) that a render,
    probe or trace is given."""
    if isinstance(field, FieldSequence):
        if frame is None:
            raise ValueError(
                f"frame must be given with a FieldSequence: the index of the time step to "
                f"draw, 0 .. {len(field) - 1}"
            )
        k = _validate.integer("frame", frame, low=0, high=len(field) - 1)
        return field[k], field, k
    if frame is not None:
        raise ValueError(
            f"frame picks a time step of a lic3d.FieldSequence; field is a "
            f"{type(field).__name__}: pass the sequence, or no frame"
        )
    return field, None, None


def pathline_frames(field: VectorField, sequence, k, lic) -> PathlineFrames | None:
    """The neighbouring steps of ``lines="pathline"`` (None for streamlines)."""
    if lic.lines != "pathline":
        return None
    if sequence is None:
        raise ValueError(
            "lines='pathline' integrates along the flow through time: pass a "
            "lic3d.FieldSequence as the field and frame=<step>"
        )
    from .derived import LocalLic

    return PathlineFrames.of(sequence, k, LocalLic.of(field, lic).unit)


@dataclass(frozen=True, eq=False)
class _FunctionStep:
    """Step k of a sequence made by a function of t (called at the sequence's times)."""

    function: object
    times: np.ndarray

    def __call__(self, k: int) -> VectorField:
        return self.function(float(self.times[k]))


@dataclass(frozen=True, eq=False)
class _ArrayStep:
    """Step k of an array (nt, nz, ny, nx, 3) with a grid (FieldSequence.from_array)."""

    data: object
    spacing: object
    origin: object

    def __call__(self, k: int) -> VectorField:
        return VectorField(np.asarray(self.data[k]), spacing=self.spacing, origin=self.origin)


@dataclass(frozen=True, eq=False)
class _XarrayStep:
    """Step k of an xarray object along ``time`` as a VectorField (FieldSequence.from_xarray)."""

    data: object
    time: str
    vectors: object
    dims: object

    def __call__(self, k: int) -> VectorField:
        from .interop import from_xarray

        return from_xarray(self.data.isel({self.time: k}), vectors=self.vectors, dims=self.dims)
