"""Animations: frame sweeps over cameras and kernel phases, written as GIF, APNG, WebP or MP4.

A sweep renders one frame per step with one :class:`~lic3d.Renderer`, so only the first frame
uploads the field and compiles shaders:

- camera paths (:func:`orbit`: a turn around the field);
- flow animation of a steady field (:func:`phases`): the LIC kernel is a ripple
  (:func:`lic3d.kernels.ripple`) whose phase moves the streaks' brightness downstream; ``N``
  phases ``2 pi k / N`` loop seamlessly, the last frame flowing into the first.

:func:`animate` does both and writes the file; :class:`Animation` holds the frames, saves them
(:meth:`Animation.save`) and shows itself in a notebook as an animated PNG (``_repr_png_``).
MP4 needs ``imageio`` with its ffmpeg plugin (``pip install 'lic3d[video]'``); progress bars
use ``tqdm`` when it is installed and stderr is a terminal.
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image

from . import _validate, kernels
from .boundary import framed
from .camera import Camera
from .field import VectorField
from .frame import Frame, _replace_atomically, over, to_uint8
from .sequence import FieldSequence

if TYPE_CHECKING:
    from .renderer import Renderer

__all__ = [
    "ANIMATION_FORMATS",
    "MOTIONS",
    "Animation",
    "animate",
    "loop_step",
    "orbit",
    "phases",
    "render_frames",
    "save",
]

#: File endings :meth:`Animation.save` writes, and their format.
ANIMATION_FORMATS: dict[str, str] = {
    ".gif": "GIF",
    ".png": "PNG",
    ".apng": "PNG",
    ".webp": "WEBP",
    ".mp4": "MP4",
}
#: What :func:`animate` moves: the camera, the flow (kernel phase) or both at once.
MOTIONS: tuple[str, ...] = ("orbit", "flow", "both")
#: The most frames one sweep renders (a guard against a typo costing hours).
MAX_FRAMES = 100_000

Progress = Callable[[int, int], None]


def orbit(
    field: VectorField,
    frames: int = 36,
    *,
    elevation: float = 20.0,
    azimuth: float = 30.0,
    turns: float = 1.0,
    boundary="clamp",
    **camera_options,
) -> list[Camera]:
    """Cameras of ``frames`` equal steps around the field, :meth:`lic3d.Camera.orbit` at
    azimuths ``azimuth + 360 turns k / frames`` degrees (k = 0 .. frames - 1): a whole turn
    loops seamlessly. ``boundary`` frames the box a render with that ``boundary=`` draws (one
    spacing longer on a periodic axis, :func:`lic3d.boundary.framed`). ``camera_options``
    (``distance``, ``fov``, ``projection``) go to :meth:`~lic3d.Camera.orbit`."""
    n = _validate.integer("frames", frames, low=1, high=MAX_FRAMES)
    turns = _validate.real("turns", turns)
    az0 = _validate.real("azimuth", azimuth)
    box = framed(field, boundary)
    return [
        Camera.orbit(
            box, azimuth=az0 + 360.0 * turns * k / n, elevation=elevation, **camera_options
        )
        for k in range(n)
    ]


def phases(frames: int = 24) -> np.ndarray:
    """Kernel phases ``2 pi k / frames`` (k = 0 .. frames - 1), radians, shape (frames,): one
    ripple period, so the animation loops (frame ``frames`` would be frame 0)."""
    n = _validate.integer("frames", frames, low=1, high=MAX_FRAMES)
    return 2.0 * np.pi * np.arange(n) / n


class Animation(Sequence):
    """Frames in order with a frame rate; a sequence of :class:`~lic3d.Frame`.

    Parameters
    ----------
    frames : sequence of Frame
        All of one size.
    fps : float, default 12
        Frames per second, in (0, 100].
    """

    def __init__(self, frames: Sequence[Frame], fps: float = 12.0) -> None:
        frames = list(frames)
        if not frames or not all(isinstance(f, Frame) for f in frames):
            raise ValueError(
                f"frames must be a non-empty sequence of lic3d.Frame; got {_validate._show(frames)}"
            )
        sizes = {f.size for f in frames}
        if len(sizes) != 1:
            raise ValueError(f"frames must all have one size; got sizes {sorted(sizes)}")
        self.frames = frames
        self.fps = _validate.real("fps", fps, low=0.0, high=100.0, low_open=True)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i):
        return self.frames[i]

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.frames[0].size

    def save(self, path: str | os.PathLike, *, background=None, loop: bool = True) -> None:
        """Write the animation; the format follows the suffix (:data:`ANIMATION_FORMATS`).

        ``.png``/``.apng`` (animated PNG) and ``.webp`` keep the alpha channel; GIF (one
        256-colour palette per frame) and MP4 (H.264 through imageio's ffmpeg, ``lic3d[video]``)
        are composited over ``background`` (default black). Written next to ``path`` and renamed
        onto it, as :meth:`lic3d.Frame.save`. ``loop``: play forever (GIF, PNG, WebP).
        """
        save(self.frames, path, fps=self.fps, background=background, loop=loop)

    def _repr_png_(self) -> bytes:
        """An animated PNG: notebooks show it as an image, browsers play it."""
        buf = io.BytesIO()
        _write_pillow(buf, self.frames, "PNG", self.fps, None, True)
        return buf.getvalue()

    def __repr__(self) -> str:
        w, h = self.size
        return f"Animation({len(self)} frames, {w}x{h}, {self.fps:g} fps)"


def _format(path) -> str:
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValueError(
            f"path must end in one of {', '.join(ANIMATION_FORMATS)} (an animation); got "
            f"{os.fspath(path)!r}"
        )
    return ANIMATION_FORMATS[suffix]


def _images(frames: Sequence[Frame], background, keep_alpha: bool) -> list[Image.Image]:
    from .options import resolve_background

    if keep_alpha and background is None:
        return [f.to_image() for f in frames]
    _check_file("PNG" if keep_alpha else "GIF", background)
    bg = resolve_background("black" if background is None else background)
    images = [Image.fromarray(to_uint8(over(f.pixels, bg))) for f in frames]
    return images if keep_alpha else [im.convert("RGB") for im in images]


def _write_pillow(file, frames, fmt: str, fps: float, background, loop: bool) -> None:
    keep_alpha = fmt != "GIF"
    images = _images(frames, background, keep_alpha)
    if fmt == "GIF":
        images = [im.quantize(256, method=Image.Quantize.MEDIANCUT) for im in images]
    options: dict[str, Any] = {"duration": max(1, round(1000.0 / fps))}
    if loop:
        options["loop"] = 0
    elif fmt != "GIF":  # Pillow's APNG and WebP loop forever unless given a play count
        options["loop"] = 1
    if fmt == "WEBP":
        options["lossless"] = True
    images[0].save(file, format=fmt, save_all=True, append_images=images[1:], **options)


def save(
    frames: Sequence[Frame],
    path: str | os.PathLike,
    *,
    fps: float | None = None,
    background=None,
    loop: bool = True,
) -> None:
    """Write ``frames`` as an animation (see :meth:`Animation.save`) at ``fps`` frames per
    second (default: an :class:`Animation`'s own, else 12)."""
    if fps is None:
        fps = frames.fps if isinstance(frames, Animation) else 12.0
    anim = Animation(frames, fps)
    fmt = _format(path)
    if fmt == "MP4":
        _write_mp4(path, anim.frames, anim.fps, background)
        return
    _check_file(fmt, background)  # a bad background before any work
    _replace_atomically(
        path, lambda file: _write_pillow(file, anim.frames, fmt, anim.fps, background, loop)
    )


def _imageio():
    try:
        import imageio.v3 as iio
    except ImportError as exc:
        raise ImportError(
            "writing .mp4 needs imageio with ffmpeg: pip install 'lic3d[video]' (or save as "
            ".gif, .png or .webp, which need nothing more)"
        ) from exc
    return iio


def _check_file(fmt: str, background) -> None:
    """What writing ``fmt`` over ``background`` needs, checked before frames are made: an
    opaque background for GIF and MP4, imageio for MP4."""
    from .options import resolve_background

    if fmt == "MP4":
        _imageio()
    bg = resolve_background("black" if background is None else background)
    if fmt in ("GIF", "MP4") and bg[3] < 1.0:
        raise ValueError(
            f"background must be an opaque colour for a format without alpha (GIF, MP4); got "
            f"{background!r} (save as .png or .webp to keep transparency)"
        )


def _write_mp4(path, frames, fps: float, background) -> None:
    iio = _imageio()
    images = np.stack([np.asarray(im) for im in _images(frames, background, False)])
    h, w = images.shape[1:3]
    if h % 2 or w % 2:  # H.264 in yuv420p needs even sizes
        images = np.pad(images, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)), mode="edge")

    # even sizes (padded above) suffice for H.264; no rescale to 16-pixel macro blocks
    data = iio.imwrite(
        "<bytes>",
        images,
        extension=".mp4",
        plugin="FFMPEG",
        fps=fps,
        codec="libx264",
        macro_block_size=1,
    )
    _replace_atomically(path, lambda file: file.write(data))


