"""Noise templates: periodic 3D noise that the LIC convolves along streamlines.

A template is an ``(n, n, n)`` periodic array that tiles world space. With ``noise_scale`` (the
world length of one noise voxel), voxel ``(i, j, k)`` (array index ``[k, j, i]``) is centred at
``(i + 0.5, j + 0.5, k + 0.5) * noise_scale`` modulo the tile ``n * noise_scale`` and the noise is
reconstructed trilinearly between voxel centres, the OpenGL convention for a ``REPEAT`` texture.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from . import _validate
from ._identity import FrozenDict, Identified, frozen_array
from .io.numpy_files import _read_npy_array

#: Storage formats of the noise texture (one global scale per quantity, see
#: :meth:`NoiseTemplate.texture_data`).
NoiseFormat = Literal["unorm8", "float16", "float32"]
NOISE_FORMATS: tuple[str, ...] = ("unorm8", "float16", "float32")
#: moderngl dtype per noise format ("nu1": normalised bytes, not the integer "u1").
NOISE_GL_DTYPES = {"unorm8": "nu1", "float16": "f2", "float32": "f4"}


@dataclass(frozen=True, eq=False)
class NoiseTemplate(Identified):
    """A periodic noise volume.

    Attributes
    ----------
    data : ndarray, shape (n, n, n), float32
        Noise values, read-only; zero mean and unit variance for :func:`dense` and
        :func:`sparse`.
    kind : str
        How it was made (``"dense"``, ``"sparse"`` or ``"custom"``).
    band : tuple of float or None
        Pass band ``(lo, hi)`` in cycles per noise voxel (dense noise).
    seed : int or None
        The integer seed it was generated from, if any.
    params : dict
        The other generation parameters (``points`` and ``sigma`` for sparse noise); a
        read-only dict (changing it raises ``TypeError``).

    Notes
    -----
    Immutable: the renderer caches its texture by :attr:`uid`, and integer-seeded templates
    are shared from a cache, so the attributes cannot be set and ``data`` and ``params`` are
    read-only copies of what was given.
    """

    data: np.ndarray
    kind: str = "custom"
    band: tuple[float, float] | None = None
    seed: int | None = None
    params: dict = field(default_factory=dict)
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
        object.__setattr__(self, "data", frozen_array(arr, np.float32))
        if self.band is not None:
            try:
                lo, hi = (float(b) for b in self.band)
            except (TypeError, ValueError):
                lo = hi = float("nan")
            if not (0.0 <= lo < hi):
                raise ValueError(
                    f"band must be None or (lo, hi) in cycles per voxel with 0 <= lo < hi; got "
                    f"{self.band!r}"
                )
            object.__setattr__(self, "band", (lo, hi))
        if not isinstance(self.params, Mapping):
            raise ValueError(
                f"params must be a dict of generation parameters; got {type(self.params).__name__}"
            )
        object.__setattr__(self, "params", FrozenDict(self.params))
        self._new_uid()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_cache"] = {}  # what was derived from the data is derived again
        return state

    @property
    def size(self) -> int:
        """Edge length ``n`` of the template in voxels."""
        return self.data.shape[0]

    @property
    def nbytes(self) -> int:
        """Memory held: the data and what was derived from it (gradient, autocorrelation)."""
        return self.data.nbytes + sum(getattr(a, "nbytes", 0) for a in list(self._cache.values()))

    def gradient(self, noise_scale: float = 1.0) -> np.ndarray:
        """Exact spectral gradient of the periodic template, shape (n, n, n, 3), float32.

        ``grad N = ifftn(i k N^)`` with ``k = 2 pi fftfreq(n)`` radians per voxel (the Nyquist
        bin of each derivative is zeroed for even n, where its derivative is not real), divided
        by ``noise_scale`` so that the components ``(dN/dx, dN/dy, dN/dz)`` are per world length.
        Unlike central differences, which scale each mode by ``sin(kh)/(kh)`` (0.90 at 1/8
        cycles per voxel), this is exact for every frequency the template holds.
        """
        scale = _validate.positive("noise_scale", noise_scale)
        if "grad" not in self._cache:
            n = self.size
            spec = np.fft.rfftn(self.data.astype(np.float64))
            k = 2.0 * np.pi * np.fft.fftfreq(n)
            kr = 2.0 * np.pi * np.fft.rfftfreq(n)
            if n % 2 == 0:  # the Nyquist mode's derivative is imaginary: drop it
                k[n // 2] = 0.0
                kr[-1] = 0.0
            ks = (kr[None, None, :], k[None, :, None], k[:, None, None])  # d/dx, d/dy, d/dz
            grad = np.stack(
                [np.fft.irfftn(1j * kj * spec, s=self.data.shape, axes=(0, 1, 2)) for kj in ks],
                axis=-1,
            ).astype(np.float32)
            # a thread that computed it first wins: every caller gets the same array
            self._cache.setdefault("grad", frozen_array(grad, copy=False))
        grad = self._cache["grad"]
        return grad if scale == 1.0 else grad / np.float32(scale)

    def texture_data(
        self, noise_format: NoiseFormat = "float32", *, gradient: bool = False
    ) -> tuple[np.ndarray, tuple[float, float]]:
        """The template as the renderer uploads it, and the scales that decode it.

        Without ``gradient`` the texture has one channel, ``N / s_N``; with it four,
        ``(grad N / s_g, N / s_N)`` with the gradient per noise voxel. ``s_N = max |N|`` and
        ``s_g = max |grad N|`` are ONE global scale per quantity, never per voxel: per-voxel
        normalisation would break the linearity that makes ``LIC(grad N) = grad LIC(N)``
        (``docs/math.md`` sections 3 and 6). The shader multiplies by the scales again.

        ``"unorm8"`` stores ``round(127 x) + 128`` in a normalised byte (zero exact, error at most
        0.5/127 = 3.9e-3 of the scale, the field's rgba8 encoding); ``"float16"`` rounds to half
        floats (relative error 4.9e-4); ``"float32"`` is exact.

        Returns
        -------
        texels : ndarray, shape (n, n, n) or (n, n, n, 4)
            uint8, float16 or float32.
        scales : (float, float)
            ``(s_N, s_g)``; ``s_g`` is 1 without ``gradient``.
        """
        noise_format = _validate.choice("noise_format", noise_format, NOISE_FORMATS)
        s_n, s_g = self.scales(gradient=gradient)
        values = self.data / np.float32(s_n)
        if gradient:
            grad = self.gradient() / np.float32(s_g)
            values = np.concatenate([grad, values[..., None]], axis=-1)
        if noise_format == "unorm8":
            texels = (np.rint(np.clip(values, -1.0, 1.0) * 127.0) + 128.0).astype(np.uint8)
        else:
            texels = values.astype(np.float16 if noise_format == "float16" else np.float32)
        return np.ascontiguousarray(texels), (s_n, s_g)

    def scales(self, *, gradient: bool = False) -> tuple[float, float]:
        """``(s_N, s_g)``: max |N| and, with ``gradient``, max |grad N| per voxel (else 1), the
        global scales of :meth:`texture_data` (1 where the quantity is all zero)."""
        key = ("scales", gradient)
        if key not in self._cache:  # the renderer derives them at every call
            s_n = float(np.max(np.abs(self.data))) or 1.0
            s_g = float(np.max(np.abs(self.gradient()))) or 1.0 if gradient else 1.0
            self._cache[key] = (s_n, s_g)
        return self._cache[key]

    def decoded(self, noise_format: NoiseFormat = "float32", *, gradient: bool = False):
        """What the shader reads back from :meth:`texture_data`: ``N`` (n, n, n), or with
        ``gradient`` ``(grad N per voxel, N)`` as (n, n, n, 4), float64."""
        texels, (s_n, s_g) = self.texture_data(noise_format, gradient=gradient)
        values = texels.astype(np.float64)
        if noise_format == "unorm8":
            values = (values - 128.0) / 127.0
        if not gradient:
            return values * s_n
        return values * np.array([s_g, s_g, s_g, s_n])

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
            self._cache.setdefault("acf", frozen_array(yz, copy=False))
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


_MEMORY: OrderedDict[tuple, NoiseTemplate] = OrderedDict()
_MEMORY_SIZE = 8
_MEMORY_BYTES = 512 * 2**20  # at most 8 templates and 512 MiB (one 512^3 template is 512 MiB)
_MEMORY_LOCK = threading.Lock()  # guards _MEMORY and _PENDING
_PENDING: dict[tuple, threading.Lock] = {}  # one lock per key being made: made once per key


def _remembered(key: tuple) -> NoiseTemplate | None:
    with _MEMORY_LOCK:
        template = _MEMORY.get(key)
        if template is not None:
            _MEMORY.move_to_end(key)
        return template


def _template(kind: str, params: dict, rng, cache_dir, make) -> NoiseTemplate:
    """Generate a template with ``make(generator)`` -> (data, band), or fetch it from the caches.

    Integer seeds make a template deterministic, so it is kept in memory (the last
    ``_MEMORY_SIZE``, within ``_MEMORY_BYTES``) and, given ``cache_dir``, as a ``.npy`` file
    keyed by a hash of the kind, the parameters and the seed: a notebook re-render or a new
    process skips the FFT. Generators (and None) give fresh noise every call and are never
    cached.
    """
    seed = rng if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) else None
    if seed is None or seed < 0:
        data, band = make(_validate.rng(rng))
        return NoiseTemplate(data, kind=kind, band=band, params=params)
    seed = int(seed)
    key = (kind, tuple(sorted(params.items())), seed)
    template = _remembered(key)
    if template is not None:
        return template
    with _MEMORY_LOCK:
        gate = _PENDING.setdefault(key, threading.Lock())
    with gate:  # threads asking for the same template wait for the first to make it
        try:
            template = _remembered(key)
            if template is None:
                template = _make_template(key, kind, params, seed, cache_dir, make)
        finally:
            with _MEMORY_LOCK:
                if _PENDING.get(key) is gate:
                    del _PENDING[key]
    return template


def _make_template(key, kind, params, seed, cache_dir, make) -> NoiseTemplate:
    """Read the template from the disk cache or generate it, and remember it."""
    path = None
    if cache_dir is not None:
        name = hashlib.sha1(repr(key).encode()).hexdigest()[:20]
        path = Path(cache_dir) / f"lic3d-noise-{kind}-{params['size']}-{name}.npy"
    template = _read_cached(path, kind, params, seed) if path is not None else None
    if template is None:
        data, band = make(np.random.default_rng(seed))
        template = NoiseTemplate(data, kind=kind, band=band, seed=seed, params=params)
        if path is not None:
            _write_cached(path, template.data)
    with _MEMORY_LOCK:
        _MEMORY[key] = template
        while len(_MEMORY) > 1 and (
            len(_MEMORY) > _MEMORY_SIZE or sum(t.nbytes for t in _MEMORY.values()) > _MEMORY_BYTES
        ):
            _MEMORY.popitem(last=False)
    return template


def _read_cached(path: Path, kind: str, params: dict, seed: int) -> NoiseTemplate | None:
    """The template stored at ``path``, or None if it is missing or unusable (truncated, empty,
    not a regular file, another size or dtype, non-finite, a header claiming more than the file
    holds): then it is generated again and the file replaced.

    Cache folders may be shared (``/tmp``) and the file names are predictable, so the file is
    untrusted: it is read with the bounded ``.npy`` reader of :func:`lic3d.load`, and its header
    must give the float32 ``(size, size, size)`` array before anything is allocated for it.
    """
    shape = (params["size"],) * 3

    def check(header) -> None:
        if header.shape != shape or header.dtype != np.float32:
            raise ValueError(f"not a cached template: {header.shape} {header.dtype}")

    try:
        data = _read_npy_array(path, os.fspath(path), check)
        return NoiseTemplate(data, kind=kind, band=params.get("band"), seed=seed, params=params)
    except (OSError, ValueError):
        return None


def _write_cached(path: Path, data: np.ndarray) -> None:
    """Write atomically through a unique temporary file: concurrent writers (threads or
    processes) each replace the file whole, and readers never see a partial one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as file:
            np.save(file, data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _normalise(data: np.ndarray) -> np.ndarray:
    data = data - data.mean()
    return data / data.std()


def dense(
    size: int = 64,
    band: tuple[float, float] = (0.125, 0.25),
    rng=0,
    *,
    cache_dir: str | os.PathLike | None = None,
) -> NoiseTemplate:
    """Band-pass filtered white noise (paper sec. 4.3, fig. 3a).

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
        Seed or generator. Integer seeds are deterministic and cached: the same call returns the
        same template object.
    cache_dir : path, optional
        Folder for an on-disk cache of integer-seeded templates (created if missing).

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

    def make(gen: np.random.Generator):
        mask = _band_mask(size, lo, hi)
        if not mask.any():
            raise ValueError(
                f"band ({lo:g}, {hi:g}) holds no frequency of a {size}^3 grid (its frequencies "
                f"are multiples of 1/{size}); widen the band or increase size"
            )
        white = gen.standard_normal((size, size, size))
        data = np.fft.irfftn(np.fft.rfftn(white) * mask, s=white.shape, axes=(0, 1, 2))
        return _normalise(data), (lo, hi)

    return _template("dense", {"size": size, "band": (lo, hi)}, rng, cache_dir, make)


def default_points(size: int) -> int:
    """Default number of sparse-noise points: one per 16^3 voxels (64 in a 64^3 template).

    A default streak is 61 noise voxels long and about 3 wide, so this fills roughly an eighth
    of the volume: separate lines with room between them (paper fig. 3c). One point per 8^3
    voxels already looks almost dense.
    """
    return max(1, size**3 // 4096)


def sparse(
    size: int = 64,
    points: int | None = None,
    sigma: float = 1.0,
    rng=0,
    *,
    cache_dir: str | os.PathLike | None = None,
) -> NoiseTemplate:
    """Sparse noise: Gaussian blobs at low-discrepancy points (paper sec. 4.3, figs. 3b-d, 4).

    The first ``points`` points of the 3D Halton sequence (bases 2, 3, 5; unscrambled, with the
    origin, its point 0, skipped) are shifted by one random vector from ``rng`` modulo 1 (a
    Cranley-Patterson rotation), rasterised into the periodic grid at voxel
    ``floor(p * size) mod size`` and blurred by multiplying the spectrum with
    ``exp(-sigma^2 |k|^2 / 2)`` (k in radians per voxel): exactly periodic Gaussian blobs of
    standard deviation ``sigma`` voxels. LIC smears each blob into one streak, so ``points``
    sets how many streaks a region holds and ``sigma`` their thickness. Like dense noise the
    result is scaled to zero mean and unit variance (the density transfer function expects
    that): blobs are positive, the background slightly negative.

    Parameters
    ----------
    size : int, default 64
        Edge length in voxels, 4..512.
    points : int, optional
        Number of blobs, 1..size^3; default :func:`default_points` (one per 16^3 voxels).
    sigma : float, default 1.0
        Blob standard deviation in voxels, 0.5..size/4. Its spectrum falls to exp(-2) at
        ``1/(pi sigma)`` cycles per voxel, so a ray step of one voxel resolves sigma >= 1.
        The grid truncates the spectrum at 1/2 cycle per voxel, so blobs are Gaussian to
        within about ``exp(-sigma^2 pi^2 / 2)`` (0.7% at sigma = 1, 0.5% measured); below
        one voxel they are band-limited points rather than Gaussians.
    rng : int, numpy.random.Generator or None, default 0
        Seed of the random shift; integer seeds are deterministic and cached.
    cache_dir : path, optional
        Folder for an on-disk cache of integer-seeded templates.

    Returns
    -------
    NoiseTemplate
        ``data`` of shape (size, size, size), float32, ``kind="sparse"``.
    """
    from scipy.stats import qmc

    size = _validate.integer("size", size, low=4, high=512)
    points = default_points(size) if points is None else points
    points = _validate.integer("points", points, low=1, high=size**3)
    sigma = _validate.real("sigma", sigma, low=0.5, high=size / 4.0)

    def make(gen: np.random.Generator):
        halton = qmc.Halton(d=3, scramble=False)
        halton.fast_forward(1)  # point 0 is the origin
        p = np.mod(halton.random(points) + gen.random(3), 1.0)
        ijk = np.mod(np.floor(p * size).astype(np.int64), size)
        grid = np.zeros((size, size, size))
        np.add.at(grid, (ijk[:, 2], ijk[:, 1], ijk[:, 0]), 1.0)
        k = 2.0 * np.pi * np.fft.fftfreq(size)
        kr = 2.0 * np.pi * np.fft.rfftfreq(size)
        k2 = k[:, None, None] ** 2 + k[None, :, None] ** 2 + kr[None, None, :] ** 2
        blur = np.exp(-0.5 * sigma**2 * k2)
        data = np.fft.irfftn(np.fft.rfftn(grid) * blur, s=grid.shape, axes=(0, 1, 2))
        if np.ptp(data) == 0:  # every voxel holds a point: constant, no texture to show
            raise ValueError(
                f"points={points} fill every voxel of a {size}^3 template evenly; use fewer"
            )
        return _normalise(data), None

    params = {"size": size, "points": points, "sigma": sigma}
    return _template("sparse", params, rng, cache_dir, make)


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
