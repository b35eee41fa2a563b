"""Importance: the scalar that the transfer function's colour and opacity are indexed by.

Paper sec. 6.1: the opacity of a sample (and so whether its LIC is computed at all) comes from an
importance function. By default it is the speed, which rides in the field texture's alpha
channel at no cost. A feature volume (``"lambda2"``, ``"q"`` or any array of the field's shape)
is a separate single-channel texture, interpolated trilinearly at each sample like the field;
the transfer function then shows, for example, vortices in one colour and the rest of the flow
faintly in another (focus and context, paper fig. 9d).

Volumes are stored divided by their largest ``|value|`` (``Importance.scale``), so any units,
however huge or tiny, fit a float texture; ``value_range`` stays in the true units.
"""

from __future__ import annotations

import hashlib
import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ._identity import frozen_array
from .field import VectorField

IMPORTANCES: tuple[str, ...] = ("magnitude", "lambda2", "q")
#: per field: its feature volumes by name, and a lock so that threads compute each once
_FEATURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: the last importance arrays resolved, by content: a re-render skips their scaling
_ARRAYS: OrderedDict[tuple, Importance] = OrderedDict()
_LOCK = threading.Lock()  # guards _FEATURES and _ARRAYS (not the computations)


@dataclass(frozen=True, eq=False)
class Importance:
    """A resolved importance quantity.

    Attributes
    ----------
    name : str
        ``"magnitude"``, ``"lambda2"``, ``"q"`` or ``"array"``.
    values : ndarray (nz, ny, nx) float32, or None
        The importance at each node divided by :attr:`scale` (so in [-1, 1]); None for the
        speed (the field texture's alpha holds ``|v| / vmax``).
    scale : float
        True importance = ``values * scale``; for the speed it is the field's vmax.
    key : tuple
        Identity of the values, for the renderer's upload caches (content hash for arrays).
    default_range : (float, float)
        The true values mapped to t = 0 and t = 1 when the transfer function gives no
        ``value_range``.
    """

    name: str
    values: np.ndarray | None
    scale: float
    key: tuple
    default_range: tuple[float, float]

    @property
    def is_volume(self) -> bool:
        return self.values is not None

    def value_map(self, value_range) -> tuple[float, float]:
        """Coefficients ``(a, b)`` with ``t = clamp(a s + b, 0, 1)`` for the stored value s.

        ``value_range`` (lo, hi) is in the importance's own units (speeds in world units for
        the magnitude); None uses :attr:`default_range`.
        """
        lo, hi = value_range if value_range is not None else self.default_range
        return self.scale / (hi - lo), -lo / (hi - lo)


#: elements per chunk of the passes over an importance array (float64 temporaries of 512 KB)
CHUNK = 1 << 16


def _importance(name, stored, lo, hi, exp, key, positive) -> Importance:
    """An Importance for values ``v * 2**exp`` whose extremes are ``lo <= v <= hi``, ``stored``
    already divided by ``max(|lo|, |hi|)`` (or 1 if that is 0)."""
    top = max(-lo, hi)
    scale = math.ldexp(top, exp) if top > 0.0 else 1.0
    if positive:  # features: 0 up to the largest positive value
        hi = math.ldexp(max(hi, 0.0), exp)
        default = (0.0, hi if hi > 0.0 else scale)
    else:
        lo, hi = math.ldexp(lo, exp), math.ldexp(hi, exp)
        default = (lo, hi if hi > lo else lo + max(1.0, abs(lo)))
    return Importance(name, frozen_array(stored, copy=False), scale, key, default)


def _extremes(values: np.ndarray) -> tuple[float, float]:
    """``(min, max)`` of a C-contiguous float array, chunk by chunk (no temporaries)."""
    flat = values.reshape(-1)
    lo, hi = math.inf, -math.inf
    for start in range(0, flat.size, CHUNK):
        chunk = flat[start : start + CHUNK]
        lo, hi = min(lo, float(chunk.min())), max(hi, float(chunk.max()))
    return lo, hi


def _feature(field: VectorField, name: str) -> Importance:
    """-lambda2 or Q of ``field``, computed once per field (threads asking at the same time
    wait for the first) and kept while the field lives."""
    with _LOCK:
        lock, cache = _FEATURES.setdefault(field, (threading.Lock(), {}))
    with lock:
        if name not in cache:
            cache[name] = _compute_feature(field, name)
        return cache[name]