def _progress(progress, total: int) -> tuple[Progress | None, Callable[[], None]]:
    """``progress=`` of a sweep: None (a tqdm bar when tqdm is installed and stderr is a
    terminal), False (none), True (tqdm, else a line on stderr) or a callable(done, total)."""
    if progress is False:
        return None, lambda: None
    if callable(progress) and not isinstance(progress, bool):
        return progress, lambda: None
    if progress is not None and progress is not True:
        raise ValueError(
            f"progress must be None, True, False or a callable(done, total); got "
            f"{_validate._show(progress)}"
        )
    if progress is None and not sys.stderr.isatty():
        return None, lambda: None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        if progress is None:
            return None, lambda: None

        def line(done: int, n: int) -> None:
            sys.stderr.write(f"\rframe {done}/{n}")
            sys.stderr.flush()

        def end() -> None:
            sys.stderr.write("\n")

        return line, end
    bar = tqdm(total=total, unit="frame", file=sys.stderr)
    return (lambda done, n: bar.update(done - bar.n)), bar.close


def _sweep(cameras, phase_list, options: dict, frames: int | None = None) -> list[dict]:
    """The options of each frame: its camera and its kernel (``frames``: a sequence's)."""
    n = frames
    for name, values in (("cameras", cameras), ("phases", phase_list)):
        if values is not None:
            if len(values) == 0:
                raise ValueError(f"{name} must not be empty; got an empty sequence")
            if n is not None and len(values) != n:
                given = f"{n} time steps" if frames is not None else f"{n} cameras"
                raise ValueError(
                    f"cameras, phases and a sequence's time steps must have one length (one of "
                    f"each per frame); got {given} and {len(values)} {name}"
                )
            n = len(values)
    if n is None:
        raise ValueError(
            "give cameras=, phases= or a FieldSequence: what changes from frame to frame"
        )
    _validate.integer("frames", n, high=MAX_FRAMES)
    base = kernels.Ripple()
    if phase_list is not None:
        kernel = options.get("kernel")
        if kernel is not None and not isinstance(kernel, kernels.Ripple):
            raise ValueError(
                f"phases animate a ripple kernel (lic3d.kernels.ripple); got kernel="
                f"{_validate._show(kernel)}: pass kernel=lic3d.kernels.ripple(waves=...) or none"
            )
        base = kernel if kernel is not None else base
        if base.waves == 0.0:
            raise ValueError(
                f"kernel must have waves > 0 for phases to move it (waves=0 is the plain Hann "
                f"window: every frame alike); got lic3d.kernels.ripple(waves={base.waves:g})"
            )
        steps = options.get("lic_steps")
        if isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and steps < 2:
            raise ValueError(
                f"lic_steps must be at least 2 for phases to move the ripple (its window is 0 "
                f"at the ends: 0 or 1 steps weigh the centre alone, every frame alike); got "
                f"{steps}"
            )
        phase_list = [_validate.real("phases", p) for p in phase_list]
    if cameras is not None and not all(isinstance(c, Camera) for c in cameras):
        raise ValueError(f"cameras must be lic3d.Camera objects; got {_validate._show(cameras)}")
    per_frame = []
    for k in range(n):
        opts = dict(options)
        if cameras is not None:
            opts["camera"] = cameras[k]
        if phase_list is not None:
            opts["kernel"] = kernels.Ripple(phase_list[k], base.waves)
        per_frame.append(opts)
    return per_frame


