"""Importance, the scalar that the transfer function's opacity is indexed by, and the colour
scalar (``color_by=``), which by default is the importance too.

Paper sec. 6.1: the opacity of a sample (and so whether its LIC is computed at all) comes from an
importance function. By default it is the speed, which rides in the field texture's alpha
channel at no cost. A feature volume (``"lambda2"``, ``"q"`` or any array of the field's shape)
is a separate single-channel texture, interpolated trilinearly at each sample like the field;
the transfer function then shows, for example, vortices in one colour and the rest of the flow
faintly in another (focus and context, paper fig. 9d).

Volumes are stored divided by their largest ``|value|`` (``Importance.scale``), so any units,
however huge or tiny, fit a float texture; ``value_range`` stays in the true units.

The colour of a sample may come from another scalar than its importance
(:func:`resolve_color`): the speed or a velocity component (both in the field texel already, no
extra fetch), a feature volume (computed and cached as for the importance) or an array; the
importance keeps driving the opacity and the culling.
"""

from __future__ import annotations

import hashlib
import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from . import _validate
from ._identity import frozen_array
from .field import VectorField

IMPORTANCES: tuple[str, ...] = ("magnitude", "lambda2", "q")
#: Names ``color_by=`` accepts (besides an array); ``"magnitude"`` is the same as ``"speed"``.
COLOR_BY: tuple[str, ...] = ("importance", "speed", "magnitude", "x", "y", "z", "lambda2", "q")
#: The velocity components ``color_by=`` names, in the field texel's order.
COMPONENTS: tuple[str, ...] = ("x", "y", "z")
#: per field: its feature volumes by name, and a lock so that threads compute each once
_FEATURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: the last importance arrays resolved, by content: a re-render skips their scaling
_ARRAYS: OrderedDict[tuple, Importance] = OrderedDict()
#: the automatic colour range of each volume (:func:`resolve_color`), while it lives
_RANGES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()  # guards _FEATURES, _ARRAYS and _RANGES (not the computations)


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


def _feature(field: VectorField, name: str, argument: str = "importance") -> Importance:
    """-lambda2 or Q of ``field``, computed once per field (threads asking at the same time
    wait for the first) and kept while the field lives; ``argument`` is the keyword that asked
    for it, for the messages. Also ``"components"``: the largest ``|v_x|, |v_y|, |v_z|``."""
    with _LOCK:
        lock, cache = _FEATURES.setdefault(field, (threading.Lock(), {}))
    with lock:
        if name not in cache:
            compute = _component_tops if name == "components" else _compute_feature
            cache[name] = compute(field, name, argument)
        return cache[name]


def _component_tops(field: VectorField, name: str, argument: str) -> tuple[float, ...]:
    """The automatic colour range ``m`` of each of x, y, z: the :data:`RANGE_PERCENTILE`
    percentile of ``|component|`` over (a regular sample of) the nodes; the largest
    ``|component|`` where that is 0, vmax where the component is 0 everywhere."""
    flat = field.data.reshape(-1, 3)
    step = _sample_step(len(flat))
    tops = []
    for c in range(3):
        sample = np.abs(flat[::step, c].astype(np.float64))
        top = float(np.percentile(sample, RANGE_PERCENTILE))
        if top == 0.0:
            top = float(np.abs(flat[:, c]).max())
        tops.append(top if top > 0.0 else field.velocity_scale)
    return tuple(tops)


#: The automatic colour ranges (:func:`resolve_color`) are percentiles, so that a few extreme
#: nodes (a vortex core's -lambda2 is often 100 times its 99th percentile) do not wash out the
#: colours: values beyond them get the colormap's end colour.
RANGE_PERCENTILE = 99.5
#: Nodes the automatic colour ranges are measured on: every k-th node of a larger volume.
RANGE_SAMPLE = 1 << 20


