"""The LIC in float64 NumPy: the field and noise as the GPU samples them, the integrators, the
probe and the trace (the counterparts of ``shaders/lic.glsl`` and :meth:`lic3d.Renderer.probe`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy import ndimage

from ..boundary import wrap
from ..derived import LocalLic
from ..field import VectorField
from ..obstacles import Solid
from ..options import (
    LIC_KEYWORDS,
    MIN_SPEED,
    LicOptions,
    check_keywords,
    check_points,
    check_s_depth,
    resolve_lic,
)
from ..sequence import pathline_frames, time_step


def interpolate(volume: np.ndarray, index: np.ndarray, periodic=None) -> np.ndarray:
    """Trilinear value of a node volume (nz, ny, nx) at index coordinates (M, 3) in (x, y, z),
    clamped at the edges (as the field); with ``periodic`` (x, y, z) bools, wrapped on those
    axes (``boundary="periodic"``: between node n - 1 and n, node 0)."""
    if periodic is not None and any(periodic):
        volume, index = periodic_nodes(volume, index, periodic)
    return ndimage.map_coordinates(
        volume, index[:, ::-1].T, order=1, mode="nearest", prefilter=False
    )


def pad_periodic(volume: np.ndarray, periodic) -> np.ndarray:
    """A node volume (nz, ny, nx, ...) with node 0 repeated past the last node on each periodic
    axis (x, y, z): clamped interpolation of the padded volume at index coordinates wrapped
    into [0, n) is the periodic interpolation (scipy's ``map_coordinates`` has one mode for
    all axes)."""
    for axis, p in enumerate(periodic):
        if p:
            along = 2 - axis
            first = np.take(volume, [0], axis=along)
            volume = np.concatenate([volume, first], axis=along)
    return volume


def wrap_index(index: np.ndarray, nodes, periodic) -> np.ndarray:
    """Index coordinates (M, 3) wrapped into [0, n) on the periodic axes (x, y, z)."""
    n = np.asarray(nodes, dtype=np.float64)
    return np.where(np.asarray(periodic, dtype=bool), index - n * np.floor(index / n), index)


def periodic_nodes(volume: np.ndarray, index: np.ndarray, periodic):
    """``(padded volume, wrapped index)`` for :func:`interpolate` with periodic axes."""
    nodes = volume.shape[2::-1]
    return pad_periodic(volume, periodic), wrap_index(index, nodes, periodic)


class Scene:
    """The field and noise as the shader samples them, in box-local coordinates (every length
    in :class:`~lic3d.derived.LocalLic` units), and the LIC over them."""

    def __init__(self, field: VectorField, lic: LicOptions, pathline=None) -> None:
        self.local = local = LocalLic.of(field, lic)
        self.texels = field.decoded(lic.texture_format)  # (nz, ny, nx, 4)
        self.spacing = local.spacing
        self.extent = local.extent
        self.opts = lic
        # the texels themselves (half floats widened exactly, which ndimage needs), one
        # contiguous volume per channel, decoded after the blend (the decoding is affine): no
        # float64 copy of a 256^3 template
        texels, _ = lic.noise.texture_data(lic.noise_format, gradient=lic.gradient)
        if texels.dtype == np.float16:
            texels = texels.astype(np.float32)
        self.noise = [texels] if texels.ndim == 3 else [texels[..., c].copy() for c in range(4)]
        offset, scale = lic.noise.decoding(lic.noise_format, gradient=lic.gradient)
        if lic.gradient:  # (grad N per voxel, N) -> per local length
            scale = scale * np.array([1.0 / local.noise_scale] * 3 + [1.0])
        self.noise_decoding = offset, scale
        self.noise_phase = local.noise_phase * np.array(lic.noise.size)  # in voxels, (x, y, z)
        self.lic_evaluations = 0
        self.lic_steps = 0
        self.last_speed = np.zeros(0)  # |v| / vmax where each point of the last lic() started
        #: the unit normal (3,) of the "surface" slice whose LIC runs (lic3d.slices), or None:
        #: the step directions are those of the field less its normal component
        self.plane_normal: np.ndarray | None = None
        self.periodic = local.periodic  # boundary="periodic" axes (x, y, z)
        # the texels padded with node 0 on the periodic axes (interpolate, periodic_nodes)
        self._padded = pad_periodic(self.texels, self.periodic) if any(self.periodic) else None
        # lines="pathline": the neighbouring steps' texels and rates (PathlineFrames)
        self.pathline = pathline
        self._neighbours = None
        if pathline is not None:
            others = (pathline.previous, pathline.next)
            texels = [f.decoded(lic.texture_format) for f in others]
            pads = [pad_periodic(t, self.periodic) if any(self.periodic) else None for t in texels]
            self._neighbours = list(zip(texels, pads, strict=True))
        self._start_inv = np.zeros(0)  # 1 / |v| where each point of the last start began
        # obstacles="flow-stops" / "show": the solid (lic3d.obstacles), else None
        solid = lic.obstacles != "none"
        self.solid = Solid(field, local.spacing, self.periodic) if solid else None

    def wrap(self, p: np.ndarray) -> np.ndarray:
        """Local points (M, 3) wrapped into the period on the periodic axes (``wrap_position``
        of shaders/field.glsl)."""
        return wrap(p, self.extent, self.periodic)

    def field_at(self, p: np.ndarray, time: np.ndarray | None = None) -> np.ndarray:
        """Decoded texel (v / vmax, |v| / vmax) at local points p (M, 3) -> (M, 4); with
        ``lines="pathline"`` and the trace's ``time`` (M,) (a fraction of the interval to the
        next step, > 0, or from the previous one, < 0), linear in time to the neighbour's
        texel (in this field's texel units) and held beyond it (``field_texel`` of
        shaders/field.glsl)."""
        out = self._texel_at(self.texels, self._padded, p)
        if time is None or self.pathline is None:
            return out
        for side, (texels, padded) in enumerate(self._neighbours):
            near = time < 0.0 if side == 0 else time > 0.0
            if near.any():
                other = self.pathline.scale[side] * self._texel_at(texels, padded, p[near])
                a = np.minimum(np.abs(time[near]), 1.0)[:, None]
                out[near] = out[near] * (1.0 - a) + other * a
        return out

    def _texel_at(self, texels: np.ndarray, padded, p: np.ndarray) -> np.ndarray:
        index = p / self.spacing
        if padded is not None:
            index = wrap_index(index, texels.shape[2::-1], self.periodic)
            texels = padded
        return np.stack([interpolate(texels[..., c], index) for c in range(4)], axis=-1)

    def inverse_speed(self, v: np.ndarray) -> np.ndarray:
        """``lines="pathline"``: 1 / |v| of texel vectors (M, 3), 0 without flow (1 for every
        vector with ``normalize=False``, whose steps already scale with the speed)."""
        if not self.opts.normalize:
            return np.ones(len(v))
        if self.plane_normal is not None:  # as unit(): the in-plane part of a surface slice
            v = v - (v @ self.plane_normal)[:, None] * self.plane_normal
        speed = np.linalg.norm(v, axis=-1)
        return np.where(speed > MIN_SPEED, 1.0 / np.where(speed > MIN_SPEED, speed, 1.0), 0.0)

    def noise_at(self, p: np.ndarray, blend: Blend | None = None) -> np.ndarray:
        """N at local points (M, 3) -> (M,), or with gradients (grad N, N) -> (M, 4); with a
        ``blend`` (of these M points) the two noise levels of ``noise_mode="adaptive"``."""
        if blend is None:
            return self._texel(p / self.local.noise_scale + self.noise_phase, 1.0)
        voxels = p / self.local.noise_scale
        a = self._texel(voxels * blend.scale[:, None] + blend.phase_a, blend.scale)
        b = self._texel(voxels * (0.5 * blend.scale[:, None]) + blend.phase_b, 0.5 * blend.scale)
        wa, wb = blend.wa, blend.wb
        if a.ndim == 2:
            wa, wb = wa[:, None], wb[:, None]
        return wa * a + np.where(wb > 0.0, wb * b, 0.0)

    def _texel(self, voxels: np.ndarray, gradient_scale) -> np.ndarray:
        """The decoded noise at voxel coordinates (M, 3) (voxel i centred at i + 1/2), its
        gradient times ``gradient_scale`` (2^-l at level l)."""
        coords = (voxels - 0.5)[:, ::-1].T
        offset, scale = self.noise_decoding
        blends = [self._wrap(channel, coords) for channel in self.noise]
        values = (np.stack(blends, axis=-1) - offset) * scale
        if len(blends) == 1:
            return values[:, 0]
        values[:, :3] *= np.reshape(gradient_scale, (-1, 1))
        return values

    def blend(self, s: np.ndarray) -> Blend:
        """The levels, weights and LIC steps of footprint ratios ``s`` (M,) (``set_levels``)."""
        levels = self.local.levels
        if any(self.periodic):  # only level 0 tiles the period (set_levels)
            s = np.minimum(s, 1.0)
        i, phi = levels.blend(s)
        size = np.array(self.opts.noise.size, dtype=np.float64)
        return Blend(
            step=self.local.lic_step * np.maximum(s, 1.0),
            phase_a=levels.phase[i] * size,
            phase_b=levels.phase[i + 1] * size,
            wa=np.cos(0.5 * np.pi * phi),
            wb=np.sin(0.5 * np.pi * phi),
            phi=phi,
            level=i,
        )

    @staticmethod
    def _wrap(volume: np.ndarray, coords: np.ndarray) -> np.ndarray:
        return ndimage.map_coordinates(
            volume, coords, output=np.float64, order=1, mode="grid-wrap", prefilter=False
        )

    def in_domain(self, p: np.ndarray) -> np.ndarray:
        """Inside the box, a periodic axis having no faces."""
        return np.all((p >= 0.0) & (p <= self.extent) | np.array(self.periodic), axis=-1)

    def in_flow(self, p: np.ndarray) -> np.ndarray:
        """Inside the domain and, with obstacles, outside the solid (``in_flow`` of
        shaders/obstacles.glsl)."""
        inside = self.in_domain(p)
        if self.solid is not None and len(p):
            inside &= ~self.solid.solid(self.wrap(p))
        return inside

    def unit(self, v: np.ndarray) -> np.ndarray:
        """The step direction of texel vectors v (M, 3): ``v / |v|``, or with
        ``normalize=False`` v itself; zero where ``|v| <= MIN_SPEED``."""
        if self.plane_normal is not None:  # a "surface" slice: v - (v . n) n
            n = self.plane_normal
            v = v - (v @ n)[:, None] * n
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        ok = speed > MIN_SPEED
        if not self.opts.normalize:
            return np.where(ok, v, 0.0)
        return np.where(ok, v / np.where(ok, speed, 1.0), 0.0)

    def direction(self, p: np.ndarray, ref: np.ndarray, time: _Time | None = None) -> np.ndarray:
        """The step direction at p (M, 3); with ``orientation="line"`` the one that agrees with
        the non-zero directions ``ref`` (M, 3); with a pathline's ``time`` (of these points)
        at its time, keeping the inverse speed there in it."""
        if self.opts.orientation == "line":
            return self.unit(self.field_line(p, ref))
        v = self.field_at(p, None if time is None else time.f)[:, :3]
        if time is not None:
            time.inv = self.inverse_speed(v)
        return self.unit(v)

    def field_line(self, p: np.ndarray, ref: np.ndarray | None) -> np.ndarray:
        """``orientation="line"``: the texel vector at p (M, 3) blended from its 8 nodes
        (clamped at the edges) after turning each node with ``node . ref < 0`` around; with
        ``ref`` None, ref is the node of largest weight times length (the first of equals, in
        the order dx + 2 dy + 4 dz). As ``field_line`` of shaders/field.glsl."""
        index = p / self.spacing
        base = np.floor(index)
        f = index - base
        top = np.array(self.texels.shape[2::-1]) - 1  # (nx, ny, nz) - 1
        lo = np.clip(base.astype(np.int64), 0, top)
        hi = np.clip(base.astype(np.int64) + 1, 0, top)
        if any(self.periodic):  # wrapped on the periodic axes
            mask = np.array(self.periodic)
            lo = np.where(mask, np.mod(base.astype(np.int64), top + 1), lo)
            hi = np.where(mask, np.mod(base.astype(np.int64) + 1, top + 1), hi)
        corners, weights = [], []
        for k in range(8):
            d = np.array([k & 1, (k >> 1) & 1, k >> 2], dtype=bool)
            i = np.where(d, hi, lo)
            corners.append(self.texels[i[:, 2], i[:, 1], i[:, 0], :3])
            weights.append(np.prod(np.where(d, f, 1.0 - f), axis=1))
        c = np.stack(corners, axis=1).astype(np.float64)  # (M, 8, 3)
        w = np.stack(weights, axis=1)  # (M, 8)
        if ref is None:
            best = np.argmax(w * np.linalg.norm(c, axis=2), axis=1)
            ref = c[np.arange(len(p)), best]
        turn = np.where(np.einsum("mkc,mc->mk", c, ref) < 0.0, -1.0, 1.0)
        return np.einsum("mk,mkc->mc", w * turn, c)

    def integrate(self, p: np.ndarray, h: float, k1: np.ndarray, time: _Time | None = None):
        """One step from p (M, 3) with known non-zero directions k1: ``(next, ok)``, ok False
        where a stage has no flow (the step is not taken: the trace ends). With a pathline's
        ``time`` (of these points) the stages advance in time too, and ``time.f`` ends at the
        step's end (``integrate`` of shaders/lic.glsl)."""
        if time is not None:
            return self._integrate_in_time(p, h, k1, time)
        method = self.opts.integrator
        if method == "euler":
            return p + h * k1, np.ones(len(p), dtype=bool)
        k2 = self.direction(p + 0.5 * h * k1, k1)
        if method == "midpoint":
            return p + h * k2, np.any(k2 != 0.0, axis=-1)
        k3 = self.direction(p + 0.5 * h * k2, k1)
        k4 = self.direction(p + h * k3, k1)
        ok = np.all([np.any(k != 0.0, axis=-1) for k in (k2, k3, k4)], axis=0)
        return p + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4), ok

    def _integrate_in_time(self, p, h, k1, time: _Time):
        f0, c = time.f.copy(), time.c
        r1 = time.inv / c
        ht = np.reshape(h, -1) if np.ndim(h) else h  # the time's step: (M,) or a number

        def stage(q, f):
            t = _Time(f, np.zeros(len(q)), c)
            k = self.direction(q, k1, t)
            return k, t.inv / c

        method = self.opts.integrator
        if method == "euler":
            time.f = f0 + ht * r1
            return p + h * k1, np.ones(len(p), dtype=bool)
        k2, r2 = stage(p + 0.5 * h * k1, f0 + 0.5 * ht * r1)
        if method == "midpoint":
            time.f = f0 + ht * r2
            return p + h * k2, np.any(k2 != 0.0, axis=-1)
        k3, r3 = stage(p + 0.5 * h * k2, f0 + 0.5 * ht * r2)
        k4, r4 = stage(p + h * k3, f0 + ht * r3)
        time.f = f0 + (ht / 6.0) * (r1 + 2.0 * (r2 + r3) + r4)
        ok = np.all([np.any(k != 0.0, axis=-1) for k in (k2, k3, k4)], axis=0)
        return p + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4), ok

    def start_direction(self, r: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """The step direction at r (zero outside the domain); with ``orientation="line"`` from
        the nodes turned to agree with the largest (v_r unused)."""
        if self.opts.orientation == "line":
            v_r = self.field_line(r, None) if len(r) else v_r
        self._start_inv = self.inverse_speed(v_r) if self.pathline is not None else None
        return np.where(self.in_flow(r)[:, None], self.unit(v_r), 0.0)

    def side(self, r, k0, sign, acc, wsum, blend=None) -> tuple[np.ndarray, np.ndarray]:
        """One side of the streamline through r: adds to acc, wsum; returns (end, steps). With
        a ``blend`` of the points (adaptive noise), its levels and steps."""
        n = self.opts.lic_steps
        w = self.opts.weights
        p = self.wrap(r.copy())
        k = k0.copy()
        steps = np.zeros(len(r), dtype=np.int64)
        alive = np.ones(len(r), dtype=bool)
        path = None  # lines="pathline": each point's time and inverse speed on this side
        if self.pathline is not None:
            c = self.pathline.speed[1 if sign > 0 else 0]
            path = _Time(np.zeros(len(r)), self._start_inv.copy(), c)
        for j in range(1, n + 1):
            alive &= np.any(k != 0.0, axis=-1)
            idx = np.flatnonzero(alive)
            if idx.size == 0:
                break
            h = self.local.lic_step if blend is None else blend.step[idx, None]
            here_t = None if path is None else path.take(idx)
            moved, ok = self.integrate(p[idx], sign * h, k[idx], here_t)
            inside = ok & self.in_flow(moved)
            alive[idx[~inside]] = False
            idx, moved = idx[inside], self.wrap(moved[inside])
            p[idx] = moved
            here = None if blend is None else blend.take(idx)
            acc[idx] += w[n + sign * j] * self.noise_at(moved, here)
            wsum[idx] += abs(w[n + sign * j]) if self.opts.signed else w[n + sign * j]
            steps[idx] += 1
            if here_t is not None:  # the step's end time, then the speed there
                path.f[idx] = here_t.f[inside]
                here_t = _Time(path.f[idx], path.inv[idx], path.c)
            if j < n:
                k[idx] = self.direction(moved, k[idx], here_t)
                if here_t is not None:
                    path.inv[idx] = here_t.inv
        self.lic_steps += int(steps.sum())
        return p, steps

    def lic(self, r: np.ndarray, v_r: np.ndarray, blend: Blend | None = None) -> np.ndarray:
        """rho at local points r (M, 3), with the field vectors v_r (M, 3) there; with a
        ``blend`` (:meth:`blend`, adaptive noise) at its levels and steps."""
        r = self.wrap(r)
        w0 = self.opts.weights[self.opts.lic_steps]
        acc = w0 * self.noise_at(r, blend)
        wsum = np.full(len(r), abs(w0) if self.opts.signed else w0)
        k0 = self.start_direction(r, v_r)
        self.last_speed = np.linalg.norm(k0, axis=-1)
        self.lic_evaluations += len(r)
        self.side(r, k0, 1, acc, wsum, blend)
        self.side(r, k0, -1, acc, wsum, blend)
        if self.opts.signed:  # sum |w| / sum_taken |w|: never a sum that cancels
            ok = wsum > 0.0
            wsum = np.where(ok, wsum / self.opts.kernel_abs_sum, np.inf)
        return acc / (wsum if acc.ndim == 1 else wsum[:, None])

    def speed_rho_std(self, blend: Blend | None = None) -> np.ndarray:
        """``normalize=False``: the predicted std of the last :meth:`lic`'s rho at each point's
        speed (and blend fraction), as ``speed_rho_std`` of shaders/lic.glsl."""
        return self.opts.speed_rho_std(self.last_speed, None if blend is None else blend.phi)


@dataclass
class _Time:
    """A pathline trace's state per point: its time ``f`` (a fraction of the side's
    interval), the inverse texel speed ``inv`` of its last direction, the side's ``c``."""

    f: np.ndarray
    inv: np.ndarray
    c: float

    def take(self, idx: np.ndarray) -> _Time:
        return _Time(self.f[idx].copy(), self.inv[idx].copy(), self.c)


@dataclass(frozen=True)
class Blend:
    """Per point of a batch: the LIC step, the level phases in voxels, the weights of levels i
    and i + 1, the blend fraction and the level i (adaptive noise)."""

    step: np.ndarray
    phase_a: np.ndarray
    phase_b: np.ndarray
    wa: np.ndarray
    wb: np.ndarray
    phi: np.ndarray
    level: np.ndarray

    @property
    def scale(self) -> np.ndarray:
        """2^-i: local coordinates of level i are the base level's times this."""
        return 2.0 ** -self.level.astype(np.float64)

    def take(self, idx: np.ndarray) -> Blend:
        return Blend(*(getattr(self, f.name)[idx] for f in fields(self)))


def _scene_points(
    field: VectorField, points, lic_options: dict, gradient: bool = False, frame=None
):
    field, sequence, k = time_step(field, frame)
    lic = resolve_lic(field, **lic_options)
    if gradient:
        lic = lic.with_gradient()
    scene = Scene(field, lic, pathline_frames(field, sequence, k, lic))
    local = scene.local.to_local(check_points(points, field))
    return scene, local, scene.field_at(local)[:, :3] if len(local) else np.zeros((0, 3))


def probe(
    field: VectorField,
    points,
    *,
    gradient: bool = False,
    s_depth=None,
    frame: int | None = None,
    **lic_options,
) -> np.ndarray:
    """rho at world ``points`` (N, 3), the float64 counterpart of :meth:`lic3d.Renderer.probe`.

    Accepts the same LIC keywords (``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``,
    ``kernel``, ``integrator``, ``texture_format``, ``noise_format``, ``noise_mode``,
    ``normalize``, ``orientation``, ``boundary``, ``lines``, ``obstacles``), ``s_depth`` and
    ``frame`` (the step of a FieldSequence); returns shape (N,), or with ``gradient`` (N, 4):
    ``(LIC(grad N), rho)``.
    """
    check_keywords("lic3d.reference.probe", lic_options, LIC_KEYWORDS | {"gradient"})
    scene, local, v = _scene_points(field, points, lic_options, gradient, frame)
    s = check_s_depth(s_depth, len(local), scene.opts.noise_mode)
    if not len(local):
        return np.zeros((0, 4) if gradient else 0)
    if s is None and scene.local.levels is not None:
        s = np.ones(len(local))
    rho = scene.lic(local, v, None if s is None else scene.blend(s))
    if gradient:
        rho[:, :3] /= scene.local.unit  # per local length -> per world length
    return rho


def trace(
    field: VectorField, points, *, frame: int | None = None, **lic_options
) -> tuple[np.ndarray, np.ndarray]:
    """Forward streamline (or pathline) end points and step counts, as
    :meth:`lic3d.Renderer.trace`."""
    check_keywords("lic3d.reference.trace", lic_options, LIC_KEYWORDS)
    scene, local, v = _scene_points(field, points, lic_options, frame=frame)
    zeros = np.zeros(len(local))
    blend = scene.blend(np.ones(len(local))) if scene.local.levels is not None else None
    end, steps = scene.side(local, scene.start_direction(local, v), 1, zeros, zeros.copy(), blend)
    return scene.local.to_world(end), steps
