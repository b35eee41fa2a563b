"""Every derived parameter, computed once for the GPU passes and for :mod:`lic3d.reference`.

The GPU and the reference work in *box-local* coordinates ``(world - origin) / unit`` with
``unit = field.length_unit`` (the largest extent), so the domain is ``[0, extent / unit]``, its
largest side 1, whatever the units of the data (``docs/math.md`` section 1). Everything they
need in those coordinates is derived here, from the resolved options, exactly once:

* :class:`LocalLic`: the field box, the LIC step, the noise scale and phase, the decode scales
  of the noise and of its gradient, the gradient epsilon of the lighting;
* :class:`LocalView`: the camera (focal plane, eye, view half extents), the ray-box interval
  and the ray sample schedule (:class:`RaySchedule`).

The shaders receive these values as uniforms (:mod:`lic3d.passes.bind`); the reference uses the
same objects, and its NumPy code mirrors the GLSL functions named in each docstring.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from . import _validate, kernels, slices
from ._identity import frozen_array
from .boundary import domain_extent
from .camera import pixel_rays
from .field import VectorField
from .lighting import GRADIENT_EPS
from .options import LicOptions, RenderOptions

#: Ray direction components below this are replaced by it before inverting (no 0 * inf = NaN
#: in the slab test); shaders/ray.glsl uses the same value.
TINY_DIRECTION = 1e-20
#: Brick skipping lands on the first sample at or past a brick's exit, biased low by this
#: fraction of a step so that a sample in the next brick is never skipped (shaders/ray.glsl).
SKIP_BIAS = 1e-3
#: Octave levels of ``noise_mode="adaptive"``: level l is the template scaled by 2**l, up to
#: footprints 2**(NOISE_LEVELS - 1) noise voxels wide.
NOISE_LEVELS = 24
#: Adaptive ray steps grow at most to where a ray takes this many samples through the box
#: (a thin slab seen face-on keeps its samples).
MIN_RAY_SAMPLES = 8
#: Entries of the table of Var(rho) over the blend fraction phi in [0, 1].
PHI_TABLE = 33
#: ``dr_l`` of every level as fractions of its tile, (NOISE_LEVELS, 3): seeded, zero at level 0
#: (so that a footprint ratio of 1 reads the fixed noise).
LEVEL_SHIFTS = frozen_array(
    np.vstack([np.zeros(3), np.random.default_rng(0x1EE7).random((NOISE_LEVELS, 3))[1:]])
)
#: Where :class:`NoiseLevels` cuts the origin's whole tiles: at ``origin / tile`` = this fraction
#: modulo 1 (the golden section), which no usual origin (whole, half or tenth tiles) is near. A
#: cut at the whole tiles would make origin 0 and -1e-16 read unrelated coarse levels.
LEVEL_TILE_CUT = 0.5 * (math.sqrt(5.0) - 1.0)


@dataclass(frozen=True, eq=False)
class NoiseLevels:
    """The octave levels of ``noise_mode="adaptive"`` (``docs/math.md`` section 3).

    Level ``l`` reads ``N_l(r) = N(2^-l (r + dr_l))``; an evaluation with footprint ratio
    ``s = 2^(i + phi)`` (``i`` whole, ``0 <= phi < 1``; ``s >= 1``) blends levels ``i`` and
    ``i + 1`` with weights ``cos(pi phi / 2)`` and ``sin(pi phi / 2)`` and takes LIC steps
    ``s`` times as long (shaders/lic.glsl ``set_levels``).

    Attributes
    ----------
    phase : ndarray (NOISE_LEVELS, 3)
        Per level, ``2^-l (o + dr_l) / tile`` modulo 1 along x, y, z, with ``o`` the field's
        origin less its whole base-level tiles (``o / tile`` in ``[LEVEL_TILE_CUT - 1,
        LEVEL_TILE_CUT)``): where the level's tiling starts at the local origin, in tiles of
        the level. ``dr_l`` is a fixed random fraction of the level's tile, zero at level 0
        (so that ``s = 1`` is the fixed noise). Moving a field by whole tiles changes no
        level, as it changes nothing with fixed noise; an origin changes the coarse levels
        continuously except where ``origin / tile`` crosses the cut.
    rho_var : ndarray (PHI_TABLE,)
        ``Var(rho)`` at ``phi = k / (PHI_TABLE - 1)``: ``cos^2 sigma(2^phi h)^2 + sin^2
        sigma(2^(phi - 1) h)^2`` with ``sigma`` the :func:`lic3d.noise.lic_std` of a step of
        ``h`` base noise voxels, interpolated linearly in between.
    """

    phase: np.ndarray
    rho_var: np.ndarray

    @classmethod
    def of(cls, field: VectorField, lic: LicOptions) -> NoiseLevels:
        from .noise import lic_std

        tile = lic.noise_scale * np.array(lic.noise.size, dtype=np.float64)
        scale = 2.0 ** -np.arange(NOISE_LEVELS, dtype=np.float64)[:, None]
        # the origin's whole tiles dropped first: a field moved by whole tiles of the base
        # level renders the same at every level, as with fixed noise (cut at LEVEL_TILE_CUT,
        # away from origin 0, so that rounding of an origin on a whole tile changes nothing)
        x = field.origin / tile
        reduced = x - np.floor(x + (1.0 - LEVEL_TILE_CUT))
        phase = np.mod(scale * reduced + LEVEL_SHIFTS, 1.0)
        phase[0] = np.mod(x, 1.0)  # level 0: the fixed noise's phase, bit for bit
        if "rho_var" not in lic._cache:  # 66 lic_std, 4 ms: once per LicOptions
            h = lic.lic_step / lic.noise_scale
            phi = np.linspace(0.0, 1.0, PHI_TABLE)
            var = [
                np.cos(0.5 * np.pi * f) ** 2 * lic_std(lic.noise, lic.weights, 2.0**f * h) ** 2
                + np.sin(0.5 * np.pi * f) ** 2
                * lic_std(lic.noise, lic.weights, 2.0 ** (f - 1) * h) ** 2
                for f in phi
            ]
            lic._cache["rho_var"] = frozen_array(np.array(var))
        return cls(phase=phase, rho_var=lic._cache["rho_var"])

    @staticmethod
    def blend(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Level ``i`` (int) and blend fraction ``phi`` of footprint ratios ``s`` (as
        ``set_levels``; ``s`` below 1 counts as 1)."""
        level = np.log2(np.maximum(np.asarray(s, dtype=np.float64), 1.0))
        i = np.minimum(np.floor(level), NOISE_LEVELS - 2).astype(np.int64)
        return i, np.clip(level - i, 0.0, 1.0)

    def rho_std(self, phi: np.ndarray) -> np.ndarray:
        """Standard deviation of rho at blend fractions ``phi`` (``rho_std_here``)."""
        x = np.asarray(phi) * (PHI_TABLE - 1)
        k = np.minimum(x.astype(np.int64), PHI_TABLE - 2)
        f = x - k
        return np.sqrt(self.rho_var[k] * (1.0 - f) + self.rho_var[k + 1] * f)


