"""The GPU renderer: owns the EGL context, the textures and the compiled shader variants."""

from __future__ import annotations

import functools
import threading
import time
from collections import Counter, OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import moderngl
import numpy as np

from . import _validate
from .empty_space import brick_occupancy
from .field import GL_DTYPES, VectorField
from .frame import Frame, composite
from .gl import GLMemoryError, ProgramCache, create_context, current, describe
from .importance import Importance
from .lighting import GRADIENT_EPS
from .noise import NOISE_GL_DTYPES
from .options import (
    BRICK_CELLS,
    LAYER_SAMPLES,
    LIC_KEYWORDS,
    MIN_SPEED,
    RENDER_KEYWORDS,
    LicOptions,
    RenderOptions,
    check_keywords,
    check_points,
    jitter_offsets,
    resolve_lic,
    resolve_render,
)
from .transfer import LUT_SIZE, Z_RANGE, TransferFunction

# texture units
_UNITS = {
    "u_field": 0,
    "u_noise": 1,
    "u_kernel": 2,
    "u_jitter": 3,
    "u_colors": 4,
    "u_opacity": 5,
    "u_density": 6,
    "u_previous": 7,
    "u_bricks": 8,
    "u_layers": 9,
    "u_lic_volume": 10,
    "u_importance": 11,
}
#: Loop iterations one shader invocation may run on drivers that cap them (llvmpipe stops
#: every loop of an invocation after 65535 iterations in all, LP_MAX_TGSI_LOOP_ITERATIONS),
#: with a margin.
SOFTWARE_LOOP_BUDGET = 65000
_PROBE_WIDTH = 1024
#: Most points one probe draw evaluates (a 1024 x 4096 target, 64 MiB with 4 channels); a probe
#: of more points is drawn in chunks of this many, so any number fits the driver's texture limit.
_PROBE_CHUNK = _PROBE_WIDTH * 4096
_COUNTERS = ("ray_samples", "lic_evaluations", "lic_steps", "empty_space_work")
_RENDER_CALL = RENDER_KEYWORDS | {"progress", "lic_volume"}  # what Renderer.render takes


@dataclass(frozen=True)
class Variant:
    """The features a draw uses; each distinct variant is one compiled program.

    What a scene does not use is not compiled in (``#define``s, not runtime branches).
    """

    program: str  # "raycast" or "probe"
    integrator: str
    texture_format: str
    interpolation: str = "hardware"
    perspective: bool = True
    jitter: bool = True
    counters: bool = False
    trace: bool = False
    culling: str = "full"
    empty_space: str = "none"
    lic_volume: bool = False
    noise_format: str = "float32"
    gradient: bool = False
    lighting: str = "none"
    importance_volume: bool = False

    def defines(self) -> dict[str, object]:
        defines: dict[str, object] = {
            f"INTEGRATOR_{self.integrator.upper()}": True,
            "FIELD_RGBA8": self.texture_format == "rgba8",
            "INTERP_EXACT": self.interpolation == "exact",
            "NOISE_UNORM8": self.noise_format == "unorm8",
            "NOISE_GRADIENT": self.gradient,
            "Z_RANGE": f"{Z_RANGE:.1f}",
            "LUT_SIZE": LUT_SIZE,
            "MIN_SPEED": f"{MIN_SPEED:.1e}",
            "COUNTERS": self.counters,
        }
        if self.program == "probe":
            defines["TRACE"] = self.trace
            return defines
        defines["PERSPECTIVE"] = self.perspective
        defines["JITTER"] = self.jitter
        defines["LAYER_SAMPLES"] = LAYER_SAMPLES
        defines["IMPORTANCE_VOLUME"] = self.importance_volume
        if self.program == "raycast":
            defines["CULL_ERT"] = self.culling in ("ert", "full")
            defines["CULL_IMPORTANCE"] = self.culling == "full"
            defines["ESS_BRICKS"] = self.empty_space == "bricks"
            defines["ESS_LAYERS"] = self.empty_space == "layers"
            defines["LIC_VOLUME"] = self.lic_volume
            defines["LIGHTING_GRADIENT"] = self.lighting == "gradient"
        return defines


class _LRU(OrderedDict):
    """A few GPU resources by key; the least recently used is released beyond ``capacity``."""

    def __init__(self, capacity: int) -> None:
        super().__init__()
        self.capacity = capacity

    def fetch(self, key, make: Callable[[], object]):
        if key in self:
            self.move_to_end(key)
            return self[key], False
        value = make()
        self[key] = value
        while len(self) > self.capacity:
            _, old = self.popitem(last=False)
            _release(old)
        return value, True

    def clear(self) -> None:
        for value in self.values():
            _release(value)
        super().clear()


@dataclass
class _Scaled:
    """A texture whose texels are values divided by ``scales``."""

    texture: moderngl.Texture
    scales: tuple[float, float]

    def release(self) -> None:
        self.texture.release()


def _release(resource) -> None:
    if isinstance(resource, dict):
        for item in resource.values():
            item.release()
    else:
        resource.release()


