"""GPU resources: the textures and buffers the passes read, cached and counted.

Data objects (:class:`~lic3d.VectorField`, :class:`~lic3d.noise.NoiseTemplate`,
:class:`~lic3d.TransferFunction`, importance volumes) are immutable and carry a ``uid``, so a
texture is cached by the identity of what it holds and uploaded again only when that changes
(:attr:`Resources.uploads` counts each upload by kind; tests and ``Frame.stats["uploads"]`` use
it to prove skipping; :attr:`Resources.prepare_ms` adds up the time each kind took, for
``Frame.stats["prepare_ms"]``). A texture whose content changes but whose shape does not is
rewritten in place (:meth:`Resources.write_volume`), with no reallocation. The field texture is
encoded on the GPU from uploaded float32 slabs (``shaders/encode.comp``).
"""

from __future__ import annotations

import contextlib
import time
from collections import Counter, OrderedDict
from collections.abc import Callable, Iterator

import moderngl
import numpy as np

from ..derived import Coverage
from ..field import GL_DTYPES, VectorField
from ..importance import Importance
from ..lighting import mallo_table
from ..noise import NOISE_GL_DTYPES
from ..obstacles import mask_texels
from ..options import LicOptions, jitter_offsets
from ..transfer import TransferFunction
from .programs import KERNEL_VEC4, EncodeVariant, ProgramCache, kernel_in_block
from .session import Session

#: Counters the shaders can fill (shaders/counters.glsl), in buffer order.
COUNTERS = (
    "ray_samples",
    "lic_evaluations",
    "lic_steps",
    "empty_space_work",
    "culled_fragments",
)
#: Nodes per upload of the field's float32 vectors to the encoding pass (12 MiB).
ENCODE_SLAB_NODES = 1 << 20
#: Bytes per texel of each field format.
TEXEL_BYTES = {"rgba8": 4, "rgba16f": 8, "rgba32f": 16}


class LRU(OrderedDict):
    """A few GPU resources by key; the least recently used is released beyond ``capacity``."""

    def __init__(self, capacity: int) -> None:
        super().__init__()
        self.capacity = capacity

    def fetch(self, key, make: Callable[[], object]):
        """``(resource, made)``: the cached resource of ``key``, or ``make()`` a new one."""
        if key in self:
            self.move_to_end(key)
            return self[key], False
        value = make()
        self[key] = value
        while len(self) > self.capacity:
            _, old = self.popitem(last=False)
            release(old)
        return value, True

    def recycle(self, fits: Callable[[object], bool]):
        """Make room for one more entry: when full, remove the least recently used one and
        return its resource if ``fits(resource)`` (for the caller to overwrite), else release it
        and return None."""
        if len(self) < self.capacity or not self:
            return None
        _, old = self.popitem(last=False)
        if fits(old):
            return old
        release(old)
        return None

    def clear(self) -> None:
        for value in self.values():
            release(value)
        super().clear()


def release(resource) -> None:
    """Release a GL object, or each of a dict of them; anything else (arrays) is left alone."""
    if isinstance(resource, dict):
        for item in resource.values():
            item.release()
    elif hasattr(resource, "release"):
        resource.release()


