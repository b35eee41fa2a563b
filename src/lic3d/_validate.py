"""Small validators used at the API boundary.

Every check raises ``ValueError`` whose message names the argument, shows the bad value and says
what is allowed, so a user can fix the call without reading the source.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"{name} must be one of {allowed}; got {_show(value)}")
    return value


def integer(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an int within ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer; got {_show(value)}")
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        if high is None:
            allowed = f">= {low}"
        elif low is None:
            allowed = f"<= {high}"
        else:
            allowed = f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {allowed}; got {value}")
    return value


def real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> float:
    """Return ``value`` as a finite float within the given bounds.

    ``low_open`` makes the lower bound exclusive (``value > low``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number; got {_show(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite; got {value}")
    if low is not None and (value <= low if low_open else value < low):
        bound = f"> {low:g}" if low_open else f">= {low:g}"
        raise ValueError(f"{name} must be {bound}; got {value:g}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high:g}; got {value:g}")
    return value


def positive(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    return real(name, value, low=0.0, low_open=True)


def vector3(name: str, value: Any, *, positive_only: bool = False) -> np.ndarray:
    """Return ``value`` (a scalar or 3 numbers) as a finite float64 array of shape (3,).

    Always a new array: an object that keeps it cannot be changed through the caller's array.
    """
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be 3 real numbers; got complex values {_show(value)}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 real numbers; got {_show(value)}") from None
    if arr.ndim == 0:
        arr = np.repeat(arr, 3)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be 3 real numbers (x, y, z); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {arr.tolist()}")
    if positive_only and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 on every axis; got {arr.tolist()}")
    return arr


def norm(value, axis: int | None = None):
    """Euclidean norm (over ``axis``, or of the whole array) without overflow or underflow of
    the squares: lengths of any magnitude, 1e-200 or 1e200, give their true norm."""
    v = np.asarray(value, dtype=np.float64)
    top = np.max(np.abs(v), axis=axis, keepdims=True)
    scale = np.where(top > 0.0, top, 1.0)
    out = np.sqrt(np.sum((v / scale) ** 2, axis=axis, keepdims=True)) * top
    return float(out.reshape(())) if axis is None else np.squeeze(out, axis=axis)


def size2(name: str, value: Any, *, high: int = 16384) -> tuple[int, int]:
    """Return an image size ``(width, height)`` from an int or a pair of ints."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = (value, value)
    try:
        width, height = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (width, height) in pixels; got {_show(value)}") from None
    return (
        integer(f"{name}[0] (width)", width, low=1, high=high),
        integer(f"{name}[1] (height)", height, low=1, high=high),
    )


def rng(value: Any) -> np.random.Generator:
    """Return a Generator from an int seed, a Generator or None (fresh entropy)."""
    if isinstance(value, np.random.Generator):
        return value
    if value is None or (isinstance(value, numbers.Integral) and not isinstance(value, bool)):
        if value is not None and value < 0:
            raise ValueError(f"rng must be a non-negative integer seed; got {value}")
        return np.random.default_rng(value)
    raise ValueError(f"rng must be an int seed, a numpy Generator or None; got {_show(value)}")


def value_range(name: str, value, of: str) -> tuple[float, float]:
    """Validate a value range ``(lo, hi)`` of the scalar the argument ``of`` names: two finite
    numbers, ``lo < hi``, ``hi - lo`` finite."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError(name)
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be (lo, hi), two numbers in the units of {of}, or None; got "
            f"{_show(value)}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and math.isfinite(hi - lo)):
        raise ValueError(f"{name} must satisfy lo < hi (finite, hi - lo too); got ({lo:g}, {hi:g})")
    return lo, hi
