"""An interactive notebook viewer: sliders for the camera, a clipping plane and time.

``lic3d.viewer(field, **options)`` (this module's :func:`viewer`) returns a :class:`Viewer`;
showing it in a notebook (its last line, or ``display(v)``) draws an image and sliders
(ipywidgets, ``pip install 'lic3d[notebook]'``). Rendering is progressive and never queues up:

- a slider change records the new state and wakes a worker thread; changes that arrive while
  the worker is busy replace each other, so a fast drag renders only the latest state
  (the superseded ones count as ``stats["dropped"]``);
- the worker first renders a quick preview (``coarse`` times fewer pixels per side, twice the
  ray step: about ``2 coarse^2`` times less work), shows it scaled up, and, once no change has
  come for ``settle`` seconds, the full image; a change during the full image aborts it at the
  next band of 64 rows (``method="slicing"``: the next of 32 groups of slabs;
  ``stats["aborted"]``), while a preview always completes (during a
  long drag the previews are what shows). Both draw in bands: moderngl holds Python's GIL
  while the driver draws, and between bands the notebook's own thread takes slider events;
- one :class:`~lic3d.Renderer` serves every update (the preview is drawn into a corner of its
  targets), so only the first update uploads anything.

The viewer's logic works without a browser or ipywidgets: :meth:`Viewer.set` and
:meth:`Viewer.process` (``threaded=False``) drive it directly, as the tests do.
"""

from __future__ import annotations

import io
import threading
from collections import Counter
from collections.abc import Callable

import numpy as np
from PIL import Image

from . import _validate
from .boundary import framed
from .camera import Camera
from .field import VectorField
from .frame import Frame
from .sequence import FieldSequence

__all__ = ["Viewer", "viewer"]

#: The slider state a viewer starts from: orbit angles (degrees), distance (times the
#: default framing distance), clip (0: nothing cut, 1: everything; a plane facing the camera)
#: and the time step of a sequence.
DEFAULT_STATE = {"azimuth": 30.0, "elevation": 20.0, "distance": 1.0, "clip": 0.0, "time": 0}
_RANGES = {
    "azimuth": (0.0, 360.0),  # the slider's; set() takes any angle
    "elevation": (-90.0, 90.0),
    "distance": (0.2, 5.0),
    "clip": (0.0, 1.0),
}


class _Stale(Exception):
    """Raised from a full render's progress callback once a newer state exists."""


