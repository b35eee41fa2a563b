"""Noise templates: periodic 3D noise that the LIC convolves along streamlines.

A template is an ``(nz, ny, nx)`` periodic array that tiles world space. With ``noise_scale``
(the world length of one noise voxel), voxel ``(i, j, k)`` (array index ``[k, j, i]``) is centred
at ``(i + 0.5, j + 0.5, k + 0.5) * noise_scale`` modulo the tile ``(nx, ny, nz) * noise_scale``
and the noise is reconstructed trilinearly between voxel centres, the OpenGL convention for a
``REPEAT`` texture.

A periodic pattern repeats wherever two visible points differ by a period, so the renderer's
default template (:func:`for_domain`) is as large as the field's box in noise voxels: then no two
points of the box see the same noise, and nothing repeats in any view (``docs/math.md``
section 3 explains why one texture fetch per LIC step allows no cheaper construction).
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import scipy.fft

from . import _validate
from ._identity import FrozenDict, Identified, frozen_array
from .io.numpy_files import _read_npy_array

#: Storage formats of the noise texture (one global scale per quantity, see
#: :meth:`NoiseTemplate.texture_data`).
NoiseFormat = Literal["unorm8", "float16", "float32"]
NOISE_FORMATS: tuple[str, ...] = ("unorm8", "float16", "float32")
#: moderngl dtype per noise format ("nu1": normalised bytes, not the integer "u1").
NOISE_GL_DTYPES = {"unorm8": "nu1", "float16": "f2", "float32": "f4"}
#: Edge lengths a generated template may have along each axis, in voxels (512^3: 512 MiB of
#: float32 noise).
EDGE_RANGE = (4, 512)
#: Most voxels of a template made to cover a field's box (:func:`for_domain`): 256^3, 64 MiB of
#: float32 noise, the box of the default ``noise_scale`` (``max(extent) / 256``) for a cube.
DOMAIN_VOXELS = 256**3
#: Fewest voxels along an axis of a :func:`for_domain` template: four periods of the longest
#: default wavelength (8 voxels), so that a thin axis still holds a band-limited spectrum.
DOMAIN_MIN_EDGE = 32
#: Template names the renderer's ``noise=`` accepts (:func:`for_domain`).
NOISE_KINDS: tuple[str, ...] = ("dense", "sparse")


@dataclass(frozen=True, eq=False)
class NoiseTemplate(Identified):
    """A periodic noise volume.

    Attributes
    ----------
    data : ndarray, shape (nz, ny, nx), float32
        Noise values, read-only; zero mean and unit variance for :func:`dense` and
        :func:`sparse`. One period of the noise: the template tiles space.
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
        if arr.ndim != 3 or min(arr.shape) < 2:
            raise ValueError(
                f"noise data must have shape (nz, ny, nx) with every edge >= 2; got {arr.shape}"
            )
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
    def size(self) -> tuple[int, int, int]:
        """Edge lengths ``(nx, ny, nz)`` of the template (one period) in voxels, x first."""
        nz, ny, nx = self.data.shape
        return nx, ny, nz

    @property
    def nbytes(self) -> int:
        """Memory held: the data and what was derived from it (gradient, autocorrelation)."""
        return self.data.nbytes + sum(getattr(a, "nbytes", 0) for a in list(self._cache.values()))

    def gradient(self, noise_scale: float = 1.0) -> np.ndarray:
        """Exact spectral gradient of the periodic template, shape (nz, ny, nx, 3), float32.

        ``grad N = ifftn(i k N^)`` with ``k = 2 pi fftfreq(n)`` radians per voxel along each axis
        (the Nyquist bin of each derivative is zeroed for even n, where it is not real), divided
        by ``noise_scale`` so that the components ``(dN/dx, dN/dy, dN/dz)`` are per world length.
        Unlike central differences, which scale each mode by ``sin(kh)/(kh)`` (0.90 at 1/8
        cycles per voxel), this is exact for every frequency the template holds.
        """
        scale = _validate.positive("noise_scale", noise_scale)
        grad = self._gradient_planes().transpose(1, 2, 3, 0)  # a view: components last
        return grad if scale == 1.0 else grad / np.float32(scale)

    def _gradient_planes(self) -> np.ndarray:
        """The gradient as three contiguous volumes (3, nz, ny, nx): dN/dx, dN/dy, dN/dz per
        voxel, computed once."""
        if "grad" not in self._cache:
            shape = self.data.shape
            spec = _rfftn(self.data)
            planes = np.empty((3,) + shape, dtype=np.float32)
            for axis, f in enumerate(_wavenumbers(shape)):  # d/dx, d/dy, d/dz
                k = 2.0 * np.pi * np.where(np.abs(f) == 0.5, 0.0, f)  # Nyquist: not real
                planes[axis] = _irfftn((1j * k).astype(np.complex64) * spec, shape)
            # a thread that computed it first wins: every caller gets the same array
            self._cache.setdefault("grad", frozen_array(planes, copy=False))
        return self._cache["grad"]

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
        texels : ndarray, shape (nz, ny, nx) or (nz, ny, nx, 4)
            uint8, float16 or float32, C-contiguous.
        scales : (float, float)
            ``(s_N, s_g)``; ``s_g`` is 1 without ``gradient``.
        """
        noise_format = _validate.choice("noise_format", noise_format, NOISE_FORMATS)
        s_n, s_g = self.scales(gradient=gradient)
        sources = [(self.data, s_n)]
        if gradient:
            sources = [(plane, s_g) for plane in self._gradient_planes()] + sources
        dtype = {"unorm8": np.uint8, "float16": np.float16, "float32": np.float32}[noise_format]
        shape = self.data.shape
        texels = np.empty(shape + ((4,) if gradient else ()), dtype=dtype)
        step = max(1, (1 << 20) // (shape[1] * shape[2]))  # layers of about 1M voxels at once
        for k0 in range(0, shape[0], step):
            for c, (source, s) in enumerate(sources):
                x = source[k0 : k0 + step] / np.float32(s)
                if noise_format == "unorm8":
                    np.clip(x, -1.0, 1.0, out=x)
                    x *= np.float32(127.0)
                    np.rint(x, out=x)
                    x += np.float32(128.0)
                if gradient:
                    texels[k0 : k0 + step, ..., c] = x
                else:
                    texels[k0 : k0 + step] = x
        return texels, (s_n, s_g)

    def scales(self, *, gradient: bool = False) -> tuple[float, float]:
        """``(s_N, s_g)``: max |N| and, with ``gradient``, max |grad N| per voxel (else 1), the
        global scales of :meth:`texture_data` (1 where the quantity is all zero)."""
        key = ("scales", gradient)
        if key not in self._cache:  # the renderer derives them at every call
            s_n = _max_abs(self.data) or 1.0
            s_g = _max_abs(self._gradient_planes()) or 1.0 if gradient else 1.0
            self._cache[key] = (s_n, s_g)
        return self._cache[key]

    def decoding(
        self, noise_format: NoiseFormat = "float32", *, gradient: bool = False
    ) -> tuple[float, np.ndarray]:
        """``(offset, scale)``: the shader reads ``(texel - offset) * scale`` from a texel of
        :meth:`texture_data`, per channel (``scale`` has shape (1,), or (4,) with ``gradient``:
        grad N per voxel, then N). The decoding is affine, so decoding a trilinear blend of
        texels equals blending the decoded values."""
        noise_format = _validate.choice("noise_format", noise_format, NOISE_FORMATS)
        s_n, s_g = self.scales(gradient=gradient)
        scale = np.array([s_g, s_g, s_g, s_n] if gradient else [s_n])
        if noise_format == "unorm8":
            return 128.0, scale / 127.0
        return 0.0, scale

    def decoded(self, noise_format: NoiseFormat = "float32", *, gradient: bool = False):
        """What the shader reads back from :meth:`texture_data`: ``N`` (nz, ny, nx), or with
        ``gradient`` ``(grad N per voxel, N)`` as (nz, ny, nx, 4), float64."""
        texels, _ = self.texture_data(noise_format, gradient=gradient)
        offset, scale = self.decoding(noise_format, gradient=gradient)
        return (texels.astype(np.float64) - offset) * (scale if gradient else scale[0])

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
            # sum_{m_y, m_z} R(., m_y, m_z) B(m_y) B(m_z) in frequency space: the power spectrum
            # weighted by B's transform 2/3 + cos(2 pi f)/3 along y and z, summed over f_y and
            # f_z, then one inverse FFT along x
            power = np.abs(_rfftn(self.data)) ** 2
            nz, ny, nx = self.data.shape
            _, fy, fz = _wavenumbers(self.data.shape)
            weight = (2.0 + np.cos(2.0 * np.pi * fy)) * (2.0 + np.cos(2.0 * np.pi * fz)) / 9.0
            reduced = np.einsum("zyx,zy->x", power, weight[..., 0], dtype=np.float64)
            yz = np.fft.irfft(reduced, n=nx) / (nz * ny * self.data.size)
            self._cache.setdefault("acf", frozen_array(yz, copy=False))
        yz = self._cache["acf"]
        d = np.asarray(lags, dtype=np.float64)
        base = np.floor(d).astype(np.int64)
        out = np.zeros_like(d)
        for offset in (-1, 0, 1, 2):
            m = base + offset
            out += yz[np.mod(m, yz.size)] * _cubic_bspline(d - m)
        return out


def _max_abs(values: np.ndarray) -> float:
    """max |values| without a temporary array of the absolute values."""
    return float(max(values.max(), -values.min()))


def _cubic_bspline(t: np.ndarray) -> np.ndarray:
    t = np.abs(t)
    return np.where(
        t < 1.0, 2.0 / 3.0 - t**2 + 0.5 * t**3, np.where(t < 2.0, (2.0 - t) ** 3 / 6.0, 0.0)
    )


def _rfftn(data: np.ndarray) -> np.ndarray:
    """``rfftn`` over all three axes on every core (complex64 for float32 data)."""
    return scipy.fft.rfftn(data, workers=os.cpu_count() or 1)


def _irfftn(spec: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    return scipy.fft.irfftn(spec, s=shape, workers=os.cpu_count() or 1)


def _wavenumbers(shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frequencies (cycles per voxel) along x, y, z on the ``rfftn`` grid of an (nz, ny, nx)
    array, shaped to broadcast against it."""
    nz, ny, nx = shape
    return (
        np.fft.rfftfreq(nx)[None, None, :],
        np.fft.fftfreq(ny)[None, :, None],
        np.fft.fftfreq(nz)[:, None, None],
    )


