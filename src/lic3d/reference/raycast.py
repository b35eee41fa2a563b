"""The ray caster in float64 NumPy: the counterpart of ``shaders/raycast.frag``."""

from __future__ import annotations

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


def _body(scene: Scene, opts, schedule, q, d, t0, u, i: int, ray, idx, t_i, p, acc) -> np.ndarray:
    """``OBSTACLES_SHOW`` of raycast.frag for sample ``i`` of the rays ``idx`` (at distances
    ``t_i``, points ``p``): where the sample is solid, the body's surface between the previous
    sample (the ray's entry for the first) and this one (:meth:`lic3d.obstacles.Solid.hit`),
    shaded there, composited into ``acc`` as opaque. Returns which rays ended (bool, like idx)."""
    body = scene.solid.solid(p)
    if not body.any():
        return body
    rays = idx[body]
    if i == 0:
        t_out = t0[rays]
    else:
        t_out = schedule.t(t0[rays], u[rays], i - 1, None if ray is None else ray.take(body))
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
    ``frame`` (with ``lines="pathline"``, its pathline LIC).
    """
    check_keywords("lic3d.reference.render", options, RENDER_KEYWORDS | {"size"})
    width, height = _validate.size2("size", size)
    field, sequence, k = time_step(field, frame)
    opts = resolve_render(field, camera=camera, **options)
    return _render(field, opts, width, height, pathline_frames(field, sequence, k, opts.lic))


def _render(field: VectorField, opts, width: int, height: int, pathline=None) -> Frame:
    """:func:`render` of resolved options (``pathline``: the neighbouring time steps)."""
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
    count = schedule.count(t0, t1, u, shape)
    hit_k, local_view = None, view  # (view is reused for the view vectors below)
    if len(view.slice_planes):  # the samples before the nearest slice only (lic3d.slices)
        t_hit, hit_k = slices.hits(view.slice_planes, view.slice_info, q, d, t0, t1)
        before = slices.samples_before(schedule, t0, u, t_hit, shape)
        count = np.where(hit_k >= 0, np.minimum(count, before), count)
        if opts.slices.only:
            count = np.zeros_like(count)
    tables = opts.transfer.tables()
    importance = opts.importance
    mag_a, mag_b = importance.value_map(opts.transfer.value_range)
    stored = importance.values.astype(np.float64) if importance.is_volume else None
    color = opts.color
    color_map = None if color.source == "importance" else color.value_map()
    color_stored = color.volume.values.astype(np.float64) if color.source == "volume" else None
    coverage = None if scene.local.levels is None else Coverage.of(opts.lic, opts.transfer)
    acc = np.zeros((width * height, 4))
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
        ratio_i = schedule.step_ratio(t_i, ray)
        p = q[idx] + t_i[:, None] * d[idx]
        if opts.obstacles_show:  # OBSTACLES_SHOW: a sample in the solid ends on the body
            body = _body(scene, opts, schedule, q, d, t0, u, i, ray, idx, t_i, p, acc)
            alive[idx[body]] = False
            keep = ~body
            idx, p, t_i, s_i, ratio_i = idx[keep], p[keep], t_i[keep], s_i[keep], ratio_i[keep]
            if idx.size == 0:
                continue
        f = scene.field_at(p)
        s = f[:, 3] if stored is None else interpolate(stored, p / scene.spacing, scene.periodic)
        t = np.clip(mag_a * s + mag_b, 0.0, 1.0)
        a_imp = sample_lut(tables["opacity"], t)
        if opts.cull_importance:  # transparent samples cost no LIC (and add nothing)
            lit = a_imp > 0.0
            idx, p, f, t, a_imp = idx[lit], p[lit], f[lit], t[lit], a_imp[lit]
            s_i, ratio_i = s_i[lit], ratio_i[lit]
        if idx.size == 0:
            continue
        z, rho, blend = _lic_z(scene, opts, p, f, s_i)  # at each sample's footprint ratio
        lum_op = sample_lut(tables["density"], z / (2.0 * Z_RANGE) + 0.5)
        a = 1.0 - (1.0 - a_imp * lum_op[:, 1]) ** (schedule.exponent * ratio_i)
        if opts.debug == "levels":  # the colour of the sample's level, as DEBUG_LEVELS
            palette = np.array(LEVEL_COLORS)
            level, phi = blend.level, blend.phi[:, None]
            base = (1.0 - phi) * palette[level % len(palette)] + phi * palette[
                (level + 1) % len(palette)
            ]
        else:
            base = _base_color(opts, tables, color_map, f, p, t, scene, color_stored)
        view = -d[idx]
        grad = None
        if opts.lighting == "gradient":
            grad = rho[:, :3]
        elif opts.lighting == "central":
            grad = _central_gradient(scene, p, s_i, blend)
        # the line's tangent and the layers' flow: with orientation="line" the nodes aligned
        # before the blend (the plain blend of opposite nodes cancels between them)
        line = opts.lic.orientation == "line" and (
            opts.lighting in LINE_LIGHTINGS or coverage is not None
        )
        flow = scene.field_line(p, None) if line else f[:, :3]
        light = _Lighting(opts, scene, grad, flow, view, lum_op[:, 2])
        c = light.shade(_color_at(base, lum_op[:, :1], opts))
        add = np.concatenate([a[:, None] * c, a[:, None]], axis=1)
        if coverage is not None:  # the layers a coarse level leaves unresolved (UNRESOLVED_LAYERS)
            far = s_i > 1.0
            flow = light.flow[far]
            norm = np.linalg.norm(flow, axis=1)
            cos = np.where(norm > 0, (flow * d[idx[far]]).sum(axis=1) / np.maximum(norm, 1e-300), 0)
            fog_c = light.shade(_color_at(base[far], coverage.luminance, opts), far)  # as it
            e = schedule.exponent * ratio_i[far] / s_i[far]  # the sample's length over s
            w = (1.0 - a[far]) * coverage.layer(a_imp[far], cos, s_i[far], e)
            add[far, :3] += w[:, None] * fog_c
            add[far, 3] += w
        acc[idx] += (1.0 - acc[idx, 3:4]) * add
        if opts.cull_ert:
            alive[idx[acc[idx, 3] >= opts.early_termination]] = False
    if hit_k is not None:  # behind the samples in front, where the ray was not terminated
        hit = np.flatnonzero((hit_k >= 0) & (alive | (count == 0)))  # alive: count > 0
        ray = None if shape is None else shape.take(hit)
        at = (q[hit], d[hit], t_hit[hit], hit_k[hit], ray)
        c = _slice_colors(scene, opts, local_view, tables, *at, stored, color_stored)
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