#: The table of unresolved layers (:class:`Coverage`): importance opacities ``a = i /
#: (COVER_ROWS - 1)``, opacity exponents ``k = 2^(j COVER_LOG2_STEP)`` (1 to 2^23, the largest
#: footprint ratio) and ray-flow angle classes ``q = c / (COVER_CLASSES - 1)``.
COVER_ROWS = 33
COVER_COLS = 24
COVER_LOG2_STEP = 1.0
COVER_CLASSES = 5
#: Simulated rays per angle class (fewer for long rays: at most _COVER_READS reads in all).
_COVER_RAYS = 2048
_COVER_READS = 1 << 21
#: (noise uid, kernel, steps, h) -> (tau, z bins); that + (density tables,) -> (table, luminance)
_COVERAGE_CACHE: dict = {}  # 32 entries at most


def _cached(key, make):
    if key not in _COVERAGE_CACHE:
        if len(_COVERAGE_CACHE) >= 32:
            _COVERAGE_CACHE.pop(next(iter(_COVERAGE_CACHE)))
        _COVERAGE_CACHE[key] = make()
    return _COVERAGE_CACHE[key]


def _correlation_lengths(lic: LicOptions) -> tuple[float, float]:
    """``(tau_par, tau_perp)``: integrated autocorrelation lengths of the base-level rho along
    straight streamlines and across them, in noise voxels (from :meth:`NoiseTemplate.
    autocorrelation`, the noise taken as isotropic)."""
    noise, w = lic.noise, lic.weights
    h = lic.lic_step / lic.noise_scale
    n = (w.size - 1) // 2
    step = 0.25
    d = np.arange(0.0, 0.5 * noise.size[0] + step / 2, step)  # to half the (periodic) tile
    r_line = noise.autocorrelation(d)
    # up to where |R~| stays below 2% of R~(0): beyond lies the tile's finite-sample tail (a
    # sparse template's mean, removed over one tile, leaves about -1% everywhere), which summed
    # along a line would outweigh the correlation itself
    core = np.flatnonzero(np.abs(r_line) >= 0.02 * r_line[0])
    d, r_line = d[: core[-1] + 2], r_line[: core[-1] + 2].copy()
    r_line[-1] = 0.0
    var = lic.rho_std**2
    tau_par = w.sum() ** 2 * 2.0 * np.trapezoid(r_line, d) / var
    lags = np.arange(-2 * n, 2 * n + 1) * h
    c = np.correlate(w, w, mode="full")  # c[k + 2n] = sum_i w_i w_{i+k}
    r_perp = np.interp(np.hypot(d[:, None], lags[None, :]), d, r_line, right=0.0) @ c
    tau_perp = 2.0 * np.trapezoid(r_perp, d) / var
    return max(float(tau_par), 0.5), max(float(tau_perp), 0.5)


