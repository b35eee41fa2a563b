"""Uniforms and textures by concern, one function per shader include that needs them.

Each pass calls the functions of the includes its fragment shader has: ``field.glsl`` (every
program), ``lic.glsl``/``noise.glsl`` (probe, ray caster), ``ray.glsl`` (ray caster, layer pass)
and the shading of ``raycast.frag``/``lighting.glsl``. The values come from
:mod:`lic3d.derived`, where the reference reads them too. With ``lic3d.gpu.programs.STRICT``
(the test suite) a uniform set for a program whose sources do not declare it raises, so a
typo or a uniform bound for the wrong concern cannot hide.
"""

from __future__ import annotations

import math

import numpy as np

from ..boundary import set_wrap
from ..derived import LocalLic, LocalView
from ..field import VectorField
from ..gpu.programs import Program
from ..gpu.resources import Resources
from ..lighting import CENTRAL_DELTA
from ..options import BRICK_CELLS, LicOptions, RenderOptions


def field_uniforms(
    program: Program, resources: Resources, field: VectorField, lic: LicOptions, local: LocalLic
) -> None:
    """``field.glsl``: the field texture and its box-local geometry."""
    texture = resources.field(field, lic.texture_format)
    set_wrap(texture, lic.periodic)  # repeats on periodic axes (cached: set on every bind)
    program.texture("u_field", texture)
    nodes = field.nodes.astype(np.float64)
    program.set("u_field_scale", tuple(1.0 / (local.spacing * nodes)))
    program.set("u_field_offset", tuple(0.5 / nodes))
    program.set("u_extent", tuple(local.extent))
    program.set("u_field_inv_spacing", tuple(1.0 / local.spacing))
    if lic.obstacles != "none":  # obstacles.glsl: the solid mask, wrapped like the field
        mask = resources.obstacles(field)
        set_wrap(mask, lic.periodic)
        program.texture("u_obstacles", mask)


def obstacle_uniforms(program: Program, opts: RenderOptions) -> None:
    """``obstacles.glsl`` with ``OBSTACLES_SHOW``: the body's colour."""
    if opts.obstacles_show:
        program.set("u_obstacle_color", tuple(opts.obstacle_color))


def pathline_uniforms(program: Program, resources: Resources, frames, lic: LicOptions) -> None:
    """``field.glsl``/``lic.glsl`` with ``PATHLINE``: the neighbouring steps' textures, their
    scales and the time rates (:class:`lic3d.sequence.PathlineFrames`)."""
    resources.hold_fields(3)
    for name, field in (("u_field_prev", frames.previous), ("u_field_next", frames.next)):
        texture = resources.field(field, lic.texture_format)
        set_wrap(texture, lic.periodic)
        program.texture(name, texture)
    program.set("u_time_scale", tuple(float(x) for x in frames.scale))
    program.set("u_time_speed", tuple(float(x) for x in frames.speed))


def lic_uniforms(program: Program, resources: Resources, lic: LicOptions, local: LocalLic) -> None:
    """``lic.glsl`` and ``noise.glsl``: noise, kernel, step and their decode."""
    program.texture("u_noise", resources.noise(lic))
    kernel = resources.kernel(lic)
    if program.variant.kernel_texture:
        program.texture("u_kernel", kernel)
    else:
        program.block("Kernel", kernel)
    g = local.gradient_decode
    program.set("u_noise_decode", (g, g, g, local.noise_scales[0]))
    program.set("u_noise_size", tuple(float(n) for n in lic.noise.size))
    program.set("u_noise_inv_tile", tuple(local.noise_inv_tile))
    program.set("u_noise_offset", tuple(local.noise_phase))
    program.set("u_lic_steps", lic.lic_steps)
    program.set("u_lic_step", local.lic_step)
    if program.variant.kernel_signed:
        program.set("u_kernel_abs_sum", lic.kernel_abs_sum)
    if program.variant.speed_steps:
        program.set("u_speed_var", [float(v) for v in lic.speed_var])
    if local.levels is not None:
        program.set("u_level_phase", [tuple(p) for p in local.levels.phase])
        program.set("u_rho_var", [float(v) for v in local.levels.rho_var])


