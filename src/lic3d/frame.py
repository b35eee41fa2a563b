"""A rendered image with its statistics."""

from __future__ import annotations

import contextlib
import difflib
import errno
import io
import os
import secrets
import stat
import time
from typing import Any

import numpy as np
from PIL import Image


def composite(premultiplied: np.ndarray, background) -> np.ndarray:
    """Put premultiplied RGBA (H, W, 4) over a straight-alpha ``background`` colour (4,) and
    return straight-alpha RGBA, float32 (fully transparent pixels are 0)."""
    acc = np.asarray(premultiplied, dtype=np.float64)
    bg = np.asarray(background, dtype=np.float64)
    out = acc + (1.0 - acc[..., 3:]) * np.append(bg[:3] * bg[3], bg[3])
    alpha = out[..., 3:]
    visible = alpha > 0
    rgb = np.where(visible, out[..., :3] / np.where(visible, alpha, 1.0), 0.0)
    return np.concatenate([np.clip(rgb, 0.0, 1.0), alpha], axis=-1).astype(np.float32)


def over(pixels: np.ndarray, background) -> np.ndarray:
    """Straight-alpha RGBA ``pixels`` (H, W, 4) put over a ``background`` RGBA (4,), float32."""
    premultiplied = np.array(pixels, dtype=np.float64)
    premultiplied[..., :3] *= premultiplied[..., 3:]
    return composite(premultiplied, background)


#: File suffixes :meth:`Frame.save` writes, and their Pillow formats (WebP where Pillow has it).
SAVE_FORMATS = {
    ".png": "PNG",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".webp": "WEBP",
    ".jpg": "JPEG",
    ".jpeg": "JPEG",
    ".bmp": "BMP",
}
#: Formats that keep the alpha channel; the others get a background behind transparent pixels.
ALPHA_FORMATS = ("PNG", "TIFF", "WEBP")
#: The Pillow options :meth:`Frame.save` passes on, per format: Pillow's writer options for one
#: still image (Pillow silently ignores a keyword it does not know, so a typo such as
#: ``qualty=95`` would give the default quality; :meth:`Frame.save` refuses it instead).
SAVE_OPTIONS = {
    "PNG": frozenset(
        "bits compress_level compress_type dictionary dpi exif icc_profile optimize pnginfo "
        "transparency".split()
    ),
    "TIFF": frozenset(
        "artist big_tiff compression copyright date_time description dpi exif icc_profile "
        "quality resolution resolution_unit software strip_size tiffinfo x_resolution "
        "y_resolution".split()
    ),
    "WEBP": frozenset("alpha_quality exact exif icc_profile lossless method quality xmp".split()),
    "JPEG": frozenset(
        "comment dpi exif extra icc_profile keep_rgb optimize progression progressive qtables "
        "quality restart_marker_blocks restart_marker_rows smooth streamtype subsampling "
        "xmp".split()
    ),
    "BMP": frozenset({"dpi"}),
}


def _check_save_options(fmt: str, options) -> None:
    """Raise ``TypeError`` for a keyword that is not one of ``SAVE_OPTIONS[fmt]``."""
    unknown = sorted(set(options) - SAVE_OPTIONS[fmt])
    if not unknown:
        return
    allowed = sorted(SAVE_OPTIONS[fmt])
    close = difflib.get_close_matches(unknown[0], allowed, n=3)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    raise TypeError(
        f"Frame.save() got an unexpected keyword argument {unknown[0]!r} for {fmt}{hint} (its "
        f"options: background, format and for {fmt} {', '.join(allowed)}; for any other Pillow "
        f"option save frame.to_image() with Pillow)"
    )


def save_suffixes() -> tuple[str, ...]:
    """The suffixes of :data:`SAVE_FORMATS` whose format this Pillow can write."""
    Image.init()
    return tuple(s for s, f in SAVE_FORMATS.items() if f in Image.SAVE)


