"""NumPy/SciPy reference of the LIC probe and the ray caster, in float64.

The same definitions as the GLSL code (``shaders/lic.glsl``, ``shaders/raycast.frag``), written
for clarity, not speed: use it on small inputs to check the GPU and to measure its error.

LIC definition
--------------
For a point r (world units) with the field's local position ``x = r - origin``::

    rho(r) = sum_{j in taken} w_j N(p_j) / sum_{j in taken} w_j,     p_0 = x,

where ``w_j`` (j = -n..n) are :func:`lic3d.kernels.weights` and ``p_j`` for ``j > 0`` (``j < 0``)
are the points reached by ``|j|`` integrator steps of length ``h = lic_step`` along (against)
the unit direction ``normalize(v(p))`` of the trilinearly interpolated field. A direction stops
at the first point whose speed is at most ``MIN_SPEED * vmax`` or whose next point leaves the
domain box; the samples taken are those before the stop (p_0 always, provided x is inside the
domain; outside it rho is N(x)). The field is read as the GPU reads it (:meth:`VectorField.decoded`
for ``texture_format``, clamped at the domain edges), and the noise is the periodic trilinear
reconstruction of the template, scaled by ``noise_scale``. Interpolation is always exact
(float64), so ``interpolation=`` is accepted and has no effect here.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .field import VectorField
from .frame import Frame, composite
from .lighting import GRADIENT_EPS, shade
from .options import (
    LIC_KEYWORDS,
    MIN_SPEED,
    RENDER_KEYWORDS,
    LicOptions,
    check_keywords,
    check_points,
    jitter_offsets,
    resolve_lic,
    resolve_render,
)
from .transfer import Z_RANGE, sample_lut

__all__ = ["probe", "render", "trace"]


class _Scene:
    """The field and noise as the shader samples them, in box-local coordinates
    ``(world - origin) / field.length_unit`` (lengths below are in that unit)."""

    def __init__(self, field: VectorField, lic: LicOptions) -> None:
        self.texels = field.decoded(lic.texture_format)  # (nz, ny, nx, 4)
        self.length_unit = unit = field.length_unit
        self.spacing = field.spacing / unit
        self.extent = field.extent / unit
        self.opts = lic
        self.lic_step = lic.lic_step / unit
        self.noise_scale = lic.noise_scale / unit
        noise = lic.noise.decoded(lic.noise_format, gradient=lic.gradient)
        if lic.gradient:  # (grad N per voxel, N) -> per local length
            noise = noise * np.array([1.0 / self.noise_scale] * 3 + [1.0])
        self.noise = noise
        tile = lic.noise_scale * lic.noise.size
        self.noise_phase = np.mod(field.origin / tile, 1.0) * lic.noise.size
        self.lic_evaluations = 0
        self.lic_steps = 0

    def field_at(self, p: np.ndarray) -> np.ndarray:
        """Decoded texel (v / vmax, |v| / vmax) at local points p (M, 3) -> (M, 4)."""
        index = p / self.spacing
        return np.stack([_interpolate(self.texels[..., c], index) for c in range(4)], axis=-1)

    def noise_at(self, p: np.ndarray) -> np.ndarray:
        """N at local points (M, 3) -> (M,), or with gradients (grad N, N) -> (M, 4)."""
        coords = (p / self.noise_scale + self.noise_phase - 0.5)[:, ::-1].T
        if self.noise.ndim == 3:
            return self._wrap(self.noise, coords)
        return np.stack([self._wrap(self.noise[..., c], coords) for c in range(4)], axis=-1)

    @staticmethod
    def _wrap(volume: np.ndarray, coords: np.ndarray) -> np.ndarray:
        return ndimage.map_coordinates(volume, coords, order=1, mode="grid-wrap", prefilter=False)

    def in_domain(self, p: np.ndarray) -> np.ndarray:
        return np.all((p >= 0.0) & (p <= self.extent), axis=-1)

    @staticmethod
    def unit(v: np.ndarray) -> np.ndarray:
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        ok = speed > MIN_SPEED
        return np.where(ok, v / np.where(ok, speed, 1.0), 0.0)

    def direction(self, p: np.ndarray) -> np.ndarray:
        return self.unit(self.field_at(p)[:, :3])

    def integrate(self, p: np.ndarray, h: float, k1: np.ndarray) -> np.ndarray:
        method = self.opts.integrator
        if method == "euler":
            return p + h * k1
        k2 = self.direction(p + 0.5 * h * k1)
        if method == "midpoint":
            return p + h * k2
        k3 = self.direction(p + 0.5 * h * k2)
        k4 = self.direction(p + h * k3)
        return p + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)

    def start_direction(self, r: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        return np.where(self.in_domain(r)[:, None], self.unit(v_r), 0.0)

    def side(self, r, k0, sign, acc, wsum) -> tuple[np.ndarray, np.ndarray]:
        """One side of the streamline through r: adds to acc, wsum; returns (end, steps)."""
        n = self.opts.lic_steps
        w = self.opts.weights
        p = r.copy()
        k = k0.copy()
        steps = np.zeros(len(r), dtype=np.int64)
        alive = np.ones(len(r), dtype=bool)
        for j in range(1, n + 1):
            alive &= np.any(k != 0.0, axis=-1)
            idx = np.flatnonzero(alive)
            if idx.size == 0:
                break
            moved = self.integrate(p[idx], sign * self.lic_step, k[idx])
            inside = self.in_domain(moved)
            alive[idx[~inside]] = False
            idx, moved = idx[inside], moved[inside]
            p[idx] = moved
            acc[idx] += w[n + sign * j] * self.noise_at(moved)
            wsum[idx] += w[n + sign * j]
            steps[idx] += 1
            if j < n:
                k[idx] = self.direction(moved)
        self.lic_steps += int(steps.sum())
        return p, steps

    def lic(self, r: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """rho at local points r (M, 3), with the field vectors v_r (M, 3) there."""
        w0 = self.opts.weights[self.opts.lic_steps]
        acc = w0 * self.noise_at(r)
        wsum = np.full(len(r), w0)
        k0 = self.start_direction(r, v_r)
        self.lic_evaluations += len(r)
        self.side(r, k0, 1, acc, wsum)
        self.side(r, k0, -1, acc, wsum)
        return acc / (wsum if acc.ndim == 1 else wsum[:, None])


def _scene_points(field: VectorField, points, lic_options: dict, gradient: bool = False):
    lic = resolve_lic(field, **lic_options)
    if gradient:
        lic = lic.with_gradient()
    scene = _Scene(field, lic)
    local = (check_points(points) - field.origin) / scene.length_unit
    return scene, local, scene.field_at(local)[:, :3] if len(local) else np.zeros((0, 3))


def probe(field: VectorField, points, *, gradient: bool = False, **lic_options) -> np.ndarray:
    """rho at world ``points`` (N, 3), the float64 counterpart of :meth:`lic3d.Renderer.probe`.

    Accepts the same LIC keywords (``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``,
    ``kernel``, ``integrator``, ``texture_format``, ``noise_format``); returns shape (N,), or
    with ``gradient`` (N, 4): ``(LIC(grad N), rho)``.
    """
    check_keywords("lic3d.reference.probe", lic_options, LIC_KEYWORDS | {"gradient"})
    scene, local, v = _scene_points(field, points, lic_options, gradient)
    if not len(local):
        return np.zeros((0, 4) if gradient else 0)
    rho = scene.lic(local, v)
    if gradient:
        rho[:, :3] /= scene.length_unit  # per local length -> per world length
    return rho


def trace(field: VectorField, points, **lic_options) -> tuple[np.ndarray, np.ndarray]:
    """Forward streamline end points and step counts, as :meth:`lic3d.Renderer.trace`."""
    check_keywords("lic3d.reference.trace", lic_options, LIC_KEYWORDS)
    scene, local, v = _scene_points(field, points, lic_options)
    zeros = np.zeros(len(local))
    end, steps = scene.side(local, scene.start_direction(local, v), 1, zeros, zeros.copy())
    return end * scene.length_unit + field.origin, steps


def _interpolate(volume: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Trilinear value of a node volume (nz, ny, nx) at index coordinates (M, 3) in (x, y, z),
    clamped at the edges (as the field)."""
    return ndimage.map_coordinates(
        volume, index[:, ::-1].T, order=1, mode="nearest", prefilter=False
    )