def ray_uniforms(
    program: Program, resources: Resources, opts: RenderOptions, view: LocalView, size
) -> None:
    """``ray.glsl``: the camera, the sample schedule, the importance and its opacity table, and
    the brick grid when bricks are in use."""
    width, height = size
    program.texture("u_opacity", resources.transfer(opts.transfer)["opacity"])
    program.texture("u_jitter", resources.jitter)
    program.set("u_viewport", (float(width), float(height)))
    program.set("u_focal", tuple(view.focal))
    program.set("u_half_right", tuple(view.half_right))
    program.set("u_half_up", tuple(view.half_up))
    program.set("u_forward", tuple(view.forward))
    program.set("u_eye_distance", view.eye_distance)
    program.set("u_level_scale", view.level_scale)
    if len(view.clip_planes):
        program.set("u_clip_planes", [tuple(p) for p in view.clip_planes])
    if len(view.slice_planes):
        program.set("u_slices", [tuple(p) for p in view.slice_planes])
        program.set("u_slice_info", [tuple(i) for i in view.slice_info])
    program.set("u_box_lo", tuple(view.box[0]))
    program.set("u_box_hi", tuple(view.box[1]))
    schedule = view.schedule
    program.set("u_ray_step", schedule.step)
    program.set("u_opacity_exponent", schedule.exponent)
    program.set("u_max_samples", schedule.max_samples)
    importance = opts.importance
    program.set("u_mag_map", importance.value_map(opts.transfer.value_range))
    if importance.is_volume:
        texture = resources.importance(importance)
        set_wrap(texture, opts.lic.periodic)
        program.texture("u_importance", texture)


def brick_uniforms(program: Program, bricks, local: LocalLic) -> None:
    """``ray.glsl`` with ``ESS_BRICKS``: the brick occupancy grid."""
    program.texture("u_bricks", bricks)
    program.set("u_brick_extent", tuple(BRICK_CELLS * local.spacing))


def shading_uniforms(
    program: Program, resources: Resources, opts: RenderOptions, local: LocalLic
) -> None:
    """``raycast.frag`` and ``lighting.glsl``: colour and density tables, the colour scalar
    and blend, lighting, early termination."""
    tables = resources.transfer(opts.transfer)
    program.texture("u_colors", tables["colors"])
    program.texture("u_density", tables["density"])
    source = opts.color_source
    if source != "importance":  # COLOR_SCALAR
        program.set("u_color_map", opts.color.value_map())
    if source == "volume":
        texture = resources.importance(opts.color.volume, kind="color")
        set_wrap(texture, opts.lic.periodic)
        program.texture("u_color_volume", texture)
    if opts.color_mode == "blend":
        program.set("u_color_weight", opts.color_weight)
    light = opts.light
    program.set("u_light", light.coefficients)
    program.set("u_light_dir", light.direction or (0.0, 0.0, 0.0))
    program.set("u_gradient_eps", local.gradient_eps)
    if opts.lighting == "central":
        program.set("u_central_delta", CENTRAL_DELTA * local.noise_scale)
    if opts.lighting == "mallo":
        program.texture("u_mallo", resources.mallo(light.shininess))
    program.set("u_inv_rho_std", 1.0 / opts.lic.rho_std)
    program.set("u_ert", opts.early_termination)
    if local.levels is not None and not program.variant.lic_volume:  # UNRESOLVED_LAYERS
        coverage, table = resources.coverage(opts.lic, opts.transfer)
        program.texture("u_cover", table)
        par, perp = coverage.tau
        span = math.log2(max(par, perp) / perp)
        program.set("u_cover_tau", (par**-2, perp**-2, 1.0 / span if span > 0 else 0.0))
        program.set("u_cover_perp", math.log2(perp))
        program.set("u_cover_luminance", coverage.luminance)
