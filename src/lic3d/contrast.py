"""Contrast enhancement of rendered images: percentile stretch, histogram equalisation, CLAHE.

Every mode remaps the **luminance** of the covered pixels (alpha > 0) and keeps their hue and
their alpha; pixels with alpha 0 (the background) neither enter the histogram nor change.

What is remapped
    The volume's own straight colour, before it is put over the background
    (:meth:`lic3d.Frame.from_premultiplied`): a semi-transparent pixel is enhanced as the colour
    the volume has there, and the background shows through it as before, whatever its colour.
    A render with ``contrast=`` is the same image as :func:`enhance` of the render without it.
Luminance
    Rec. 709 luma ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` of the stored (display) values in
    [0, 1]. Each covered pixel counts in the histogram and the percentiles with the weight of its
    alpha, so a faint fringe weighs what it shows.
Colour
    Each pixel's RGB is scaled by ``Y' / Y``, which keeps its chromaticity (the ratios of R, G,
    B). Where that would push a channel above 1, the colour is instead moved towards the grey of
    luminance ``Y'`` until its largest channel is 1: the pixel gets its new luminance exactly and
    keeps its hue (the direction of ``RGB - Y`` in the chroma plane), losing only saturation, as a
    highlight burns to white. A black pixel (``Y = 0``, no hue) becomes the grey ``Y'``.
Degenerate histograms
    Where all the covered pixels (of the image, or of a CLAHE tile) have one luminance, or for
    ``"stretch"`` where the two percentiles coincide, the luminance is left as it is: a
    constant image stays the same constant, and an empty one is returned unchanged.

Modes
    ``"stretch"``: the luminance at the ``limits`` percentiles ``(lo, hi)`` (default 1 and 99)
    maps to 0 and 1, linearly between, clipped outside. ``"equalize"``: global histogram
    equalisation, ``Y' = F(Y)`` with ``F`` the cumulative histogram of :data:`BINS` bins over
    [0, 1], linear within each bin (so a luminance spread evenly within its bin comes out
    uniform). ``"clahe"``: contrast-limited adaptive histogram equalisation (Zuiderveld 1994):
    the image is cut into a grid of ``tiles``; each tile's histogram is clipped so that the
    slope of its mapping ``dY'/dY`` is at most ``clip`` (the clipped mass spread evenly over
    all bins), and each pixel's new luminance blends the mappings of the four nearest tile
    centres bilinearly. A tile with no covered pixel uses the mapping of the whole image.
    ``clip=1`` is the identity, ``clip=inf`` plain adaptive equalisation; one tile with
    ``clip=inf`` is ``"equalize"``.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import _validate

Mode = Literal["none", "stretch", "equalize", "clahe"]
#: The values of ``contrast=``.
CONTRASTS: tuple[str, ...] = ("none", "stretch", "equalize", "clahe")
#: Percentiles ``(lo, hi)`` of the covered luminance that ``"stretch"`` maps to 0 and 1.
DEFAULT_LIMITS = (1.0, 99.0)
#: CLAHE tiles ``(across, down)``.
DEFAULT_TILES = (8, 8)
#: CLAHE clip limit: the steepest slope of a tile's luminance mapping.
DEFAULT_CLIP = 3.0
#: Most CLAHE tiles per axis (the grid is also capped at one tile per pixel).
MAX_TILES = 256
#: Histogram bins over the luminance range [0, 1].
BINS = 256
#: Rec. 709 luma weights (as :data:`lic3d.metrics.LUMA`).
LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class Contrast:
    """A validated contrast enhancement (see :func:`resolve_contrast` and the module notes).

    Attributes
    ----------
    mode : {"none", "stretch", "equalize", "clahe"}
    limits : (float, float)
        Percentiles (0..100) of ``"stretch"``.
    tiles : (int, int)
        Tiles ``(across, down)`` of ``"clahe"``.
    clip : float
        Clip limit of ``"clahe"`` (>= 1, may be ``inf``).
    """

    mode: str = "none"
    limits: tuple[float, float] = DEFAULT_LIMITS
    tiles: tuple[int, int] = DEFAULT_TILES
    clip: float = DEFAULT_CLIP

    def straight(self, rgb: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """Enhance straight-alpha colours.

        Parameters
        ----------
        rgb : ndarray, shape (H, W, 3)
            Straight colour in [0, 1] (values outside are clipped first).
        alpha : ndarray, shape (H, W)
            Opacity; pixels with alpha > 0 are covered, and weigh alpha in the histogram.

        Returns
        -------
        ndarray, shape (H, W, 3), float64
            The new colour; pixels with alpha <= 0 keep theirs.
        """
        out = np.array(rgb, dtype=np.float64)
        if self.mode == "none":
            return out
        alpha = np.asarray(alpha, dtype=np.float64)
        rows, cols = np.nonzero(alpha > 0)
        if rows.size == 0:
            return out
        c = np.clip(out[rows, cols], 0.0, 1.0)
        y = c @ LUMA
        w = alpha[rows, cols]
        if self.mode == "stretch":
            y_new = _stretch(y, w, self.limits)
        else:
            tiles = (1, 1) if self.mode == "equalize" else self.tiles
            clip = math.inf if self.mode == "equalize" else self.clip
            y_new = _adaptive(y, w, rows, cols, alpha.shape, tiles, clip)
        out[rows, cols] = recolour(c, y, y_new)
        return out

    def premultiplied(self, rgba: np.ndarray) -> np.ndarray:
        """Enhance premultiplied RGBA (what a ray caster accumulates, before the background).

        Parameters
        ----------
        rgba : ndarray, shape (H, W, 4), float
            Premultiplied colour and alpha.

        Returns
        -------
        ndarray, shape (H, W, 4), the dtype of ``rgba``
            The same alpha; the colour of each covered pixel is ``alpha`` times its enhanced
            straight colour (:meth:`straight`), the others are unchanged.
        """
        rgba = np.asarray(rgba)
        if self.mode == "none":
            return rgba
        acc = rgba.astype(np.float64)
        alpha = acc[..., 3]
        covered = alpha > 0
        straight = np.zeros(acc.shape[:2] + (3,))
        straight[covered] = acc[covered, :3] / alpha[covered, None]
        new = self.straight(straight, alpha)
        acc[covered, :3] = new[covered] * alpha[covered, None]
        return acc.astype(rgba.dtype, copy=False)


def resolve_contrast(
    contrast: str = "none",
    *,
    limits=None,
    tiles=None,
    clip=None,
    names: tuple[str, str, str, str] = (
        "contrast",
        "contrast_limits",
        "contrast_tiles",
        "contrast_clip",
    ),
) -> Contrast:
    """Validate a contrast mode and its parameters and fill in the defaults.

    Parameters
    ----------
    contrast : {"none", "stretch", "equalize", "clahe"}, default "none"
    limits : (float, float), optional
        Percentiles ``(lo, hi)``, ``0 <= lo < hi <= 100``, for ``"stretch"`` only; default
        :data:`DEFAULT_LIMITS` (1, 99).
    tiles : int or (int, int), optional
        CLAHE tile grid ``(across, down)`` (an int: both), each in [1, 256], for ``"clahe"``
        only; default :data:`DEFAULT_TILES` (8, 8). An image with fewer pixels along an axis
        than tiles gets one tile per pixel there.
    clip : float, optional
        CLAHE clip limit, the steepest slope of a tile's mapping: a number >= 1 (1: no change,
        ``math.inf``: no limit), for ``"clahe"`` only; default :data:`DEFAULT_CLIP` (3).
    names : 4 str
        The names the caller's arguments have, for the messages (command-line options start
        with ``--``).

    Returns
    -------
    Contrast

    Raises
    ------
    ValueError
        For an unknown mode, a parameter out of range, or a parameter the mode does not use.
    """
    mode_name, limits_name, tiles_name, clip_name = names
    _validate.choice(mode_name, contrast, CONTRASTS)
    used = {
        limits_name: ("stretch", limits),
        tiles_name: ("clahe", tiles),
        clip_name: ("clahe", clip),
    }
    for name, (needs, value) in used.items():
        if value is not None and contrast != needs:
            wanted, given = _setting(mode_name, needs), _setting(mode_name, contrast)
            raise ValueError(
                f"{name} is a parameter of {wanted}; got {given}: pass {wanted} or no {name}"
            )
    return Contrast(
        contrast,
        DEFAULT_LIMITS if limits is None else _limits(limits_name, limits),
        DEFAULT_TILES if tiles is None else _tiles(tiles_name, tiles),
        DEFAULT_CLIP if clip is None else _clip(clip_name, clip),
    )


def _setting(name: str, value: str) -> str:
    """``name='value'`` for a keyword, ``--name value`` for a command-line option."""
    return f"{name} {value}" if name.startswith("--") else f"{name}={value!r}"


def _limits(name: str, value) -> tuple[float, float]:
    message = f"{name} must be two percentiles (lo, hi) with 0 <= lo < hi <= 100"
    try:
        lo, hi = (float(v) for v in value)
        ok = all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{message}; got {_validate._show(value)}") from None
    if not (ok and 0.0 <= lo < hi <= 100.0):
        raise ValueError(f"{message}; got {_validate._show(value)}")
    return lo, hi


def _tiles(name: str, value) -> tuple[int, int]:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = (value, value)
    try:
        across, down = value
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be an integer or (across, down) integers; got {_validate._show(value)}"
        ) from None
    return (
        _validate.integer(f"{name}[0] (across)", across, low=1, high=MAX_TILES),
        _validate.integer(f"{name}[1] (down)", down, low=1, high=MAX_TILES),
    )


def _clip(name: str, value) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or math.isnan(value)
        or value < 1.0
    ):
        raise ValueError(
            f"{name} must be a number >= 1 (the steepest slope of a tile's luminance mapping; "
            f"math.inf: no limit); got {_validate._show(value)}"
        )
    return float(value)


def recolour(rgb: np.ndarray, y: np.ndarray, y_new: np.ndarray) -> np.ndarray:
    """Colours of new luminance with the same hue (see the module notes).

    Parameters
    ----------
    rgb : ndarray, shape (N, 3)
        Straight colours in [0, 1].
    y : ndarray, shape (N,)
        Their luminance ``rgb @ LUMA``.
    y_new : ndarray, shape (N,)
        The luminance wanted, in [0, 1].

    Returns
    -------
    ndarray, shape (N, 3), float64
        ``rgb * y_new / y`` where no channel passes 1; else that colour moved towards the grey
        ``y_new`` until its largest channel is 1; ``y_new`` grey where ``y == 0``. Its
        luminance is ``y_new`` in every case.
    """
    rgb, y, y_new = (np.asarray(a, dtype=np.float64) for a in (rgb, y, y_new))
    black = y <= 0
    ratio = np.divide(y_new, y, out=np.zeros_like(y), where=~black)
    out = rgb * ratio[:, None]
    out[black] = y_new[black, None]
    top = out.max(axis=1)
    over = top > 1.0
    if over.any():
        grey = y_new[over, None]
        k = (1.0 - grey) / (top[over, None] - grey)
        out[over] = grey + k * (out[over] - grey)
    return np.clip(out, 0.0, 1.0)


def percentiles(y: np.ndarray, w: np.ndarray, q) -> np.ndarray:
    """Weighted percentiles: NumPy's ``"linear"`` method when all weights are equal.

    Parameters
    ----------
    y : ndarray, shape (N,), N >= 1
        Values.
    w : ndarray, shape (N,)
        Weights > 0.
    q : float or array
        Percentiles in [0, 100].

    Returns
    -------
    ndarray
        The values at ``q``: the sorted values sit at the cumulative weight before them over
        the total weight less the last one, so the smallest is at 0 and the largest at 100.
    """
    order = np.argsort(y, kind="stable")
    ys, ws = y[order], w[order]
    before = np.cumsum(ws) - ws
    span = before[-1]
    if span <= 0:
        return np.full(np.shape(q), ys[-1])
    return np.interp(np.asarray(q, dtype=np.float64) / 100.0, before / span, ys)


def _stretch(y: np.ndarray, w: np.ndarray, limits: tuple[float, float]) -> np.ndarray:
    lo, hi = percentiles(y, w, limits)
    if not hi > lo:
        return y
    return np.clip((y - lo) / (hi - lo), 0.0, 1.0)


def _edges(n: int, tiles: int) -> np.ndarray:
    """Tile boundaries along an axis of ``n`` pixels, ``tiles + 1`` increasing ints."""
    return np.rint(np.linspace(0.0, n, tiles + 1)).astype(np.int64)


def _grid(shape: tuple[int, int], tiles: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Row and column tile boundaries of an image of ``shape`` (H, W), at most one tile per
    pixel."""
    height, width = shape
    return _edges(height, min(tiles[1], height)), _edges(width, min(tiles[0], width))