def _sample_step(n: int) -> int:
    return max(1, -(-n // RANGE_SAMPLE))


def _robust_range(volume: Importance, positive: bool) -> tuple[float, float]:
    """The automatic colour range of a volume, true units: ``(0, p)`` with ``p`` the
    :data:`RANGE_PERCENTILE` percentile of its positive values (features), or the percentiles
    ``100 - RANGE_PERCENTILE`` and ``RANGE_PERCENTILE`` of all values (arrays); the volume's
    :attr:`Importance.default_range` where that is empty."""
    flat = volume.values.reshape(-1)
    sample = flat[:: _sample_step(flat.size)].astype(np.float64)
    if positive:
        sample = sample[sample > 0.0]
        lo, hi = 0.0, float(np.percentile(sample, RANGE_PERCENTILE)) if sample.size else 0.0
    else:
        lo, hi = (
            float(v) for v in np.percentile(sample, [100 - RANGE_PERCENTILE, RANGE_PERCENTILE])
        )
    lo, hi = lo * volume.scale, hi * volume.scale
    return (lo, hi) if lo < hi and math.isfinite(hi - lo) else volume.default_range


def _compute_feature(field: VectorField, name: str, argument: str = "importance") -> Importance:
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
            f"{argument}={name!r} of this field is of order {top:.3g} * 2**{exp} (velocity over "
            f"length, squared, in its units), beyond the float64 range: rescale the velocities or "
            f"the spacing, or pass the feature as an array"
        )
    if top > 0.0:  # values / top, or -values / top for lambda2 (float32, exact max 1)
        np.divide(values, -top if name == "lambda2" else top, out=values)
    return _importance(name, values, lo, hi, exp, (name, field.uid), True)


def _array_importance(arr: np.ndarray, key: tuple, argument: str = "importance") -> Importance:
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
        raise ValueError(f"{argument} array must be finite; got {bad} NaN or Inf values")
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
    return _resolve_array(field, importance, "importance")


def _resolve_array(field: VectorField, value, argument: str) -> Importance:
    """An array of the field's node shape as a volume (``argument`` names it in messages):
    checked, scaled and cached by content (the last two arrays)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise ValueError(
            f"{argument} must be a name or an array of the field's shape {field.shape}; got "
            f"{type(value).__name__}"
        )
    if arr.shape != field.shape:
        raise ValueError(
            f"{argument} array must have the field's shape {field.shape} (nz, ny, nx); got "
            f"{arr.shape}"
        )
    arr = np.ascontiguousarray(arr)
    key = ("array", arr.shape, arr.dtype.str, _digest(arr))
    with _LOCK:
        known = _ARRAYS.get(key)
        if known is not None:  # the same content again (a re-render): no re-check, no re-scaling
            _ARRAYS.move_to_end(key)
            return known
    resolved = _array_importance(arr, key, argument)
    with _LOCK:
        resolved = _ARRAYS.setdefault(key, resolved)  # another thread's, if it was first
        _ARRAYS.move_to_end(key)
        while len(_ARRAYS) > 2:
            _ARRAYS.popitem(last=False)
    return resolved


def _digest(arr: np.ndarray) -> str:
    """Content hash of a C-contiguous array (about 1 GB/s)."""
    return hashlib.blake2b(memoryview(arr).cast("B"), digest_size=16).hexdigest()


@dataclass(frozen=True, eq=False)
class ColorScalar:
    """A resolved colour scalar (``color_by=``, :func:`resolve_color`).

    Attributes
    ----------
    name : str
        ``"importance"``, ``"speed"`` (also for ``"magnitude"``), ``"x"``, ``"y"``, ``"z"``,
        ``"lambda2"``, ``"q"`` or ``"array"``.
    source : str
        Where a sample reads it: ``"importance"`` (its importance t, as without ``color_by``),
        ``"speed"`` (the field texel's alpha, ``|v| / vmax``), ``"component"`` (one of the
        texel's rgb, ``v_c / vmax``) or ``"volume"`` (:attr:`volume`).
    component : int
        0, 1, 2 for ``"x"``, ``"y"``, ``"z"``; -1 otherwise.
    volume : Importance or None
        The feature or array volume of ``source="volume"`` (stored as an importance is, and
        shared with it when both name the same quantity).
    scale : float
        True value = stored value times ``scale`` (vmax for the speed and the components).
    value_range : (float, float) or None
        The true values mapped to the colormap's ends (None for ``"importance"``, which
        follows the transfer function's ``value_range``).
    """

    name: str
    source: str
    component: int = -1
    volume: Importance | None = None
    scale: float = 1.0
    value_range: tuple[float, float] | None = None

    def value_map(self) -> tuple[float, float]:
        """Coefficients ``(a, b)`` with ``t_c = clamp(a s + b, 0, 1)`` for the stored value s,
        the colormap coordinate (not for ``"importance"``)."""
        lo, hi = self.value_range
        return self.scale / (hi - lo), -lo / (hi - lo)


#: The colour scalar of ``color_by="importance"`` (the default).
BY_IMPORTANCE = ColorScalar("importance", "importance")


def _by_importance(color_by) -> bool:
    return color_by is None or (isinstance(color_by, str) and color_by == "importance")


def _setting(name: str, value: str) -> str:
    """``name='value'`` for a keyword, ``--name value`` for a command-line option."""
    return f"{name} {value}" if name.startswith("--") else f"{name}={value!r}"


def check_color_range(
    color_by, color_range, *, names: tuple[str, str] = ("color_by", "color_range")
) -> tuple[float, float] | None:
    """The checks of ``color_range=`` that need no field: None, or ``(lo, hi)`` as
    ``_validate.value_range`` wants it, and only with a ``color_by`` other than the
    importance (whose range is the transfer function's ``value_range``). ``names`` as in
    :func:`resolve_color`."""
    by_name, range_name = names
    if color_range is None:
        return None
    if _by_importance(color_by):
        raise ValueError(
            f"{range_name} is the range of a {by_name} scalar; got "
            f"{_setting(by_name, 'importance')}, whose colours follow the transfer function's "
            f"value_range: pass another {by_name} or no {range_name}"
        )
    return _validate.value_range(range_name, color_range, by_name)


def resolve_color(
    field: VectorField,
    color_by="importance",
    color_range=None,
    *,
    names: tuple[str, str] = ("color_by", "color_range"),
) -> ColorScalar:
    """Validate ``color_by=`` and ``color_range=`` and build what the colour is read from.

    Parameters
    ----------
    field : VectorField
    color_by : str or ndarray (nz, ny, nx), default "importance"
        ``"importance"`` (or None): the importance's t, as without the option
        (``color_range`` is then not allowed: the transfer function's ``value_range`` sets
        it). ``"speed"`` (or ``"magnitude"``): ``|v|``, default range ``(0, vmax)`` (as the
        importance's). ``"x"``, ``"y"``, ``"z"``: the signed velocity component, default range
        ``(-m, m)`` with ``m`` the 99.5th percentile of its ``|value|`` (0 falls on the
        colormap's middle, so a diverging colormap shows the sign). ``"lambda2"``
        (``-lambda2``, positive in vortices), ``"q"``: the feature volume of
        :func:`resolve_importance` (the same cache), default range ``(0, p)`` with ``p`` the
        99.5th percentile of its positive values. An array of the field's node shape: those
        values, default range their 0.5th to 99.5th percentiles. The percentiles
        (:data:`RANGE_PERCENTILE`, over at most :data:`RANGE_SAMPLE` evenly strided nodes)
        keep a few extreme nodes from washing out the colours; values beyond get the end
        colours. Where a percentile range is empty the extremes are used instead (``vmax``
        for a component that is 0 everywhere).
    color_range : (lo, hi) or None
        The values mapped to the colormap's ends, in the scalar's units (world speeds for the
        speed and the components); None for the default range above.
    names : 2 str
        The names the caller's arguments have, for the messages.

    Returns
    -------
    ColorScalar
    """
    by_name = names[0]
    chosen = check_color_range(color_by, color_range, names=names)
    if _by_importance(color_by):
        return BY_IMPORTANCE
    if isinstance(color_by, str) and color_by not in COLOR_BY:
        allowed = ", ".join(repr(c) for c in COLOR_BY)
        raise ValueError(
            f"{by_name} must be one of {allowed} or an array of the field's shape "
            f"{field.shape} (nz, ny, nx); got {color_by!r}"
        )
    if not isinstance(color_by, str):
        volume = _resolve_array(field, color_by, by_name)
    elif color_by in ("lambda2", "q"):
        volume = _feature(field, color_by, by_name)
    else:
        vmax = field.velocity_scale
        if color_by in ("speed", "magnitude"):
            return ColorScalar("speed", "speed", scale=vmax, value_range=chosen or (0.0, vmax))
        c = COMPONENTS.index(color_by)
        if chosen is None:
            top = _feature(field, "components")[c]
            top = top if top > 0.0 else vmax
            chosen = (-top, top)
        return ColorScalar(color_by, "component", c, scale=vmax, value_range=chosen)
    if chosen is None:
        with _LOCK:
            chosen = _RANGES.get(volume)
        if chosen is None:
            chosen = _robust_range(volume, positive=volume.name != "array")
            with _LOCK:
                _RANGES[volume] = chosen
    return ColorScalar(volume.name, "volume", volume=volume, scale=volume.scale, value_range=chosen)
