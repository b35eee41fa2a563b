"""Importance: the scalar that the transfer function's colour and opacity are indexed by.

Paper sec. 6.1: the opacity of a sample (and so whether its LIC is computed at all) comes from an
importance function. By default it is the speed, which rides in the field texture's alpha
channel at no cost. A feature volume (``"lambda2"``, ``"q"`` or any array of the field's shape)
is a separate single-channel texture, interpolated trilinearly at each sample like the field;
the transfer function then shows, for example, vortices in one colour and the rest of the flow
faintly in another (focus and context, paper fig. 9d).
"""

from __future__ import annotations

import hashlib
import weakref
from dataclasses import dataclass

import numpy as np

from .field import VectorField

IMPORTANCES: tuple[str, ...] = ("magnitude", "lambda2", "q")
_FEATURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class Importance:
    """A resolved importance quantity.

    Attributes
    ----------
    name : str
        ``"magnitude"``, ``"lambda2"``, ``"q"`` or ``"array"``.
    values : ndarray (nz, ny, nx) float32, or None
        The importance at each node; None for the speed (the field texture's alpha).
    key : tuple
        Identity of the values, for the renderer's upload caches (content hash for arrays).
    default_range : (float, float)
        The values mapped to t = 0 and t = 1 when the transfer function gives no
        ``value_range``.
    """

    name: str
    values: np.ndarray | None
    key: tuple
    default_range: tuple[float, float]
    scale: float = 1.0

    @property
    def is_volume(self) -> bool:
        return self.values is not None

    def unit(self, field: VectorField) -> float:
        """The scale the stored values are divided by: vmax for the speed, the largest
        ``|value|`` of a volume (so huge or tiny units neither overflow nor underflow)."""
        return field.velocity_scale if self.values is None else self.scale

    def texture_data(self, field: VectorField) -> np.ndarray:
        """The volume as uploaded: ``values / unit``, (nz, ny, nx) float32."""
        return (self.values.astype(np.float64) / self.unit(field)).astype(np.float32)

    def stored(self, field: VectorField, texture_format: str) -> np.ndarray:
        """What the shader reads per node, (nz, ny, nx): ``|v| / vmax`` as stored in the field
        texture, or :meth:`texture_data`."""
        if self.values is None:
            return field.decoded(texture_format)[..., 3]
        return self.texture_data(field).astype(np.float64)

    def value_map(self, field: VectorField, value_range) -> tuple[float, float]:
        """Coefficients ``(a, b)`` with ``t = clamp(a s + b, 0, 1)`` for the stored value s.

        ``value_range`` (lo, hi) is in the importance's own units (speeds in world units for
        the magnitude); None uses :attr:`default_range`.
        """
        lo, hi = value_range if value_range is not None else self.default_range
        return self.unit(field) / (hi - lo), -lo / (hi - lo)


def _volume(name: str, values: np.ndarray, key: tuple, default_range) -> Importance:
    top = float(np.max(np.abs(values), initial=0.0))
    return Importance(name, values, key, default_range, top if top > 0.0 else 1.0)


def _positive_range(values: np.ndarray) -> tuple[float, float]:
    top = float(values.max(initial=0.0))
    return (0.0, top if top > 0.0 else 1.0)


def _feature(field: VectorField, name: str) -> np.ndarray:
    from . import features

    cache = _FEATURES.setdefault(field, {})
    if name not in cache:
        if name == "lambda2":
            values = -features.lambda2(field)  # positive inside vortices
        else:
            values = features.q_criterion(field)
        values = np.asarray(values, dtype=np.float32)
        values.flags.writeable = False
        cache[name] = values
    return cache[name]


def resolve_importance(field: VectorField, importance) -> Importance:
    """Validate ``importance=`` and build the volume it names.

    ``"magnitude"`` (default): the speed ``|v|``, range (0, vmax). ``"lambda2"``: ``-lambda2``
    (:func:`lic3d.features.lambda2`; positive inside vortices), range (0, its maximum).
    ``"q"``: the Q criterion, range (0, its maximum). An array of shape (nz, ny, nx): those
    values, range (min, max). Feature volumes are computed once per field and kept while it
    lives.
    """
    if importance is None or (isinstance(importance, str) and importance == "magnitude"):
        return Importance("magnitude", None, ("magnitude", field.uid), (0.0, field.velocity_scale))
    if isinstance(importance, str):
        if importance not in IMPORTANCES:
            allowed = ", ".join(repr(c) for c in IMPORTANCES)
            raise ValueError(
                f"importance must be one of {allowed} or an array of the field's shape "
                f"{field.shape}; got {importance!r}"
            )
        values = _feature(field, importance)
        return _volume(importance, values, (importance, field.uid), _positive_range(values))
    try:
        arr = np.asarray(importance, dtype=np.float32)
    except (TypeError, ValueError):
        raise ValueError(
            f"importance must be a name or an array of the field's shape {field.shape}; got "
            f"{type(importance).__name__}"
        ) from None
    if arr.shape != field.shape:
        raise ValueError(
            f"importance array must have the field's shape {field.shape} (nz, ny, nx); got "
            f"{arr.shape}"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"importance array must be finite; got {int(bad.sum())} NaN or Inf values")
    arr = np.array(arr, dtype=np.float32, copy=True, order="C")
    arr.flags.writeable = False
    digest = hashlib.blake2b(arr.tobytes(), digest_size=16).hexdigest()
    lo, hi = float(arr.min()), float(arr.max())
    return _volume(
        "array", arr, ("array", arr.shape, digest), (lo, hi if hi > lo else lo + max(1.0, abs(lo)))
    )
