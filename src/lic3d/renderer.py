"""The renderer: a thin facade over the GL session, its resources, programs and passes.

:class:`Renderer` owns one :class:`~lic3d.gpu.Session` (the EGL context and the thread rule),
its :class:`~lic3d.gpu.resources.Resources` (cached textures) and a
:class:`~lic3d.gpu.ProgramCache`; each public method validates its options
(:mod:`lic3d.options`) and runs a pass (:mod:`lic3d.passes`).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from . import _validate
from .boundary import wrap
from .derived import LocalLic
from .field import VectorField
from .frame import Frame
from .gpu import Gpu, ProgramCache, Resources, Session, current
from .gpu.session import exclusive
from .options import (
    LIC_KEYWORDS,
    RENDER_KEYWORDS,
    check_keywords,
    check_lic_volume,
    check_points,
    check_s_depth,
    resolve_lic,
    resolve_render,
)
from .passes.points import evaluate
from .passes.raycast import raycast, samples_per_pass
from .passes.slicing import slicing
from .sequence import pathline_frames as _pathline
from .sequence import time_step as _time_step
from .slices import SLICE_KEYWORDS as _SLICE_RENDER_KEYWORDS
from .slices import slice_options, slice_view

_RENDER_CALL = RENDER_KEYWORDS | {"progress", "lic_volume"}  # what Renderer.render takes
#: The render keywords of a standalone slice (:meth:`Renderer.slice`), besides its placement.
SLICE_KEYWORDS = LIC_KEYWORDS | _SLICE_RENDER_KEYWORDS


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
    lic3d.GLMemoryError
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
    render in parallel need a Renderer each. Processes too: EGL does not survive ``fork``, so a
    process forked after its parent used a Renderer gets a ``RuntimeError`` from any GL call;
    start worker processes with ``multiprocessing.get_context("spawn")``. The data objects a
    render reads (:class:`~lic3d.VectorField`, :class:`~lic3d.noise.NoiseTemplate`,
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
        self.session = Session()
        try:
            with current(self.session.ctx):
                self._check_size()
                self.programs = ProgramCache(self.session.ctx)
                self.resources = Resources(self.session, self.size, self.programs)
        except BaseException:
            self.session.close(lambda: self._release())
            raise

    def _check_size(self) -> None:
        info = self.session.info
        limits = [self.session.limit("GL_MAX_TEXTURE_SIZE", 16384)]
        limits += [int(v) for v in np.ravel(info.get("GL_MAX_VIEWPORT_DIMS") or [])]
        if max(self.size) > min(limits):
            raise ValueError(
                f"size must be at most {min(limits)} pixels per side for this GL driver "
                f"({info.get('GL_RENDERER')}); got {self.size}"
            )

    def _check_smaller(self, size) -> tuple[int, int]:
        w, h = _validate.size2("size", size)
        if w > self.size[0] or h > self.size[1]:
            raise ValueError(
                f"size must fit within the Renderer's size {self.size} (its image targets); got "
                f"{(w, h)}: make the Renderer as large as its largest image"
            )
        return w, h

    def _release(self) -> None:
        for part in ("programs", "resources"):
            if part in self.__dict__:
                getattr(self, part).release()

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        """Release every GPU resource and the context; calling it again does nothing.

        Called from another thread while a call runs, it waits for that call to return.
        """
        session = self.session
        with session.lock:
            session.check_not_in_callback("close")
            session.close(self._release)

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        # Best effort, also at interpreter exit. A call in progress keeps the renderer alive,
        # so the lock is free here; should it not be, give up rather than block.
        session = self.__dict__.get("session")
        if session is None or not session.lock.acquire(blocking=False):
            return
        try:
            if not session.in_callback:
                self.close()
        except Exception:
            pass
        finally:
            session.lock.release()

    @property
    def gpu(self) -> Gpu:
        """What the passes draw with (built at each call: ``programs`` may be replaced, as
        ``benchmarks/lic_loop.py`` does with a cache of edited shaders)."""
        return Gpu(self.session, self.resources, self.programs, self.size)

    @property
    def ctx(self):
        """The moderngl context (raises ``RuntimeError`` once closed)."""
        return self.session.ctx

    @property
    def info(self) -> dict[str, object]:
        """GL vendor, renderer, version and limits of the context."""
        return dict(self.session.info)

    @property
    def compiles(self) -> int:
        """Number of shader programs compiled so far."""
        return self.programs.compiles

    @property
    def uploads(self) -> Counter[str]:
        """Uploads so far, by kind (``field``, ``noise``, ``kernel``, ``transfer``, ...): a copy."""
        with self.session.lock:
            return Counter(self.resources.uploads)

    @property
    def allocations(self) -> Counter[str]:
        """GPU textures allocated so far, by kind (``field``): a copy. A new field of an
        evicted one's shape and format (the next time step) is written into that texture, so
        a sequence of same-shape fields allocates at most two."""
        with self.session.lock:
            return Counter(self.resources.allocations)

    @property
    def loop_budget(self) -> int | None:
        """Loop iterations one shader invocation may run (software rasterisers), or None."""
        return self.session.loop_budget

    @loop_budget.setter
    def loop_budget(self, value: int | None) -> None:
        self.session.loop_budget = value

    def samples_per_pass(self, lic_steps: int, max_samples: int) -> int:
        """Ray samples per pass: all of them, unless the driver caps loop iterations
        (:func:`lic3d.passes.raycast.samples_per_pass`)."""
        return samples_per_pass(self.loop_budget, lic_steps, max_samples)

    @exclusive
    def check_error(self) -> None:
        """Raise ``RuntimeError`` if the GL error flag is set."""
        self.session.check_error()

    # -- public API ---------------------------------------------------------------------------
    @exclusive
    def render(
        self,
        field: VectorField,
        *,
        camera=None,
        progress: Callable[[int, int], None] | None = None,
        lic_volume: np.ndarray | None = None,
        size=None,
        frame: int | None = None,
        **options,
    ) -> Frame:
        """Render ``field`` with inline LIC: ray casting, or texture slicing
        (``method="slicing"``, :mod:`lic3d.passes.slicing`).

        Parameters
        ----------
        field : VectorField or lic3d.FieldSequence
            A sequence renders its step ``frame`` (with ``lines="pathline"``, the LIC along
            the pathlines through that step's time).
        frame : int, optional
            The time step of a sequence.
        camera : Camera, optional
            Default ``Camera.orbit(field)``.
        size : int or (width, height), optional
            A smaller image than the renderer's own size (its default), drawn into the corner
            of the same targets: previews and thumbnails share the textures and shaders.
        lic_volume : ndarray, shape (nz, ny, nx), optional
            rho precomputed at the field's nodes (:meth:`lic_volume`): the ray caster then
            interpolates it instead of integrating the LIC at each sample. This is the two-step
            pipeline of earlier 3D LIC methods, kept to measure what on-the-fly LIC saves
            (``benchmarks/output_sensitivity.py``); its streaks are only as fine as the grid.
            The volume is uploaded at every call (arrays are mutable, so it is not cached).
        progress : callable(done, total), optional
            Called after each band of 64 rows of each pass with the rows done so far and the
            total (rows times passes); the image is then drawn band by band. With
            ``method="slicing"``: after groups of slabs, with the layers drawn so far and
            their number (the slabs on screen, and one for the opaque slices if any:
            ``stats["passes"]``).
        **options
            ``ray_step``, ``transfer`` (a TransferFunction or a preset name), ``colormap``,
            ``color_by``, ``color_range``, ``color_mode``, ``color_weight``, ``background``,
            ``jitter``, ``early_termination``, ``counters``, ``culling``, ``empty_space``,
            ``importance``, ``lighting``, ``light``, ``debug``, ``contrast``, ``contrast_limits``,
            ``contrast_tiles``, ``contrast_clip``, ``clip_planes``, ``clip_box``, ``slices``,
            ``clip_caps``, ``cap_mode``, ``obstacle_color``, ``method`` (``"raycast"`` or
            ``"slicing"``, the volume renderer), ``target_format`` (the slicing renderer's
            blending target) (:func:`lic3d.options.resolve_render`) and the LIC keywords
            ``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``, ``kernel``, ``integrator``,
            ``texture_format``, ``interpolation``, ``noise_format``, ``noise_mode``,
            ``normalize``, ``orientation``, ``boundary``, ``obstacles``
            (:func:`lic3d.options.resolve_lic`).

        Returns
        -------
        Frame
        """
        start = time.perf_counter()
        check_keywords("Renderer.render", options, _RENDER_CALL)
        field, sequence, k = _time_step(field, frame)
        opts = resolve_render(field, camera=camera, **options)
        pathline = _pathline(field, sequence, k, opts.lic)
        if pathline is not None and lic_volume is not None:
            raise ValueError(
                "lic_volume holds rho of one field; lines='pathline' integrates through time: "
                "pass one of them"
            )
        rho = check_lic_volume(lic_volume, field, opts.lighting, opts.debug)
        if rho is not None and len(opts.slices):
            raise ValueError(
                f"slices and clip_caps need the inline LIC; got lic_volume with "
                f"{len(opts.slices)} slice(s): pass lic_volume=None or no slices"
            )
        options_ms = (time.perf_counter() - start) * 1e3
        gpu = self.gpu
        if size is not None:
            gpu = dataclasses.replace(gpu, size=self._check_smaller(size))
        if opts.method == "slicing":
            if rho is not None:
                raise ValueError(
                    "lic_volume is the ray caster's two-step comparison; method='slicing' "
                    "evaluates the LIC inline: pass method='raycast' with it"
                )
            image = slicing(gpu, field, opts, progress=progress, start=start, pathline=pathline)
        else:
            image = raycast(
                gpu,
                field,
                opts,
                lic_volume=rho,
                progress=progress,
                start=start,
                pathline=pathline,
            )
        image.stats["prepare_ms"] = {"options": options_ms, **image.stats["prepare_ms"]}
        return image

    @exclusive
    def slice(
        self,
        field: VectorField,
        *,
        origin=None,
        normal=None,
        axis: str | None = None,
        position: float | None = None,
        size=None,
        extent=None,
        mode: str = "volume",
        **options,
    ) -> Frame:
        """The 2D LIC image of one plane through ``field`` (:mod:`lic3d.slices`).

        Rendered by the ray caster's shader: an orthographic camera looks along ``-normal`` at
        the plane, which is an opaque slice in an otherwise empty scene (no volume sample: one
        LIC per pixel inside the box, ``Frame.stats["lic_evaluations"]`` with ``counters``).
        Pixel ``(row, col)`` shows the point :func:`lic3d.slices.pixel_points` gives; pixels
        outside the box are transparent (the background).

        Parameters
        ----------
        field : VectorField
        origin : (3,) floats, optional
            A point of the plane, world units; default the box centre.
        normal : (3,) floats, optional
            The plane's normal (any length). Or ``axis``.
        axis : {"x", "y", "z"}, optional
            The plane perpendicular to this axis, at ``position``.
        position : float in [0, 1], optional
            With ``axis``: where along it, a fraction of the box (default 0.5, the middle).
        size : None, int or (width, height), optional
            Pixels. None: the longer side 512, the other one following the rectangle's aspect
            ratio; an int: that longer side; a pair: exactly that (square pixels, the whole
            rectangle in view, centred).
        extent : (width, height), optional
            World size of the rectangle shown, centred on the plane's cross-section with the
            box; default that cross-section's bounding rectangle in the image axes (a z slice
            shows x to the right and y up, an x slice y and z, a y slice -x and z; other planes
            z up, or y for planes facing z).
        mode : {"volume", "surface"}, default "volume"
            ``"volume"``: rho of the 3D streamline through each point (``probe`` at the
            plane's points); ``"surface"``: the LIC of the field less its normal component.
        **options
            ``transfer``, ``colormap``, ``color_by``, ``color_range``, ``color_mode``,
            ``color_weight``, ``importance``, ``background``, ``counters``, ``contrast``,
            ``contrast_limits``, ``contrast_tiles``, ``contrast_clip`` and the LIC keywords
            (:meth:`render`). The colour is the slice colour of a render (not lit).

        Returns
        -------
        Frame
            ``size`` pixels.
        """
        start = time.perf_counter()
        check_keywords("Renderer.slice", options, SLICE_KEYWORDS)
        view = slice_view(
            field, origin=origin, normal=normal, axis=axis, position=position, size=size,
            extent=extent, mode=mode,
        )  # fmt: skip
        opts = slice_options(field, view, options)
        gpu, targets = dataclasses.replace(self.gpu, size=view.size), None
        if view.size[0] > self.size[0] or view.size[1] > self.size[1]:  # targets of its own
            targets = self._targets(view.size)
        return raycast(gpu, field, opts, start=start, targets=targets)

    def _targets(self, size: tuple[int, int]) -> tuple[list, list]:
        """Ping-pong targets of another image size (the last one kept)."""
        ctx = self.session.ctx

        def make() -> dict[str, object]:
            made: dict[str, object] = {}
            for k in range(2):
                made[f"tex{k}"] = tex = self.session.allocate(
                    lambda: ctx.texture(size, 4, dtype="f4"),
                    f"a slice of {size[0]} x {size[1]} pixels needs {{bytes}} of GPU memory",
                    2 * size[0] * size[1] * 16,
                    "choose a smaller size",
                )
                made[f"fbo{k}"] = ctx.framebuffer(color_attachments=[tex])
            return made

        made, _ = self.resources.cached("slice targets", size, make, capacity=1)
        return [made["fbo0"], made["fbo1"]], [made["tex0"], made["tex1"]]

    @exclusive
    def probe(
        self,
        field: VectorField,
        points,
        *,
        gradient: bool = False,
        s_depth=None,
        frame: int | None = None,
        **lic_options,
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
        s_depth : float or array_like, shape (N,), optional
            With ``noise_mode="adaptive"``: the footprint ratio ``s`` of each point (the pixel
            footprint there over the noise voxel, as the ray caster computes it from the
            camera; below 1 counts as 1, the default). It picks the noise levels and scales
            the LIC step by ``s``.
        **lic_options
            ``noise``, ``noise_scale``, ``lic_steps``, ``lic_step``, ``kernel``, ``integrator``,
            ``texture_format``, ``interpolation``, ``noise_format``, ``noise_mode``,
            ``normalize``, ``orientation``, ``boundary``, ``obstacles``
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
        field, sequence, k = _time_step(field, frame)
        lic = resolve_lic(field, **lic_options)
        if gradient:
            lic = lic.with_gradient()
        pathline = _pathline(field, sequence, k, lic)
        values = self._at_points(
            field, lic, points, trace=False, s_depth=s_depth, pathline=pathline
        )
        values = values.astype(np.float64)
        if not gradient:
            return values[:, 0]
        values[:, :3] /= LocalLic.of(field, lic).unit  # per local length -> per world length
        return values

    @exclusive
    def lic_volume(self, field: VectorField, **lic_options) -> np.ndarray:
        """rho at every node of the field, shape (nz, ny, nx), float64 (see :meth:`probe`).

        The first step of the two-step pipeline (compute the LIC everywhere, then render it,
        ``render(field, lic_volume=...)``): its cost grows with the number of nodes, not with
        what the image shows.
        """
        check_keywords("Renderer.lic_volume", lic_options, LIC_KEYWORDS)
        lic = resolve_lic(field, **lic_options)
        nz, ny, nx = field.shape
        local, spacing = LocalLic.of(field, lic), field.spacing

        def nodes(start: int, stop: int) -> np.ndarray:  # node i = (x, y, z) in C order
            i = np.arange(start, stop)
            ijk = np.column_stack([i % nx, (i // nx) % ny, i // (nx * ny)])
            return local.to_local(ijk * spacing + local.origin)  # as probe() of the nodes

        rho = evaluate(self.gpu, field, lic, nz * ny * nx, nodes, trace=False)
        return rho[:, 0].astype(np.float64).reshape(field.shape)

    @exclusive
    def trace(
        self, field: VectorField, points, *, frame: int | None = None, **lic_options
    ) -> tuple[np.ndarray, np.ndarray]:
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
        field, sequence, k = _time_step(field, frame)
        lic = resolve_lic(field, **lic_options)
        pathline = _pathline(field, sequence, k, lic)
        out = self._at_points(field, lic, points, trace=True, pathline=pathline)
        end = LocalLic.of(field, lic).to_world(out[:, :3])
        return end, np.rint(out[:, 3]).astype(np.int64)

    def _at_points(
        self, field: VectorField, lic, points, *, trace: bool, s_depth=None, pathline=None
    ) -> np.ndarray:
        """The probe pass at world ``points`` (N, 3), with footprint ratios ``s_depth`` (N,)
        or None: float32 (N, 1 or 4), box-local units."""
        pts = check_points(points, field)
        s = check_s_depth(s_depth, len(pts), lic.noise_mode)
        local = LocalLic.of(field, lic)

        def chunk(a: int, b: int) -> np.ndarray:
            # wrapped into the period in float64: float32 holds far points too coarsely
            p = wrap(local.to_local(pts[a:b]), local.extent, local.periodic)
            return p if s is None else np.column_stack([p, s[a:b]])

        return evaluate(self.gpu, field, lic, len(pts), chunk, trace=trace, pathline=pathline)

    @exclusive
    def render_frames(
        self,
        field: VectorField,
        *,
        cameras=None,
        phases=None,
        fps: float = 12.0,
        progress=None,
        **options,
    ):
        """Render a sweep of frames, in order, with this renderer (uploads and compiles happen
        for the first frame only).

        Parameters
        ----------
        field : VectorField or lic3d.FieldSequence
            A sequence renders one frame per time step, with one importance value range over
            all of them (:meth:`lic3d.FieldSequence.value_range`) unless ``transfer`` has its
            own, and one colour range for a named ``color_by`` scalar (the speed, a component,
            ``"lambda2"``, ``"q"``: :meth:`lic3d.FieldSequence.color_range`) unless
            ``color_range`` is given.
        cameras : sequence of Camera, optional
            One per frame (e.g. :func:`lic3d.animation.orbit`).
        phases : sequence of float, radians, optional
            One per frame: the phase of a ripple kernel (:func:`lic3d.kernels.ripple`, the
            ``kernel=`` given or the default one), which makes a steady flow move
            (:func:`lic3d.animation.phases`: a seamless loop). With ``cameras``, one length.
        fps : float, default 12
            The frame rate the returned animation is saved and shown at.
        progress : None, bool or callable(done, total)
            None: a tqdm bar when tqdm is installed and stderr is a terminal; True: always
            (tqdm, or a line on stderr); False: none; a callable is called after each frame.
        **options
            The render keywords of :meth:`render` (``camera`` when ``cameras`` is not given).

        Returns
        -------
        lic3d.animation.Animation
            The frames (:class:`Frame`), with ``save(path)`` (GIF, APNG, WebP, MP4).
        """
        from .animation import render_frames

        return render_frames(
            self, field, cameras=cameras, phases=phases, fps=fps, progress=progress, **options
        )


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