def _compute_feature(field: VectorField, name: str) -> Importance:
    """-lambda2 or Q, from float32 values scaled by a power of two (they go as (v / h)^2, which
    overflows or underflows for huge speeds or tiny cells), normalised in place: the only
    full-size array made is the stored volume."""
    from . import features

    values, exp = features.scaled_criterion(field, name)
    lo, hi = _extremes(values)
    if name == "lambda2":  # positive in vortices
        lo, hi = -hi, -lo
    top = max(-lo, hi)
    try:
        finite = top == 0.0 or 0.0 < math.ldexp(top, exp) < math.inf
    except OverflowError:
        finite = False
    if not finite:
        raise ValueError(
            f"importance={name!r} of this field is of order {top:.3g} * 2**{exp} (velocity over "
            f"length, squared, in its units), beyond the float64 range: rescale the velocities or "
            f"the spacing, or pass the feature as an array"
        )
    if top > 0.0:  # values / top, or -values / top for lambda2 (float32, exact max 1)
        np.divide(values, -top if name == "lambda2" else top, out=values)
    return _importance(name, values, lo, hi, exp, (name, field.uid), True)


def _array_importance(arr: np.ndarray, key: tuple) -> Importance:
    """An importance array (C-contiguous, numeric) checked and stored divided by its largest
    ``|value|``, in two passes over chunks: ``float32(float64(arr) / top)`` element by element,
    with no full-size temporary."""
    flat = arr.reshape(-1)
    lo, hi, bad = math.inf, -math.inf, 0
    for start in range(0, flat.size, CHUNK):
        chunk = flat[start : start + CHUNK].astype(np.float64)
        finite = np.isfinite(chunk)
        if not finite.all():
            bad += int(finite.size - np.count_nonzero(finite))
        elif not bad:
            lo, hi = min(lo, float(chunk.min())), max(hi, float(chunk.max()))
    if bad:
        raise ValueError(f"importance array must be finite; got {bad} NaN or Inf values")
    top = max(-lo, hi)
    top = top if top > 0.0 else 1.0
    stored = np.empty(arr.shape, dtype=np.float32)
    out = stored.reshape(-1)
    for start in range(0, flat.size, CHUNK):
        chunk = flat[start : start + CHUNK].astype(np.float64)
        chunk /= top
        out[start : start + CHUNK] = chunk
    return _importance("array", stored, lo, hi, 0, key, False)


def resolve_importance(field: VectorField, importance) -> Importance:
    """Validate ``importance=`` and build the volume it names.

    ``"magnitude"`` (default): the speed ``|v|``, range (0, vmax). ``"lambda2"``: ``-lambda2``
    (:func:`lic3d.features.lambda2`; positive inside vortices), range (0, its maximum).
    ``"q"``: the Q criterion, range (0, its maximum). An array of shape (nz, ny, nx): those
    values, range (min, max) (a constant array maps to t = 0 unless the transfer function's
    ``value_range`` says otherwise; booleans are 0 and 1). Feature volumes are computed once per
    field and kept while it lives; arrays are identified by a hash of their content, so an
    unchanged array is neither rescaled nor uploaded again.
    """
    if importance is None or (isinstance(importance, str) and importance == "magnitude"):
        vmax = field.velocity_scale
        return Importance("magnitude", None, vmax, ("magnitude", field.uid), (0.0, vmax))
    if isinstance(importance, str):
        if importance not in IMPORTANCES:
            allowed = ", ".join(repr(c) for c in IMPORTANCES)
            raise ValueError(
                f"importance must be one of {allowed} or an array of the field's shape "
                f"{field.shape}; got {importance!r}"
            )
        return _feature(field, importance)
    arr = np.asarray(importance)
    if arr.dtype.kind not in "biuf":
        raise ValueError(
            f"importance must be a name or an array of the field's shape {field.shape}; got "
            f"{type(importance).__name__}"
        )
    if arr.shape != field.shape:
        raise ValueError(
            f"importance array must have the field's shape {field.shape} (nz, ny, nx); got "
            f"{arr.shape}"
        )
    arr = np.ascontiguousarray(arr)
    key = ("array", arr.shape, arr.dtype.str, _digest(arr))
    with _LOCK:
        known = _ARRAYS.get(key)
        if known is not None:  # the same content again (a re-render): no re-check, no re-scaling
            _ARRAYS.move_to_end(key)
            return known
    resolved = _array_importance(arr, key)
    with _LOCK:
        resolved = _ARRAYS.setdefault(key, resolved)  # another thread's, if it was first
        _ARRAYS.move_to_end(key)
        while len(_ARRAYS) > 2:
            _ARRAYS.popitem(last=False)
    return resolved


def _digest(arr: np.ndarray) -> str:
    """Content hash of a C-contiguous array (about 1 GB/s)."""
    return hashlib.blake2b(memoryview(arr).cast("B"), digest_size=16).hexdigest()
