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

    def stored(self, field: VectorField, texture_format: str) -> np.ndarray:
        """What the shader reads per node, (nz, ny, nx): ``|v| / vmax`` as stored in the field
        texture, or :attr:`values`."""
        if self.values is None:
            return field.decoded(texture_format)[..., 3]
        return self.values.astype(np.float64)

    def value_map(self, value_range) -> tuple[float, float]:
        """Coefficients ``(a, b)`` with ``t = clamp(a s + b, 0, 1)`` for the stored value s.

        ``value_range`` (lo, hi) is in the importance's own units (speeds in world units for
        the magnitude); None uses :attr:`default_range`.
        """
        lo, hi = value_range if value_range is not None else self.default_range
        return self.scale / (hi - lo), -lo / (hi - lo)


def _normalised(name: str, values: np.ndarray, unit: float, key: tuple, positive: bool):
    """An Importance for ``values * unit`` (values float64), stored divided by its max |.|."""
    top = float(np.max(np.abs(values), initial=0.0))
    top = top if top > 0.0 else 1.0
    stored = frozen_array(values / top, np.float32)
    scale = top * unit
    if positive:  # features: 0 up to the largest positive value
        hi = float(values.max(initial=0.0)) * unit
        default = (0.0, hi if hi > 0.0 else scale)
    else:
        lo, hi = float(values.min()) * unit, float(values.max()) * unit
        default = (lo, hi if hi > lo else lo + max(1.0, abs(lo)))
    return Importance(name, stored, scale, key, default)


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
    """-lambda2 or Q, from values scaled by a power of two (they go as (v / h)^2, which
    overflows or underflows for huge speeds or tiny cells); the true values must be float64."""
    from . import features

    values, exp = features.scaled_criterion(field, name)
    if name == "lambda2":
        values = -values  # positive in vortices
    top = float(np.max(np.abs(values), initial=0.0))
    try:
        unit = math.ldexp(1.0, exp)
        finite = top == 0.0 or 0.0 < top * unit < math.inf
    except OverflowError:
        finite = False
    if not finite:
        raise ValueError(
            f"importance={name!r} of this field is of order {top:.3g} * 2**{exp} (velocity over "
            f"length, squared, in its units), beyond the float64 range: rescale the velocities or "
            f"the spacing, or pass the feature as an array"
        )
    return _normalised(name, values, unit, (name, field.uid), True)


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
    values = arr.astype(np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        raise ValueError(f"importance array must be finite; got {int(bad.sum())} NaN or Inf values")
    resolved = _normalised("array", values, 1.0, key, False)
    with _LOCK:
        resolved = _ARRAYS.setdefault(key, resolved)  # another thread's, if it was first
        _ARRAYS.move_to_end(key)
        while len(_ARRAYS) > 2:
            _ARRAYS.popitem(last=False)
    return resolved


def _digest(arr: np.ndarray) -> str:
    """Content hash of a C-contiguous array (about 1 GB/s)."""
    return hashlib.blake2b(memoryview(arr).cast("B"), digest_size=16).hexdigest()