def _shared_ranges(sequence: FieldSequence, options: dict) -> dict:
    """The options with one importance value range (the transfer function's, unless it has
    one) and, for a named ``color_by`` scalar (the speed, a component, a feature), one colour
    range (unless given) over the sequence."""
    from .options import _transfer

    opts = dict(options)
    tf = _transfer(opts.pop("transfer", None), opts.pop("colormap", None))
    if tf.value_range is None:
        importance = opts.get("importance", "magnitude")
        tf = dataclasses.replace(tf, value_range=sequence.value_range(importance))
    opts["transfer"] = tf
    color_by = opts.get("color_by")
    if opts.get("color_range") is None:
        shared = sequence.color_range(color_by)
        if shared is not None:
            opts["color_range"] = shared
    return opts


def plan(field, cameras, phases, fps, options: dict) -> tuple[FieldSequence | None, list, float]:
    """What a sweep renders, checked: ``(the sequence or None, the options of each frame, the
    frame rate)`` (:func:`render_frames`, :func:`lic3d.distributed.render_frames`)."""
    if "camera" in options and cameras is not None:
        raise ValueError("give camera= (one for all frames) or cameras=, not both")
    fps = _validate.real("fps", fps, low=0.0, high=100.0, low_open=True)
    sequence = field if isinstance(field, FieldSequence) else None
    if sequence is not None:
        options = _shared_ranges(sequence, options)
    per_frame = _sweep(cameras, phases, options, None if sequence is None else len(sequence))
    return sequence, per_frame, fps