class Resources:
    """The textures and buffers of one :class:`~lic3d.gpu.Session`, created on first use.

    Parameters
    ----------
    session : Session
    size : (width, height)
        Image size: the accumulation targets of the ray caster are made here.
    programs : ProgramCache
        Where the encoding pass of the field texture comes from.
    """

    def __init__(self, session: Session, size: tuple[int, int], programs: ProgramCache) -> None:
        self.session = session
        self.programs = programs
        self.uploads: Counter[str] = Counter()
        #: textures allocated per kind (a field rewritten into a recycled texture is not one)
        self.allocations: Counter[str] = Counter()
        #: milliseconds spent making each kind of resource (uploads, encoding, brick ranges)
        self.prepare_ms: Counter[str] = Counter()
        self._fields = LRU(2)
        self._noises = LRU(2)
        self._importances = LRU(3)  # an importance and a colour volume, and one more
        self._kernels = LRU(4)
        self._transfers = LRU(4)
        self._coverages = LRU(4)
        self._mallos = LRU(2)
        self._lic_volumes = LRU(1)
        self._obstacles = LRU(2)
        self._probe_targets = LRU(2)
        self._passes: dict[str, LRU] = {}  # what passes derive and cache (bricks, layers)
        self.accum: list[moderngl.Texture] = []
        self.fbos: list[moderngl.Framebuffer] = []
        ctx = session.ctx
        # ping-pong accumulation targets (premultiplied RGBA) for rays drawn in several passes
        width, height = size
        what = (
            f"Renderer(size={size}) needs {{bytes}} of GPU memory for its two float32 RGBA "
            f"image targets (2 x {width} x {height} x 16 bytes)"
        )
        for _ in range(2):
            tex = session.allocate(
                lambda: ctx.texture(size, 4, dtype="f4"),
                what,
                2 * width * height * 16,
                "choose a smaller size",
            )
            self.accum.append(tex)
            self.fbos.append(ctx.framebuffer(color_attachments=[tex]))
        jitter = jitter_offsets()
        self.jitter = ctx.texture(jitter.shape[::-1], 1, jitter.tobytes(), dtype="f4")
        self.jitter.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.counter_buffer = ctx.buffer(reserve=4 * len(COUNTERS))
        self.query = ctx.query(time=True)  # one for all renders: moderngl cannot free queries

    def release(self) -> None:
        """Release everything (the session's context must be current)."""
        for cache in (
            *self._passes.values(),
            self._lic_volumes,
            self._obstacles,
            self._fields,
            self._noises,
            self._importances,
            self._kernels,
            self._transfers,
            self._coverages,
            self._mallos,
            self._probe_targets,
        ):
            cache.clear()
        for resource in (*self.fbos, *self.accum, self.jitter, self.counter_buffer):
            resource.release()
        self.fbos, self.accum = [], []

    def cached(self, kind: str, key, make: Callable[[], object], *, capacity: int = 2):
        """A resource a pass derives, cached by ``key`` among the last ``capacity`` of its
        ``kind``; returns ``(resource, made)``."""
        cache = self._passes.setdefault(kind, LRU(capacity))
        return cache.fetch(key, make)

    @contextlib.contextmanager
    def timed(self, kind: str) -> Iterator[None]:
        """Add the wall time of the block, until the GPU has finished it, to
        ``prepare_ms[kind]``."""
        start, compiling = time.perf_counter(), self.programs.compile_ms
        try:
            yield
        finally:
            self.session.ctx.finish()
            elapsed = (time.perf_counter() - start) * 1e3
            # shaders compiled meanwhile count under "compile" (ProgramCache.compile_ms) only
            self.prepare_ms[kind] += elapsed - (self.programs.compile_ms - compiling)

    # -- counters -----------------------------------------------------------------------------
    def clear_counters(self) -> None:
        self.counter_buffer.clear()
        self.counter_buffer.bind_to_storage_buffer(0)

    def read_counters(self) -> dict[str, int]:
        values = np.frombuffer(self.counter_buffer.read(), dtype=np.uint32)
        return {name: int(v) for name, v in zip(COUNTERS, values, strict=True)}

    # -- 3D textures --------------------------------------------------------------------------
    def volume_texture(
        self, texels: np.ndarray, dtype: str, *, what: str, hint: str, repeat: bool = False
    ) -> moderngl.Texture:
        """A trilinearly filtered 3D texture of ``texels`` (nz, ny, nx) or (nz, ny, nx, c):
        clamped at the edges (grid data) or repeating (periodic noise). ``what`` it holds and the
        ``hint`` (what to make smaller) go into the :class:`GLMemoryError` if it does not fit."""
        comps = 1 if texels.ndim == 3 else texels.shape[3]
        data = np.ascontiguousarray(texels)
        return self.empty_volume(
            texels.shape[:3], comps, dtype, data, what=what, hint=hint, repeat=repeat
        )

    def empty_volume(
        self,
        shape: tuple[int, int, int],
        comps: int,
        dtype: str,
        data: np.ndarray | None = None,
        *,
        what: str,
        hint: str,
        repeat: bool = False,
    ) -> moderngl.Texture:
        """A 3D texture of ``shape`` (nz, ny, nx) with ``comps`` channels of moderngl ``dtype``,
        holding ``data`` (C-contiguous) or nothing yet; filtered as :meth:`volume_texture`."""
        size = tuple(shape[::-1])
        nbytes = int(np.prod(size)) * comps * np.dtype(dtype.lstrip("n")).itemsize
        content = None if data is None else memoryview(data).cast("B")
        shape_text = " x ".join(str(n) for n in (*size, comps))
        ctx = self.session.ctx
        tex = self.session.allocate(
            lambda: ctx.texture3d(size, comps, content, dtype=dtype),
            f"{what} ({shape_text} {np.dtype(dtype.lstrip('n')).name}) needs {{bytes}} of GPU "
            "memory",
            nbytes,
            hint,
        )
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = repeat
        return tex

    def write_volume(self, texture: moderngl.Texture, texels: np.ndarray) -> None:
        """Replace the texels of a 3D texture of the same shape, in place (no reallocation)."""
        comps = 1 if texels.ndim == 3 else texels.shape[3]
        data = np.ascontiguousarray(texels)
        itemsize = np.dtype(texture.dtype.lstrip("n")).itemsize  # "nu1" is a normalised "u1"
        expected = texture.width * texture.height * texture.depth * comps * itemsize
        if tuple(texture.size) != texels.shape[2::-1] or texture.components != comps:
            raise ValueError(
                f"cannot write texels of shape {texels.shape} into a texture of size "
                f"{texture.size} with {texture.components} components"
            )
        if data.nbytes != expected:
            raise ValueError(
                f"cannot write {data.dtype} texels ({data.nbytes} bytes) into a texture of "
                f"dtype {texture.dtype!r} ({expected} bytes)"
            )
        texture.write(memoryview(data).cast("B"))

    def hold_fields(self, n: int) -> None:
        """Keep at least ``n`` + 1 field textures (a pathline draw binds three at once: with
        one more, the next frame's three share two with this one's)."""
        self._fields.capacity = max(self._fields.capacity, n + 1)

    def field(self, field: VectorField, fmt: str) -> moderngl.Texture:
        limit = self.session.limit("GL_MAX_3D_TEXTURE_SIZE", 2048)
        if int(field.nodes.max()) > limit:
            raise ValueError(
                f"field has {field.nodes.tolist()} nodes (x, y, z); this GL driver allows at most "
                f"{limit} per axis of a 3D texture"
            )

        dtype, size = GL_DTYPES[fmt], tuple(field.shape[::-1])

        @self.timed("field")
        def make() -> moderngl.Texture:
            # a new field of an evicted one's shape and format (the next time step) is written
            # into that texture: no reallocation
            tex = self._fields.recycle(lambda t: t.size == size and t.dtype == dtype)
            if tex is None:
                tex = self.empty_volume(
                    field.shape,
                    4,
                    dtype,
                    what=f"the field texture (texture_format={fmt!r})",
                    hint="use a smaller field, or texture_format='rgba8' (a quarter of rgba32f)",
                )
                self.allocations["field"] += 1
            try:
                self._encode(tex, field, fmt)
            except BaseException:
                tex.release()
                raise
            return tex

        tex, made = self._fields.fetch((field.uid, fmt), make)
        self.uploads["field"] += made
        return tex

    def storage_nodes(self, bytes_per_node: int) -> int:
        """How many nodes of ``bytes_per_node`` one shader storage block may hold (with the
        three nodes of slack encode.comp reads past a slab's end)."""
        limit = self.session.limit("GL_MAX_SHADER_STORAGE_BLOCK_SIZE", 1 << 24)
        return max(1, limit // bytes_per_node - 3)

    def _encode(self, tex: moderngl.Texture, field: VectorField, fmt: str) -> None:
        """Fill the field texture: upload the float32 vectors slab by slab (whole layers, or
        bands of rows of one layer where a layer exceeds a storage block), let encode.comp
        compute each slab's texel bits (those of :meth:`VectorField.texture_data`) into a
        buffer and copy that buffer into the slab's box of the texture."""
        nz, ny, nx = field.shape
        cap = min(ENCODE_SLAB_NODES, self.storage_nodes(max(12, TEXEL_BYTES[fmt])))
        layers = max(1, min(nz, cap // (ny * nx)))
        rows = ny if cap >= ny * nx else max(1, cap // nx)
        slab = layers * rows * nx
        inv, _ = field.encoding_input()
        program = self.programs.get(EncodeVariant(fmt))
        hint = "use a smaller field or close other Renderers"
        buffers = []
        try:
            for nbytes in (12, TEXEL_BYTES[fmt]):  # the last group of four nodes may run past
                size = nbytes * (slab + 3)
                buffers.append(
                    self.session.allocate(
                        lambda size=size: self.session.ctx.buffer(reserve=size),
                        "the field encoding's slab buffer needs {bytes} of GPU memory",
                        size,
                        hint,
                    )
                )
            vectors, texels = buffers
            vectors.bind_to_storage_buffer(1)
            texels.bind_to_storage_buffer(2)
            program.set("u_inverse_scale", inv)
            for k0 in range(0, nz, layers):
                k1 = min(k0 + layers, nz)
                for y0 in range(0, ny, rows):
                    y1 = min(y0 + rows, ny)
                    data = np.ascontiguousarray(field.encoding_slab(k0, k1, slice(y0, y1)))
                    vectors.write(memoryview(data).cast("B"))
                    quads = -(-data.size // 12)
                    program.set("u_quads", quads)
                    program.run((quads, 1, 1))
                    tex.write(texels, viewport=(0, y0, k0, nx, y1 - y0, k1 - k0))
        finally:
            for buffer in buffers:
                buffer.release()

    def noise(self, lic: LicOptions) -> moderngl.Texture:
        """The noise texture: one channel, or (grad N, N) when the scene needs gradients
        (decoded with :attr:`lic3d.derived.LocalLic.noise_scales`)."""
        noise = lic.noise
        limit = self.session.limit("GL_MAX_3D_TEXTURE_SIZE", 2048)
        if max(noise.size) > limit:  # GL 3.3 guarantees 256; GL_INVALID_VALUE otherwise
            raise ValueError(
                f"the noise template has {' x '.join(map(str, noise.size))} voxels (x, y, z); "
                f"this GL driver allows at most {limit} per axis of a 3D texture: use a larger "
                f"noise_scale (the default template spans the box in noise voxels) or a smaller "
                f"template"
            )

        @self.timed("noise")
        def make() -> moderngl.Texture:
            texels, _ = noise.texture_data(lic.noise_format, gradient=lic.gradient)
            return self.volume_texture(
                texels,
                NOISE_GL_DTYPES[lic.noise_format],
                repeat=True,
                what=f"the noise texture (noise_format={lic.noise_format!r})",
                hint="use a larger noise_scale, a smaller noise template or noise_format='unorm8'",
            )

        tex, made = self._noises.fetch((noise.uid, lic.noise_format, lic.gradient), make)
        self.uploads["noise"] += made
        return tex

    def importance(self, importance: Importance, kind: str = "importance") -> moderngl.Texture:
        """The single-channel texture of an importance volume, or of a colour scalar's volume
        (``kind="color"``: ``color_by``): one cache for both, so a volume that is both is one
        texture; uploads and their time count under ``kind``."""
        hints = {
            "importance": "importance='magnitude' (no extra texture)",
            "color": "color_by='importance', 'speed' or a component (no extra texture)",
        }

        @self.timed(kind)
        def make() -> moderngl.Texture:
            return self.volume_texture(
                importance.values,
                "f4",
                what=f"the {kind} texture ({importance.name})",
                hint=f"use a smaller field, or {hints[kind]}",
            )

        tex, made = self._importances.fetch(importance.key, make)
        self.uploads[kind] += made
        return tex

    def obstacles(self, field: VectorField) -> moderngl.Texture:
        """The field's obstacle mask (:func:`lic3d.obstacles.mask_texels`: 0 and 255) as a
        single-channel normalised 8-bit texture (``"nu1"``: read as 0 and 1; ``"u1"`` would
        be an integer texture that float samplers read as zero), interpolated like the field;
        uploaded once per field (``uploads["obstacles"]``)."""

        @self.timed("obstacles")
        def make() -> moderngl.Texture:
            return self.volume_texture(
                mask_texels(field),
                "nu1",
                what="the obstacle mask texture",
                hint="use a smaller field, or obstacles='none'",
            )

        tex, made = self._obstacles.fetch(field.uid, make)
        self.uploads["obstacles"] += made
        return tex

    def lic_volume(self, rho: np.ndarray) -> moderngl.Texture:
        """A texture holding ``rho`` (nz, ny, nx) float32. Arrays are mutable, so it is written
        at every call, into the texture of the previous call when the shape is the same."""

        def make() -> moderngl.Texture:
            return self.volume_texture(
                rho, "f4", what="the lic_volume texture", hint="use a smaller field"
            )

        tex, made = self._lic_volumes.fetch(rho.shape, make)
        if not made:
            self.write_volume(tex, rho)
        self.uploads["lic_volume"] += 1
        return tex

    # -- small textures and targets -----------------------------------------------------------
    def kernel(self, lic: LicOptions):
        """The kernel weights as float32: a uniform-block buffer of ``4 KERNEL_VEC4`` values
        (zero padded) when they fit it, else a one-row texture read with ``texelFetch``."""

        def make():
            w = lic.weights.astype(np.float32)
            ctx = self.session.ctx
            if kernel_in_block(lic.lic_steps):
                padded = np.zeros(4 * KERNEL_VEC4, dtype=np.float32)
                padded[: w.size] = w
                return ctx.buffer(padded.tobytes())
            tex = ctx.texture((w.size, 1), 1, w.tobytes(), dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            return tex

        tex, made = self._kernels.fetch((lic.kernel, lic.lic_steps), make)
        self.uploads["kernel"] += made
        return tex

    def transfer(self, transfer: TransferFunction) -> dict[str, moderngl.Texture]:
        """One linearly filtered 1-row texture per table: ``colors``, ``opacity``, ``density``."""

        def make() -> dict[str, moderngl.Texture]:
            out = {}
            for name, table in transfer.tables().items():
                comps = 1 if table.ndim == 1 else table.shape[1]
                tex = self.session.ctx.texture(
                    (table.shape[0], 1), comps, table.tobytes(), dtype="f4"
                )
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                tex.repeat_x = tex.repeat_y = False
                out[name] = tex
            return out

        textures, made = self._transfers.fetch(transfer.uid, make)
        self.uploads["transfer"] += made
        return textures

    def coverage(
        self, lic: LicOptions, transfer: TransferFunction
    ) -> tuple[Coverage, moderngl.Texture]:
        """``Coverage.of(lic, transfer)`` (:class:`lic3d.derived.Coverage`) and its rate table
        as a linearly filtered 3D texture: x along the importance opacity, y along log2 k, z
        along the angle class. Measuring the table (the first time for its LIC setting and
        density tables) and uploading it count as ``prepare_ms["coverage"]``."""
        made_now: list[Coverage] = []

        @self.timed("coverage")
        def make() -> moderngl.Texture:
            made_now.append(Coverage.of(lic, transfer))
            table = np.ascontiguousarray(made_now[0].table, dtype=np.float32)
            tex = self.session.ctx.texture3d(table.shape[::-1], 1, table.tobytes(), dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = tex.repeat_z = False
            return tex

        tex, made = self._coverages.fetch(Coverage.key_of(lic, transfer), make)
        self.uploads["coverage"] += made
        return (made_now[0] if made else Coverage.of(lic, transfer)), tex  # cached: a lookup

    def mallo(self, shininess: float) -> moderngl.Texture:
        """:func:`lic3d.lighting.mallo_table` of ``shininess`` as a linearly filtered 2D
        texture (x: cos alpha, y: cos beta)."""

        def make() -> moderngl.Texture:
            table = mallo_table(shininess)
            tex = self.session.ctx.texture(table.shape[::-1], 1, table.tobytes(), dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            return tex

        tex, made = self._mallos.fetch(float(shininess), make)
        self.uploads["lighting"] += made
        return tex

    def probe_target(self, width: int, height: int, comps: int) -> moderngl.Framebuffer:
        """A float32 framebuffer of ``comps`` channels for the probe pass."""
        ctx = self.session.ctx

        def make() -> dict[str, object]:
            tex = self.session.allocate(
                lambda: ctx.texture((width, height), comps, dtype="f4"),
                f"the probe target ({width} x {height} x {comps} float32) needs {{bytes}} of GPU "
                "memory",
                width * height * comps * 4,
                "close other Renderers or free GPU memory",
            )
            return {"tex": tex, "fbo": ctx.framebuffer(color_attachments=[tex])}

        target, _ = self._probe_targets.fetch((width, height, comps), make)
        return target["fbo"]
