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

import numpy as np

from . import _validate
from .field import VectorField

__all__ = ["FieldSequence"]

#: Fields a sequence keeps made (the frame being rendered and the one before it).
KEEP = 2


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
        self._function = self._list = self._array = None
        if callable(fields) and not isinstance(fields, VectorField):
            if times is None:
                raise ValueError(
                    "times must be given with a function of t: the times to call it at"
                )
            self._function = fields
            n = None
        else:
            items = list(fields) if not isinstance(fields, VectorField) else [fields]
            if not items or not all(isinstance(f, VectorField) for f in items):
                raise ValueError(
                    f"fields must be a non-empty sequence of lic3d.VectorField or a function "
                    f"t -> VectorField; got {_validate._show(fields)}"
                )
            self._list = items
            n = len(items)
        self.times = self._times(times, n)
        self._kept: OrderedDict[int, VectorField] = OrderedDict()
        self._lock = threading.RLock()
        self._grid = None
        for k, f in enumerate(self._list or ()):
            self._check(k, f)

    @property
    def made_by_function(self) -> bool:
        """Whether frames come from a function of t (cheap to send: the function, not data)."""
        return self._function is not None

    def _make(self, k: int) -> VectorField:
        if self._list is not None:
            return self._list[k]
        if self._array is not None:
            data, spacing, origin = self._array
            return VectorField(np.asarray(data[k]), spacing=spacing, origin=origin)
        field = self._function(float(self.times[k]))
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
        seq._function = seq._list = None
        seq._array = (data, spacing, origin)
        seq.times = cls._times(times, int(shape[0]))
        seq._kept = OrderedDict()
        seq._lock = threading.RLock()
        seq._grid = None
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
