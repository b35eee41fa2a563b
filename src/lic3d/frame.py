"""A rendered image with its statistics."""

from __future__ import annotations

import io
import os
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
        submission), ``wall_time_ms`` (the whole call, uploads included), ``gl_renderer``,
        ``size``, ``passes`` (ray segments drawn; 1 unless the driver caps loop iterations),
        ``uploads`` (what had to be sent to the GPU) and, when the render asked for
        ``counters=True``, ``ray_samples``, ``lic_evaluations`` and ``lic_steps``.
    """

    def __init__(self, pixels: np.ndarray, stats: dict[str, Any] | None = None) -> None:
        pixels = np.asarray(pixels, dtype=np.float32)
        if pixels.ndim != 3 or pixels.shape[2] != 4:
            raise ValueError(f"pixels must have shape (H, W, 4); got {pixels.shape}")
        self.pixels = pixels
        self.stats: dict[str, Any] = dict(stats or {})
        self._rgba: np.ndarray | None = None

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

    def save(self, path: str | os.PathLike, **kwargs) -> None:
        """Write the image; the format follows the file name (PNG keeps the alpha channel)."""
        self.to_image().save(path, **kwargs)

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
        premultiplied = frame.pixels.copy()
        premultiplied[..., :3] *= premultiplied[..., 3:]
        tile = Image.fromarray(to_uint8(composite(premultiplied, bg)))
        sheet.paste(tile, (x, y))
        if labels is not None:
            draw.text((x + 6, y + 4), str(labels[k]), fill=(255, 255, 255, 255))
    return sheet
