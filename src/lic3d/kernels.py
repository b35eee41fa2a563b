"""LIC filter kernels, tabulated at the integration samples.

The LIC sum ``rho = sum_{j=-n..n} w_j N(sigma(s_j))`` with ``s_j = j * lic_step`` uses the kernel
``k`` over the support ``[-L, L]``, ``L = n * lic_step``. Because the samples are equidistant the
kernel is needed only at ``t_j = j / n`` in [-1, 1]: :func:`weights` returns those 2n+1 values,
entry ``n + j`` for sample ``j``; ``j > 0`` are the samples of the *forward* trace (along +v,
downstream), ``j < 0`` those of the backward trace. The GPU reads them as float32 from a uniform
block (a one-row texture read with ``texelFetch`` beyond 4096 weights; no filtering either way)
and the reference uses the same array, so both sum with identical weights.

A kernel is one of

- a name: ``"gaussian"`` (sigma = 1/3 of the half-length), ``"box"`` (flat) or ``"tent"``
  (``n + 1 - |j|``, the box of n + 1 samples convolved with itself);
- :func:`asymmetric`, a piecewise Gaussian with its own fall-off forward and backward (OLIC
  streaks whose heads point downstream, see :class:`Asymmetric`);
- :func:`ripple`, a windowed periodic ripple whose phase animates a steady flow
  (:class:`Ripple`, :mod:`lic3d.animation`);
- an array of ``2 n + 1`` real weights (:class:`Weights`), negative values allowed.

Every kernel is normalised by the sum of its weights, or, where that sum nearly cancels (below
:data:`SUM_TOLERANCE` of the sum of ``|w|``, e.g. a derivative-like kernel), by the sum of
``|w|``. Where the trace stops early (domain edge, no flow) the sum is renormalised over the
samples actually taken: by their weights' sum for a kernel of non-negative weights with a
positive centre (:func:`is_signed` false: a constant noise then gives a constant rho), else by
``sum |w| / sum_taken |w|``, which never divides by a sum that cancels (docs/math.md section 1).
"""

from __future__ import annotations

import hashlib
import numbers
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from . import _validate
from ._identity import frozen_array

Name = Literal["gaussian", "box", "tent"]
KERNELS: tuple[str, ...] = ("gaussian", "box", "tent")

#: Standard deviation of the Gaussian kernel as a fraction of the half-length ``L``.
GAUSSIAN_SIGMA = 1.0 / 3.0
#: Default fall-offs of :func:`asymmetric` (fractions of the half-length): a long forward half
#: and a short backward half, which draws streaks with a steep head downstream.
ASYMMETRIC_FORWARD = 1.0 / 3.0
ASYMMETRIC_BACKWARD = 1.0 / 12.0
#: A user kernel whose ``|sum w|`` is below this fraction of ``sum |w|`` is normalised by
#: ``sum |w|`` instead of its (nearly cancelling) sum.
SUM_TOLERANCE = 1e-2


@dataclass(frozen=True)
class Asymmetric:
    r"""A piecewise Gaussian kernel (paper sec. 6.1: "one half with short fall-off distance and
    the other half with long fall-off distance"), made by :func:`asymmetric`.

    ``k(t) = exp(-t^2 / (2 forward^2))`` for ``t >= 0`` (the forward trace, downstream) and
    ``exp(-t^2 / (2 backward^2))`` for ``t <= 0``, t in units of the half-length ``L = n h``;
    a fall-off of 0 gives that half zero weight (a one-sided kernel).

    The streak a single noise blob at ``b`` draws is the kernel *mirrored*: a point ``x``
    upstream of the blob sees it through its forward samples (``x + j h v = b``, j > 0), so
    the streak's upstream part has the forward half's length and its downstream part the
    backward half's. With a long forward half and a short backward half (the defaults), the
    brightness along the streak of one blob at ``b``::

        flow  ------------------------------------------------------>

                                         peak at b
                                             |\
                                        ..--'| \
                               ..----''      |  \
                ......-----''                |   \
        ______''                             |    \________
        upstream: the tail, the forward      b     downstream: the head, the
        half's length (forward = 1/3)              backward half's length (1/12)

    so each streak is a comet whose bright, sharp head points downstream (paper fig. 12).
    """

    forward: float
    backward: float

    def __post_init__(self) -> None:  # made directly too, not only by asymmetric()
        for name in ("forward", "backward"):
            object.__setattr__(self, name, _validate.real(name, getattr(self, name), low=0.0))

    def table(self, lic_steps: int) -> np.ndarray:
        """``k(t_j)`` at ``t_j = j / n``, j = -n..n (not normalised)."""
        n = lic_steps
        t = np.arange(-n, n + 1, dtype=np.float64) / max(n, 1)
        sigma = np.where(t > 0, self.forward, self.backward)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.exp(-0.5 * (t / sigma) ** 2)
        k[sigma == 0.0] = 0.0
        k[n] = 1.0
        return k