def _band_mask(shape: tuple[int, int, int], lo: float, hi: float) -> np.ndarray:
    """Boolean mask on the ``rfftn`` grid of an (nz, ny, nx) array: lo <= |f| < hi
    (cycles/voxel)."""
    fx, fy, fz = _wavenumbers(shape)
    yz = fy**2 + fz**2  # (nz, ny, 1)
    mask = np.empty(np.broadcast_shapes(yz.shape, fx.shape), dtype=bool)
    step = max(1, (1 << 16) // mask[0].size)  # a few layers at a time: temporaries stay in cache
    for k0 in range(0, mask.shape[0], step):
        radius = np.sqrt(yz[k0 : k0 + step] + fx**2)
        mask[k0 : k0 + step] = (radius >= lo) & (radius < hi)
    return mask


def _edges(size) -> tuple[int, int, int]:
    """``size`` (an edge n, or (nx, ny, nz)) as the array shape (nz, ny, nx), validated."""
    if isinstance(size, (tuple, list, np.ndarray)):
        if len(size) != 3:
            raise ValueError(f"size must be an integer or (nx, ny, nz); got {size!r}")
        edges = [_validate.integer("size", n, low=EDGE_RANGE[0], high=EDGE_RANGE[1]) for n in size]
    else:
        edges = [_validate.integer("size", size, low=EDGE_RANGE[0], high=EDGE_RANGE[1])] * 3
    nx, ny, nz = edges
    return nz, ny, nx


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
        edges = "x".join(str(n) for n in params["size"])
        path = Path(cache_dir) / f"lic3d-noise-{kind}-{edges}-{name}.npy"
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
    must give the float32 ``(nz, ny, nx)`` array before anything is allocated for it.
    """
    shape = tuple(params["size"][::-1])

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
    """``data`` (float32, changed in place) shifted and scaled to zero mean and unit variance,
    with the moments summed in float64 a layer at a time."""
    total = squares = 0.0
    for layer in data:
        layer = layer.astype(np.float64)
        total += float(layer.sum())
        squares += float(np.vdot(layer, layer))
    mean = total / data.size
    std = math.sqrt(max(squares / data.size - mean * mean, 0.0))
    data -= np.float32(mean)
    data *= np.float32(1.0 / std)
    return data


def dense(
    size: int | tuple[int, int, int] = 64,
    band: tuple[float, float] = (0.125, 0.25),
    rng=0,
    *,
    cache_dir: str | os.PathLike | None = None,
) -> NoiseTemplate:
    """Band-pass filtered white noise (paper sec. 4.3, fig. 3a).

    White Gaussian noise on a periodic grid, band-passed by the ideal mask ``lo <= |f| < hi``:
    the spectrum of white noise (independent complex Gaussian coefficients, Hermitian) is drawn
    directly inside the band, and one inverse FFT gives the template. That is the same random
    field as filtering white noise in space, without the forward transform or the out-of-band
    draws. The result has zero mean and unit variance and is exactly periodic.

    Parameters
    ----------
    size : int or (int, int, int), default 64
        Edge length of the cube, or edges ``(nx, ny, nz)``, in voxels: 4..512 each.
        :func:`for_domain` chooses the edges that cover a field's box.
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
        ``data`` of shape (nz, ny, nx), float32.
    """
    shape = _edges(size)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"band must be (lo, hi) in cycles per voxel; got {band!r}") from None
    if not (0.0 < lo < hi < 0.5):
        raise ValueError(
            f"band must satisfy 0 < lo < hi < 0.5 (cycles per voxel); got ({lo:g}, {hi:g})"
        )

    def make(gen: np.random.Generator):
        mask = _band_mask(shape, lo, hi)
        count = int(np.count_nonzero(mask))
        if count == 0:
            grid = "x".join(str(n) for n in shape[::-1])
            raise ValueError(
                f"band ({lo:g}, {hi:g}) holds no frequency of a {grid} grid (its frequencies "
                f"are multiples of 1/edge); widen the band or increase size"
            )
        draws = gen.standard_normal((2, count), dtype=np.float32)
        spec = np.zeros(mask.shape, dtype=np.complex64)
        spec[mask] = draws[0] + 1j * draws[1]
        # The plane f_x = 0 holds both halves of the full spectrum, and irfftn keeps only its
        # Hermitian part, which halves the variance of its modes: sqrt(2) restores it (then
        # every mode has the variance of white noise's). The plane f_x = 1/2 is outside any band.
        spec[..., 0] *= np.float32(math.sqrt(2.0))
        return _normalise(_irfftn(spec, shape)), (lo, hi)

    params = {"size": shape[::-1], "band": (lo, hi)}
    return _template("dense", params, rng, cache_dir, make)


def default_points(size: int | tuple[int, int, int]) -> int:
    """Default number of sparse-noise points: one per 16^3 voxels (64 in a 64^3 template).

    A default streak is 61 noise voxels long and about 3 wide, so this fills roughly an eighth
    of the volume: separate lines with room between them (paper fig. 3c). One point per 8^3
    voxels already looks almost dense.
    """
    return max(1, math.prod(_edges(size)) // 4096)


def sparse(
    size: int | tuple[int, int, int] = 64,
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
    ``floor(p * (nx, ny, nz)) mod (nx, ny, nz)`` and blurred by multiplying the spectrum with
    ``exp(-sigma^2 |k|^2 / 2)`` (k in radians per voxel): exactly periodic Gaussian blobs of
    standard deviation ``sigma`` voxels. LIC smears each blob into one streak, so ``points``
    sets how many streaks a region holds and ``sigma`` their thickness. Like dense noise the
    result is scaled to zero mean and unit variance (the density transfer function expects
    that): blobs are positive, the background slightly negative.

    Parameters
    ----------
    size : int or (int, int, int), default 64
        Edge length of the cube, or edges ``(nx, ny, nz)``, in voxels (as :func:`dense`).
    points : int, optional
        Number of blobs, 1..voxels; default :func:`default_points` (one per 16^3 voxels).
    sigma : float, default 1.0
        Blob standard deviation in voxels, 0.5..(shortest edge)/4. Its spectrum falls to
        exp(-2) at ``1/(pi sigma)`` cycles per voxel, so a ray step of one voxel resolves
        sigma >= 1. The grid truncates the spectrum at 1/2 cycle per voxel, so blobs are
        Gaussian to within about ``exp(-sigma^2 pi^2 / 2)`` (0.7% at sigma = 1, 0.5% measured);
        below one voxel they are band-limited points rather than Gaussians.
    rng : int, numpy.random.Generator or None, default 0
        Seed of the random shift; integer seeds are deterministic and cached.
    cache_dir : path, optional
        Folder for an on-disk cache of integer-seeded templates.

    Returns
    -------
    NoiseTemplate
        ``data`` of shape (nz, ny, nx), float32, ``kind="sparse"``.
    """
    from scipy.stats import qmc

    shape = _edges(size)
    edges = np.array(shape[::-1])  # (nx, ny, nz)
    voxels = math.prod(shape)
    points = default_points(size) if points is None else points
    points = _validate.integer("points", points, low=1, high=voxels)
    sigma = _validate.real("sigma", sigma, low=0.5, high=min(shape) / 4.0)

    def make(gen: np.random.Generator):
        halton = qmc.Halton(d=3, scramble=False)
        halton.fast_forward(1)  # point 0 is the origin
        p = np.mod(halton.random(points) + gen.random(3), 1.0)
        ijk = np.mod(np.floor(p * edges).astype(np.int64), edges)
        grid = np.zeros(shape, dtype=np.float32)
        np.add.at(grid, (ijk[:, 2], ijk[:, 1], ijk[:, 0]), 1.0)
        spec = _rfftn(grid)
        fx, fy, fz = (np.exp(-0.5 * (sigma * 2.0 * np.pi * f) ** 2) for f in _wavenumbers(shape))
        spec *= (fy * fz).astype(np.float32)  # the Gaussian is separable: no 3D temporaries
        spec *= fx.astype(np.float32)
        data = _irfftn(spec, shape)
        if np.ptp(data) == 0:  # every voxel holds a point: constant, no texture to show
            raise ValueError(
                f"points={points} fill every voxel of a {voxels}-voxel template evenly; use fewer"
            )
        return _normalise(data), None

    params = {"size": shape[::-1], "points": points, "sigma": sigma}
    return _template("sparse", params, rng, cache_dir, make)


def domain_size(extent, noise_scale: float) -> tuple[int, int, int]:
    """Edges ``(nx, ny, nz)`` of a template whose tile covers a box of ``extent``.

    The box spans ``extent / noise_scale`` noise voxels along each axis; each edge is that,
    rounded up to a multiple of 8, and at least :data:`DOMAIN_MIN_EDGE`. Then no two points of
    the box differ by a period (every period is at least as long as the box along its axis),
    so nothing in the box repeats. Above :data:`DOMAIN_VOXELS` voxels (a cube of
    ``noise_scale < max(extent) / 256``) every edge is scaled down by one factor until the
    template fits, and the tile repeats ``cover / edge`` times along the box; edges stop at 512.

    Parameters
    ----------
    extent : (3,) floats
        The box's size along x, y, z, world units (>= 0).
    noise_scale : float
        World length of one noise voxel (> 0).
    """
    scale = _validate.positive("noise_scale", noise_scale)
    box = _validate.vector3("extent", extent)
    if np.any(box < 0):
        raise ValueError(f"extent must be >= 0 along every axis; got {list(extent)!r}")
    with np.errstate(over="ignore"):  # 1e300 / 1e-300: far beyond any edge, as 1e9 is
        cover = np.minimum(box / scale, 1e9)

    def edges(factor: float) -> np.ndarray:
        n = 8.0 * np.ceil(cover * factor / 8.0 - 1e-6)
        return np.clip(n, DOMAIN_MIN_EDGE, EDGE_RANGE[1]).astype(np.int64)

    def fits(factor: float) -> bool:
        return math.prod(edges(factor).tolist()) <= DOMAIN_VOXELS

    factor = 1.0
    if not fits(factor):
        low, high = 0.0, 1.0  # edges(0) is the smallest template, within the budget
        for _ in range(64):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if fits(mid) else (low, mid)
        factor = low
    nx, ny, nz = (int(n) for n in edges(factor))
    return nx, ny, nz


def for_domain(extent, noise_scale: float, kind: str = "dense", rng=0) -> NoiseTemplate:
    """The default template of a field: ``kind`` noise whose tile covers the box.

    Parameters
    ----------
    extent : (3,) floats
        The field's box size along x, y, z (``VectorField.extent``), world units.
    noise_scale : float
        World length of one noise voxel.
    kind : {"dense", "sparse"}
        :func:`dense` with its default band, or :func:`sparse` with its default points (one per
        16^3 voxels) and sigma.
    rng : int, Generator or None, default 0
        As for :func:`dense`; integer seeds are cached, so every field of the same box shares
        one template (and one texture).

    Returns
    -------
    NoiseTemplate
        Edges :func:`domain_size`; 256^3 voxels (64 MiB) for a cube with the default
        ``noise_scale``, less for flatter boxes.
    """
    kind = _validate.choice("noise", kind, NOISE_KINDS)
    size = domain_size(extent, noise_scale)
    return dense(size, rng=rng) if kind == "dense" else sparse(size, rng=rng)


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
