"""Image metrics for comparing renders (``benchmarks/time_vs_error.py``), for finding a
repeating pattern in one (``benchmarks/noise_tiling.py``) and for how well streaks in front
separate from those behind (``benchmarks/halos.py``).

All take :class:`~lic3d.Frame` objects or float RGBA arrays of shape (H, W, 4) in [0, 1] with
straight alpha (``Frame.pixels``) and compare them *premultiplied* (over black), so the colour of
an invisible pixel does not count.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: Rec. 709 luma weights.
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _premultiplied(image) -> np.ndarray:
    px = np.asarray(getattr(image, "pixels", image), dtype=np.float64)
    if px.ndim != 3 or px.shape[2] != 4:
        raise ValueError(f"images must have shape (H, W, 4); got {px.shape}")
    return np.concatenate([px[..., :3] * px[..., 3:], px[..., 3:]], axis=-1)


def _pair(a, b) -> tuple[np.ndarray, np.ndarray]:
    pa, pb = _premultiplied(a), _premultiplied(b)
    if pa.shape != pb.shape:
        raise ValueError(f"images must have the same shape; got {pa.shape} and {pb.shape}")
    return pa, pb


def rmse(a, b) -> float:
    """Root mean square difference of premultiplied linear RGBA over all pixels and channels."""
    pa, pb = _pair(a, b)
    return float(np.sqrt(np.mean((pa - pb) ** 2)))


def ssim(a, b, *, sigma: float = 1.5) -> float:
    """Mean structural similarity (Wang et al. 2004) of the luminance, Gaussian window.

    Luminance of the premultiplied colour; window standard deviation ``sigma`` pixels;
    constants ``C1 = 0.01^2``, ``C2 = 0.03^2`` for a dynamic range of 1. 1 means identical.
    """
    pa, pb = _pair(a, b)
    la, lb = pa[..., :3] @ LUMA, pb[..., :3] @ LUMA
    blur = lambda x: ndimage.gaussian_filter(x, sigma, mode="reflect", truncate=3.5)  # noqa: E731
    mu_a, mu_b = blur(la), blur(lb)
    var_a = blur(la * la) - mu_a**2
    var_b = blur(lb * lb) - mu_b**2
    cov = blur(la * lb) - mu_a * mu_b
    c1, c2 = 0.01**2, 0.03**2
    s = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / (
        (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
    )
    return float(s.mean())


def shift_correlation(image, shift, *, min_alpha: float = 0.5) -> float:
    """Correlation of the image's luminance with itself moved by ``shift`` pixels.

    Pearson correlation of the premultiplied luminance at pixel ``p`` and at ``p + shift``
    over every pair whose two pixels have alpha >= ``min_alpha``. A pattern that repeats with
    that shift scores near 1, unrelated noise near 0: the test of a periodic noise template.

    Parameters
    ----------
    image : Frame or ndarray, shape (H, W, 4)
    shift : (float, float)
        ``(dx, dy)`` in pixels, x to the right, y down (row order); rounded to whole pixels.
    min_alpha : float, default 0.5
        Pixels less opaque than this are left out (the background is not a pattern).
    """
    px = _premultiplied(image)
    dx, dy = (round(float(s)) for s in shift)
    h, w = px.shape[:2]
    if abs(dx) >= w or abs(dy) >= h:
        raise ValueError(f"shift must be smaller than the image {w} x {h}; got ({dx}, {dy})")
    lum = px[..., :3] @ LUMA
    ok = px[..., 3] >= min_alpha
    rows = slice(max(0, -dy), h - max(0, dy)), slice(max(0, dy), h - max(0, -dy))
    cols = slice(max(0, -dx), w - max(0, dx)), slice(max(0, dx), w - max(0, -dx))
    a, b = lum[rows[0], cols[0]], lum[rows[1], cols[1]]
    both = ok[rows[0], cols[0]] & ok[rows[1], cols[1]]
    if np.count_nonzero(both) < 2:
        raise ValueError(f"the image has fewer than 2 opaque pixel pairs {shift} apart")
    x, y = a[both] - a[both].mean(), b[both] - b[both].mean()
    denom = float(np.sqrt(np.dot(x, x) * np.dot(y, y)))
    return float(np.dot(x, y) / denom) if denom > 0 else 0.0


def edge_profile(image, front, behind=None, *, reach: int = 4) -> np.ndarray:
    """Mean premultiplied luminance by signed distance to the edge of a front object.

    ``front`` (H, W) bool marks the pixels of the front object (e.g. ``alpha > 0.5`` in a render
    of it alone); ``behind`` (H, W) bool, optional, keeps only pixels where something lies
    behind (the profile then crosses from the front object onto what it occludes). Returns
    the mean luminance at whole signed distances ``-reach .. reach`` pixels (negative
    outside, positive inside; the edge itself, distance 0, is NaN: no pixel centre lies on
    it), shape (2 reach + 1,).
    """
    px = _premultiplied(image)
    front = np.asarray(front, dtype=bool)
    if front.shape != px.shape[:2]:
        raise ValueError(f"front must have the image's shape {px.shape[:2]}; got {front.shape}")
    keep = np.ones_like(front) if behind is None else np.asarray(behind, dtype=bool)
    if keep.shape != front.shape:  # a (H, 1) or (W,) mask would broadcast silently
        raise ValueError(
            f"behind must be None or have the image's shape {px.shape[:2]}; got {keep.shape}"
        )
    dist = ndimage.distance_transform_edt(front) - ndimage.distance_transform_edt(~front)
    lum = px[..., :3] @ LUMA
    out = np.full(2 * reach + 1, np.nan)
    for k in range(-reach, reach + 1):
        sel = keep & (np.round(dist) == k)
        if k != 0 and sel.any():
            out[k + reach] = lum[sel].mean()
    return out


def edge_separation(image, front, behind=None, *, reach: int = 4) -> float:
    """How much darker the band around the edge of a front object is than both of its sides:
    ``1 - min(L at distances -reach + 1 .. reach - 1) / mean(L at -reach, reach)`` of
    :func:`edge_profile`; 0 for no dip, 1 for a black outline. The measure of halos: streaks
    in front separate from those behind by a dark line between them. ``reach`` should exceed
    the outline's width in pixels."""
    p = edge_profile(image, front, behind, reach=reach)
    sides = np.nanmean([p[0], p[-1]])
    edge = np.nanmin(p[1:-1])
    return float(1.0 - edge / sides) if sides > 0 else 0.0