def render(field: VectorField, *, camera=None, size=(64, 64), **options) -> Frame:
    """The ray caster of :meth:`lic3d.Renderer.render` in float64 NumPy.

    Same keywords and the same meaning (rays through pixel centres from the focal plane, the
    per-pixel jitter texture, importance check before each LIC, front-to-back compositing with
    opacity correction, early ray termination, background, ``culling``). Slow: keep images
    small (the default is 64 x 64). ``Frame.stats`` holds the exact ``ray_samples``,
    ``lic_evaluations`` and ``lic_steps`` counts. ``empty_space`` is accepted and changes no
    pixel (it only skips samples that cannot contribute), so the reference visits every sample:
    its ``ray_samples`` are those of ``empty_space="none"``.
    """
    from . import _validate

    check_keywords("lic3d.reference.render", options, RENDER_KEYWORDS | {"size"})
    width, height = _validate.size2("size", size)
    opts = resolve_render(field, camera=camera, **options)
    scene = _Scene(field, opts.lic)
    cam = opts.camera
    q, d, t_eye = cam.rays(width, height)
    q = ((q - field.origin) / scene.length_unit).reshape(-1, 3)
    d = d.reshape(-1, 3)
    t_eye = t_eye.reshape(-1) / scene.length_unit
    safe = np.where(np.abs(d) < 1e-20, 1e-20, d)
    ta = (0.0 - q) / safe
    tb = (scene.extent - q) / safe
    t0 = np.maximum(np.minimum(ta, tb).max(axis=-1), t_eye)
    t1 = np.maximum(ta, tb).min(axis=-1)
    if opts.jitter:
        jit = jitter_offsets().astype(np.float64)
        ys, xs = np.mgrid[0:height, 0:width]
        u = jit[ys % jit.shape[0], xs % jit.shape[1]].reshape(-1)
    else:
        u = np.zeros(width * height)
    step = opts.ray_step / scene.length_unit
    with np.errstate(invalid="ignore"):
        count = np.where(t0 <= t1, np.floor((t1 - t0) / step - u) + 1.0, 0.0)
    count = np.clip(count, 0, opts.max_samples(field)).astype(np.int64)
    tables = opts.transfer.tables()
    importance = opts.importance
    mag_a, mag_b = importance.value_map(opts.transfer.value_range)
    stored = importance.values.astype(np.float64) if importance.is_volume else None
    if opts.lighting == "gradient":
        eps = GRADIENT_EPS * opts.lic.noise.scales(gradient=True)[1] / scene.noise_scale
    inv_std = 1.0 / opts.lic.rho_std
    acc = np.zeros((width * height, 4))
    alive = count > 0
    ray_samples = 0
    for i in range(int(count.max(initial=0))):
        idx = np.flatnonzero(alive & (i < count))
        if idx.size == 0:
            break
        ray_samples += idx.size
        p = q[idx] + (t0[idx] + (i + u[idx]) * step)[:, None] * d[idx]
        f = scene.field_at(p)
        s = f[:, 3] if stored is None else _interpolate(stored, p / scene.spacing)
        t = np.clip(mag_a * s + mag_b, 0.0, 1.0)
        a_imp = sample_lut(tables["opacity"], t)
        lit = a_imp > 0.0 if opts.culling == "full" else np.ones(a_imp.shape, dtype=bool)
        idx, p, f, t, a_imp = idx[lit], p[lit], f[lit], t[lit], a_imp[lit]
        if idx.size == 0:
            continue
        rho = scene.lic(p, f[:, :3])
        z = (rho if rho.ndim == 1 else rho[:, 3]) * inv_std
        lum_op = sample_lut(tables["density"], z / (2.0 * Z_RANGE) + 0.5)
        a = 1.0 - (1.0 - a_imp * lum_op[:, 1]) ** opts.opacity_exponent
        c = sample_lut(tables["colors"], t) * lum_op[:, :1]
        if opts.lighting == "gradient":
            c = shade(c, rho[:, :3], -d[idx], opts.light, eps)
        front = 1.0 - acc[idx, 3:4]
        acc[idx, :3] += front * a[:, None] * c
        acc[idx, 3:4] += front * a[:, None]
        if opts.culling != "none":
            alive[idx[acc[idx, 3] >= opts.early_termination]] = False
    pixels = composite(acc.reshape(height, width, 4)[::-1], opts.background)
    stats = {
        "ray_samples": ray_samples,
        "lic_evaluations": scene.lic_evaluations,
        "lic_steps": scene.lic_steps,
        "size": (width, height),
    }
    return Frame(pixels, stats)