def asymmetric(
    *, forward: float = ASYMMETRIC_FORWARD, backward: float = ASYMMETRIC_BACKWARD
) -> Asymmetric:
    """An asymmetric piecewise Gaussian kernel for OLIC-style streaks (see :class:`Asymmetric`).

    Parameters
    ----------
    forward : float >= 0, default 1/3
        Standard deviation of the forward half (samples along +v, j > 0), as a fraction of the
        half-length ``n * lic_step``; it sets the length of the streak's tail *upstream* of each
        noise feature. 1/3 is the ``"gaussian"`` kernel's.
    backward : float >= 0, default 1/12
        The same for the backward half (j < 0); it sets how steeply the streak's head ends
        *downstream*. ``asymmetric(forward=1/3, backward=1/3)`` is ``"gaussian"``.

    Returns
    -------
    Asymmetric
        Pass it as ``kernel=``.
    """
    return Asymmetric(forward, backward)


#: Default number of ripple periods across a :func:`ripple` kernel's length ``2 L``.
RIPPLE_WAVES = 2.0
#: The ripple's trough as a fraction of its crest: above 0, so the centre weight stays > 0 at
#: every phase and truncated streaks renormalise the same way in every frame.
RIPPLE_FLOOR = 0.05


@dataclass(frozen=True)
class Ripple:
    r"""A periodic ripple under a Hann window, whose phase moves the streaks' brightness along
    the streamlines: the kernel of flow animations of a steady field (Cabral and Leedom's
    phase-shifted kernels), made by :func:`ripple`.

    ``k(t) = (1 + cos(pi t)) / 2 * (f + (1 - f) (1 + cos(pi W t + phase)) / 2)``, t in units of
    the half-length ``L = n h``, ``W`` = ``waves`` periods across ``[-L, L]``, ``f`` =
    :data:`RIPPLE_FLOOR`. Kernel weight ``j`` reads the noise ``j`` steps downstream, so a
    crest at ``t`` paints each noise feature ``t L`` *upstream* of it; as the phase grows the
    crests move toward ``-t``, i.e. the painted pattern moves *downstream*, ``2 L / W`` per
    ``2 pi`` of phase. Phases ``2 pi k / N`` make a loop of N frames whose last frame flows into
    the first (the weights are ``2 pi``-periodic in the phase).
    """

    phase: float = 0.0
    waves: float = RIPPLE_WAVES

    def __post_init__(self) -> None:
        object.__setattr__(self, "phase", _validate.real("phase", self.phase))
        object.__setattr__(self, "waves", _validate.real("waves", self.waves, low=0.0))

    def table(self, lic_steps: int) -> np.ndarray:
        """``k(t_j)`` at ``t_j = j / n``, j = -n..n (not normalised)."""
        n = lic_steps
        t = np.arange(-n, n + 1, dtype=np.float64) / max(n, 1)
        window = 0.5 * (1.0 + np.cos(np.pi * t))
        wave = 0.5 * (1.0 + np.cos(np.pi * self.waves * t + self.phase))
        k = window * (RIPPLE_FLOOR + (1.0 - RIPPLE_FLOOR) * wave)
        if n == 0:
            k[0] = 1.0
        return k


def ripple(phase: float = 0.0, *, waves: float = RIPPLE_WAVES) -> Ripple:
    """A ripple kernel for flow animations of steady fields (see :class:`Ripple`).

    Parameters
    ----------
    phase : float, radians
        Where the ripple stands; ``2 pi`` moves it by one period. ``lic3d.animation`` sets it
        per frame.
    waves : float >= 0, default 2
        Ripple periods across the kernel's length ``2 * lic_steps * lic_step``; 0 is the plain
        Hann window (which no phase moves). The phase moves the pattern only with
        ``lic_steps >= 2`` (the window is 0 at the ends); sweeps refuse less.

    Returns
    -------
    Ripple
        Pass it as ``kernel=``.
    """
    return Ripple(phase, waves)


@dataclass(frozen=True, eq=False)
class Weights:
    """A user array of ``2 n + 1`` kernel weights, read-only, compared and hashed by content
    (the renderer caches the kernel's uniform block by it). Made by :func:`as_kernel`.

    Attributes
    ----------
    values : ndarray, shape (2 n + 1,), float64
        The weights as given (entry ``n + j`` for sample ``j``), not normalised.
    digest : str
        SHA-1 of ``values``.
    """

    values: np.ndarray
    digest: str = field(init=False, repr=False)

    def __post_init__(self) -> None:
        values = frozen_array(self.values, np.float64)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "digest", hashlib.sha1(values.tobytes()).hexdigest())

    def __setstate__(self, state: dict) -> None:
        # arrays come back writable from pickle and deepcopy: freeze them again (the digest is
        # a cache key for the values)
        values = frozen_array(state["values"], np.float64)
        self.__dict__.update(values=values, digest=hashlib.sha1(values.tobytes()).hexdigest())

    def __eq__(self, other) -> bool:
        return isinstance(other, Weights) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(("Weights", self.digest))

    def __repr__(self) -> str:
        return f"Weights({self.values.size} weights, sha1 {self.digest[:10]})"