def _spread(values: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """Per label 0..count-1, max - min of ``values`` (0 for labels with none)."""
    order = np.argsort(labels, kind="stable")
    v, lab = values[order], labels[order]
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    out = np.zeros(count)
    out[lab[starts]] = np.maximum.reduceat(v, starts) - np.minimum.reduceat(v, starts)
    return out


def _clipped(p: np.ndarray, clip: float) -> np.ndarray:
    """Histograms ``p`` (T, BINS), each summing to 1, clipped at a height ``h`` with the
    clipped mass spread evenly, ``h`` chosen so that no bin ends above ``clip / BINS``."""
    if not math.isfinite(clip):
        return p
    limit = clip / BINS
    lo, hi = np.zeros(len(p)), p.max(axis=1)
    for _ in range(64):  # bisection on h: g(h) = h + (1 - sum min(p, h)) / BINS - limit rises
        mid = 0.5 * (lo + hi)
        low = mid + (1.0 - np.minimum(p, mid[:, None]).sum(axis=1)) / BINS <= limit
        lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
    kept = np.minimum(p, lo[:, None])
    q = kept + (1.0 - kept.sum(axis=1, keepdims=True)) / BINS
    return np.where((p.max(axis=1) > limit)[:, None], q, p)


def mappings(
    y: np.ndarray,
    w: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    shape: tuple[int, int],
    tiles: tuple[int, int],
    clip: float,
) -> np.ndarray:
    """The luminance mapping of each CLAHE tile, at the bin edges.

    Parameters
    ----------
    y, w : ndarray, shape (N,)
        Luminance in [0, 1] and weight (> 0) of the covered pixels.
    rows, cols : ndarray of int, shape (N,)
        Their pixel positions (row 0 at the top).
    shape : (int, int)
        The image's (H, W).
    tiles : (int, int)
        Tiles (across, down); at most one per pixel is used.
    clip : float
        Clip limit >= 1 (``inf``: none).

    Returns
    -------
    ndarray, shape (down, across, BINS + 1), float64
        ``T[i, j, k]``: the new luminance of luminance ``k / BINS`` in tile ``(i, j)``;
        increasing from 0 to 1, linear between the edges, slope at most ``clip``. The identity
        for a tile whose covered pixels have one luminance; the whole image's mapping for a
        tile with none.
    """
    row_edges, col_edges = _grid(shape, tiles)
    down, across = len(row_edges) - 1, len(col_edges) - 1
    tile = (np.searchsorted(row_edges, rows, side="right") - 1) * across + (
        np.searchsorted(col_edges, cols, side="right") - 1
    )
    count = down * across
    b = np.minimum((y * BINS).astype(np.int64), BINS - 1)
    hist = np.bincount(tile * BINS + b, weights=w, minlength=count * BINS).reshape(count, BINS)
    hist = np.vstack([hist, hist.sum(axis=0)])  # the last row: the whole image
    spread = np.append(_spread(y, tile, count), np.ptp(y))
    total = hist.sum(axis=1)
    identity = np.linspace(0.0, 1.0, BINS + 1)
    tables = np.tile(identity, (count + 1, 1))
    live = (total > 0) & (spread > 0)
    if live.any():
        p = _clipped(hist[live] / total[live, None], clip)
        cdf = np.cumsum(p, axis=1)
        tables[live, 1:] = cdf / cdf[:, -1:]
    empty = np.flatnonzero(total[:count] <= 0)
    tables[empty] = tables[count]
    return tables[:count].reshape(down, across, BINS + 1)


def _adaptive(y, w, rows, cols, shape, tiles, clip) -> np.ndarray:
    """New luminance of the covered pixels: each tile's mapping (:func:`mappings`), blended
    bilinearly between the four nearest tile centres (clamped at the image's border)."""
    tables = mappings(y, w, rows, cols, shape, tiles, clip)
    down, across = tables.shape[:2]
    row_edges, col_edges = _grid(shape, tiles)

    def axis(pos: np.ndarray, edges: np.ndarray, n: int):
        centres = 0.5 * (edges[:-1] + edges[1:])
        f = np.interp(pos + 0.5, centres, np.arange(n, dtype=np.float64))
        i0 = np.clip(np.floor(f).astype(np.int64), 0, max(n - 2, 0))
        return i0, np.minimum(i0 + 1, n - 1), f - i0

    i0, i1, fy = axis(rows, row_edges, down)
    j0, j1, fx = axis(cols, col_edges, across)
    u = y * BINS
    k = np.minimum(np.floor(u).astype(np.int64), BINS - 1)
    t = u - k

    def at(i, j):
        return tables[i, j, k] * (1.0 - t) + tables[i, j, k + 1] * t

    top = at(i0, j0) * (1.0 - fx) + at(i0, j1) * fx
    bottom = at(i1, j0) * (1.0 - fx) + at(i1, j1) * fx
    return np.clip(top * (1.0 - fy) + bottom * fy, 0.0, 1.0)


def enhance(image, mode: Mode = "clahe", *, limits=None, tiles=None, clip=None):
    """Contrast enhancement of a rendered image (see the module notes for what it does).

    Parameters
    ----------
    image : Frame or ndarray, shape (H, W, 4) or (H, W, 3)
        A :class:`lic3d.Frame`, or straight-alpha RGBA (RGB: opaque) as uint8 or floats in
        [0, 1] (values outside are clipped). A frame from a render is enhanced as the render
        with ``contrast=mode`` would be: on the volume's colour before the background
        (:attr:`lic3d.Frame.foreground`), then put over the frame's background again. Any
        other frame is enhanced on its pixels, covered where alpha > 0.
    mode : {"clahe", "equalize", "stretch", "none"}, default "clahe"
    limits : (float, float), optional
        Percentiles of ``"stretch"`` mapped to 0 and 1; default (1, 99).
    tiles : int or (int, int), optional
        Tiles ``(across, down)`` of ``"clahe"``; default (8, 8).
    clip : float, optional
        Clip limit (>= 1, ``math.inf``: none) of ``"clahe"``; default 3.

    Returns
    -------
    Frame or ndarray
        A new Frame (its stats those of ``image`` plus ``contrast_ms``, the time this took), or
        an array of the shape and dtype given, its alpha and its uncovered pixels unchanged.

    Raises
    ------
    ValueError
        For a bad option (:func:`resolve_contrast`) or an image that is neither a Frame nor
        such an array.
    """
    from .frame import Frame

    spec = resolve_contrast(
        mode, limits=limits, tiles=tiles, clip=clip, names=("mode", "limits", "tiles", "clip")
    )
    if isinstance(image, Frame):
        start = time.perf_counter()
        if image.foreground is not None:
            stats = dict(image.stats)
            stats.pop("contrast_ms", None)
            return Frame.from_premultiplied(
                image.foreground, image.background, stats, contrast=spec
            )
        px = image.pixels
        out = Frame(
            np.concatenate([spec.straight(px[..., :3], px[..., 3]), px[..., 3:]], axis=-1),
            image.stats,
        )
        out.stats["contrast_ms"] = (time.perf_counter() - start) * 1e3
        return out
    arr = np.asarray(image)
    if (
        arr.ndim != 3
        or arr.shape[2] not in (3, 4)
        or not (arr.dtype == np.uint8 or np.issubdtype(arr.dtype, np.floating))
    ):
        raise ValueError(
            f"image must be a lic3d.Frame or an (H, W, 4) or (H, W, 3) array of uint8 or floats "
            f"in [0, 1]; got {_describe(image)}"
        )
    if arr.dtype != np.uint8 and not np.all(np.isfinite(arr)):
        raise ValueError(
            f"image must be finite; got {int(np.sum(~np.isfinite(arr)))} NaN or Inf values"
        )
    scale = 255.0 if arr.dtype == np.uint8 else 1.0
    px = arr.astype(np.float64) / scale
    alpha = px[..., 3] if arr.shape[2] == 4 else np.ones(arr.shape[:2])
    out = arr.copy()
    rgb = spec.straight(px[..., :3], alpha)
    if arr.dtype == np.uint8:
        rgb = np.rint(rgb * 255.0)
    out[..., :3] = rgb
    return out


def _describe(image) -> str:
    if isinstance(image, np.ndarray):
        return f"an array of shape {image.shape} and dtype {image.dtype}"
    return type(image).__name__
