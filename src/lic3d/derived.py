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

import math
from dataclasses import dataclass

import numpy as np

from . import _validate
from ._identity import frozen_array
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
#: Entries of the table of Var(rho) over the blend fraction phi in [0, 1].
PHI_TABLE = 33
#: ``dr_l`` of every level as fractions of its tile, (NOISE_LEVELS, 3): seeded, zero at level 0
#: (so that a footprint ratio of 1 reads the fixed noise).
LEVEL_SHIFTS = frozen_array(
    np.vstack([np.zeros(3), np.random.default_rng(0x1EE7).random((NOISE_LEVELS, 3))[1:]])
)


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
        Per level, ``2^-l (origin + dr_l) / tile`` modulo 1 along x, y, z: where the level's
        tiling starts at the local origin, in tiles of the level. ``dr_l`` is a fixed random
        fraction of the level's tile, zero at level 0 (so that ``s = 1`` is the fixed noise).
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
        phase = np.mod(scale * (field.origin / tile) + LEVEL_SHIFTS, 1.0)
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
        ``|LIC(grad N)|`` (per local length) at or below this is zero: the sample stays unlit.
    levels : NoiseLevels or None
        The octave levels of ``noise_mode="adaptive"`` (None for ``"fixed"``).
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

    @classmethod
    def of(cls, field: VectorField, lic: LicOptions) -> LocalLic:
        unit = field.length_unit
        tile = lic.noise_scale * np.array(lic.noise.size, dtype=np.float64)  # world, (x, y, z)
        s_n, s_g = lic.noise.scales(gradient=lic.gradient)
        decode = s_g * unit / lic.noise_scale
        return cls(
            unit=unit,
            origin=field.origin,
            extent=field.extent / unit,
            spacing=field.spacing / unit,
            lic_step=lic.lic_step / unit,
            noise_scale=lic.noise_scale / unit,
            noise_inv_tile=unit / tile,
            noise_phase=np.mod(field.origin / tile, 1.0),
            noise_scales=(s_n, s_g),
            gradient_decode=decode,
            gradient_eps=GRADIENT_EPS * decode,
            levels=NoiseLevels.of(field, lic) if lic.noise_mode == "adaptive" else None,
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
    (perspective), or ``s = max(1, ratio)`` everywhere (orthographic); the samples sit at
    equal steps of ``x(t) = integral dt / (step s)``: constant up to where ``s`` reaches 1,
    then in geometric progression; ``dt_i = step s(t_i)``. Every step is at least ``step``,
    so ``max_samples`` bounds both.
    """

    step: float
    exponent: float
    max_samples: int
    adaptive: bool = False
    rate: float = 0.0  # perspective: footprint ratio per local eye depth
    ratio: float = 0.0  # orthographic: the footprint ratio
    forward: np.ndarray | None = None  # the view direction (perspective rates)

    def along(self, d: np.ndarray, t_eye: np.ndarray, t0: np.ndarray) -> RayShape | None:
        """What the adaptive schedule needs of rays ``d`` (M, 3) with eyes at ``t_eye`` entering
        at ``t0`` (``make_ray``), or None for the constant schedule."""
        if not self.adaptive:
            return None
        if self.rate == 0.0:  # orthographic: a constant ratio, folded into the step
            step = np.full(len(t0), self.step * max(self.ratio, 1.0))
            never = np.full(len(t0), np.inf)  # s never changes: the constant part only
            return RayShape(step, np.zeros(len(t0)), t_eye, never, never, never)
        a = self.rate * (d @ self.forward)
        step = np.full(len(t0), self.step)
        tau0 = t0 - t_eye
        with np.errstate(divide="ignore", invalid="ignore"):
            kb = np.where(a * step > 1e-30, np.maximum(1.0 - a * tau0, 0.0) / (a * step), np.inf)
            t_s = np.where(kb > 0.0, t0 + kb * step, t0)
            tau_s = np.where(kb > 0.0, 1.0 / np.maximum(a, 1e-30), tau0)
        return RayShape(step, a, t_eye, kb, t_s, tau_s)

    def t(self, t0, u, i, ray: RayShape | None = None):
        """Distance of sample ``i`` (elementwise; ``ray`` from :meth:`along`)."""
        if ray is None:
            return t0 + (i + u) * self.step
        x = i + u
        with np.errstate(over="ignore", invalid="ignore"):
            far = ray.t_s + ray.tau_s * np.expm1((x - ray.kb) * (ray.a * ray.step))
        return np.where(x <= ray.kb, t0 + x * ray.step, far)

    def s(self, t: np.ndarray, ray: RayShape | None) -> np.ndarray:
        """Footprint ratios at distances ``t`` (1 for the constant schedule)."""
        if ray is None:
            return np.ones(np.shape(t))
        if self.rate == 0.0:
            return np.full(np.shape(t), max(self.ratio, 1.0))
        return np.maximum(ray.a * (t - ray.t_eye), 1.0)

    def count(self, t0: np.ndarray, t1: np.ndarray, u: np.ndarray, ray=None) -> np.ndarray:
        """Samples of rays entering at ``t0`` and leaving at ``t1`` (0 where ``t0 > t1``)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            if ray is None:
                x1 = (t1 - t0) / self.step
            else:
                x1 = np.where(
                    t1 <= ray.t_s,
                    (t1 - t0) / ray.step,
                    ray.kb + np.log1p((t1 - ray.t_s) / ray.tau_s) / (ray.a * ray.step),
                )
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
        return cls(
            step=step,
            exponent=opts.ray_step / opts.lic.noise_scale,
            max_samples=math.ceil(_validate.norm(field.extent) / opts.ray_step) + 2,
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
    t_eye``. Distances past ``t_s`` are ``t_s + tau_s expm1(...)``, not ``t_eye + tau_s
    exp(...)``: both terms of the latter are about the camera's distance, and float32 (the
    shader) would lose the difference on a far view."""

    step: np.ndarray
    a: np.ndarray
    t_eye: np.ndarray
    kb: np.ndarray
    t_s: np.ndarray
    tau_s: np.ndarray

    def take(self, idx: np.ndarray) -> RayShape:
        return RayShape(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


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
        return cls(
            focal=(cam.focal_point - origin) / unit,
            half_right=cam.right * (half_w / unit),
            half_up=cam.up * (half_h / unit),
            forward=cam.forward,
            eye_distance=cam.distance / unit,
            perspective=cam.projection == "perspective",
            extent=field.extent / unit,
            schedule=RaySchedule.of(field, opts, level_scale),
            level_scale=level_scale,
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
        """Where rays ``q + t d`` are inside the box and past the eye: ``(t0, t1)``, empty
        where ``t0 > t1`` (the slab test of ``make_ray``)."""
        safe = np.where(np.abs(d) < TINY_DIRECTION, TINY_DIRECTION, d)
        ta = (0.0 - q) / safe
        tb = (self.extent - q) / safe
        t0 = np.maximum(np.minimum(ta, tb).max(axis=-1), t_eye)
        t1 = np.maximum(ta, tb).min(axis=-1)
        return t0, t1
