"""Noise templates: periodic 3D noise that the LIC convolves along streamlines.

A template is an ``(n, n, n)`` periodic array that tiles world space. With ``noise_scale`` (the
world length of one noise voxel), voxel ``(i, j, k)`` (array index ``[k, j, i]``) is centred at
``(i + 0.5, j + 0.5, k + 0.5) * noise_scale`` modulo the tile ``n * noise_scale`` and the noise is
reconstructed trilinearly between voxel centres, the OpenGL convention for a ``REPEAT`` texture.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import numpy as np

from . import _validate

_uid = itertools.count(1)


@dataclass(frozen=True, eq=False)
class NoiseTemplate:
    """A periodic noise volume.

    Attributes
    ----------
    data : ndarray, shape (n, n, n), float32
        Noise values, read-only; zero mean and unit variance for :func:`dense`.
    kind : str
        How it was made (``"dense"``).
    band : tuple of float
        Pass band ``(lo, hi)`` in cycles per noise voxel.
    seed : int or None
        The integer seed it was generated from, if any.
    """

    data: np.ndarray
    kind: str = "custom"
    band: tuple[float, float] | None = None
    seed: int | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)
    uid: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arr = np.asarray(self.data)
        if arr.ndim != 3 or len(set(arr.shape)) != 1 or arr.shape[0] < 2:
            raise ValueError(f"noise data must have shape (n, n, n) with n >= 2; got {arr.shape}")
        if arr.dtype.kind not in "iuf":
            raise ValueError(f"noise data must be real numbers; got dtype {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(
                f"noise data must be finite; got {int(np.sum(~np.isfinite(arr)))} NaN or Inf values"
            )
        arr = np.array(arr, dtype=np.float32, copy=True)
        arr.flags.writeable = False
        object.__setattr__(self, "data", arr)
        object.__setattr__(self, "uid", next(_uid))

    @property
    def size(self) -> int:
        """Edge length ``n`` of the template in voxels."""
        return self.data.shape[0]

    def autocorrelation(self, lags) -> np.ndarray:
        """Autocorrelation of the *trilinearly reconstructed* noise along x, averaged over position.

        ``R~(d) = mean over positions a of N~(a) N~(a + d e_x)`` for lags ``d`` in voxels, where
        N~ is the trilinear (GL) reconstruction. Writing the reconstruction with hat functions,
        ``R~(d) = sum_m R(m) B(d_x - m_x) B(m_y) B(m_z)`` with R the template's periodic
        autocorrelation at integer lags and ``B`` the cubic B-spline (the hat's autocorrelation:
        ``B(0) = 2/3``, ``B(+-1) = 1/6``). This is the exact variance structure that the LIC of
        straight streamlines through random positions sees; ``R~(0) < 1`` because interpolation
        averages neighbouring voxels.
        """
        if "acf" not in self._cache:
            data = self.data.astype(np.float64)
            spec = np.abs(np.fft.rfftn(data)) ** 2
            acf = np.fft.irfftn(spec, s=data.shape, axes=(0, 1, 2)) / data.size  # [z, y, x]
            b = (1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0)
            yz = sum(b[i + 1] * b[j + 1] * acf[i, j, :] for i in (-1, 0, 1) for j in (-1, 0, 1))
            self._cache["acf"] = yz
        yz = self._cache["acf"]
        d = np.asarray(lags, dtype=np.float64)
        base = np.floor(d).astype(np.int64)
        out = np.zeros_like(d)
        for offset in (-1, 0, 1, 2):
            m = base + offset
            out += yz[np.mod(m, yz.size)] * _cubic_bspline(d - m)
        return out


def _cubic_bspline(t: np.ndarray) -> np.ndarray:
    t = np.abs(t)
    return np.where(
        t < 1.0, 2.0 / 3.0 - t**2 + 0.5 * t**3, np.where(t < 2.0, (2.0 - t) ** 3 / 6.0, 0.0)
    )


def _band_mask(n: int, lo: float, hi: float) -> np.ndarray:
    """Boolean mask on the ``rfftn`` grid of an n^3 array: lo <= |f| < hi (cycles/voxel)."""
    f = np.fft.fftfreq(n)
    fr = np.fft.rfftfreq(n)
    radius = np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + fr[None, None, :] ** 2)
    return (radius >= lo) & (radius < hi)


@functools.lru_cache(maxsize=8)
def _dense_cached(size: int, lo: float, hi: float, seed: int) -> NoiseTemplate:
    return _dense(size, lo, hi, np.random.default_rng(seed), seed)


def _dense(size: int, lo: float, hi: float, gen: np.random.Generator, seed) -> NoiseTemplate:
    white = gen.standard_normal((size, size, size))
    mask = _band_mask(size, lo, hi)
    if not mask.any():
        raise ValueError(
            f"band ({lo:g}, {hi:g}) holds no frequency of a {size}^3 grid (its frequencies are "
            f"multiples of 1/{size}); widen the band or increase size"
        )
    data = np.fft.irfftn(np.fft.rfftn(white) * mask, s=white.shape, axes=(0, 1, 2))
    data -= data.mean()
    data /= data.std()
    return NoiseTemplate(data, kind="dense", band=(lo, hi), seed=seed)


def dense(size: int = 64, band: tuple[float, float] = (0.125, 0.25), rng=0) -> NoiseTemplate:
    """Band-pass filtered white noise (paper sec. 4.3).

    White Gaussian noise on a periodic ``size^3`` grid is transformed by FFT, multiplied by the
    ideal band mask ``lo <= |f| < hi`` and transformed back; the result has zero mean and unit
    variance and is exactly periodic.

    Parameters
    ----------
    size : int, default 64
        Edge length of the template in voxels, 4..512.
    band : (float, float), default (0.125, 0.25)
        Pass band in cycles per voxel, ``0 < lo < hi < 0.5``. The default octave keeps the
        trilinear reconstruction loss small (sinc^2(1/4) = 0.81 at the top of the band) and lets
        LIC and ray steps of one voxel sample the noise at twice its Nyquist rate.
    rng : int, numpy.random.Generator or None, default 0
        Seed or generator. Integer seeds are cached: the same call returns the same template.

    Returns
    -------
    NoiseTemplate
        ``data`` of shape (size, size, size), float32.
    """
    size = _validate.integer("size", size, low=4, high=512)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be (lo, hi) in cycles per voxel; got {band!r}") from None
    if not (0.0 < lo < hi < 0.5):
        raise ValueError(
            f"band must satisfy 0 < lo < hi < 0.5 (cycles per voxel); got ({lo:g}, {hi:g})"
        )
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0:
        return _dense_cached(size, lo, hi, int(rng))
    return _dense(size, lo, hi, _validate.rng(rng), None)


def lic_std(noise: NoiseTemplate, weights: np.ndarray, step_voxels: float) -> float:
    """Predicted standard deviation of the LIC of ``noise`` along straight streamlines.

    ``rho = sum_j w_j N~(r + j h e)`` with normalised ``weights`` w (length 2n+1) and step ``h``
    (``step_voxels``, in noise voxels) has variance ``sum_ij w_i w_j R~(|i - j| h)`` over random
    positions r, with R~ from :meth:`NoiseTemplate.autocorrelation`. The renderer divides rho by
    this value so that its density transfer function sees a quantity of unit variance whatever
    the kernel, the number of steps and the noise.
    """
    w = np.asarray(weights, dtype=np.float64)
    r = noise.autocorrelation(np.arange(w.size) * float(step_voxels))
    corr = np.correlate(w, w, mode="full")[w.size - 1 :]  # c[l] = sum_i w_i w_{i+l}
    var = corr[0] * r[0] + 2.0 * np.dot(corr[1:], r[1:])
    return float(np.sqrt(max(var, 1e-12)))
