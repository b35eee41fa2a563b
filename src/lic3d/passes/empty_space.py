"""Empty-space skipping for ``culling="full"``: the brick occupancy grid and the layer pass.

**Bricks** (made once per field, transfer function and importance). The brick
occupancy grid marks, per brick of ``BRICK_CELLS^3`` grid cells, whether any point in
it can have a non-zero importance opacity. It is conservative by construction, so skipping the
empty bricks changes no pixel:

* the importance at a point is interpolated from the 8 nodes of its cell (the speed channel of
  the field texture, or the importance volume), so it lies between their minimum and maximum;
* each brick takes the range over its cells and one cell of apron around them (points on a
  brick face may be assigned to either neighbour by float rounding), which is the range over
  the nodes ``[BRICK_CELLS b - 1, BRICK_CELLS b + BRICK_CELLS + 1]`` of each axis (clamped
  to the grid). A GPU pass (``shaders/bricks.comp``) reduces these boxes from the texture the
  ray caster samples, one axis per run, so the ranges are those of the stored values exactly
  and cost a few texel reads per node; they are kept per field, format and importance, and a
  new transfer function only re-classifies them (numpy, at brick resolution);
* the importance opacity table is piecewise linear (a linearly filtered 1D texture), so its
  maximum over a range ``[t_lo, t_hi]`` is the larger end value or an entry inside; the range
  is widened by the float32 rounding error of the shader's ``t = a s + b``.

**Layers** (a GPU pass per render, the paper's layered structure): for each slab of
``LAYER_SAMPLES`` ray samples, how many leading samples of the pixel's ray are transparent
(``shaders/empty.frag``); the ray caster starts each slab past them.

With ``obstacles="show"`` a ray ends on the solid body, whatever the importance there (zero: the
solid has no flow), so both structures count the solid as occupied: a brick whose nodes (with
the apron) include a solid node is never empty, and a layer's leading empty samples stop at the
first solid one.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..boundary import periodic_brick_ranges
from ..derived import LocalLic, LocalView
from ..field import VectorField
from ..gpu import Gpu
from ..gpu.programs import BRICK_SOURCE_FORMATS, BrickRangeVariant, LayerVariant
from ..importance import Importance
from ..obstacles import brick_solid
from ..options import BRICK_CELLS, LAYER_SAMPLES, RenderOptions
from ..transfer import TransferFunction, sample_lut
from . import bind


def _bricks(nodes: int) -> int:
    """Bricks along an axis of ``nodes`` nodes: ``ceil((nodes - 1) / BRICK_CELLS)``."""
    return -(-(nodes - 1) // BRICK_CELLS)


def brick_shape(field: VectorField) -> tuple[int, int, int]:
    """Bricks per axis ``(nbz, nby, nbx)``: ``ceil((n - 1) / BRICK_CELLS)``."""
    return tuple(_bricks(n) for n in field.shape)  # type: ignore[return-value]


def _values(resources, field: VectorField, texture_format: str, importance: Importance):
    """The texture the shader reads the importance from, and its brick-range source."""
    if importance.is_volume:
        return resources.importance(importance), "r32f"
    return resources.field(field, texture_format), texture_format


def _slab_ranges(gpu: Gpu, texture, source: str, nodes, z0: int, bricks_z: int, shift: int):
    """The brick ranges of ``bricks_z`` layers of bricks from ``nodes`` (x, y, z) layers of the
    texture starting at ``z0`` (``shift``: 1 when ``z0`` is the apron node below the first
    brick), as float32 (bricks_z, nby, nbx, 2)."""
    session = gpu.session
    nx, ny, nzs = nodes
    nbx, nby = _bricks(nx), _bricks(ny)
    # (x, y, z) sizes: the nodes, then the outputs of the runs over x, y and z
    sizes = [(nx, ny, nzs), (nbx, ny, nzs), (nbx, nby, nzs), (nbx, nby, bricks_z)]
    buffers: list[moderngl.Buffer] = []
    try:
        for axis in range(3):
            program = gpu.programs.get(BrickRangeVariant(source if axis == 0 else None))
            nbytes = 8 * int(np.prod(sizes[axis + 1]))
            out = session.allocate(
                lambda nbytes=nbytes: session.ctx.buffer(reserve=nbytes),
                "the brick ranges need a buffer of {bytes} of GPU memory",
                nbytes,
                "use empty_space='layers' or a smaller field",
            )
            buffers.append(out)
            out.bind_to_storage_buffer(3)
            if axis == 0:
                fmt = BRICK_SOURCE_FORMATS[source]
                texture.bind_to_image(1, read=True, write=False, format=fmt)
                program.set("u_values", 1)  # image unit 1 (its layout binding)
                program.set("u_source_z", z0)
            else:
                buffers[-2].bind_to_storage_buffer(4)
            program.set("u_axis", axis)
            program.set("u_shift", shift if axis == 2 else 0)
            program.set("u_in_size", sizes[axis])
            program.set("u_out_size", sizes[axis + 1])
            program.run(sizes[axis + 1])
        ranges = np.frombuffer(buffers[-1].read(), dtype=np.float32)
    finally:
        for buffer in buffers:
            buffer.release()
    return ranges.reshape(bricks_z, nby, nbx, 2)


def brick_ranges(
    gpu: Gpu, field: VectorField, texture_format: str, importance: Importance
) -> tuple[np.ndarray, np.ndarray]:
    """Range ``(lo, hi)`` of the stored importance (the value the shader reads: ``|v| / vmax``
    from the field texture's alpha, or the importance volume) over each brick and its apron,
    float64, each of shape :func:`brick_shape`."""
    resources = gpu.resources
    texture, source = _values(resources, field, texture_format, importance)
    nz, ny, nx = field.shape
    nbz, _, nbx = brick_shape(field)
    # slabs of bricks along z, so that the x run's output fits one storage block
    per_slab = max(1, (resources.storage_nodes(8) // (nbx * ny) - 3) // BRICK_CELLS)
    slabs = []
    for bz0 in range(0, nbz, per_slab):
        bz1 = min(bz0 + per_slab, nbz)
        z0 = max(BRICK_CELLS * bz0 - 1, 0)  # the slab's nodes, with the apron
        z1 = min(BRICK_CELLS * bz1 + 1, nz - 1)
        slabs.append(
            _slab_ranges(
                gpu, texture, source, (nx, ny, z1 - z0 + 1), z0, bz1 - bz0, BRICK_CELLS * bz0 - z0
            )
        )
    ranges = np.concatenate(slabs)
    ranges = ranges.astype(np.float64)
    if source == "rgba8":  # bytes: the stored value is the byte over 255
        ranges /= 255.0
    return ranges[..., 0], ranges[..., 1]


def max_opacity(table: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray) -> np.ndarray:
    """Maximum of a linearly filtered table over ``[t_lo, t_hi]`` (elementwise)."""
    table = np.asarray(table, dtype=np.float64)
    m = table.size
    ends = np.maximum(sample_lut(table, t_lo), sample_lut(table, t_hi))
    # entries (at i / (m - 1)) inside the range
    first = np.clip(np.ceil(t_lo * (m - 1)), 0, m).astype(np.int64)
    last = np.clip(np.floor(t_hi * (m - 1)), -1, m - 1).astype(np.int64)
    # running maximum from each start: a sparse table would do; m = 256 keeps this small
    best = np.zeros(np.broadcast(t_lo, t_hi).shape)
    for i in np.flatnonzero(table > 0):
        inside = (first <= i) & (i <= last)
        best = np.where(inside, np.maximum(best, table[i]), best)
    return np.maximum(ends, best)


def brick_occupancy(
    lo: np.ndarray, hi: np.ndarray, transfer: TransferFunction, importance: Importance
) -> np.ndarray:
    """1 where a brick may hold a visible sample, 0 where it cannot, from the ranges of
    :func:`brick_ranges`; uint8, their shape."""
    a, b = importance.value_map(transfer.value_range)
    # the shader computes t = a s + b in float32 (a, b rounded to float32 too): widen each end
    # by that rounding error, so a value sitting exactly on a step of the opacity table is never
    # classified on the wrong side (exact values such as s = 0 with b = 0 get no margin)
    eps = 4 * float(np.finfo(np.float32).eps)
    t_lo = np.clip(a * lo + b - eps * (np.abs(a * lo) + abs(b)), 0.0, 1.0)
    t_hi = np.clip(a * hi + b + eps * (np.abs(a * hi) + abs(b)), 0.0, 1.0)
    opacity = transfer.tables()["opacity"]
    return (max_opacity(opacity, t_lo, t_hi) > 0.0).astype(np.uint8)


def brick_texture(gpu: Gpu, field: VectorField, opts: RenderOptions) -> moderngl.Texture:
    """The brick occupancy as a uint8 3D texture; the ranges are reduced again only when the
    field, its texture format or the importance changes, and classified again when the transfer
    function changes. Run it before a draw binds its textures (it binds image unit 1)."""
    session, resources = gpu.session, gpu.resources
    fmt, importance = opts.lic.texture_format, opts.importance
    _values(resources, field, fmt, importance)  # uploaded (and timed) first, on its own
    (lo, hi), _ = resources.cached(
        "brick_ranges",
        (field.uid, fmt, importance.key),
        resources.timed("brick_ranges")(lambda: brick_ranges(gpu, field, fmt, importance)),
    )

    periodic = opts.lic.periodic

    @resources.timed("bricks")
    def make() -> moderngl.Texture:
        ranges = (lo, hi)
        if any(periodic):  # the seam cells (lic3d.boundary)
            ranges = periodic_brick_ranges(lo, hi, field.nodes, periodic, BRICK_CELLS)
        occ = brick_occupancy(*ranges, opts.transfer, importance)
        if opts.obstacles_show:  # a brick that may hold solid holds the body's surface
            occ |= brick_solid(field.obstacles, BRICK_CELLS, occ.shape)
        tex = session.ctx.texture3d(occ.shape[::-1], 1, occ.tobytes(), dtype="u1")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    key = (field.uid, fmt, opts.transfer.uid, importance.key)
    if any(periodic):
        key = (*key, periodic)
    if opts.obstacles_show:
        key += ("obstacles",)
    tex, made = resources.cached("bricks", key, make)
    resources.uploads["bricks"] += made
    return tex


def layer_pass(
    gpu: Gpu,
    field: VectorField,
    opts: RenderOptions,
    local: LocalLic,
    view: LocalView,
) -> moderngl.TextureArray:
    """Fill the layered structure (one image layer per slab of samples) and return it."""
    session, resources, programs, size = gpu.session, gpu.resources, gpu.programs, gpu.size
    width, height = size
    slabs = -(-view.schedule.max_samples // LAYER_SAMPLES)
    ctx = session.ctx
    layers, _ = resources.cached(
        "layers",
        (width, height, slabs),
        lambda: session.allocate(
            lambda: ctx.texture_array((width, height, slabs), 1, dtype="u1"),
            f"empty_space='layers' needs {{bytes}} of GPU memory for its {slabs} layers of "
            f"{width} x {height} bytes",
            width * height * slabs,
            "use empty_space='bricks', a larger ray_step or a smaller Renderer size",
        ),
        capacity=1,
    )
    program = programs.get(LayerVariant.of(opts))
    bind.field_uniforms(program, resources, field, opts.lic, local)
    bind.ray_uniforms(program, resources, opts, view, size)
    per_draw = slabs
    if session.loop_budget is not None:
        per_draw = max(1, session.loop_budget // (LAYER_SAMPLES + 1))
    layers.bind_to_image(0, read=False, write=True)
    program.set("u_slabs", per_draw)
    program.set("u_layers_out", 0)  # image unit 0 (its layout binding)
    resources.fbos[1].viewport = (0, 0, width, height)
    resources.fbos[1].use()  # colour output unused; the layers are written as an image
    for first in range(0, slabs, per_draw):
        program.set("u_first_slab", first)
        program.draw()
    session.ctx.memory_barrier()
    return layers