Kernel = str | Asymmetric | Ripple | Weights


def as_kernel(kernel) -> Kernel:
    """Validate ``kernel=`` (a name, an :class:`Asymmetric` or an array of weights) and return
    its hashable form: the name, the :class:`Asymmetric`, or the array as :class:`Weights`.
    The array's length is checked against ``lic_steps`` by :func:`weights`."""
    if isinstance(kernel, (Asymmetric, Ripple, Weights)):
        return kernel
    if isinstance(kernel, str):
        return _validate.choice("kernel", kernel, KERNELS)
    if isinstance(kernel, (numbers.Number, bool)) or not hasattr(kernel, "__len__"):
        raise ValueError(
            f"kernel must be one of {', '.join(map(repr, KERNELS))}, "
            f"lic3d.kernels.asymmetric(forward=, backward=) or an array of 2 * lic_steps + 1 "
            f"weights; got {_validate._show(kernel)}"
        )
    if np.iscomplexobj(kernel):
        raise ValueError(f"kernel weights must be real numbers; got {_validate._show(kernel)}")
    try:
        values = np.array(kernel, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"kernel weights must be real numbers; got {_validate._show(kernel)}"
        ) from None
    if values.ndim != 1 or values.size % 2 == 0:
        raise ValueError(
            f"kernel must be a 1-D array of an odd number (2 * lic_steps + 1) of weights; got "
            f"shape {values.shape}"
        )
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"kernel weights must be finite; got {values[i]} at index {i}")
    if not np.any(values != 0.0):
        raise ValueError(f"kernel weights must not all be zero; got {values.size} zeros")
    return Weights(values)


def weights(kernel, lic_steps: int) -> np.ndarray:
    """Kernel values ``k(t_j)`` at ``t_j = j / n``, j = -n..n, normalised.

    Parameters
    ----------
    kernel : {"gaussian", "box", "tent"}, Asymmetric or array of 2 n + 1 floats
        ``"gaussian"``: ``exp(-t^2 / (2 sigma^2))`` with sigma = 1/3 of the half-length (the
        support ends at 3 sigma, where the weight is 1.1% of the centre's). ``"box"``: 1.
        ``"tent"``: ``n + 1 - |j|`` (zero one step beyond each end, so every sample counts).
        :func:`asymmetric`: a piecewise Gaussian. An array: its values, negative ones allowed.
    lic_steps : int
        Steps per direction, n >= 0.

    Returns
    -------
    ndarray, shape (2 n + 1,), float64
        Entry ``j + n`` belongs to sample ``j`` (j > 0 forward, along +v). Divided by the sum
        of the values, or by the sum of their magnitudes where ``|sum| < SUM_TOLERANCE *
        sum |w|``.
    """
    kernel = as_kernel(kernel)
    n = _validate.integer("lic_steps", lic_steps, low=0)
    if isinstance(kernel, Weights):
        if kernel.values.size != 2 * n + 1:
            m = kernel.values.size
            raise ValueError(
                f"kernel has {m} weights; lic_steps={n} needs 2 * {n} + 1 = {2 * n + 1} (pass "
                f"lic_steps={(m - 1) // 2} for these)"
            )
        k = np.array(kernel.values)
    elif isinstance(kernel, (Asymmetric, Ripple)):
        k = kernel.table(n)
    elif kernel == "gaussian":
        t = np.arange(-n, n + 1, dtype=np.float64) / max(n, 1)
        k = np.exp(-0.5 * (t / GAUSSIAN_SIGMA) ** 2)
    elif kernel == "tent":
        k = (n + 1.0) - np.abs(np.arange(-n, n + 1, dtype=np.float64))
    else:
        k = np.ones(2 * n + 1)
    total, magnitude = k.sum(), np.abs(k).sum()
    return k / (total if abs(total) >= SUM_TOLERANCE * magnitude else magnitude)


def is_signed(w: np.ndarray) -> bool:
    """Whether normalised weights need the magnitude renormalisation of truncated streaks
    (``sum |w| / sum_taken |w|``): some weight is negative or the centre weight is not > 0.
    Otherwise a truncated streak divides by the sum of the weights it took, as always."""
    n = (w.size - 1) // 2
    return bool(np.any(w < 0.0) or w[n] <= 0.0)
