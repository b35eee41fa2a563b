"""Clipping planes and a clipping box: cutting occluding parts of the volume away (paper sec.
6.1, fig. 9b).

``clip_planes=[(point, normal), ...]`` removes, for each plane, the half-space its normal points
into; ``clip_box=(lo, hi)`` keeps only what lies inside the box. Both are in world units and
both are convex, so a ray meets what is kept of the domain in one interval: the ray caster
intersects the ray's box interval with each plane's half-line before it marches
(``make_ray`` in shaders/ray.glsl, :meth:`lic3d.derived.LocalView.interval` in the reference).
Clipped space costs nothing (no samples, no LIC), rays start on the cut surface even where the
camera looks through a removed region, and the LIC itself is not cut: streamlines run through
the removed parts as before, so the cut face shows the interior of the same 3D LIC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate

#: At most this many clipping planes.
MAX_CLIP_PLANES = 6


@dataclass(frozen=True, eq=False)
class Clipping:
    """Resolved clipping: ``planes`` (k, 2, 3) world (point, unit normal) per plane, ``box``
    (2, 3) world (lo, hi) or None."""

    planes: np.ndarray
    box: np.ndarray | None


NO_CLIPPING = Clipping(np.zeros((0, 2, 3)), None)


def resolve_clipping(clip_planes=None, clip_box=None) -> Clipping:
    """Validate ``clip_planes=`` and ``clip_box=`` (see :mod:`lic3d.clipping`)."""
    planes = []
    if clip_planes is not None:
        try:
            items = list(clip_planes)
        except TypeError:
            raise ValueError(
                f"clip_planes must be a list of (point, normal) pairs; got "
                f"{_validate._show(clip_planes)}"
            ) from None
        if len(items) > MAX_CLIP_PLANES:
            raise ValueError(
                f"clip_planes takes at most {MAX_CLIP_PLANES} planes; got {len(items)}"
            )
        for k, item in enumerate(items):
            try:
                point, normal = item
            except (TypeError, ValueError):
                raise ValueError(
                    f"clip_planes[{k}] must be a (point, normal) pair of 3-vectors; got "
                    f"{_validate._show(item)}"
                ) from None
            p = _validate.vector3(f"clip_planes[{k}] point", point)
            n = _validate.vector3(f"clip_planes[{k}] normal", normal)
            top = float(np.max(np.abs(n)))
            if top == 0.0:
                raise ValueError(
                    f"clip_planes[{k}] normal must be a non-zero vector; got [0, 0, 0]"
                )
            n = n / top
            planes.append((p, n / np.linalg.norm(n)))
    box = None
    if clip_box is not None:
        try:
            lo, hi = clip_box
        except (TypeError, ValueError):
            raise ValueError(
                f"clip_box must be (lo, hi), two 3-vectors in world units, or None; got "
                f"{_validate._show(clip_box)}"
            ) from None
        lo = _validate.vector3("clip_box lo", lo)
        hi = _validate.vector3("clip_box hi", hi)
        if not np.all(lo < hi):
            raise ValueError(
                f"clip_box must have lo < hi on every axis; got lo {lo.tolist()}, hi {hi.tolist()}"
            )
        box = np.stack([lo, hi])
    if not planes and box is None:
        return NO_CLIPPING
    arr = np.array(planes, dtype=np.float64).reshape(-1, 2, 3)
    return Clipping(arr, box)