def render_frames(
    renderer: Renderer,
    field: VectorField,
    *,
    cameras: Sequence[Camera] | None = None,
    phases: Sequence[float] | None = None,
    fps: float = 12.0,
    progress=None,
    **options,
) -> Animation:
    """The frames of a sweep, in order (:meth:`lic3d.Renderer.render_frames`)."""
    sequence, per_frame, fps = plan(field, cameras, phases, fps, options)
    report, end = _progress(progress, len(per_frame))
    frames = []
    try:
        for k, opts in enumerate(per_frame):
            step = {} if sequence is None else {"frame": k}  # a sequence: its step k
            frames.append(renderer.render(field, **step, **opts))
            if report is not None:
                report(k + 1, len(per_frame))
    finally:
        end()
    return Animation(frames, fps)


def animate(
    field: VectorField,
    path: str | os.PathLike | None = None,
    *,
    frames: int = 36,
    motion: str = "orbit",
    size=(256, 256),
    fps: float = 12.0,
    elevation: float = 20.0,
    progress=None,
    **options,
) -> Animation:
    """Render an animation of ``field`` and write it to ``path`` (if given).

    Parameters
    ----------
    field : VectorField
    path : str or os.PathLike, optional
        ``.gif``, ``.png``/``.apng``, ``.webp`` or ``.mp4`` (:meth:`Animation.save`); checked
        before rendering.
    frames : int, default 36
        Number of frames; every motion loops seamlessly over them.
    motion : {"orbit", "flow", "both"}, default "orbit"
        ``"orbit"``: one turn of the camera around the field (:func:`orbit`). ``"flow"``: the
        camera stays (``camera=`` or the default) and a ripple kernel's phase makes the streaks
        flow downstream (:func:`phases`). ``"both"``: the two at once.
    size : int or (int, int), default (256, 256)
        Pixels of each frame.
    fps : float, default 12
    elevation : float, degrees, default 20
        Of the orbit.
    progress : None, bool or callable(done, total)
        A progress bar (tqdm) when None and stderr is a terminal; see :func:`render_frames`.
    **options
        Render keywords (:meth:`lic3d.Renderer.render`); ``kernel`` must be a
        :func:`lic3d.kernels.ripple` with ``motion="flow"`` or ``"both"``.
    """
    from .renderer import Renderer

    n = _validate.integer("frames", frames, low=1, high=MAX_FRAMES)
    _validate.choice("motion", motion, MOTIONS)
    if path is not None:  # what the file needs, before the frames are rendered
        _check_file(_format(path), options.get("background"))
    boundary = options.get("boundary", "clamp")
    cameras = (
        orbit(field, n, elevation=elevation, boundary=boundary)
        if motion in ("orbit", "both")
        else None
    )
    phase_list = phases(n) if motion in ("flow", "both") else None
    with Renderer(size=size) as renderer:
        anim = render_frames(
            renderer,
            field,
            cameras=cameras,
            phases=phase_list,
            fps=fps,
            progress=progress,
            **options,
        )
    if path is not None:
        anim.save(path, background=options.get("background"))
    return anim


def loop_step(frames: Sequence[Frame]) -> tuple[float, float]:
    """``(mean change between consecutive frames, change from the last frame to the first)``,
    RMS over pixels: a seamless loop has the second no larger than the first's typical size."""
    px = [f.pixels for f in frames]
    steps = [math.sqrt(float(np.mean((b - a) ** 2))) for a, b in itertools.pairwise(px)]
    wrap = math.sqrt(float(np.mean((px[0] - px[-1]) ** 2)))
    return float(np.mean(steps)), wrap