def _exclusive(method):
    """Run a public Renderer method under the renderer's thread rule.

    The one mechanism behind "a Renderer belongs to one thread at a time": the renderer's lock
    serialises calls from different threads, and the outermost call on the thread holding it
    makes the context current there (:func:`lic3d.gl.current`) and releases it afterwards, so the
    next call may come from any thread. Calls nested inside it (``render`` calling
    ``check_error``) run as they are; a call from inside a progress callback of the same
    renderer raises ``RuntimeError``: it would redo the GL state of the draw that is running.
    """
    name = method.__name__

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            self._check_not_in_callback(name)
            if self._depth:  # nested in a call of this renderer on this thread
                return method(self, *args, **kwargs)
            ctx = self.ctx
            self._depth = 1
            try:
                with current(ctx):
                    return method(self, *args, **kwargs)
            except moderngl.Error as exc:
                raise RuntimeError(
                    f"Renderer.{name} failed in the OpenGL driver ({exc}; GL renderer "
                    f"{self._gl_info.get('GL_RENDERER')!r}). This is not expected from valid "
                    f"options: please report it with Renderer.info and the call's arguments"
                ) from exc
            finally:
                self._depth = 0

    return wrapper


def _format_bytes(nbytes: int) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes} bytes"


def _set(program: moderngl.Program, name: str, value) -> None:
    """Set a uniform if the variant uses it (the compiler drops unused ones)."""
    if name in program:
        program[name].value = value


