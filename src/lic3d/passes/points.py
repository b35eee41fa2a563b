"""LIC at arbitrary points: the probe pass behind ``Renderer.probe``, ``trace`` and ``lic_volume``.

``shaders/probe.frag`` runs the ray caster's LIC code (``lic.glsl``) once per point: fragment
``(x, y)`` of a target ``width`` wide evaluates point ``y * width + x``, independently of the
others, so any number of points is drawn in chunks of at most :data:`PROBE_CHUNK` and the
result does not depend on the chunking.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..derived import LocalLic
from ..field import VectorField
from ..gpu import Gpu
from ..gpu.programs import ProbeVariant
from ..options import LicOptions
from . import bind

#: Width of a probe target in fragments.
PROBE_WIDTH = 1024
#: Most points one probe draw evaluates (a 1024 x 4096 target, 64 MiB with 4 channels).
PROBE_CHUNK = PROBE_WIDTH * 4096


def evaluate(
    gpu: Gpu,
    field: VectorField,
    lic: LicOptions,
    count: int,
    local_points: Callable[[int, int], np.ndarray],
    *,
    trace: bool,
    pathline=None,
) -> np.ndarray:
    """Run the probe shader on ``count`` points; ``local_points(start, stop)`` gives the
    box-local positions (stop - start, 3) of a chunk, or (stop - start, 4) with the footprint
    ratio ``s`` of ``noise_mode="adaptive"`` (0, the default, counts as 1). Returns float32
    (count, 1 or 4): rho,
    ``(LIC(grad N) per local length, rho)`` with ``lic.gradient``, or with ``trace`` the local
    end point of the forward trace and its steps."""
    session, resources, programs = gpu.session, gpu.resources, gpu.programs
    comps = 4 if trace or lic.gradient else 1
    out = np.empty((count, comps), dtype=np.float32)
    if count == 0:
        return out
    ctx = session.ctx
    max_side = session.limit("GL_MAX_TEXTURE_SIZE", 16384)
    width = min(count, PROBE_WIDTH, PROBE_CHUNK, max_side)
    chunk = min(PROBE_CHUNK, width * max_side)
    program = programs.get(ProbeVariant.of(lic, trace=trace))
    local = LocalLic.of(field, lic)
    bind.field_uniforms(program, resources, field, lic, local)
    bind.lic_uniforms(program, resources, lic, local)
    if pathline is not None:  # lines="pathline": the neighbouring time steps
        bind.pathline_uniforms(program, resources, pathline, lic)
    program.set("u_width", width)
    first = min(count, chunk)
    buffer = session.allocate(
        lambda: ctx.buffer(reserve=16 * first),
        f"probing {first} points needs {{bytes}} of GPU memory for them",
        16 * first,
        "close other Renderers or free GPU memory",
    )
    try:
        buffer.bind_to_storage_buffer(1)
        staged = np.zeros((first, 4), dtype=np.float32)
        for start in range(0, count, chunk):
            n = min(chunk, count - start)
            target = resources.probe_target(width, -(-n // width), comps)
            chunk_points = local_points(start, start + n)
            staged[:n, : chunk_points.shape[1]] = chunk_points
            buffer.write(memoryview(staged[:n]).cast("B"))
            program.set("u_count", n)
            target.use()
            program.draw()
            raw = target.read(components=comps, dtype="f4")
            out[start : start + n] = np.frombuffer(raw, np.float32).reshape(-1, comps)[:n]
    finally:
        buffer.release()
    session.check_error()
    return out