def _class_lengths(tau: tuple[float, float]) -> np.ndarray:
    """``u`` of the angle classes: ``tau_perp (tau_par / tau_perp)^q``, q = 0 .. 1."""
    par, perp = tau
    q = np.linspace(0.0, 1.0, COVER_CLASSES)
    return perp * (max(par, perp) / perp) ** q


def _ray_z(lic: LicOptions, tau: tuple[float, float]) -> list[np.ndarray]:
    """Per angle class, z = rho / rho_std along seeded straight rays through the base level of
    uniform flow (along x), one noise voxel apart: (rays, samples) arrays, ``2 u + 4 u`` voxels
    long (u of the class, at least 12 samples).

    rho is the LIC of the template along x with linear interpolation there, ``sum_j w_j N(x +
    j h)``: one periodic convolution along x (its kernel spread over whole-voxel shifts), on a
    slab of the template wide enough in y and z for the rays; the rays read it trilinearly."""
    from scipy import ndimage

    noise, w = lic.noise, lic.weights
    h = lic.lic_step / lic.noise_scale
    n = (w.size - 1) // 2
    par, perp = tau
    u = _class_lengths(tau)
    inv = (1.0 / u**2 - 1.0 / par**2) / max(1.0 / perp**2 - 1.0 / par**2, 1e-300)
    sin = np.sqrt(np.clip(inv, 0.0, 1.0))  # the angle of each class in the ellipse model
    sin[0] = 1.0
    length = np.maximum(np.ceil(6.0 * u), 12).astype(np.int64)
    rays = int(np.clip(_COVER_READS // length.sum(), 128, _COVER_RAYS))
    nz, ny, nx = noise.data.shape
    reach = float((length * sin).max()) + 2.0
    cz, cy = (min(e, max(32, int(np.ceil(reach)) + 2)) for e in (nz, ny))
    # the kernel over whole-voxel shifts along x (linear interpolation between them)
    offsets = np.arange(-n, n + 1) * h
    k0 = np.floor(offsets).astype(np.int64)
    frac = offsets - k0
    g = np.zeros(nx)
    np.add.at(g, np.mod(k0, nx), w * (1.0 - frac))
    np.add.at(g, np.mod(k0 + 1, nx), w * frac)
    slab = np.asarray(noise.data[:cz, :cy], dtype=np.float64)
    # rho[x] = sum_k g[k] N[x + k]: a circular correlation along x
    rho = np.fft.irfft(np.fft.rfft(slab, axis=2) * np.conj(np.fft.rfft(g)), n=nx, axis=2)
    rho /= lic.rho_std
    rng = np.random.default_rng(0xC0E7)
    out = []
    for length_c, sin_c in zip(length, sin, strict=True):
        cos_c = np.sqrt(max(1.0 - sin_c * sin_c, 0.0))
        phi = rng.random(rays) * 2.0 * np.pi
        e = np.stack([np.full(rays, cos_c), sin_c * np.cos(phi), sin_c * np.sin(phi)], axis=1)
        span = np.abs(e[:, 1:]) * (length_c - 1)  # y, z extent of each ray
        lo = np.where(e[:, 1:] < 0, span, 0.0)
        room = np.array([cy, cz]) - 1.0 - span
        if cy == ny and cz == nz:  # the whole period: rays wrap
            room = np.full_like(room, float(max(ny, nz)))
        start = np.column_stack([rng.random(rays) * nx, lo + rng.random((rays, 2)) * room])
        t = np.arange(length_c, dtype=np.float64)
        p = start[:, None, :] + t[None, :, None] * e[:, None, :]  # (x, y, z)
        coords = p.reshape(-1, 3)[:, ::-1].T
        z = ndimage.map_coordinates(rho, coords, order=1, mode="grid-wrap")
        out.append(z.reshape(rays, length_c))
    return out


#: z bins of the ray samples (their centres), over the density tables' range
_Z_BINS = np.linspace(-4.0, 4.0, 1025)[:-1] + 4.0 / 1024


def _z_bins(z: np.ndarray) -> np.ndarray:
    """The z bin of each ray sample, (rays, samples) uint16: what the tables of every transfer
    function are made of (2 bytes a sample; the histograms of :func:`_histograms` take 8 kB a
    ray)."""
    bins = _Z_BINS.size
    return np.clip(((z + 4.0) / 8.0 * bins).astype(np.int64), 0, bins - 1).astype(np.uint16)


def _histograms(bin_of: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Per ray, how many of its samples fall in each z bin (``bin_of`` from :func:`_z_bins`):
    over its first third, over all of it; and the ray length. Shapes (rays, bins)."""
    rays, length = bin_of.shape
    bins = _Z_BINS.size
    idx = bin_of.astype(np.int64) + np.arange(rays)[:, None] * bins
    head = np.bincount(idx[:, : length // 3].ravel(), minlength=rays * bins)
    whole = np.bincount(idx.ravel(), minlength=rays * bins)
    return head.reshape(rays, bins).astype(np.float64), whole.reshape(rays, bins), length


def _log_mean_exp(v: np.ndarray, axis: int) -> np.ndarray:
    top = v.max(axis=axis, keepdims=True)
    mean = np.mean(np.exp(v - top), axis=axis, keepdims=True, dtype=np.float64)
    return (top + np.log(mean)).squeeze(axis)


@dataclass(frozen=True, eq=False)
class Coverage:
    """The layers of base-level noise that a coarse level does not resolve (``noise_mode=
    "adaptive"``, ``docs/math.md`` section 3, "Unresolved layers").

    A sample of footprint ratio ``s`` stands for a stretch of ray ``s`` times as long as a
    base-level sample, through features ``s`` times as large: per unit length it meets ``s``
    times fewer independent features, each ``s`` times as opaque, and its mean transmittance
    is higher than the base level's (a few dark blobs let more light through than many pale
    ones of the same mean density). The missing opacity is composited behind the sample as a
    uniform layer of log-transmittance

        fog = e (s L(a, 1) - L(a, s)) <= 0

    with ``e`` the sample's length in noise voxels over ``s`` (its exponent over ``s``: the
    base exponent where the step is ``s`` base steps, less where the step is capped), ``a``
    its importance opacity and ``L(a, k)`` the rate, per noise voxel, at which the mean of
    ``prod_i (1 - a op(z_i))^k`` falls along base-level rays (``op`` the density opacity
    table; ``k = s`` is the coarse level, which is the base level scaled by ``s`` with
    exponents ``s`` times as large). ``L`` depends on the angle between the ray and the flow;
    it is measured on seeded straight rays through the LIC of uniform flow in the template,
    in angle classes ``q`` (:meth:`angle_class`). The layer's luminance is the density
    luminance averaged with the density opacity as weight. At ``s = 1`` the layer is empty.

    Attributes
    ----------
    table : ndarray (COVER_CLASSES, COVER_COLS, COVER_ROWS) float32
        ``L`` at angle class ``q = c / (COVER_CLASSES - 1)``, ``log2 k = j COVER_LOG2_STEP``
        and ``a = i / (COVER_ROWS - 1)``, per noise voxel (<= 0).
    tau : (float, float)
        ``(tau_par, tau_perp)``: correlation lengths of rho along and across the flow, noise
        voxels (the angle classes run from across, q = 0, to along, q = 1).
    luminance : float
        The layer's luminance factor.
    key : tuple
        What the table depends on: the LIC setting and the transfer function's density tables
        (the renderer caches its texture by it).
    """

    table: np.ndarray
    tau: tuple[float, float]
    luminance: float
    key: tuple

    @staticmethod
    def phase_free(lic: LicOptions) -> LicOptions:
        """The LIC setting whose table serves ``lic``: itself, or for a ripple kernel of any
        phase (:func:`lic3d.kernels.ripple`) the same ripple at phase 0. The phase moves the
        ripple along the streak under a fixed window, which changes the rates little, so
        every frame of a flow animation (:mod:`lic3d.animation`) shares one table: no table
        to measure per frame, and no frame-to-frame flicker of the layers' opacity."""
        k = lic.kernel
        if isinstance(k, kernels.Ripple) and k.phase != 0.0:
            return dataclasses.replace(lic, kernel=kernels.Ripple(0.0, k.waves), _cache={})
        return lic

    @staticmethod
    def key_of(lic: LicOptions, transfer) -> tuple:
        """The :attr:`key` of ``Coverage.of(lic, transfer)``, without making the table: the
        LIC setting and the transfer function's density tables (a transfer function that
        differs only in its colours, importance opacity or illumination table shares it: the
        density texture's luminance and opacity columns, not the third, line lighting's
        specular weight)."""
        lic = Coverage.phase_free(lic)
        base = (lic.noise.uid, lic.kernel, lic.lic_steps, lic.lic_step / lic.noise_scale)
        return base + (np.ascontiguousarray(transfer.tables()["density"][:, :2]).tobytes(),)

    @classmethod
    def of(cls, lic: LicOptions, transfer) -> Coverage:
        lic = cls.phase_free(lic)
        key = cls.key_of(lic, transfer)
        base = key[:-1]

        def measure():
            tau = _correlation_lengths(lic)
            return tau, [_z_bins(z) for z in _ray_z(lic, tau)]

        tau, bins = _cached(base, measure)

        def make():
            from .transfer import Z_RANGE, sample_lut

            density = transfer.tables()["density"].astype(np.float64)
            lum, op = sample_lut(density, _Z_BINS / (2.0 * Z_RANGE) + 0.5)[:, :2].T
            a = np.linspace(0.0, 1.0, COVER_ROWS)
            k = 2.0 ** (COVER_LOG2_STEP * np.arange(COVER_COLS))
            # per-sample log-transmittance; an opaque sample counts as -1e4 (exp: 0)
            with np.errstate(divide="ignore"):
                log_clear = np.maximum(np.log1p(-op[:, None] * a[None, :]), -1e4)
            table = np.zeros((COVER_CLASSES, COVER_COLS, COVER_ROWS))
            lum_sum = op_sum = 0.0
            for c, bin_of in enumerate(bins):
                head, whole, length = _histograms(bin_of)
                lum_sum += whole.sum(axis=0) @ (lum * op)
                op_sum += whole.sum(axis=0) @ op
                first = length // 3  # the rate from a third of the way on: past the start
                logs = []
                for hist in (head, whole):
                    x = (hist @ log_clear).T.astype(np.float32)  # (rows, rays)
                    kx = k.astype(np.float32)[:, None, None] * x[None]  # (cols, rows, rays)
                    logs.append(_log_mean_exp(kx, 2))
                table[c] = np.minimum((logs[1] - logs[0]) / (length - first), 0.0)
            table[:, :, 0] = 0.0  # a = 0: clear
            luminance = lum_sum / op_sum if op_sum > 0 else 1.0
            return frozen_array(np.maximum(table, -1e30).astype(np.float32)), float(luminance)

        table, luminance = _cached(key, make)
        return cls(table=table, tau=tau, luminance=luminance, key=key)

    def angle_class(self, cos: np.ndarray) -> np.ndarray:
        """``q`` in [0, 1] at ``cos`` = cosine of the angle between the ray and the flow: the
        correlation length along the ray ``u = 1 / sqrt((cos / tau_par)^2 + (sin /
        tau_perp)^2)`` on the log scale from ``tau_perp`` (q = 0) to ``tau_par`` (q = 1)."""
        par, perp = self.tau
        c2 = np.minimum(np.asarray(cos, dtype=np.float64) ** 2, 1.0)
        u = 1.0 / np.sqrt(c2 / par**2 + (1.0 - c2) / perp**2)
        span = math.log2(max(par, perp) / perp)
        return np.clip(np.log2(u / perp) / span, 0.0, 1.0) if span > 0 else np.zeros_like(u)

    def rate(self, a: np.ndarray, k: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Trilinear ``L`` at importance opacities ``a``, exponents ``k`` and angle classes
        ``q`` (shape (N,)), as the shader's linearly filtered 3D texture reads it."""
        from .transfer import sample_grid

        log2_k = np.log2(np.maximum(k, 1.0)) / (COVER_LOG2_STEP * (COVER_COLS - 1))
        return sample_grid(self.table, q, log2_k, a)

    def layer(self, a, cos, s, exponent) -> np.ndarray:
        """Opacity of the unresolved layer of samples with importance opacity ``a``, ray-flow
        cosine ``cos``, footprint ratio ``s`` (>= 1) and ``exponent`` over ``s`` (``unresolved`` in
        shaders/raycast.frag). Shapes (N,)."""
        q = self.angle_class(cos)
        s = np.asarray(s, dtype=np.float64)
        fog = exponent * (s * self.rate(a, np.ones_like(s), q) - self.rate(a, s, q))
        return -np.expm1(np.minimum(fog, 0.0))


@dataclass(frozen=True, eq=False)
class LocalLic:
    """The field and the LIC in box-local units.

    Attributes
    ----------
    unit : float
        World length of one local unit (``field.length_unit``).
    origin : ndarray (3,)
        World position of the local origin (the field's first node).
    extent, spacing : ndarray (3,)
        The domain box ``[0, extent]`` and the node spacing, local units.
    lic_step, noise_scale : float
        LIC step h and noise voxel, local units.
    noise_inv_tile : ndarray (3,)
        Local length -> noise tiles along x, y, z (``1 / (noise_scale * template edges)``).
    noise_phase : ndarray (3,)
        ``origin / tile`` modulo 1: where the world-fixed noise tiling starts at the local
        origin, in tiles.
    noise_scales : (float, float)
        ``(s_N, s_g)``: the noise texture holds ``N / s_N`` and ``grad N / s_g`` (per voxel).
    gradient_decode : float
        Gradient texel -> gradient per local length (``s_g / noise_scale``).
    gradient_eps : float
        ``|G|`` (per local length; ``LIC(grad N)`` or central differences of rho) at or below
        this is zero: the sample stays unlit. ``GRADIENT_EPS`` times the noise's largest
        ``|grad N|`` per voxel, or without gradients (``lighting="central"``) its largest
        ``|N|`` per voxel, so that it scales with the noise.
    levels : NoiseLevels or None
        The octave levels of ``noise_mode="adaptive"`` (None for ``"fixed"``).
    periodic : (bool, bool, bool)
        The periodic axes x, y, z (``boundary=``): there ``extent`` is the period ``n *
        spacing`` (:func:`lic3d.boundary.domain_extent`) and positions wrap into it.
    """

    unit: float
    origin: np.ndarray
    extent: np.ndarray
    spacing: np.ndarray
    lic_step: float
    noise_scale: float
    noise_inv_tile: np.ndarray
    noise_phase: np.ndarray
    noise_scales: tuple[float, float]
    gradient_decode: float
    gradient_eps: float
    levels: NoiseLevels | None = None
    periodic: tuple[bool, bool, bool] = (False, False, False)

    @classmethod
    def of(cls, field: VectorField, lic: LicOptions) -> LocalLic:
        unit = field.length_unit
        tile = lic.noise_scale * np.array(lic.noise.size, dtype=np.float64)  # world, (x, y, z)
        s_n, s_g = lic.noise.scales(gradient=lic.gradient)
        decode = s_g * unit / lic.noise_scale
        # |G| per local length counts as zero below GRADIENT_EPS of the noise's own scale: its
        # largest |grad N| per voxel (LIC of the noise gradients), or its largest |N| per voxel
        # (central differences of rho, s_g = 1 without a gradient texture)
        eps_scale = decode if lic.gradient else s_n * unit / lic.noise_scale
        return cls(
            unit=unit,
            origin=field.origin,
            extent=domain_extent(field, lic.periodic) / unit,
            spacing=field.spacing / unit,
            lic_step=lic.lic_step / unit,
            noise_scale=lic.noise_scale / unit,
            noise_inv_tile=unit / tile,
            noise_phase=np.mod(field.origin / tile, 1.0),
            noise_scales=(s_n, s_g),
            gradient_decode=decode,
            gradient_eps=GRADIENT_EPS * eps_scale,
            levels=NoiseLevels.of(field, lic) if lic.noise_mode == "adaptive" else None,
            periodic=lic.periodic,
        )

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> local points."""
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.unit

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Local points (N, 3) -> world points."""
        return np.asarray(points, dtype=np.float64) * self.unit + self.origin


@dataclass(frozen=True, eq=False)
class RaySchedule:
    """Where the samples of a ray lie, by distance.

    Sample ``i`` of a ray sits at distance ``t_i`` along it (from its point on the focal plane)
    and stands for a length ``dt_i`` of the ray; its opacity is corrected by ``dt_i`` over the
    reference length (the noise voxel), its ``exponent``. The ray loop, brick skipping, the
    layer slabs and the passes of a split ray all go through the schedule (``ray_sample``,
    the sample count of ``make_ray`` and ``first_sample_at`` in shaders/ray.glsl).

    Fixed noise: one constant step, ``t_i = t0 + (i + u) step``, ``dt_i = step``, with the
    jitter ``u``. Adaptive noise (``rate`` or ``ratio`` given): the step is ``step * s(t)``
    with the footprint ratio ``s(t) = max(1, a (t - t_eye))``, ``a = rate (d . forward)``
    (perspective), or ``s = max(1, ratio)`` everywhere (orthographic), capped per ray at
    ``max(1, (t1 - t0) / (MIN_RAY_SAMPLES step))`` (a thin slab seen face-on keeps
    MIN_RAY_SAMPLES samples); the samples sit at equal steps of ``x(t) = integral dt / (step
    min(s, cap))``: constant up to where ``s`` reaches 1, then in geometric progression up to
    where it reaches the cap, then constant; ``dt_i = step min(s(t_i), cap)``. Every step is
    at least ``step``, so ``max_samples`` bounds both.
    """

    step: float
    exponent: float
    max_samples: int
    adaptive: bool = False
    rate: float = 0.0  # perspective: footprint ratio per local eye depth
    ratio: float = 0.0  # orthographic: the footprint ratio
    forward: np.ndarray | None = None  # the view direction (perspective rates)

    def along(self, d, t_eye, t0, t1) -> RayShape | None:
        """What the adaptive schedule needs of rays ``d`` (M, 3) with eyes at ``t_eye``
        entering the box at ``t0`` and leaving at ``t1`` (``make_ray``), or None for the
        constant schedule."""
        if not self.adaptive:
            return None
        with np.errstate(invalid="ignore", over="ignore"):
            cap = np.maximum((t1 - t0) / (MIN_RAY_SAMPLES * self.step), 1.0)
        cap = np.where(np.isfinite(cap), cap, 1.0)
        never = np.full(len(t0), np.inf)
        if self.rate == 0.0:  # orthographic: a constant ratio, folded into the step
            step = self.step * np.minimum(max(self.ratio, 1.0), cap)
            return RayShape(step, np.zeros(len(t0)), t_eye, never, never, never, cap, never, never)
        a = self.rate * (d @ self.forward)
        step = np.full(len(t0), self.step)
        tau0 = t0 - t_eye
        with np.errstate(divide="ignore", invalid="ignore"):
            kb = np.where(a * step > 1e-30, np.maximum(1.0 - a * tau0, 0.0) / (a * step), np.inf)
            t_s = np.where(kb > 0.0, t0 + kb * step, t0)
            tau_s = np.where(kb > 0.0, 1.0 / np.maximum(a, 1e-30), tau0)
            s_s = np.where(kb > 0.0, 1.0, a * tau0)
            capped = np.isfinite(kb) & (s_s < cap)
            kc = np.where(capped, kb + np.log(cap / s_s) / (a * step), kb)
            t_c = np.where(capped, t_s + tau_s * (cap / s_s - 1.0), t_s)
        return RayShape(step, a, t_eye, kb, t_s, tau_s, cap, kc, t_c)

    def t(self, t0, u, i, ray: RayShape | None = None):
        """Distance of sample ``i`` (elementwise; ``ray`` from :meth:`along`)."""
        if ray is None:
            return t0 + (i + u) * self.step
        x = i + u
        with np.errstate(over="ignore", invalid="ignore"):
            middle = ray.t_s + ray.tau_s * np.expm1((x - ray.kb) * (ray.a * ray.step))
            last = ray.t_c + (x - ray.kc) * (ray.step * ray.cap)
        return np.where(x <= ray.kb, t0 + x * ray.step, np.where(x <= ray.kc, middle, last))

    def s(self, t: np.ndarray, ray: RayShape | None) -> np.ndarray:
        """Footprint ratios at distances ``t`` (1 for the constant schedule)."""
        if ray is None:
            return np.ones(np.shape(t))
        if self.rate == 0.0:
            return np.full(np.shape(t), max(self.ratio, 1.0))
        return np.maximum(ray.a * (t - ray.t_eye), 1.0)

    def step_ratio(self, t: np.ndarray, ray: RayShape | None) -> np.ndarray:
        """Step over the base step at distances ``t``: ``min(s, cap)`` (``Sample.ratio``)."""
        s = self.s(t, ray)
        return s if ray is None else np.minimum(s, ray.cap)

    def index(self, t: np.ndarray, t0: np.ndarray, ray=None) -> np.ndarray:
        """The continuous sample index of distances ``t`` on rays entering at ``t0``, counted
        from ``t0`` (``ray_index`` of shaders/ray.glsl; ``ray`` as for :meth:`t`)."""
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            if ray is None:
                return (t - t0) / self.step
            return np.where(
                t <= ray.t_s,
                (t - t0) / ray.step,
                np.where(
                    t <= ray.t_c,
                    ray.kb + np.log1p((t - ray.t_s) / ray.tau_s) / (ray.a * ray.step),
                    ray.kc + (t - ray.t_c) / (ray.step * ray.cap),
                ),
            )

    def count(self, t0: np.ndarray, t1: np.ndarray, u: np.ndarray, ray=None) -> np.ndarray:
        """Samples of rays entering at ``t0`` and leaving at ``t1`` (0 where ``t0 > t1``)."""
        x1 = self.index(t1, t0, ray)
        with np.errstate(invalid="ignore"):
            n = np.where(t0 <= t1, np.floor(x1 - u) + 1.0, 0.0)
        return np.clip(n, 0, self.max_samples).astype(np.int64)

    @classmethod
    def of(cls, field: VectorField, opts: RenderOptions, level_scale: float = 0.0) -> RaySchedule:
        """The schedule of ``opts.ray_step`` (adaptive with ``noise_mode="adaptive"``, from the
        view's ``level_scale``); ``max_samples`` bounds the samples of any ray through the box
        (the layer slabs and the passes of a split ray are sized by it)."""
        unit = field.length_unit
        step = opts.ray_step / unit
        adaptive = opts.lic.noise_mode == "adaptive"
        perspective = opts.camera.projection == "perspective"
        extent = domain_extent(field, opts.lic.periodic)  # world; the period on periodic axes
        return cls(
            step=step,
            exponent=opts.ray_step / opts.lic.noise_scale,
            max_samples=math.ceil(_validate.norm(extent) / opts.ray_step) + 2,
            adaptive=adaptive,
            rate=level_scale if adaptive and perspective else 0.0,
            ratio=level_scale if adaptive and not perspective else 0.0,
            forward=opts.camera.forward,
        )


@dataclass(frozen=True)
class RayShape:
    """Per ray, what the adaptive schedule needs (``make_ray`` with ``ADAPTIVE_STEPS``): the
    step before the footprint ratio, ``a = ds/dt``, the eye's distance, the continuous sample
    index ``kb`` where ``s`` reaches 1, the distance ``t_s`` there (or ``t0``) and ``t_s -
    t_eye``; the step ratio's cap ``max(1, (t1 - t0) / (MIN_RAY_SAMPLES step))``, the index
    ``kc`` where ``s`` reaches it and the distance ``t_c`` there. Distances past ``t_s`` are
    ``t_s + tau_s expm1(...)``, not ``t_eye + tau_s exp(...)``: both terms of the latter are
    about the camera's distance, and float32 (the shader) would lose the difference on a far
    view."""

    step: np.ndarray
    a: np.ndarray
    t_eye: np.ndarray
    kb: np.ndarray
    t_s: np.ndarray
    tau_s: np.ndarray
    cap: np.ndarray
    kc: np.ndarray
    t_c: np.ndarray

    def take(self, idx: np.ndarray) -> RayShape:
        return RayShape(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


def _local_planes(clipping, origin: np.ndarray, unit: float) -> np.ndarray:
    """Clipping planes in box-local units, (k, 4): the unit normal and ``n . p_local``."""
    planes = clipping.planes
    if len(planes) == 0:
        return np.zeros((0, 4))
    normals = planes[:, 1]
    points = (planes[:, 0] - origin) / unit
    return np.column_stack([normals, np.sum(normals * points, axis=1)])


def _local_box(clipping, origin: np.ndarray, unit: float, extent: np.ndarray) -> np.ndarray:
    """The box rays are clipped to, local (lo, hi): the domain box, less what the clip box
    removes (empty where lo >= hi on some axis: ``interval`` then keeps nothing)."""
    if clipping.box is None:
        return np.stack([np.zeros(3), extent])
    lo = np.maximum((clipping.box[0] - origin) / unit, 0.0)
    hi = np.minimum((clipping.box[1] - origin) / unit, extent)
    return np.stack([lo, hi])


@dataclass(frozen=True, eq=False)
class LocalView:
    """The camera and the rays of a render, in box-local units (shaders/ray.glsl ``make_ray``).

    Pixel ``(x, y)`` (centres, y up) has the point ``q = focal + ndc_x half_right + ndc_y
    half_up`` on the focal plane and the direction ``d = normalize(q - eye)`` (perspective, with
    ``q - eye = eye_distance forward + ndc_x half_right + ndc_y half_up``) or ``forward``; its
    ray is ``q + t d`` for ``t >= t_eye`` (the eye), clipped to the box.

    ``level_scale`` gives ``noise_mode="adaptive"`` its footprint ratio (:class:`RaySchedule`):
    the pixel footprint over the noise voxel, per local eye depth (perspective) or everywhere
    (orthographic).
    """

    focal: np.ndarray
    half_right: np.ndarray
    half_up: np.ndarray
    forward: np.ndarray
    eye_distance: float
    perspective: bool
    extent: np.ndarray
    schedule: RaySchedule
    level_scale: float = 1.0
    #: the clipping planes, (k, 4) local ``(n, c)``: kept where ``n . x <= c``
    clip_planes: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 4)))
    #: the box rays are clipped to, local (lo, hi): the domain, or its part in the clip box
    box: np.ndarray | None = None  # None: the domain box [0, extent]
    #: the opaque slices (lic3d.slices), (k, 4) local ``(n, c)``, and per slice (surface, cap)
    slice_planes: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 4)))
    slice_info: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def of(cls, field: VectorField, opts: RenderOptions, size: tuple[int, int]) -> LocalView:
        width, height = size
        cam = opts.camera
        half_w, half_h = cam.half_extent(width / height)
        origin, unit = field.origin, field.length_unit
        # pixel footprint in the focal plane over the noise voxel, per local eye depth when the
        # footprint grows with depth (perspective)
        level_scale = 2.0 * half_h / height / opts.lic.noise_scale
        if cam.projection == "perspective":
            level_scale /= cam.distance / unit
        extent = domain_extent(field, opts.lic.periodic) / unit  # one period on periodic axes
        return cls(
            focal=(cam.focal_point - origin) / unit,
            half_right=cam.right * (half_w / unit),
            half_up=cam.up * (half_h / unit),
            forward=cam.forward,
            eye_distance=cam.distance / unit,
            perspective=cam.projection == "perspective",
            extent=extent,
            schedule=RaySchedule.of(field, opts, level_scale),
            level_scale=level_scale,
            clip_planes=_local_planes(opts.clipping, origin, unit),
            box=_local_box(opts.clipping, origin, unit, extent),
            slice_planes=slices.local_planes(opts.slices, origin, unit),
            slice_info=slices.local_info(opts.slices),
        )

    def rays(self, width: int, height: int) -> tuple[np.ndarray, ...]:
        """``(q, d, t_eye)`` of every pixel, flattened bottom row first (GL order): shapes
        (H W, 3), (H W, 3), (H W,)."""
        q, d, t_eye = pixel_rays(
            self.focal,
            self.half_right,
            self.half_up,
            self.forward,
            self.eye_distance,
            self.perspective,
            width,
            height,
        )
        return q.reshape(-1, 3), d.reshape(-1, 3), t_eye.reshape(-1)

    def interval(self, q: np.ndarray, d: np.ndarray, t_eye: np.ndarray):
        """Where rays ``q + t d`` are inside the box (less what the clipping removes) and past
        the eye: ``(t0, t1)``, empty where ``t0 > t1`` (the slab test and ``clip`` of
        ``make_ray``)."""
        lo, hi = (np.zeros(3), self.extent) if self.box is None else self.box
        safe = np.where(np.abs(d) < TINY_DIRECTION, TINY_DIRECTION, d)
        ta = (lo - q) / safe
        tb = (hi - q) / safe
        t0 = np.maximum(np.minimum(ta, tb).max(axis=-1), t_eye)
        t1 = np.maximum(ta, tb).min(axis=-1)
        if np.any(lo >= hi):  # a clip box that misses the domain keeps nothing
            t1 = np.full_like(t1, -np.inf)
        for plane in self.clip_planes:  # kept: n . (q + t d) <= c
            dn = d @ plane[:3]
            c = plane[3] - q @ plane[:3]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = c / dn
            t1 = np.where(dn > 0.0, np.minimum(t1, t), t1)
            t0 = np.where(dn < 0.0, np.maximum(t0, t), t0)
            t1 = np.where((dn == 0.0) & (c < 0.0), -np.inf, t1)
        return t0, t1