class Renderer:
    """Renders vector fields by ray casting with inline LIC, and probes LIC values.

    Parameters
    ----------
    size : int or (width, height), default (512, 512)
        Image size in pixels.

    Raises
    ------
    ValueError
        ``size`` is above the driver's largest texture or viewport.
    lic3d.gl.GLMemoryError
        The GL driver cannot allocate the image targets of this size (a ``MemoryError``; the
        message gives the memory needed). Renders raise it too for textures that do not fit.

    Notes
    -----
    Use it as a context manager, or call :meth:`close`. It keeps the field, noise, kernel and
    transfer-function textures of recent calls on the GPU and re-uploads only what changed
    (:attr:`uploads` counts each kind), and compiles each shader variant once
    (:attr:`compiles`). Each call makes the renderer's own context current, so several
    renderers can be used in turn, one inside another's progress callback too.

    **A Renderer belongs to one thread at a time.** Its methods may be called from any thread,
    but calls are serialised: a call from a second thread waits until the running one returns
    (an EGL context is current on one thread at a time; each call makes it current on its
    thread and releases it when it returns). :meth:`close` from another thread waits likewise.
    A progress callback runs on the rendering thread while the renderer is busy: calling
    :meth:`render`, :meth:`probe`, :meth:`trace`, :meth:`lic_volume`, :meth:`check_error` or
    :meth:`close` of the same renderer from it raises ``RuntimeError`` (another renderer may
    be used there), and a callback must not wait for another thread that uses this renderer
    (that thread waits for the render, which waits for the callback). Threads that should
    render in parallel need a Renderer each. The data objects a render reads
    (:class:`~lic3d.VectorField`, :class:`~lic3d.noise.NoiseTemplate`,
    :class:`~lic3d.TransferFunction`, :class:`~lic3d.Light`) are immutable, so threads may share
    them.

    Software rasterisers cap the loop iterations of one shader invocation (llvmpipe ends every
    loop after 65535 iterations in all, silently). There :attr:`loop_budget` is set and a ray is
    drawn in segments of :meth:`samples_per_pass` samples, one pass each, each continuing from
    the colour the previous pass accumulated; the image is the same as in one pass
    (``Frame.stats["passes"]`` tells how many were needed). On GPUs every ray is one pass.

    Examples
    --------
    >>> import lic3d
    >>> field = lic3d.datasets.tornado((32, 32, 32))
    >>> with lic3d.Renderer(size=(64, 64)) as r:
    ...     frame = r.render(field)
    >>> frame.rgba.shape
    (64, 64, 4)
    """

    def __init__(self, size=(512, 512)) -> None:
        self.size = _validate.size2("size", size)
        self._lock = threading.RLock()  # the thread rule: see _exclusive
        self._depth = 0  # calls of this renderer running on the thread holding the lock
        self._in_callback = False  # a progress callback of this renderer is running
        self.uploads: Counter[str] = Counter()
        self._programs: ProgramCache | None = None
        self._vaos: dict[int, moderngl.VertexArray] = {}
        self._accum: list[moderngl.Texture] = []
        self._fbos: list[moderngl.Framebuffer] = []
        self._jitter: moderngl.Texture | None = None
        self._counter_buffer: moderngl.Buffer | None = None
        self._probe_targets = _LRU(2)
        self._fields = _LRU(2)
        self._noises = _LRU(2)
        self._importances = _LRU(2)
        self._kernels = _LRU(4)
        self._transfers = _LRU(4)
        self._bricks = _LRU(2)
        self._layers = _LRU(1)
        self._ctx: moderngl.Context | None = None
        ctx = create_context()
        self._ctx = ctx
        try:
            with current(ctx):
                self._setup(ctx)
        except BaseException:
            self._ctx = None  # nothing is left for close() or __del__
            self._discard(ctx)
            raise

    def _setup(self, ctx: moderngl.Context) -> None:
        self._gl_info = describe(ctx)
        renderer_name = str(self._gl_info.get("GL_RENDERER", "")).lower()
        software = any(name in renderer_name for name in ("llvmpipe", "softpipe"))
        self.loop_budget: int | None = SOFTWARE_LOOP_BUDGET if software else None
        limits = [int(self._gl_info.get("GL_MAX_TEXTURE_SIZE") or 16384)]
        limits += [int(v) for v in np.ravel(self._gl_info.get("GL_MAX_VIEWPORT_DIMS") or [])]
        if max(self.size) > min(limits):
            raise ValueError(
                f"size must be at most {min(limits)} pixels per side for this GL driver "
                f"({self._gl_info.get('GL_RENDERER')}); got {self.size}"
            )
        self._programs = ProgramCache(ctx)
        # ping-pong accumulation targets (premultiplied RGBA) for multi-pass rays
        width, height = self.size
        what = (
            f"Renderer(size={self.size}) needs {{bytes}} of GPU memory for its two float32 RGBA "
            f"image targets (2 x {width} x {height} x 16 bytes)"
        )
        for _ in range(2):
            tex = self._allocate(
                lambda: ctx.texture(self.size, 4, dtype="f4"),
                what,
                2 * width * height * 16,
                "choose a smaller size",
            )
            self._accum.append(tex)
            self._fbos.append(ctx.framebuffer(color_attachments=[tex]))
        jitter = jitter_offsets()
        self._jitter = ctx.texture(jitter.shape[::-1], 1, jitter.tobytes(), dtype="f4")
        self._jitter.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._counter_buffer = ctx.buffer(reserve=4 * len(_COUNTERS))
        self._query = ctx.query(time=True)  # one for all renders: moderngl cannot free queries

    def _allocate(self, make: Callable[[], object], what: str, nbytes: int, hint: str):
        """``make()`` a texture or buffer of about ``nbytes``, or raise :class:`GLMemoryError`.

        Drivers report a failed allocation only through the GL error flag (the object is made,
        without storage), so the flag is read right after. ``what`` may hold ``{bytes}``.
        """
        ctx = self.ctx
        failure = None
        try:
            resource = make()
        except moderngl.Error as exc:  # some drivers refuse instead
            resource, failure = None, exc
        error = ctx.error
        if error == "GL_NO_ERROR" and failure is None:
            return resource
        if resource is not None:
            resource.release()
        if error == "GL_OUT_OF_MEMORY":
            raise GLMemoryError(
                f"{what.format(bytes=_format_bytes(nbytes))}, which the GL driver "
                f"({self._gl_info.get('GL_RENDERER')}) could not allocate: {hint}"
            ) from failure
        if failure is not None:
            raise failure
        raise RuntimeError(f"OpenGL error {error} allocating {_format_bytes(nbytes)}: {hint}")

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        """Release every GPU resource and the context; calling it again does nothing.

        Called from another thread while a call runs, it waits for that call to return.
        """
        with self._lock:
            self._check_not_in_callback("close")
            if self._ctx is None:
                return
            ctx, self._ctx = self._ctx, None
            self._discard(ctx)

    def _discard(self, ctx: moderngl.Context) -> None:
        """Release the resources made so far and the context itself (also after a failure)."""
        try:
            with current(ctx):
                self._release_resources()
        finally:
            ctx.release()

    def _callback(self, callback: Callable, *args) -> None:
        """Run user code from inside a call: the renderer refuses to be used by it."""
        self._in_callback = True
        try:
            callback(*args)
        finally:
            self._in_callback = False

    def _check_not_in_callback(self, name: str) -> None:
        if self._in_callback:
            raise RuntimeError(
                f"Renderer.{name} was called from inside a progress callback of the same "
                f"Renderer: a callback may not use the renderer that is calling it (it would "
                f"change the GL state of the draw in progress). Record what you need and call "
                f"it after render() returns, or use a second Renderer"
            )

    def _release_resources(self) -> None:
        for cache in (
            self._bricks,
            self._layers,
            self._fields,
            self._noises,
            self._importances,
            self._kernels,
            self._transfers,
            self._probe_targets,
        ):
            cache.clear()
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        if self._programs is not None:
            self._programs.release()
        for resource in (*self._fbos, *self._accum, self._jitter, self._counter_buffer):
            if resource is not None:
                resource.release()
        self._fbos, self._accum = [], []
        self._jitter = self._counter_buffer = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        # Best effort, also at interpreter exit. A call in progress keeps the renderer alive,
        # so the lock is free here; should it not be, give up rather than block.
        lock = getattr(self, "_lock", None)
        if lock is None or not lock.acquire(blocking=False):
            return
        try:
            if not self._in_callback:
                self.close()
        except Exception:
            pass
        finally:
            lock.release()

    @property
    def ctx(self) -> moderngl.Context:
        if self._ctx is None:
            raise RuntimeError("this Renderer is closed")
        return self._ctx

    @property
    def info(self) -> dict[str, object]:
        """GL vendor, renderer, version and limits of the context."""
        return dict(self._gl_info)

    @property
    def compiles(self) -> int:
        """Number of shader programs compiled so far."""
        return self._programs.compiles

    @_exclusive
    def check_error(self) -> None:
        """Raise ``RuntimeError`` if the GL error flag is set."""
        err = self.ctx.error
        if err != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error: {err}")

    # -- resources ----------------------------------------------------------------------------
    def _volume_texture(
        self, texels: np.ndarray, dtype: str, *, what: str, hint: str, repeat: bool = False
    ) -> moderngl.Texture:
        """A trilinearly filtered 3D texture of ``texels`` (nz, ny, nx) or (nz, ny, nx, c):
        clamped at the edges (grid data) or repeating (periodic noise). ``what`` it holds and the
        ``hint`` (what to make smaller) go into the :class:`GLMemoryError` if it does not fit."""
        comps = 1 if texels.ndim == 3 else texels.shape[3]
        size = texels.shape[2::-1]
        data = np.ascontiguousarray(texels)
        shape = " x ".join(str(n) for n in (*size, comps))
        tex = self._allocate(
            lambda: self.ctx.texture3d(size, comps, memoryview(data).cast("B"), dtype=dtype),
            f"{what} ({shape} {data.dtype.name}) needs {{bytes}} of GPU memory",
            data.nbytes,
            hint,
        )
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = repeat
        return tex

    def _field_texture(self, field: VectorField, fmt: str) -> moderngl.Texture:
        limit = int(self._gl_info.get("GL_MAX_3D_TEXTURE_SIZE") or 2048)
        if int(field.nodes.max()) > limit:
            raise ValueError(
                f"field has {field.nodes.tolist()} nodes (x, y, z); this GL driver allows at most "
                f"{limit} per axis of a 3D texture"
            )

        def make() -> moderngl.Texture:
            return self._volume_texture(
                field.texture_data(fmt),
                GL_DTYPES[fmt],
                what=f"the field texture (texture_format={fmt!r})",
                hint="use a smaller field, or texture_format='rgba8' (a quarter of rgba32f)",
            )

        tex, made = self._fields.fetch((field.uid, fmt), make)
        self.uploads["field"] += made
        return tex

    def _noise_texture(self, lic: LicOptions) -> tuple[moderngl.Texture, tuple[float, float]]:
        """The noise texture (one channel, or (grad N, N) when the scene needs gradients) and
        its decode scales (s_N, s_g)."""
        noise = lic.noise

        def make() -> tuple[moderngl.Texture, tuple[float, float]]:
            texels, scales = noise.texture_data(lic.noise_format, gradient=lic.gradient)
            dtype = NOISE_GL_DTYPES[lic.noise_format]
            tex = self._volume_texture(
                texels,
                dtype,
                repeat=True,
                what=f"the noise texture (noise_format={lic.noise_format!r})",
                hint="use a smaller noise template, or noise_format='unorm8'",
            )
            return _Scaled(tex, scales)

        entry, made = self._noises.fetch((noise.uid, lic.noise_format, lic.gradient), make)
        self.uploads["noise"] += made
        return entry.texture, entry.scales

    def _importance_texture(self, field: VectorField, importance: Importance) -> moderngl.Texture:
        def make() -> moderngl.Texture:
            return self._volume_texture(
                importance.values,
                "f4",
                what=f"the importance texture ({importance.name})",
                hint="use a smaller field, or importance='magnitude' (no extra texture)",
            )

        tex, made = self._importances.fetch(importance.key, make)
        self.uploads["importance"] += made
        return tex

    def _kernel_texture(self, lic: LicOptions) -> moderngl.Texture:
        def make() -> moderngl.Texture:
            w = lic.weights.astype(np.float32)
            tex = self.ctx.texture((w.size, 1), 1, w.tobytes(), dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            return tex

        tex, made = self._kernels.fetch((lic.kernel, lic.lic_steps), make)
        self.uploads["kernel"] += made
        return tex

    def _transfer_textures(self, transfer: TransferFunction) -> dict[str, moderngl.Texture]:
        def make() -> dict[str, moderngl.Texture]:
            out = {}
            for name, table in transfer.tables().items():
                comps = 1 if table.ndim == 1 else table.shape[1]
                tex = self.ctx.texture((table.shape[0], 1), comps, table.tobytes(), dtype="f4")
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                tex.repeat_x = tex.repeat_y = False
                out[name] = tex
            return out

        textures, made = self._transfers.fetch(transfer.uid, make)
        self.uploads["transfer"] += made
        return textures

    def _brick_texture(self, field: VectorField, opts: RenderOptions) -> moderngl.Texture:
        """Occupancy of the field's bricks under the importance transfer function; recomputed
        only when the field, its texture format or the transfer function changes."""
        fmt = opts.lic.texture_format

        def make() -> moderngl.Texture:
            occ = brick_occupancy(field, fmt, opts.transfer, opts.importance)
            tex = self.ctx.texture3d(occ.shape[::-1], 1, occ.tobytes(), dtype="u1")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            return tex

        key = (field.uid, fmt, opts.transfer.uid, opts.importance.key)
        tex, made = self._bricks.fetch(key, make)
        self.uploads["bricks"] += made
        return tex

    def _layer_pass(self, field: VectorField, opts: RenderOptions, variant: Variant) -> None:
        """Fill the layered empty-space structure (one image layer per slab of samples)."""
        slabs = -(-opts.max_samples(field) // LAYER_SAMPLES)
        width, height = self.size

        def make() -> moderngl.TextureArray:
            return self._allocate(
                lambda: self.ctx.texture_array((width, height, slabs), 1, dtype="u1"),
                f"empty_space='layers' needs {{bytes}} of GPU memory for its {slabs} layers of "
                f"{width} x {height} bytes",
                width * height * slabs,
                "use empty_space='bricks', a larger ray_step or a smaller Renderer size",
            )

        layers, _ = self._layers.fetch((width, height, slabs), make)
        # the layer pass reads only the field: the integrator is not compiled in, so one
        # variant serves every integrator
        empty = Variant(
            "empty",
            "euler",
            variant.texture_format,
            variant.interpolation,
            variant.perspective,
            variant.jitter,
            variant.counters,
            importance_volume=variant.importance_volume,
        )
        program, vao = self._program(empty)
        self._bind_lic(program, field, opts.lic)
        self._bind_render(program, field, opts)
        per_draw = slabs
        if self.loop_budget is not None:
            per_draw = max(1, self.loop_budget // (LAYER_SAMPLES + 1))
        layers.bind_to_image(0, read=False, write=True)
        _set(program, "u_slabs", per_draw)
        self._fbos[1].use()  # colour output unused; the layers are written as an image
        for first in range(0, slabs, per_draw):
            _set(program, "u_first_slab", first)
            vao.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.memory_barrier()
        layers.use(_UNITS["u_layers"])

    def _program(self, variant: Variant) -> tuple[moderngl.Program, moderngl.VertexArray]:
        program = self._programs.get(
            "fullscreen.vert", f"{variant.program}.frag", variant.defines()
        )
        vao = self._vaos.get(program.glo)
        if vao is None:
            for name, unit in _UNITS.items():
                _set(program, name, unit)
            vao = self._vaos[program.glo] = self.ctx.vertex_array(program, [])
        return program, vao

    def _bind_lic(self, program: moderngl.Program, field: VectorField, lic: LicOptions) -> None:
        self._field_texture(field, lic.texture_format).use(_UNITS["u_field"])
        noise_tex, (s_n, s_g) = self._noise_texture(lic)
        noise_tex.use(_UNITS["u_noise"])
        self._kernel_texture(lic).use(_UNITS["u_kernel"])
        # every length the GPU sees is in box-local units (world - origin) / unit
        unit = field.length_unit
        g = s_g * unit / lic.noise_scale  # gradient per local length
        _set(program, "u_noise_decode", (g, g, g, s_n))
        _set(program, "u_gradient_eps", GRADIENT_EPS * g)
        nodes = field.nodes.astype(np.float64)
        spacing = field.spacing / unit
        _set(program, "u_field_scale", tuple(1.0 / (spacing * nodes)))
        _set(program, "u_field_offset", tuple(0.5 / nodes))
        _set(program, "u_extent", tuple(field.extent / unit))
        _set(program, "u_field_inv_spacing", tuple(1.0 / spacing))
        _set(program, "u_noise_size", float(lic.noise.size))
        tile = lic.noise_scale * lic.noise.size
        _set(program, "u_noise_inv_tile", unit / tile)
        _set(program, "u_noise_offset", tuple(np.mod(field.origin / tile, 1.0)))
        _set(program, "u_lic_steps", lic.lic_steps)
        _set(program, "u_lic_step", lic.lic_step / unit)

    def samples_per_pass(self, lic_steps: int, max_samples: int) -> int:
        """Ray samples per pass: all of them, unless the driver caps loop iterations.

        A sample costs at most 1 + 2 ``lic_steps`` loop iterations (the ray loop and both LIC
        directions), so a pass of ``loop_budget // (1 + 2 lic_steps)`` samples cannot hit the cap.
        """
        if self.loop_budget is None:
            return max(1, max_samples)
        return max(1, min(max_samples, self.loop_budget // (1 + 2 * lic_steps)))

    def _read_counters(self) -> dict[str, int]:
        values = np.frombuffer(self._counter_buffer.read(), dtype=np.uint32)
        return {name: int(v) for name, v in zip(_COUNTERS, values, strict=True)}

    # -- public API ---------------------------------------------------------------------------
    @_exclusive
    def render(
        self,
        field: VectorField,
        *,
        camera=None,
        progress: Callable[[int, int], None] | None = None,
        lic_volume: np.ndarray | None = None,
        **options,
    ) -> Frame:
        """Ray cast ``field`` with inline LIC.

        Parameters
        ----------
        field : VectorField
        camera : Camera, optional
            Default ``Camera.orbit(field)``.
        lic_volume : ndarray, shape (nz, ny, nx), optional
            rho precomputed at the field's nodes (:meth:`lic_volume`): the ray caster then
            interpolates it instead of integrating the LIC at each sample. This is the two-step
            pipeline of earlier 3D LIC methods, kept to measure what on-the-fly LIC saves
            (``benchmarks/output_sensitivity.py``); its streaks are only as fine as the grid.
            The volume is uploaded at every call (arrays are mutable, so it is not cached).
        progress : callable(done, total), optional
            Called after each band of 64 rows of each pass with the rows done so far and the
            total (rows times passes); the image is then drawn band by band.
        **options
            ``ray_step``, ``transfer``, ``colormap``, ``background``, ``jitter``,
            ``early_termination``, ``counters``, ``culling``, ``empty_space``, ``importance``,
            ``lighting``, ``light`` (:func:`lic3d.options.resolve_render`) and the
            LIC keywords ``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``, ``kernel``,
            ``integrator``, ``texture_format``, ``interpolation``, ``noise_format``
            (:func:`lic3d.options.resolve_lic`).

        Returns
        -------
        Frame
        """
        start = time.perf_counter()
        check_keywords("Renderer.render", options, _RENDER_CALL)
        uploads_before = self.uploads.copy()
        opts = resolve_render(field, camera=camera, **options)
        if lic_volume is not None and opts.lighting != "none":
            raise ValueError(
                f"lighting={opts.lighting!r} needs the inline LIC of the noise gradients; a "
                f"lic_volume holds rho only: use lighting='none' with it"
            )
        rho = None
        if lic_volume is not None:
            rho = np.asarray(lic_volume, dtype=np.float32)
            if rho.shape != field.shape or not np.all(np.isfinite(rho)):
                raise ValueError(
                    f"lic_volume must be finite with the field's shape {field.shape}; got "
                    f"shape {rho.shape}"
                )
        ctx = self.ctx
        variant = Variant(
            "raycast",
            opts.lic.integrator,
            opts.lic.texture_format,
            opts.lic.interpolation,
            perspective=opts.camera.projection == "perspective",
            jitter=opts.jitter,
            counters=opts.counters,
            culling=opts.culling,
            empty_space=opts.empty_space,
            lic_volume=lic_volume is not None,
            noise_format=opts.lic.noise_format,
            gradient=opts.lic.gradient,
            lighting=opts.lighting,
            importance_volume=opts.importance.is_volume,
        )
        if opts.counters:
            self._counter_buffer.clear()
            self._counter_buffer.bind_to_storage_buffer(0)
        if opts.empty_space == "layers":
            ctx.finish()
            layer_start = time.perf_counter()
            self._layer_pass(field, opts, variant)
            ctx.finish()
            layer_ms = (time.perf_counter() - layer_start) * 1e3
        program, vao = self._program(variant)
        self._bind_lic(program, field, opts.lic)
        self._bind_render(program, field, opts)
        volume_texture = None
        if rho is not None:
            volume_texture = self._volume_texture(
                rho, "f4", what="the lic_volume texture", hint="use a smaller field"
            )
            self.uploads["lic_volume"] += 1
        try:
            if volume_texture is not None:
                volume_texture.use(_UNITS["u_lic_volume"])
            if opts.empty_space == "bricks":
                self._brick_texture(field, opts).use(_UNITS["u_bricks"])
                brick = BRICK_CELLS * field.spacing / field.length_unit
                _set(program, "u_brick_extent", tuple(brick))
            width, height = self.size
            max_samples = opts.max_samples(field)
            # a LIC volume runs no LIC loop: only the ray loop counts against the budget
            loop_steps = 0 if lic_volume is not None else opts.lic.lic_steps
            per_pass = self.samples_per_pass(loop_steps, max_samples)
            passes = -(-max_samples // per_pass)
            _set(program, "u_pass_samples", per_pass)
            band = 64 if progress is not None else height
            query = self._query
            ctx.finish()
            draw_start = time.perf_counter()
            with query:
                for k in range(passes):
                    target = self._fbos[k % 2]
                    self._accum[(k + 1) % 2].use(_UNITS["u_previous"])
                    _set(program, "u_first_sample", k * per_pass)
                    target.use()
                    for y0 in range(0, height, band):
                        rows = min(band, height - y0)
                        ctx.scissor = (0, y0, width, rows)
                        vao.render(moderngl.TRIANGLES, vertices=3)
                        if progress is not None:
                            ctx.finish()
                            self._callback(progress, k * height + y0 + rows, passes * height)
            ctx.finish()
            render_ms = (time.perf_counter() - draw_start) * 1e3
            if opts.empty_space == "layers":
                render_ms += layer_ms
            raw = target.read(components=4, dtype="f4")
        finally:  # however the draw ends (a progress callback may raise)
            ctx.scissor = None
            if volume_texture is not None:
                volume_texture.release()
        self.check_error()
        acc = np.frombuffer(raw, dtype=np.float32).reshape(height, width, 4)[::-1]
        pixels = composite(acc, opts.background)

        stats: dict[str, object] = {
            "render_ms": render_ms,
            "gpu_time_ms": query.elapsed / 1e6,
            "wall_time_ms": (time.perf_counter() - start) * 1e3,
            "gl_renderer": self._gl_info["GL_RENDERER"],
            "size": self.size,
            "passes": passes,
            "culling": opts.culling,
            "empty_space": opts.empty_space,
            "uploads": sorted((self.uploads - uploads_before).elements()),
        }
        if opts.counters:
            stats.update(self._read_counters())
        return Frame(pixels, stats)

    def _bind_render(
        self, program: moderngl.Program, field: VectorField, opts: RenderOptions
    ) -> None:
        width, height = self.size
        cam = opts.camera
        half_w, half_h = cam.half_extent(width / height)
        origin, unit = field.origin, field.length_unit
        textures = self._transfer_textures(opts.transfer)
        for name, tex in textures.items():
            tex.use(_UNITS[f"u_{name}"])
        self._jitter.use(_UNITS["u_jitter"])
        _set(program, "u_viewport", (float(width), float(height)))
        _set(program, "u_focal", tuple((cam.focal_point - origin) / unit))
        _set(program, "u_eye", tuple((cam.position - origin) / unit))
        _set(program, "u_half_right", tuple(cam.right * (half_w / unit)))
        _set(program, "u_half_up", tuple(cam.up * (half_h / unit)))
        _set(program, "u_forward", tuple(cam.forward))
        _set(program, "u_eye_distance", cam.distance / unit)
        _set(program, "u_ray_step", opts.ray_step / unit)
        _set(program, "u_max_samples", opts.max_samples(field))
        importance = opts.importance
        _set(program, "u_mag_map", importance.value_map(opts.transfer.value_range))
        if importance.is_volume:
            self._importance_texture(field, importance).use(_UNITS["u_importance"])
        light = opts.light
        _set(program, "u_light", light.coefficients)
        _set(program, "u_light_dir", light.direction or (0.0, 0.0, 0.0))
        _set(program, "u_inv_rho_std", 1.0 / opts.lic.rho_std)
        _set(program, "u_opacity_exponent", opts.opacity_exponent)
        _set(program, "u_ert", opts.early_termination)

    @_exclusive
    def probe(
        self, field: VectorField, points, *, gradient: bool = False, **lic_options
    ) -> np.ndarray:
        """Evaluate the LIC value rho at world points with the ray caster's GLSL code.

        Parameters
        ----------
        field : VectorField
        points : array_like, shape (N, 3)
            World positions ``(x, y, z)``. Outside the domain rho is the noise value there.
        gradient : bool, default False
            Also integrate the precomputed noise gradient along the same streamline, as
            ``lighting="gradient"`` does: ``LIC(grad N)``, per world length, which is
            ``grad rho`` for straight streamlines.
        **lic_options
            ``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``, ``kernel``, ``integrator``,
            ``texture_format``, ``interpolation``, ``noise_format``
            (:func:`lic3d.options.resolve_lic`).

        Returns
        -------
        ndarray, shape (N,) or with ``gradient`` (N, 4), float64
            rho at each point (unnormalised: the noise has unit variance before the LIC); with
            ``gradient`` the columns are ``(G_x, G_y, G_z, rho)``.

        Notes
        -----
        Any number of points works: they are drawn in chunks of at most 4M points (a 1024 x
        4096 target), each within the driver's texture size; the result does not depend on
        the chunking.
        """
        check_keywords("Renderer.probe", lic_options, LIC_KEYWORDS | {"gradient"})
        if not isinstance(gradient, bool):
            raise ValueError(f"gradient must be True or False; got {gradient!r}")
        out = self._points_pass(field, points, lic_options, trace=False, gradient=gradient)
        if gradient:
            out[:, :3] /= field.length_unit  # per local length -> per world length
        return out

    @_exclusive
    def lic_volume(self, field: VectorField, **lic_options) -> np.ndarray:
        """rho at every node of the field, shape (nz, ny, nx), float64 (see :meth:`probe`).

        The first step of the two-step pipeline (compute the LIC everywhere, then render it,
        ``render(field, lic_volume=...)``): its cost grows with the number of nodes, not with
        what the image shows.
        """
        check_keywords("Renderer.lic_volume", lic_options, LIC_KEYWORDS)
        lic = resolve_lic(field, **lic_options)
        nz, ny, nx = field.shape
        spacing, origin, unit = field.spacing, field.origin, field.length_unit

        def nodes(start: int, stop: int) -> np.ndarray:  # node i = (x, y, z) in C order
            i = np.arange(start, stop)
            xyz = np.column_stack([i % nx, (i // nx) % ny, i // (nx * ny)])
            return (xyz * spacing + origin - origin) / unit  # as probe() of the world nodes

        rho = self._evaluate(field, lic, nz * ny * nx, nodes, trace=False)
        return rho[:, 0].astype(np.float64).reshape(field.shape)

    @_exclusive
    def trace(self, field: VectorField, points, **lic_options) -> tuple[np.ndarray, np.ndarray]:
        """Follow the streamline forward from each point as the LIC does.

        Up to ``lic_steps`` steps of ``lic_step`` with the chosen ``integrator``, stopping where
        the LIC stops (domain exit, zero speed). Same keywords as :meth:`probe`.

        Returns
        -------
        end : ndarray, shape (N, 3), float64
            World position of the last point reached.
        steps : ndarray, shape (N,), int
            Steps taken (``lic_steps`` unless the trace stopped early).
        """
        check_keywords("Renderer.trace", lic_options, LIC_KEYWORDS)
        out = self._points_pass(field, points, lic_options, trace=True)
        return out[:, :3] * field.length_unit + field.origin, np.rint(out[:, 3]).astype(np.int64)

    def _points_pass(
        self, field: VectorField, points, lic_options: dict, *, trace: bool, gradient=False
    ) -> np.ndarray:
        """Probe (rho, or with ``gradient`` (G, rho)) or trace at world points, float64 (N,) or
        (N, 4), in box-local units."""
        lic = resolve_lic(field, **lic_options)
        if gradient:
            lic = lic.with_gradient()
        pts = check_points(points)
        origin, unit = field.origin, field.length_unit
        values = self._evaluate(
            field, lic, len(pts), lambda a, b: (pts[a:b] - origin) / unit, trace=trace
        )
        if not (trace or gradient):
            return values[:, 0].astype(np.float64)
        return values.astype(np.float64)

    def _evaluate(
        self,
        field: VectorField,
        lic: LicOptions,
        count: int,
        local_points: Callable[[int, int], np.ndarray],
        *,
        trace: bool,
    ) -> np.ndarray:
        """Run the probe shader on ``count`` points, ``local_points(start, stop)`` giving the
        box-local positions (stop - start, 3) of a chunk; returns float32 (count, 1 or 4).

        Fragment (x, y) of a chunk's target evaluates its point y * width + x, independently of
        the others, so the chunks give the values one draw would.
        """
        comps = 4 if trace or lic.gradient else 1
        out = np.empty((count, comps), dtype=np.float32)
        if count == 0:
            return out
        ctx = self.ctx
        max_side = int(self._gl_info.get("GL_MAX_TEXTURE_SIZE") or 16384)
        width = min(count, _PROBE_WIDTH, _PROBE_CHUNK, max_side)
        chunk = min(_PROBE_CHUNK, width * max_side)
        variant = Variant(
            "probe",
            lic.integrator,
            lic.texture_format,
            lic.interpolation,
            trace=trace,
            noise_format=lic.noise_format,
            gradient=lic.gradient,
        )
        program, vao = self._program(variant)
        self._bind_lic(program, field, lic)
        _set(program, "u_width", width)
        first = min(count, chunk)
        hint = "close other Renderers or free GPU memory"
        buffer = self._allocate(
            lambda: ctx.buffer(reserve=16 * first),
            f"probing {first} points needs {{bytes}} of GPU memory for them",
            16 * first,
            hint,
        )
        try:
            buffer.bind_to_storage_buffer(1)
            local = np.zeros((first, 4), dtype=np.float32)
            for start in range(0, count, chunk):
                n = min(chunk, count - start)
                height = -(-n // width)

                def make(height=height) -> dict[str, object]:
                    tex = self._allocate(
                        lambda: ctx.texture((width, height), comps, dtype="f4"),
                        f"the probe target ({width} x {height} x {comps} float32) needs "
                        f"{{bytes}} of GPU memory",
                        width * height * comps * 4,
                        hint,
                    )
                    return {"tex": tex, "fbo": ctx.framebuffer(color_attachments=[tex])}

                target, _ = self._probe_targets.fetch((width, height, comps), make)
                local[:n, :3] = local_points(start, start + n)
                buffer.write(memoryview(local[:n]).cast("B"))
                _set(program, "u_count", n)
                target["fbo"].use()
                vao.render(moderngl.TRIANGLES, vertices=3)
                raw = target["fbo"].read(components=comps, dtype="f4")
                out[start : start + n] = np.frombuffer(raw, np.float32).reshape(-1, comps)[:n]
        finally:
            buffer.release()
        self.check_error()
        return out


def render(field: VectorField, *, camera=None, size=(512, 512), **options) -> Frame:
    """Render ``field`` once with a temporary :class:`Renderer` (see :meth:`Renderer.render`).

    For several images of the same field use a ``Renderer``: it keeps the textures and compiled
    shaders between calls.

    Parameters
    ----------
    field : VectorField
    camera : Camera, optional
        Default ``Camera.orbit(field)`` (the whole field in view).
    size : int or (width, height), default (512, 512)
        Image size in pixels.
    **options
        See :meth:`Renderer.render`.
    """
    check_keywords("lic3d.render", options, _RENDER_CALL | {"size"})
    with Renderer(size=size) as renderer:
        return renderer.render(field, camera=camera, **options)
