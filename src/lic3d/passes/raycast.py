"""The ray-casting pass: rays through the pixel centres, inline LIC, front-to-back compositing.

Culling is compiled in by variant (:class:`~lic3d.gpu.programs.RaycastVariant`): early ray
termination, the importance check before each LIC and empty-space skipping with bricks or
layers (:mod:`lic3d.passes.empty_space`). Drivers that cap the loop iterations of one shader
invocation (llvmpipe) get each ray in segments of :func:`samples_per_pass` samples, one draw
each, every draw continuing from the colour the previous one accumulated (ping-pong targets);
the image is the same as in one draw.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..boundary import set_wrap
from ..derived import LocalLic, LocalView
from ..field import VectorField
from ..frame import Frame
from ..gpu import Gpu
from ..gpu.programs import RaycastVariant
from ..options import RenderOptions
from . import bind
from .empty_space import brick_texture, layer_pass

#: Rows per draw when a progress callback is given (the image is then drawn in bands).
PROGRESS_ROWS = 64


def samples_per_pass(
    loop_budget: int | None, lic_steps: int, max_samples: int, lics: int = 1
) -> int:
    """Ray samples per draw: all of them, unless the driver caps loop iterations.

    A sample costs at most 1 + 2 ``lics lic_steps`` loop iterations (the ray loop and both LIC
    directions of its ``lics`` LIC integrals: 7 with ``lighting="central"``), so a draw of
    ``loop_budget // (1 + 2 lics lic_steps)`` samples cannot hit the cap.
    """
    if loop_budget is None:
        return max(1, max_samples)
    return max(1, min(max_samples, loop_budget // (1 + 2 * lics * lic_steps)))


def _prepared(made: dict[str, float], compile_ms: float) -> dict[str, float]:
    """What a render spent before its first draw, by step (ms), the steps that ran only."""
    steps = dict(made)
    if compile_ms > 0:
        steps["compile"] = compile_ms
    return steps


def bind_samples(
    program,
    resources,
    field: VectorField,
    opts: RenderOptions,
    local,
    view,
    size,
    *,
    pathline=None,
    lic: bool = True,
) -> None:
    """The uniforms and textures of sample.glsl and ray.glsl that every pass drawing volume
    samples reads (the ray caster, the slicing renderer's colour pass): the field, the LIC
    (not for a LIC volume: ``lic=False``), the neighbouring steps of a pathline, the camera and
    schedule, the shading and the obstacles."""
    bind.field_uniforms(program, resources, field, opts.lic, local)
    if lic:
        bind.lic_uniforms(program, resources, opts.lic, local)
    if pathline is not None:
        bind.pathline_uniforms(program, resources, pathline, opts.lic)
    bind.ray_uniforms(program, resources, opts, view, size)
    bind.shading_uniforms(program, resources, opts, local)
    bind.obstacle_uniforms(program, opts)


#: What moderngl's 32-bit read of a timer query gives when the time does not fit (or the driver
#: has no result): 2^32 - 1 ns, 4.29 s.
QUERY_SATURATED = 2**32 - 1


def gpu_ms(query) -> float | None:
    """The GPU time of ``query`` in ms, or None where the driver gave no usable result: the
    32-bit value saturated (a longer time, or llvmpipe's first query of a context)."""
    elapsed = query.elapsed
    return None if elapsed >= QUERY_SATURATED else elapsed / 1e6


def frame_stats(gpu: Gpu, opts: RenderOptions, render_ms: float, start: float, before) -> dict:
    """The ``Frame.stats`` every render has: times, renderer, size, culling, what was uploaded
    and prepared since ``before`` (:func:`mark`)."""
    resources = gpu.resources
    uploads_before, prepared_before, compile_before = before
    compile_ms = gpu.programs.compile_ms - compile_before
    return {
        "render_ms": render_ms,
        "gpu_time_ms": gpu_ms(resources.query),
        "wall_time_ms": (time.perf_counter() - start) * 1e3,
        "gl_renderer": gpu.session.info["GL_RENDERER"],
        "size": gpu.size,
        "method": opts.method,
        "culling": opts.culling,
        "empty_space": opts.empty_space,
        "uploads": sorted((resources.uploads - uploads_before).elements()),
        "prepare_ms": _prepared(resources.prepare_ms - prepared_before, compile_ms),
    }


def begin(gpu: Gpu, field: VectorField, opts: RenderOptions, start: float | None):
    """What a render pass starts from: ``(start, before, local, view)``, the call's time (now,
    if None), :func:`mark`, the box-local LIC and view; the counters cleared if counted."""
    start = time.perf_counter() if start is None else start
    before = mark(gpu)
    if opts.counters:
        gpu.resources.clear_counters()
    return start, before, LocalLic.of(field, opts.lic), LocalView.of(field, opts, gpu.size)


def mark(gpu: Gpu) -> tuple:
    """What :func:`frame_stats` counts from: the uploads, preparation and compile times so far."""
    resources = gpu.resources
    return resources.uploads.copy(), resources.prepare_ms.copy(), gpu.programs.compile_ms


def raycast(
    gpu: Gpu,
    field: VectorField,
    opts: RenderOptions,
    *,
    lic_volume: np.ndarray | None = None,
    progress: Callable[[int, int], None] | None = None,
    start: float | None = None,
    targets: tuple[list, list] | None = None,
    pathline=None,
) -> Frame:
    """Draw ``field`` under ``opts`` into a :class:`Frame` (see :meth:`lic3d.Renderer.render`).

    ``pathline`` (:class:`lic3d.sequence.PathlineFrames`, with ``lines="pathline"``) holds
    the neighbouring time steps the LIC reads.
    ``lic_volume`` (validated, float32, the field's shape) replaces the inline LIC by a lookup;
    ``start`` is the ``time.perf_counter()`` of the call, for ``stats["wall_time_ms"]``;
    ``targets`` the ping-pong ``(framebuffers, textures)`` of ``gpu.size`` when it is not the
    renderer's size (the standalone slice).
    """
    start, before, local, view = begin(gpu, field, opts, start)
    session, resources, programs, size = gpu.session, gpu.resources, gpu.programs, gpu.size
    ctx = session.ctx
    width, height = size
    layer_ms = 0.0
    if opts.empty_space == "layers":
        ctx.finish()
        layer_start = time.perf_counter()
        layers = layer_pass(gpu, field, opts, local, view)
        ctx.finish()
        layer_ms = (time.perf_counter() - layer_start) * 1e3
    # the brick passes (compute, image unit 1) run before the draw binds anything
    bricks = brick_texture(gpu, field, opts) if opts.empty_space == "bricks" else None
    program = programs.get(RaycastVariant.of(opts, lic_volume=lic_volume is not None))
    bind_samples(
        program,
        resources,
        field,
        opts,
        local,
        view,
        size,
        pathline=pathline,
        lic=lic_volume is None,  # a LIC volume replaces the inline LIC: no noise, no kernel
    )
    if opts.empty_space == "layers":
        program.texture("u_layers", layers)
    if bricks is not None:
        bind.brick_uniforms(program, bricks, local)
    if lic_volume is not None:
        texture = resources.lic_volume(lic_volume)
        set_wrap(texture, opts.lic.periodic)
        program.texture("u_lic_volume", texture)
    max_samples = view.schedule.max_samples
    # a LIC volume runs no LIC loop: only the ray loop counts against the budget
    loop_steps = 0 if lic_volume is not None else opts.lic.lic_steps
    lics = 7 if opts.lighting == "central" else 1  # the sample's LIC and six differences
    per_pass = samples_per_pass(session.loop_budget, loop_steps, max_samples, lics)
    passes = -(-max_samples // per_pass)
    if opts.slices.only:  # the standalone slice: no samples, one pass
        passes = 1
    program.set("u_pass_samples", per_pass)
    band = PROGRESS_ROWS if progress is not None else height
    query = resources.query
    ctx.finish()
    draw_start = time.perf_counter()
    try:
        with query:
            for k in range(passes):
                fbos, accum = targets or (resources.fbos, resources.accum)
                target = fbos[k % 2]
                program.texture("u_previous", accum[(k + 1) % 2])
                program.set("u_first_sample", k * per_pass)
                target.viewport = (0, 0, width, height)  # a render smaller than the targets
                target.use()
                for y0 in range(0, height, band):
                    rows = min(band, height - y0)
                    ctx.scissor = (0, y0, width, rows)
                    program.draw()
                    if progress is not None:
                        ctx.finish()
                        session.callback(progress, k * height + y0 + rows, passes * height)
        ctx.finish()
        render_ms = (time.perf_counter() - draw_start) * 1e3 + layer_ms
        raw = target.read(viewport=(0, 0, width, height), components=4, dtype="f4")
    finally:  # however the draw ends (a progress callback may raise)
        ctx.scissor = None
    session.check_error()
    acc = np.frombuffer(raw, dtype=np.float32).reshape(height, width, 4)[::-1]
    stats = frame_stats(gpu, opts, render_ms, start, before)
    stats["passes"] = passes
    if opts.counters:
        stats.update(resources.read_counters())
    frame = Frame.from_premultiplied(acc, opts.background, stats, contrast=opts.contrast)
    frame.stats["wall_time_ms"] = (time.perf_counter() - start) * 1e3
    return frame
