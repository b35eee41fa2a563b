"""The slicing renderer: view-aligned slabs drawn front to back, with early-z culling.

The paper's other volume renderer (sec. 6.2). The box is cut into slabs of equal eye depth
(:class:`lic3d.slabs.SlabStack`, the same schedule as a ray along the view direction); each
slab's proxy polygon (the projection of the box's part in it) is drawn twice:

1. the **mask pass** (``shaders/slicing.frag`` with ``MASK``, depth only) writes depth 0 where
   the fragment's sample is culled (outside the pixel ray's kept interval; ``culling="ert"``
   or ``"full"``: the pixel's alpha already at ``early_termination``, read from the target;
   ``"full"``: the sample transparent under the importance) and 1 where it is drawn;
2. the **colour pass** (``shaders/slicing.frag``), at depth 0.5 with the depth test ``<``, no
   depth writes and early fragment tests forced, blends the sample's colour front to back
   (``dst += (1 - dst.a) src``). A culled fragment never runs it: it computes no LIC. The
   counters count what runs, so ``lic_evaluations`` equals the ray caster's for the same
   samples, and ``culled_fragments`` counts what the mask removed.

``culling="none"`` draws no mask: every fragment in the box runs the colour pass, the paper's
non-optimised renderer (behind the opaque body of ``obstacles="show"`` too, where the ray caster
stops: the same image, more LIC evaluations). The opaque
slices (``slices``, ``clip_caps``) are one more layer behind every slab, masked the same way.
The target is 16-bit float (``target_format``; 8-bit as the paper's standard framebuffer, or
32-bit float). Each fragment takes its pixel's jittered sample, so the Monte Carlo offsets are
the ray caster's, and its opacity is corrected by the length of its ray between two slabs.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import moderngl
import numpy as np

from ..field import VectorField
from ..frame import Frame
from ..gpu import Gpu
from ..gpu.programs import SlabMaskVariant, SlicingVariant
from ..options import RenderOptions
from ..slabs import SlabStack
from . import bind
from .raycast import begin, bind_samples, frame_stats

#: moderngl dtype and bytes per texel of each blending target format.
TARGET_DTYPES = {"rgba16f": ("f2", 8), "rgba8": ("nu1", 4), "rgba32f": ("f4", 16)}
#: How many times a render with a progress callback reports (slabs are grouped to that).
PROGRESS_REPORTS = 32
#: The opaque slices' layer: a quad over the whole viewport (two triangles, NDC).
FULLSCREEN = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float32)


def targets(gpu: Gpu, target_format: str) -> dict[str, object]:
    """The blending target of ``target_format`` and the depth mask, at the renderer's size
    (cached): ``{"color", "depth", "draw", "mask"}``; "draw" has both attachments, "mask" the
    depth only (the mask pass reads the colour texture, so it must not be attached there)."""
    resources, session = gpu.resources, gpu.session
    size = resources.accum[0].size
    dtype, texel = TARGET_DTYPES[target_format]

    def make() -> dict[str, object]:
        ctx = session.ctx
        width, height = size
        color = session.allocate(
            lambda: ctx.texture(size, 4, dtype=dtype),
            f"method='slicing' needs {{bytes}} for its {target_format} target and depth mask "
            f"({width} x {height} x {texel + 4} bytes)",
            width * height * (texel + 4),
            "choose a smaller size",
        )
        depth = ctx.depth_texture(size)
        return {
            "color": color,
            "depth": depth,
            "draw": ctx.framebuffer(color_attachments=[color], depth_attachment=depth),
            "mask": ctx.framebuffer(depth_attachment=depth),
        }

    return resources.cached("slicing", (size, target_format), make)[0]


def _geometry_buffer(gpu: Gpu, target: dict, geometry: np.ndarray):
    """The vertex buffer of the targets, holding ``geometry`` (the view's proxy polygons):
    rewritten in place, and remade only when it is too small (to twice the size)."""
    data = geometry.tobytes()
    buffer = target.get("geometry")
    if buffer is None or buffer.size < len(data):
        if buffer is not None:
            buffer.release()
        buffer = target["geometry"] = gpu.session.ctx.buffer(reserve=2 * len(data))
    buffer.write(data)
    return buffer


def slicing(
    gpu: Gpu,
    field: VectorField,
    opts: RenderOptions,
    *,
    progress: Callable[[int, int], None] | None = None,
    start: float | None = None,
    pathline=None,
) -> Frame:
    """Draw ``field`` under ``opts`` (``method="slicing"``) into a :class:`Frame` (see
    :meth:`lic3d.Renderer.render`; ``pathline`` and ``start`` as for
    :func:`lic3d.passes.raycast.raycast`). ``progress(done, total)`` is called after groups of
    slabs, with the layers drawn so far and their number (the slabs on screen, and the opaque
    slices' layer: ``stats["passes"]``)."""
    start, before, local, view = begin(gpu, field, opts, start)
    session, resources, programs, size = gpu.session, gpu.resources, gpu.programs, gpu.size
    ctx = session.ctx
    width, height = size
    proxy_start = time.perf_counter()
    stack = SlabStack.of(view)
    vertices, first, count = stack.polygons(view, width, height)
    geometry = np.concatenate([vertices.reshape(-1, 2), FULLSCREEN]).astype(np.float32)
    target = targets(gpu, opts.target_format)
    buffer = _geometry_buffer(gpu, target, geometry)
    proxy_ms = (time.perf_counter() - proxy_start) * 1e3
    program = programs.get(SlicingVariant.of(opts))
    bind_samples(program, resources, field, opts, local, view, size, pathline=pathline)
    mask = programs.get(SlabMaskVariant.of(opts)) if program.variant.masked else None
    layers = [(k, int(first[k]), int(count[k])) for k in range(stack.count) if count[k] > 0]
    if len(opts.slices):  # the opaque slices behind everything
        layers.append((-1, len(geometry) - len(FULLSCREEN), len(FULLSCREEN)))
    axis = stack.axis_uniforms()
    for prog in (program, mask):
        if prog is None:
            continue
        prog.set("u_slab_w0", axis["w0"])
        prog.set("u_axis_a", (axis["step"], axis["a"], axis["kb"], axis["t_s"]))
        prog.set("u_axis_b", (axis["tau_s"], axis["cap"], axis["kc"], axis["t_c"]))
    if mask is not None:
        bind.field_uniforms(mask, resources, field, opts.lic, local)
        bind.ray_uniforms(mask, resources, opts, view, size)
        mask.set("u_ert", opts.early_termination)
        mask.texture("u_accum", target["color"])
    draw, depth_fbo = target["draw"], target["mask"]
    every = max(1, -(-len(layers) // PROGRESS_REPORTS)) if progress is not None else 0
    query = resources.query
    ctx.finish()
    draw_start = time.perf_counter()
    try:
        for fbo in (draw, depth_fbo):
            fbo.viewport = (0, 0, width, height)  # a render smaller than the targets
        draw.depth_mask = True
        draw.use()
        draw.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=(0, 0, width, height))
        draw.depth_mask = False  # the colour pass only tests the mask
        ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND)  # the mask pass has no colour
        ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        with query:
            for n, (k, at, vertices_k) in enumerate(layers, 1):
                if mask is not None:
                    depth_fbo.use()
                    ctx.depth_func = "1"  # always: the mask writes every fragment's depth
                    mask.set("u_slab", k)
                    mask.polygons(buffer, at, vertices_k)
                draw.use()
                ctx.depth_func = "<"  # the colour pass at 0.5: drawn where the mask wrote 1
                program.set("u_slab", k)
                program.polygons(buffer, at, vertices_k)
                if every and (n % every == 0 or n == len(layers)):
                    ctx.finish()
                    session.callback(progress, n, len(layers))
        ctx.finish()
        render_ms = (time.perf_counter() - draw_start) * 1e3
        raw = draw.read(viewport=(0, 0, width, height), components=4, dtype="f4")
    finally:  # however the draw ends (a progress callback may raise)
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        draw.depth_mask = True
    session.check_error()
    acc = np.frombuffer(raw, dtype=np.float32).reshape(height, width, 4)[::-1]
    stats = frame_stats(gpu, opts, render_ms, start, before)
    stats["prepare_ms"]["slabs"] = proxy_ms
    stats.update(slabs=stack.count, target_format=opts.target_format, passes=len(layers))
    if opts.counters:
        stats.update(resources.read_counters())
    frame = Frame.from_premultiplied(acc, opts.background, stats, contrast=opts.contrast)
    frame.stats["wall_time_ms"] = (time.perf_counter() - start) * 1e3
    return frame
