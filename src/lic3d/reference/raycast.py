"""The ray caster in float64 NumPy: the counterpart of ``shaders/raycast.frag``."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .. import _validate, slices
from ..derived import Coverage, LocalView
from ..field import VectorField
from ..frame import Frame
from ..lighting import (
    CENTRAL_DELTA,
    GRADIENT_LIGHTINGS,
    LINE_LIGHTINGS,
    shade,
    shade_line,
)
from ..obstacles import shade_body
from ..options import (
    LEVEL_COLORS,
    LIC_KEYWORDS,
    RENDER_KEYWORDS,
    check_keywords,
    jitter_offsets,
    resolve_render,
)
from ..sequence import pathline_frames, time_step
from ..slabs import SlabStack
from ..transfer import Z_RANGE, sample_lut
from .lic import Scene, interpolate


@dataclass(frozen=True)
class _Lighting:
    """``SHADE`` of raycast.frag for a batch of samples: the chosen model with the samples'
    gradients (gradient models), field vectors and specular weights (line models)."""

    opts: object
    scene: Scene
    grad: np.ndarray | None
    flow: np.ndarray
    view: np.ndarray
    weight: np.ndarray

    def shade(self, color: np.ndarray, where=slice(None)) -> np.ndarray:
        model, light = self.opts.lighting, self.opts.light
        if model in GRADIENT_LIGHTINGS:
            eps = self.scene.local.gradient_eps
            return shade(color, self.grad[where], self.view[where], light, eps)
        if model in LINE_LIGHTINGS:
            flow, view, weight = self.flow[where], self.view[where], self.weight[where]
            return shade_line(color, flow, view, light, model, weight)
        return color


def _central_gradient(scene: Scene, p: np.ndarray, s: np.ndarray, blend) -> np.ndarray:
    """``central_gradient`` of raycast.frag: grad rho by central differences with a step of
    CENTRAL_DELTA noise voxels of each sample's level (the sample's blend for all six)."""
    d = CENTRAL_DELTA * scene.local.noise_scale * s
    grad = np.zeros((len(p), 3))
    for k in range(3):
        step = np.zeros((len(p), 3))
        step[:, k] = d
        ahead, behind = p + step, p - step
        rho_a = scene.lic(ahead, scene.field_at(ahead)[:, :3], blend)
        rho_b = scene.lic(behind, scene.field_at(behind)[:, :3], blend)
        grad[:, k] = (rho_a - rho_b) / (2.0 * d)
    return grad


def _color_t(color, color_map, f, p, scene: Scene, stored) -> np.ndarray:
    """``t_c`` of raycast.frag's ``COLOR_SCALAR``: the colour scalar's stored value at the
    samples (field texels ``f``, local points ``p``) mapped by ``color_map`` = (a, b)."""
    if color.source == "speed":
        s = f[:, 3]
    elif color.source == "component":
        s = f[:, color.component]
    else:  # a volume (the importance's own, or one of its own: the same values either way)
        s = interpolate(stored, p / scene.spacing, scene.periodic)
    a, b = color_map
    return np.clip(a * s + b, 0.0, 1.0)


def _color_at(base: np.ndarray, lum, opts) -> np.ndarray:
    """``color_at`` of raycast.frag: colormap colour times the LIC luminance, or with
    ``color_mode="blend"`` mixed with it, ``(1 - w) c + w lum``."""
    if opts.color_mode == "blend":
        w = opts.color_weight
        return (1.0 - w) * base + w * lum
    return base * lum


def _body(scene: Scene, opts, q, d, idx, t_i, p, previous, acc) -> np.ndarray:
    """``OBSTACLES_SHOW`` of raycast.frag for a sample of the rays ``idx`` (at distances
    ``t_i``, points ``p``): where the sample is solid, the body's surface between the previous
    sample (``previous(where)``: its distance on the rays ``idx[where]``; the ray's entry for
    the first) and this one (:meth:`lic3d.obstacles.Solid.hit`), shaded there, composited into
    ``acc`` as opaque. Returns which rays ended (bool, like idx)."""
    body = scene.solid.solid(p)
    if not body.any():
        return body
    rays = idx[body]
    t_out = previous(body)
    t_in = t_i[body]
    t_hit = scene.solid.hit(q[rays], d[rays], np.minimum(t_out, t_in), t_in)
    hit = q[rays] + t_hit[:, None] * d[rays]
    color = shade_body(opts.obstacle_color, scene.solid.normal(hit), -d[rays])
    add = np.concatenate([color, np.ones((len(rays), 1))], axis=1)
    acc[rays] += (1.0 - acc[rays, 3:4]) * add
    return body


def _lic_z(scene: Scene, opts, p, f, s) -> tuple[np.ndarray, np.ndarray, object]:
    """``lic_z`` of raycast.frag: ``(z, rho, blend)`` of the LIC at points p (field texels f)
    at footprint ratios ``s`` (M,) (adaptive noise: its levels; ``normalize=False``: the std at
    each point's speed)."""
    blend = None
    if scene.local.levels is None:
        rho = scene.lic(p, f[:, :3])
        z = (rho if rho.ndim == 1 else rho[:, 3]) / opts.lic.rho_std
    else:
        blend = scene.blend(s)
        rho = scene.lic(p, f[:, :3], blend)
        z = (rho if rho.ndim == 1 else rho[:, 3]) / scene.local.levels.rho_std(blend.phi)
    if not opts.lic.normalize:  # the std at each point's speed (Scene.speed_rho_std)
        z = (rho if rho.ndim == 1 else rho[:, 3]) / scene.speed_rho_std(blend)
    return z, rho, blend


def _base_color(opts, tables, color_map, f, p, t, scene: Scene, color_stored) -> np.ndarray:
    """``base_color`` of raycast.frag: the colormap at the importance's ``t``, or at the
    colour scalar's ``t_c``."""
    if color_map is None:
        return sample_lut(tables["colors"], t)
    return sample_lut(tables["colors"], _color_t(opts.color, color_map, f, p, scene, color_stored))


def _slice_colors(scene, opts, view, tables, q, d, t_hit, k, shape, stored, color_stored):
    """``slice_color`` of raycast.frag: the opaque colour (M, 3) of the slices ``k`` (M,) that
    rays ``q + t d`` meet at ``t_hit`` (local)."""
    out = np.zeros((len(k), 3))
    importance, color = opts.importance, opts.color
    mag_a, mag_b = importance.value_map(opts.transfer.value_range)
    color_map = None if color.source == "importance" else color.value_map()
    for j in np.unique(k):
        at = np.flatnonzero(k == j)
        p = q[at] + t_hit[at, None] * d[at]
        f = scene.field_at(p)
        s = f[:, 3] if stored is None else interpolate(stored, p / scene.spacing)
        t = np.clip(mag_a * s + mag_b, 0.0, 1.0)
        surface = view.slice_info[j, 0] > 0.0
        scene.plane_normal = view.slice_planes[j, :3] if surface else None
        # the footprint ratio at the hit (only adaptive noise reads it)
        ratio = np.ones(len(at)) if shape is None else view.schedule.s(t_hit[at], shape.take(at))
        try:
            z, _, _ = _lic_z(scene, opts, p, f, ratio)
        finally:
            scene.plane_normal = None
        lum = sample_lut(tables["density"], z / (2.0 * Z_RANGE) + 0.5)[:, :1]
        base = _base_color(opts, tables, color_map, f, p, t, scene, color_stored)
        out[at] = _color_at(base, lum, opts)
    return out


@dataclass(frozen=True, eq=False)
class _Volume:
    """What every volume sample of a render shares, and the work of one sample (the body of
    raycast.frag's loop): the ray caster and the slicing renderer differ only in where their
    samples lie (:func:`_ray_march`, :func:`_slab_march`)."""

    scene: Scene
    opts: object
    q: np.ndarray  # (M, 3) the pixels' rays q + t d
    d: np.ndarray
    tables: dict
    value_map: tuple[float, float]  # the importance's (a, b)
    stored: np.ndarray | None  # the importance volume's values, or None (the speed)
    color_map: tuple[float, float] | None  # the colour scalar's (a, b), None: the importance
    color_stored: np.ndarray | None  # the colour volume's values
    coverage: Coverage | None  # adaptive noise: the unresolved layers

    def sample(self, idx, t_i, s_i, e_i, previous, acc) -> np.ndarray:
        """Sample the rays ``idx`` (M,) at distances ``t_i`` with footprint ratios ``s_i`` and
        opacity exponents ``e_i`` (M,) (``previous(where)``: the previous sample's distances on
        ``idx[where]``, for the body's bracket) and composite front to back into ``acc``: the
        body (``obstacles="show"``), the importance (culled where 0 with ``culling="full"``),
        the LIC, colour, lighting, the unresolved layers, early termination. Returns the rays
        that ended (int indices: on the body, or at ``early_termination``)."""
        scene, opts, q, d, tables = self.scene, self.opts, self.q, self.d, self.tables
        mag_a, mag_b = self.value_map
        ended = [np.zeros(0, np.int64)]
        p = q[idx] + t_i[:, None] * d[idx]
        if opts.obstacles_show:  # OBSTACLES_SHOW: a sample in the solid ends on the body
            body = _body(scene, opts, q, d, idx, t_i, p, previous, acc)
            ended.append(idx[body])
            keep = ~body
            idx, p, t_i, s_i, e_i = idx[keep], p[keep], t_i[keep], s_i[keep], e_i[keep]
            if idx.size == 0:
                return np.concatenate(ended)
        f = scene.field_at(p)
        if self.stored is None:
            s = f[:, 3]
        else:
            s = interpolate(self.stored, p / scene.spacing, scene.periodic)
        t = np.clip(mag_a * s + mag_b, 0.0, 1.0)
        a_imp = sample_lut(tables["opacity"], t)
        if opts.cull_importance:  # transparent samples cost no LIC (and add nothing)
            lit = a_imp > 0.0
            idx, p, f, t, a_imp = idx[lit], p[lit], f[lit], t[lit], a_imp[lit]
            s_i, e_i = s_i[lit], e_i[lit]
        if idx.size == 0:
            return np.concatenate(ended)
        z, rho, blend = _lic_z(scene, opts, p, f, s_i)  # at each sample's footprint ratio
        lum_op = sample_lut(tables["density"], z / (2.0 * Z_RANGE) + 0.5)
        a = 1.0 - (1.0 - a_imp * lum_op[:, 1]) ** e_i
        if opts.debug == "levels":  # the colour of the sample's level, as DEBUG_LEVELS
            palette = np.array(LEVEL_COLORS)
            level, phi = blend.level, blend.phi[:, None]
            base = (1.0 - phi) * palette[level % len(palette)] + phi * palette[
                (level + 1) % len(palette)
            ]
        else:
            base = _base_color(opts, tables, self.color_map, f, p, t, scene, self.color_stored)
        to_eye = -d[idx]
        grad = None
        if opts.lighting == "gradient":
            grad = rho[:, :3]
        elif opts.lighting == "central":
            grad = _central_gradient(scene, p, s_i, blend)
        coverage = self.coverage
        # the line's tangent and the layers' flow: with orientation="line" the nodes aligned
        # before the blend (the plain blend of opposite nodes cancels between them)
        line = opts.lic.orientation == "line" and (
            opts.lighting in LINE_LIGHTINGS or coverage is not None
        )
        flow = scene.field_line(p, None) if line else f[:, :3]
        light = _Lighting(opts, scene, grad, flow, to_eye, lum_op[:, 2])
        c = light.shade(_color_at(base, lum_op[:, :1], opts))
        add = np.concatenate([a[:, None] * c, a[:, None]], axis=1)
        if coverage is not None:  # the layers a coarse level leaves unresolved (UNRESOLVED_LAYERS)
            far = s_i > 1.0
            flow = light.flow[far]
            norm = np.linalg.norm(flow, axis=1)
            cos = np.where(norm > 0, (flow * d[idx[far]]).sum(axis=1) / np.maximum(norm, 1e-300), 0)
            fog_c = light.shade(_color_at(base[far], coverage.luminance, opts), far)  # as it
            e = e_i[far] / s_i[far]  # the sample's length over s
            w = (1.0 - a[far]) * coverage.layer(a_imp[far], cos, s_i[far], e)
            add[far, :3] += w[:, None] * fog_c
            add[far, 3] += w
        acc[idx] += (1.0 - acc[idx, 3:4]) * add
        if opts.cull_ert:
            ended.append(idx[acc[idx, 3] >= opts.early_termination])
        return np.concatenate(ended)


def slice(field: VectorField, **options) -> Frame:
    """The standalone slice of :meth:`lic3d.Renderer.slice` in float64 NumPy: the same
    keywords, the same camera, plane and colour (no volume samples; one LIC per covered
    pixel, ``Frame.stats["lic_evaluations"]``). Slow: keep images small."""
    accepted = slices.SLICE_KEYWORDS | LIC_KEYWORDS | set(slices.PLACE_KEYWORDS)
    check_keywords("lic3d.reference.slice", options, accepted)
    place = {k: options.pop(k) for k in slices.PLACE_KEYWORDS if k in options}
    view = slices.slice_view(field, **place)
    opts = slices.slice_options(field, view, options)
    return _render(field, opts, *view.size)


def render(
    field: VectorField, *, camera=None, size=(64, 64), frame: int | None = None, **options
) -> Frame:
    """The ray caster of :meth:`lic3d.Renderer.render` in float64 NumPy.

    Same keywords and the same meaning (rays through pixel centres from the focal plane, the
    per-pixel jitter texture, importance check before each LIC, front-to-back compositing with
    opacity correction, early ray termination, background, ``culling``). Slow: keep images
    small (the default is 64 x 64). ``Frame.stats`` holds the exact ``ray_samples``,
    ``lic_evaluations`` and ``lic_steps`` counts. ``empty_space`` is accepted and changes no
    pixel (it only skips samples that cannot contribute), so the reference visits every sample:
    its ``ray_samples`` are those of ``empty_space="none"``. A FieldSequence draws its step
    ``frame`` (with ``lines="pathline"``, its pathline LIC). ``method="slicing"`` draws the
    slicing renderer's samples instead (:class:`lic3d.slabs.SlabStack`, ``docs/math.md``
    section 14: slab by slab, at the same depths for every pixel), with the same work per
    sample; ``target_format`` changes nothing here (float64).
    """
    check_keywords("lic3d.reference.render", options, RENDER_KEYWORDS | {"size"})
    width, height = _validate.size2("size", size)
    field, sequence, k = time_step(field, frame)
    opts = resolve_render(field, camera=camera, **options)
    return _render(field, opts, width, height, pathline_frames(field, sequence, k, opts.lic))


def _render(field: VectorField, opts, width: int, height: int, pathline=None) -> Frame:
    """:func:`render` of resolved options (``pathline``: the neighbouring time steps):
    ``opts.method`` picks the ray caster's samples or the slicing renderer's (same work per
    sample, :class:`_Volume`)."""
    scene = Scene(field, opts.lic, pathline)
    view = LocalView.of(field, opts, (width, height))
    schedule = view.schedule
    q, d, t_eye = view.rays(width, height)
    t0, t1 = view.interval(q, d, t_eye)
    if opts.jitter:
        jit = jitter_offsets().astype(np.float64)
        ys, xs = np.mgrid[0:height, 0:width]
        u = jit[ys % jit.shape[0], xs % jit.shape[1]].reshape(-1)
    else:
        u = np.zeros(width * height)
    shape = schedule.along(d, t_eye, t0, t1)  # None for fixed noise: the constant step
    t_hit, hit_k = None, None
    if len(view.slice_planes):  # the samples before the nearest slice only (lic3d.slices)
        t_hit, hit_k = slices.hits(view.slice_planes, view.slice_info, q, d, t0, t1)
    tables = opts.transfer.tables()
    importance = opts.importance
    stored = importance.values.astype(np.float64) if importance.is_volume else None
    color = opts.color
    color_stored = color.volume.values.astype(np.float64) if color.source == "volume" else None
    volume = _Volume(
        scene=scene,
        opts=opts,
        q=q,
        d=d,
        tables=tables,
        value_map=importance.value_map(opts.transfer.value_range),
        stored=stored,
        color_map=None if color.source == "importance" else color.value_map(),
        color_stored=color_stored,
        coverage=None if scene.local.levels is None else Coverage.of(opts.lic, opts.transfer),
    )
    acc = np.zeros((width * height, 4))
    march = _slab_march if opts.method == "slicing" else _ray_march
    ended, ray_samples = march(volume, view, t0, t1, u, shape, t_hit, hit_k, acc)
    if hit_k is not None:  # behind the samples in front, where the ray was not terminated
        hit = np.flatnonzero((hit_k >= 0) & ~ended)
        ray = None if shape is None else shape.take(hit)
        at = (q[hit], d[hit], t_hit[hit], hit_k[hit], ray)
        c = _slice_colors(scene, opts, view, tables, *at, stored, color_stored)
        acc[hit] += (1.0 - acc[hit, 3:4]) * np.concatenate([c, np.ones((len(hit), 1))], axis=1)
    stats = {
        "ray_samples": ray_samples,
        "lic_evaluations": scene.lic_evaluations,
        "lic_steps": scene.lic_steps,
        "size": (width, height),
    }
    return Frame.from_premultiplied(
        acc.reshape(height, width, 4)[::-1], opts.background, stats, contrast=opts.contrast
    )


def _ray_march(volume, view, t0, t1, u, shape, t_hit, hit_k, acc) -> tuple[np.ndarray, int]:
    """The ray caster's samples (raycast.frag's loop): sample ``i`` of every ray still alive,
    at ``t_i = schedule.t(t0, u, i)``, up to its count (before the nearest opaque slice).
    Composites into ``acc``; returns which rays were terminated (bool) and ``ray_samples``."""
    schedule = view.schedule
    count = schedule.count(t0, t1, u, shape)
    if hit_k is not None:
        before = slices.samples_before(schedule, t0, u, t_hit, shape)
        count = np.where(hit_k >= 0, np.minimum(count, before), count)
        if volume.opts.slices.only:
            count = np.zeros_like(count)
    alive = count > 0
    ray_samples = 0
    for i in range(int(count.max(initial=0))):
        idx = np.flatnonzero(alive & (i < count))
        if idx.size == 0:
            break
        ray_samples += idx.size
        ray = None if shape is None else shape.take(idx)
        t_i = schedule.t(t0[idx], u[idx], i, ray)
        s_i = schedule.s(t_i, ray)
        e_i = schedule.exponent * schedule.step_ratio(t_i, ray)
        previous = functools.partial(_ray_previous, schedule, t0, u, i, idx, ray)
        alive[volume.sample(idx, t_i, s_i, e_i, previous, acc)] = False
    return (count > 0) & ~alive, ray_samples


def _ray_previous(schedule, t0, u, i: int, idx, ray, where) -> np.ndarray:
    """The distance of the sample before sample ``i`` of the rays ``idx[where]`` (their entry
    ``t0`` for the first): where a body's bracket starts."""
    rays = idx[where]
    if i == 0:
        return t0[rays]
    return schedule.t(t0[rays], u[rays], i - 1, None if ray is None else ray.take(where))


def _slab_march(volume, view, t0, t1, u, shape, t_hit, hit_k, acc) -> tuple[np.ndarray, int]:
    """The slicing renderer's samples (``method="slicing"``, :class:`lic3d.slabs.SlabStack`):
    slab by slab front to back, sample ``k`` of every pixel not yet terminated where it is
    valid (``t0 <= t_k <= t1``, before the nearest opaque slice), with its opacity exponent over
    ``cos``. Composites into ``acc``; returns which pixels were terminated and ``ray_samples``."""
    stack = SlabStack.of(view)
    q, d = volume.q, volume.d
    cos = stack.cosines(d)
    stop = np.full(len(t0), np.inf) if hit_k is None else np.where(hit_k >= 0, t_hit, np.inf)
    ended = np.zeros(len(t0), dtype=bool)
    ray_samples = 0
    slabs = 0 if (hit_k is not None and volume.opts.slices.only) else stack.count
    for k in range(slabs):
        sample = stack.samples(q, d, t0, t1, u, k)
        idx = np.flatnonzero(sample.valid & (sample.t < stop) & ~ended)
        if idx.size == 0:
            continue
        ray_samples += idx.size
        previous = functools.partial(_slab_previous, stack, t0, u, cos, k, idx)
        e_k = sample.exponent[idx]
        ended[volume.sample(idx, sample.t[idx], sample.s[idx], e_k, previous, acc)] = True
    return ended, ray_samples


def _slab_previous(stack, t0, u, cos, k: int, idx, where) -> np.ndarray:
    """``max(t_{k-1}, t0)`` of the pixels ``idx[where]`` (``t0`` for the first slab): where a
    body's bracket starts."""
    rays = idx[where]
    if k == 0:
        return t0[rays]
    return np.maximum(stack.depth(k - 1, u[rays]) / cos[rays], t0[rays])