class Viewer:
    """A progressive, interactive view of a field (see :mod:`lic3d.viewing`).

    Parameters
    ----------
    field : VectorField or FieldSequence
        A sequence adds a time slider; its frames share one value range
        (:meth:`lic3d.FieldSequence.value_range`, computed once here).
    size : int or (int, int), default 512
        Pixels of the full image.
    coarse : int, default 2
        The preview has ``coarse`` times fewer pixels per side (and twice the ray step).
    settle : float, default 0.25
        Seconds without a change before the full image is rendered.
    threaded : bool, default True
        Render on a worker thread (the notebook stays responsive). False: nothing renders
        until :meth:`process` is called (for scripts and tests).
    **options
        Render keywords (:meth:`lic3d.Renderer.render`), except ``camera`` and
        ``clip_planes``, which the sliders set.
    """

    def __init__(
        self,
        field: VectorField | FieldSequence,
        *,
        size=512,
        coarse: int = 2,
        settle: float = 0.25,
        threaded: bool = True,
        **options,
    ) -> None:
        from .animation import _shared_ranges
        from .options import RENDER_KEYWORDS, check_keywords, resolve_render
        from .renderer import Renderer

        if not isinstance(field, (VectorField, FieldSequence)):
            raise ValueError(
                f"field must be a lic3d.VectorField or lic3d.FieldSequence; got "
                f"{type(field).__name__}"
            )
        for name in ("camera", "clip_planes"):
            if name in options:
                raise ValueError(f"{name} is set by the viewer's sliders; do not pass {name}=")
        # progress is the viewer's own (its bands); the rest is checked here, not on the worker
        check_keywords("lic3d.viewer", options, RENDER_KEYWORDS | {"lic_volume"})
        self.size = _validate.size2("size", size)
        self.coarse = _validate.integer("coarse", coarse, low=1, high=16)
        self.settle = _validate.real("settle", settle, low=0.0, high=60.0)
        if not isinstance(threaded, bool):
            raise ValueError(f"threaded must be True or False; got {threaded!r}")
        self.sequence = field if isinstance(field, FieldSequence) else None
        self.options = _shared_ranges(self.sequence, options) if self.sequence else options
        first = self.sequence[0] if self.sequence is not None else field
        resolved = resolve_render(
            first, **{k: v for k, v in self.options.items() if k != "lic_volume"}
        )
        self._field = field
        self._coarse_step = 2.0 * resolved.ray_step
        self._boundary = options.get("boundary", "clamp")
        self._framing = resolved.camera  # render's default: the box it draws
        self.renderer = Renderer(size=self.size)
        self.stats: Counter[str] = Counter()
        self.state = dict(DEFAULT_STATE)
        self.frame: Frame | None = None  # the last full image
        self.image: Image.Image | None = None  # what is shown (preview or full)
        self.on_image: Callable[[Image.Image, str], None] | None = None
        self.error: Exception | None = None  # the last render's error (threaded)
        self._widget = None
        self._lock = threading.Condition()
        self._generation = 0  # of the latest state
        self._taken = 0  # the generation the worker last started on
        self._shown = 0  # the generation whose full image is shown (0: none asked yet)
        self._closed = False
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="lic3d-viewer", daemon=True)
            self._thread.start()
        self.set()  # the first image

    # -- state --------------------------------------------------------------------------------
    def set(self, **changes) -> None:
        """Change the view: ``azimuth``, ``elevation`` (degrees), ``distance`` (times the
        default), ``clip`` (0 to 1), ``time`` (a sequence's step index). Returns at once; the
        worker (or :meth:`process`) renders the latest state."""
        for name, value in changes.items():
            if name == "time":
                n = len(self.sequence) if self.sequence is not None else 1
                changes[name] = _validate.integer("time", value, low=0, high=n - 1)
            elif name == "azimuth":
                changes[name] = _validate.real(name, value)
            elif name in _RANGES:
                lo, hi = _RANGES[name]
                changes[name] = _validate.real(name, value, low=lo, high=hi)
            else:
                allowed = ", ".join(DEFAULT_STATE)
                raise ValueError(f"the viewer's state has {allowed}; got {name!r}")
        with self._lock:
            self.state.update(changes)
            self._generation += 1
            self.stats["requests"] += 1
            self._lock.notify_all()

    def camera(self, state: dict | None = None) -> Camera:
        """The camera of a state (default the current one)."""
        s = self.state if state is None else state
        return Camera.orbit(
            framed(self._field_at(s), self._boundary),
            azimuth=s["azimuth"],
            elevation=s["elevation"],
            distance=s["distance"] * self._framing.distance,
        )

    def render_options(self, state: dict | None = None) -> dict:
        """The keywords of the full render of a state: the options, its camera and its clip."""
        s = self.state if state is None else state
        cam = self.camera(s)
        opts = dict(self.options, camera=cam)
        if s["clip"] > 0.0:
            field = self._field_at(s)
            box = framed(field, self._boundary)
            lo, hi = np.asarray(getattr(box, "bounds", box), dtype=np.float64)
            radius = 0.5 * float(np.linalg.norm(hi - lo))
            point = 0.5 * (lo + hi) + cam.forward * radius * (2.0 * s["clip"] - 1.0)
            opts["clip_planes"] = [(point, -cam.forward)]  # removes the side facing the eye
        return opts

    def _field_at(self, state: dict) -> VectorField:
        return self._field if self.sequence is None else self.sequence[state["time"]]

    # -- rendering ----------------------------------------------------------------------------
    def process(self) -> bool:
        """Render the latest state if it is not shown yet: the preview, then (if no newer
        state came meanwhile and, threaded, within ``settle`` seconds) the full image.
        Returns whether it rendered anything."""
        with self._lock:
            generation = self._generation
            if generation == self._shown or self._closed:
                return False
            self.stats["dropped"] += max(0, generation - self._taken - 1)
            self._taken = generation
            state = dict(self.state)
        field = self._field_at(state)
        opts = self.render_options(state)
        w, h = self.size
        small = (max(1, w // self.coarse), max(1, h // self.coarse))
        if self.coarse > 1:
            self.stats["coarse"] += 1
            preview = self._render(
                field, dict(opts, ray_step=self._coarse_step, size=small), generation, abort=False
            )
            if preview is None:  # closed meanwhile
                return True
            self._show(preview.to_image().resize(self.size, Image.Resampling.BILINEAR), "coarse")
            if self._newer(generation, wait=self._thread is not None):
                return True
        self.stats["full"] += 1
        frame = self._render(field, opts, generation)
        if frame is not None:
            self.stats["images"] += 1  # full images completed and shown
            self.frame = frame
            self._show(frame.to_image(), "full")
            with self._lock:
                self._shown = generation
                self._lock.notify_all()
        return True

    def _newer(self, generation: int, *, wait: bool) -> bool:
        """Whether a newer state exists (or the viewer was closed), waiting up to ``settle``
        seconds for one."""
        with self._lock:
            if wait and self.settle > 0:
                self._lock.wait_for(
                    lambda: self._closed or self._generation != generation, self.settle
                )
            return self._closed or self._generation != generation

    def _render(self, field, opts: dict, generation: int, abort: bool = True) -> Frame | None:
        """A render of ``generation``'s state, drawn in bands of rows; with ``abort``, None if
        a newer state arrived while it was drawn (stopped at the next band). The bands also let
        other threads run (moderngl holds the GIL while the driver draws), so slider events
        keep arriving. Previews are not aborted by newer states: during a long drag they are
        what shows. Either is aborted (None) once :meth:`close` has been called."""

        def stale(done: int, total: int) -> None:
            if self._closed or (abort and self._generation != generation):
                raise _Stale

        try:
            return self.renderer.render(field, progress=stale, **opts)
        except _Stale:
            self.stats["aborted"] += 1
            return None

    def _show(self, image: Image.Image, kind: str) -> None:
        self.image = image
        if self._widget is not None:
            buf = io.BytesIO()
            image.save(buf, format="PNG")
            self._widget.children[0].value = buf.getvalue()
        if self.on_image is not None:
            self.on_image(image, kind)

    def _run(self) -> None:
        while True:
            with self._lock:
                self._lock.wait_for(lambda: self._closed or self._generation != self._shown)
                if self._closed:
                    return
            try:
                self.process()
            except Exception as exc:  # keep serving; viewer.error and stats['errors'] tell
                self.stats["errors"] += 1
                self.error = exc
                with self._lock:
                    # do not retry the failed state forever, but do render one set meanwhile
                    self._shown = max(self._shown, self._taken)
                    self._lock.notify_all()

    def wait(self, timeout: float = 60.0) -> bool:
        """Block until the latest state's full image is shown (True), or ``timeout`` passes or
        the viewer is closed with a change not shown (False)."""
        if self._thread is None:
            while self.process():
                pass
            return self._shown == self._generation  # False once closed with a change pending
        with self._lock:
            self._lock.wait_for(lambda: self._closed or self._shown == self._generation, timeout)
            return self._shown == self._generation

    def close(self) -> None:
        """Stop the worker (a render in progress stops at its next band) and release the
        renderer."""
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=60)  # (from the worker itself: it stops on return)
        self.renderer.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- widgets ------------------------------------------------------------------------------
    @property
    def widget(self):
        """The ipywidgets box: the image, then one slider per state entry (a time slider only
        for a sequence). Needs ipywidgets."""
        if self._widget is None:
            try:
                import ipywidgets as w
            except ImportError as exc:
                raise ImportError(
                    "the viewer's widgets need ipywidgets: pip install 'lic3d[notebook]'"
                ) from exc
            image = w.Image(format="png", width=self.size[0], height=self.size[1])
            sliders = []
            for name, (lo, hi) in _RANGES.items():
                step = 0.01 if name == "clip" else (0.05 if name == "distance" else 1.0)
                s = w.FloatSlider(
                    value=self.state[name],
                    min=lo,
                    max=hi,
                    step=step,
                    description=name,
                    continuous_update=True,
                )
                sliders.append(s)
            if self.sequence is not None:
                sliders.append(
                    w.IntSlider(
                        value=self.state["time"],
                        min=0,
                        max=len(self.sequence) - 1,
                        description="time",
                        continuous_update=True,
                    )
                )
            for s in sliders:
                s.observe(lambda change, s=s: self.set(**{s.description: change["new"]}), "value")
            self._widget = w.VBox([image, *sliders])
            if self.image is not None:
                self._show(self.image, "full" if self.frame is not None else "coarse")
        return self._widget

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.widget)

    def __repr__(self) -> str:
        s = self.state
        return (
            f"Viewer({self.size[0]}x{self.size[1]}, azimuth {s['azimuth']:g}, elevation "
            f"{s['elevation']:g}, {dict(self.stats)})"
        )


def viewer(field: VectorField | FieldSequence, **options) -> Viewer:
    """An interactive, progressive view of ``field`` in a notebook (:class:`Viewer`)."""
    return Viewer(field, **options)