def image_format(path: str | os.PathLike, name: str = "path", format: str | None = None) -> str:
    """The Pillow format :meth:`Frame.save` writes ``path`` in: ``format`` if given (a name of
    :data:`SAVE_FORMATS`, any case), else from the suffix of ``path`` (any case).

    Raises ``ValueError`` naming ``name`` and the supported suffixes for any other suffix.
    """
    if format is not None:
        names = sorted({SAVE_FORMATS[s] for s in save_suffixes()})
        if not isinstance(format, str) or format.upper() not in names:
            raise ValueError(f"format must be None or one of {', '.join(names)}; got {format!r}")
        return format.upper()
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in save_suffixes():
        raise ValueError(
            f"{name} must end in one of {', '.join(save_suffixes())} (the image format); "
            f"got {os.fspath(path)!r}"
        )
    return SAVE_FORMATS[suffix]


def _replace_atomically(path: str | os.PathLike, write) -> None:
    """Call ``write(file)`` on a new file next to ``path``, then rename it onto ``path``.

    A failed write removes the new file and leaves ``path`` as it was. The file gets the mode an
    ordinary ``open(path, "wb")`` would give it: that of the file it replaces, else 0o666 less
    the umask. A symbolic link at ``path`` stays and the file it points to is replaced.

    Raises
    ------
    OSError
        As ``open(path, "wb")`` would raise it: the same subclass, errno and strerror, naming
        ``path`` (never the temporary file); ``IsADirectoryError`` for a directory at ``path``.
        An OSError without an errno (Pillow's "cannot write mode ..." say) passes unchanged.
    """
    name = os.fspath(path)
    target = os.path.realpath(name)
    if os.path.isdir(target):  # else the rename would report the temporary file
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), name)
    directory, base = os.path.split(target)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        temporary = os.path.join(directory, f".{base}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(temporary, flags, 0o666)
            break
        except FileExistsError:  # pragma: no cover - 1 in 4 billion
            continue
        except OSError as exc:
            raise _os_error(exc, name) from None
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        with contextlib.suppress(FileNotFoundError):
            os.chmod(temporary, stat.S_IMODE(os.stat(target).st_mode))
        os.replace(temporary, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(exc, OSError) and exc.errno is not None:
            raise _os_error(exc, name) from None
        raise


def _os_error(exc: OSError, name: str) -> OSError:
    """``exc`` as the same OSError subclass with its errno and strerror, naming ``name``."""
    return type(exc)(exc.errno, exc.strerror, name)


def to_uint8(pixels: np.ndarray) -> np.ndarray:
    """Float RGBA in [0, 1] -> uint8 with rounding (values outside are clipped)."""
    return np.rint(np.clip(pixels, 0.0, 1.0) * 255.0).astype(np.uint8)


class Frame:
    """The result of a render.

    Attributes
    ----------
    pixels : ndarray, shape (H, W, 4), float32
        Straight-alpha RGBA in [0, 1], composited over the background, row 0 at the top.
    stats : dict
        ``render_ms`` (wall time from the first draw call until the GPU finished: what the
        image cost on any driver), ``gpu_time_ms`` (the GL timer query around the draw calls;
        exact on hardware GPUs, but Mesa's llvmpipe rasterises later and reports only command
        submission; None where the query gave no usable time: its 32-bit result saturates at
        4.29 s, and llvmpipe's first query of a context reads saturated), ``wall_time_ms``
        (the whole call, uploads included), ``gl_renderer``,
        ``size``, ``method`` (``"raycast"`` or ``"slicing"``), ``culling``, ``empty_space``,
        ``passes`` (ray segments drawn, 1 unless the driver caps loop iterations; slicing: the
        layers drawn, the slabs on screen and the opaque slices' layer), with slicing also
        ``slabs`` (the slab stack's size) and ``target_format``,
        ``uploads`` (what had to be sent to the GPU), ``prepare_ms`` (where the time before
        the first draw went, in ms, by step: ``options`` (validating the options, which makes
        the noise template and computes feature importances such as lambda2 the first time),
        ``compile`` (shader variants compiled), ``field`` (uploading and encoding the field
        texture), ``noise``, ``importance`` (uploads), ``brick_ranges`` and ``bricks``
        (empty-space skipping), ``coverage`` (measuring and uploading the rate table of
        ``noise_mode="adaptive"``'s unresolved layers, :class:`lic3d.derived.Coverage`);
        shaders compiled within a step count under ``compile`` only; the steps a cached render
        skips are absent; slicing adds ``slabs``, its proxy polygons), ``contrast_ms`` (the
        time a ``contrast=`` other than ``"none"`` took, :mod:`lic3d.contrast`) and, when the
        render asked for ``counters=True``,
        ``ray_samples``, ``lic_evaluations``, ``lic_steps``, ``empty_space_work`` and
        ``culled_fragments`` (slicing: the fragments its mask passes culled; 0 otherwise).
    foreground : ndarray, shape (H, W, 4), float, or None
        Premultiplied RGBA of the volume alone, before it was put over ``background`` (after
        any contrast enhancement): what :func:`lic3d.contrast.enhance` works on. None for a
        frame made from pixels only.
    background : (float, float, float, float) or None
        The straight RGBA the foreground was put over ((0, 0, 0, 0): transparent); None
        without a foreground.
    """

    def __init__(
        self,
        pixels: np.ndarray,
        stats: dict[str, Any] | None = None,
        *,
        foreground: np.ndarray | None = None,
        background=None,
    ) -> None:
        pixels = np.asarray(pixels, dtype=np.float32)
        if pixels.ndim != 3 or pixels.shape[2] != 4:
            raise ValueError(f"pixels must have shape (H, W, 4); got {pixels.shape}")
        if foreground is not None:
            foreground = np.asarray(foreground)
            if foreground.shape != pixels.shape:
                raise ValueError(
                    f"foreground must have the pixels' shape {pixels.shape}; got {foreground.shape}"
                )
            background = (0.0, 0.0, 0.0, 0.0) if background is None else background
            background = tuple(float(c) for c in background)
        self.pixels = pixels
        self.stats: dict[str, Any] = dict(stats or {})
        self.foreground = foreground
        self.background = background
        self._rgba: np.ndarray | None = None

    @classmethod
    def from_premultiplied(
        cls, premultiplied: np.ndarray, background, stats=None, *, contrast=None
    ) -> Frame:
        """The frame of a volume's premultiplied RGBA put over ``background``: the last step
        of every ray caster.

        Parameters
        ----------
        premultiplied : ndarray, shape (H, W, 4), float
            The volume's premultiplied colour and alpha, row 0 at the top (kept as
            :attr:`foreground`).
        background : 4 floats
            Straight RGBA in [0, 1] (:func:`lic3d.options.resolve_background`).
        stats : dict, optional
        contrast : lic3d.contrast.Contrast, optional
            Applied to the volume's colour before the background (:mod:`lic3d.contrast`);
            its time goes to ``stats["contrast_ms"]``.
        """
        stats = dict(stats or {})
        if contrast is not None and contrast.mode != "none":
            start = time.perf_counter()
            premultiplied = contrast.premultiplied(premultiplied)
            stats["contrast_ms"] = (time.perf_counter() - start) * 1e3
        pixels = composite(premultiplied, background)
        return cls(pixels, stats, foreground=premultiplied, background=background)

    @property
    def rgba(self) -> np.ndarray:
        """Straight-alpha RGBA, shape (H, W, 4), uint8, row 0 at the top."""
        if self._rgba is None:
            self._rgba = to_uint8(self.pixels)
        return self._rgba

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return self.pixels.shape[1], self.pixels.shape[0]

    def to_image(self) -> Image.Image:
        """The frame as a Pillow RGBA image."""
        return Image.fromarray(self.rgba)

    def save(
        self, path: str | os.PathLike, *, background=None, format: str | None = None, **kwargs
    ) -> None:
        """Write the image to a file; the format follows the file name's suffix.

        PNG (``.png``), TIFF (``.tif``, ``.tiff``) and WebP (``.webp``) keep the alpha channel;
        JPEG (``.jpg``, ``.jpeg``) and BMP (``.bmp``) have none, so the frame is composited over
        a background and written as RGB. The file is written next to ``path`` and renamed onto
        it, so a failed save (a full disk, say) leaves no truncated image and any earlier file
        at ``path`` stays as it was.

        Parameters
        ----------
        path : str or os.PathLike
            File name; its suffix (any case) picks the format, see :data:`SAVE_FORMATS`.
        background : None, colour name, ``"#rrggbb"`` or 3-4 floats in [0, 1]
            What transparent pixels are composited over. ``None`` (default): nothing in formats
            with alpha, black in JPEG and BMP. A colour is used in every format (a PNG saved
            over an opaque colour is opaque); JPEG and BMP need an opaque one.
        format : {"PNG", "TIFF", "WEBP", "JPEG", "BMP"}, optional
            The format whatever the suffix (any case).
        **kwargs
            Pillow's writer options for the format (e.g. ``quality=95`` for JPEG,
            ``lossless=True`` for WebP), those of :data:`SAVE_OPTIONS`; for others (animation,
            say) save :meth:`to_image` with Pillow.

        Raises
        ------
        ValueError
            For any other suffix or format, or a background that is not opaque for JPEG or BMP.
        TypeError
            For a keyword that is not an option of the format (Pillow would ignore it).
        OSError
            When the file cannot be written, naming ``path`` as ``open(path, "wb")`` would;
            ``path`` is then unchanged.
        """
        from .options import resolve_background

        fmt = image_format(path, format=format)
        _check_save_options(fmt, kwargs)
        keeps_alpha = fmt in ALPHA_FORMATS
        image = self.to_image()
        if background is not None or not keeps_alpha:
            bg = resolve_background("black" if background is None else background)
            if not keeps_alpha and bg[3] < 1.0:
                raise ValueError(
                    f"background must be an opaque colour to save as {fmt}, which has no alpha "
                    f"channel; got {background!r} (save as .png to keep transparency)"
                )
            image = Image.fromarray(to_uint8(over(self.pixels, bg)))
        if not keeps_alpha:
            image = image.convert("RGB")
        _replace_atomically(path, lambda file: image.save(file, format=fmt, **kwargs))

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.to_image().save(buf, format="PNG")
        return buf.getvalue()

    def __repr__(self) -> str:
        w, h = self.size
        ms = self.stats.get("render_ms")
        timing = f", render_ms={ms:.1f}" if isinstance(ms, (int, float)) else ""
        return f"Frame({w}x{h}{timing})"


def montage(
    frames, columns: int | None = None, labels=None, *, gap: int = 4, background="black"
) -> Image.Image:
    """Lay frames of equal size out in a grid, optionally captioned: a contact sheet.

    Parameters
    ----------
    frames : sequence of Frame
        All of the same size.
    columns : int, optional
        Frames per row; default all in one row.
    labels : sequence of str, optional
        One caption per frame, drawn in its top-left corner.
    gap : int, default 4
        Pixels between tiles.
    background : colour name or RGB(A) floats, default "black"
        Colour of the gaps and of transparent pixels.

    Returns
    -------
    PIL.Image.Image
        RGBA image.
    """
    from PIL import ImageDraw

    from . import _validate
    from .options import resolve_background

    frames = list(frames)
    if not frames or not all(isinstance(f, Frame) for f in frames):
        raise ValueError("frames must be a non-empty sequence of lic3d.Frame")
    sizes = {f.size for f in frames}
    if len(sizes) != 1:
        raise ValueError(f"frames must all have one size; got {sorted(sizes)}")
    columns = len(frames) if columns is None else _validate.integer("columns", columns, low=1)
    gap = _validate.integer("gap", gap, low=0)
    if labels is not None and len(labels) != len(frames):
        raise ValueError(f"labels must have one entry per frame ({len(frames)}); got {len(labels)}")
    (w, h), rows = sizes.pop(), -(-len(frames) // columns)
    bg = resolve_background(background)
    sheet = Image.new(
        "RGBA",
        (columns * w + (columns - 1) * gap, rows * h + (rows - 1) * gap),
        tuple(round(255 * c) for c in bg),
    )
    draw = ImageDraw.Draw(sheet)
    for k, frame in enumerate(frames):
        x, y = (k % columns) * (w + gap), (k // columns) * (h + gap)
        tile = Image.fromarray(to_uint8(over(frame.pixels, bg)))
        sheet.paste(tile, (x, y))
        if labels is not None:
            draw.text((x + 6, y + 4), str(labels[k]), fill=(255, 255, 255, 255))
    return sheet
