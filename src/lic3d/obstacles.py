"""Obstacles: solid bodies in the flow (``docs/math.md``, section "Obstacles").

A :class:`~lic3d.VectorField` keeps the nodes whose vectors were NaN (and those of a user mask)
as its obstacle mask :attr:`~lic3d.VectorField.obstacles`. The LIC keyword ``obstacles``
chooses what renders and probes make of it:

``"none"`` (default)
    The mask is ignored: the NaN vectors are zero flow, as without this option.
``"flow-stops"``
    Streamlines stop at the solid: a LIC step whose end lies in the solid is not taken, as one
    that leaves the domain box, and a point inside the solid has ``rho = N(r)``, as one outside
    the box.
``"show"``
    ``"flow-stops"``, and the ray caster draws the solid as an opaque body of
    ``obstacle_color``, lit by a headlight: a ray that reaches the solid ends there.

Geometry, one definition for the GPU and :mod:`lic3d.reference`: the mask is a node volume of
0 and 1, interpolated trilinearly like the field (clamped at the edges); a point is solid where
the interpolated mask ``m(p)`` is at least :data:`MASK_THRESHOLD`. On the GPU it is a
single-channel normalised 8-bit texture (0 and 255, read as exactly 0 and 1).

The body's surface: between the last ray sample outside the solid (the ray's entry into the box
for its first sample) and the first inside, :data:`BISECTION_STEPS` bisections of the ray
interval on ``m >= 0.5``; the hit is the middle of the final interval. Its normal is
``-grad m`` (outward) by central differences of one node spacing per axis, and its colour
``c (AMBIENT + (1 - AMBIENT) max(n . v, 0))`` with ``v`` towards the eye (a headlight).
"""

from __future__ import annotations

import numpy as np
from PIL import ImageColor
from scipy import ndimage

from . import _validate
from .field import VectorField

#: The values of the ``obstacles`` keyword.
OBSTACLE_MODES: tuple[str, ...] = ("none", "flow-stops", "show")
#: A point is solid where the trilinearly interpolated 0/1 mask is at least this.
MASK_THRESHOLD = 0.5
#: Bisections of the ray interval that holds the body's surface (the hit is within
#: ``2^-BISECTION_STEPS`` of a ray step of the surface).
BISECTION_STEPS = 8
#: The body's ambient term: its silhouette, lit edge-on, keeps this fraction of its colour.
OBSTACLE_AMBIENT = 0.25
#: ``obstacle_color`` unless told otherwise (a light grey), linear RGB in [0, 1].
DEFAULT_OBSTACLE_COLOR = (0.8, 0.8, 0.8)


def resolve_obstacles(field: VectorField, obstacles: str) -> str:
    """Validate the ``obstacles`` keyword; returns the mode the scene uses: ``"none"`` when the
    field has no obstacle mask (the option then compiles to nothing, and the image is the one
    an empty solid gives, that of ``"none"``)."""
    _validate.choice("obstacles", obstacles, OBSTACLE_MODES)
    return obstacles if field.obstacles is not None else "none"


def resolve_obstacle_color(obstacle_color, obstacles: str) -> tuple[float, float, float]:
    """Validate ``obstacle_color`` (None, a colour name or ``"#rrggbb"``, or 3 floats in
    [0, 1]) given with the requested ``obstacles`` mode (only ``"show"`` draws a body)."""
    if obstacle_color is None:
        return DEFAULT_OBSTACLE_COLOR
    if obstacles != "show":
        raise ValueError(
            f"obstacle_color is a parameter of obstacles='show'; got obstacles={obstacles!r}: "
            f"pass obstacles='show' or no obstacle_color"
        )
    if isinstance(obstacle_color, str):
        try:
            rgb = ImageColor.getrgb(obstacle_color)[:3]
        except ValueError:
            raise ValueError(
                f"obstacle_color must be a colour name such as 'grey' or '#rrggbb', or 3 floats "
                f"in [0, 1]; got {obstacle_color!r}"
            ) from None
        return tuple(c / 255.0 for c in rgb)  # type: ignore[return-value]
    try:
        arr = np.asarray(obstacle_color, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 1:
        raise ValueError(
            f"obstacle_color must be a colour name such as 'grey' or '#rrggbb', or 3 floats in "
            f"[0, 1]; got {_validate._show(obstacle_color)}"
        )
    return tuple(float(c) for c in arr)  # type: ignore[return-value]


def mask_texels(field: VectorField) -> np.ndarray:
    """The obstacle texture's texels: uint8 (nz, ny, nx), 255 in the solid, 0 elsewhere (read
    as 1 and 0 through a normalised sampler)."""
    return np.where(field.obstacles, np.uint8(255), np.uint8(0))


def brick_solid(mask: np.ndarray, cells: int, bricks: tuple[int, int, int]) -> np.ndarray:
    """1 where a brick of ``cells``^3 grid cells, or its apron of one node, holds a solid node
    (so that some point in it may be solid), else 0; uint8 of shape ``bricks`` (nbz, nby, nbx).
    The same node windows ``[cells b - 1, cells b + cells + 1]`` as the brick ranges of the
    importance (lic3d.passes.empty_space)."""
    out = mask
    for axis, nb in enumerate(bricks):
        n = out.shape[axis]
        parts = []
        for b in range(nb):
            lo, hi = max(cells * b - 1, 0), min(cells * b + cells + 1, n - 1)
            window = np.take(out, np.arange(lo, hi + 1), axis=axis)
            parts.append(window.any(axis=axis, keepdims=True))
        out = np.concatenate(parts, axis=axis)
    return out.astype(np.uint8)


class Solid:
    """The obstacle mask as the shaders read it, in float64 (for :mod:`lic3d.reference`):
    local positions (box-local units, as :class:`lic3d.derived.LocalLic`)."""

    def __init__(self, field: VectorField, spacing: np.ndarray, periodic=(False,) * 3) -> None:
        mask = field.obstacles.astype(np.float64)
        self.nodes = np.array(mask.shape[::-1], dtype=np.float64)  # (nx, ny, nz)
        self.periodic = np.array(periodic, dtype=bool)
        for axis, p in enumerate(self.periodic):  # node 0 repeated past node n - 1
            if p:
                along = 2 - axis
                mask = np.concatenate([mask, np.take(mask, [0], axis=along)], axis=along)
        self.mask = mask
        self.spacing = np.asarray(spacing, dtype=np.float64)

    def value_at_index(self, index: np.ndarray) -> np.ndarray:
        """Trilinear mask at node-index coordinates (M, 3) in (x, y, z), clamped at the edges
        (wrapped on the periodic axes of ``boundary="periodic"``, as the field)."""
        if self.periodic.any():
            n = self.nodes
            index = np.where(self.periodic, index - n * np.floor(index / n), index)
        return ndimage.map_coordinates(
            self.mask, index[:, ::-1].T, order=1, mode="nearest", prefilter=False
        )

    def value(self, p: np.ndarray) -> np.ndarray:
        """Trilinear mask at local points (M, 3)."""
        return self.value_at_index(p / self.spacing)

    def solid(self, p: np.ndarray) -> np.ndarray:
        """Whether local points (M, 3) lie in the solid (``m >= MASK_THRESHOLD``)."""
        return self.value(p) >= MASK_THRESHOLD

    def hit(self, q: np.ndarray, d: np.ndarray, t_out: np.ndarray, t_in: np.ndarray):
        """The body's surface on rays ``q + t d`` (M, 3) between ``t_out`` (not solid) and
        ``t_in`` (solid), by :data:`BISECTION_STEPS` bisections: the hit distance (M,)."""
        lo, hi = t_out.astype(np.float64).copy(), t_in.astype(np.float64).copy()
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            inside = self.solid(q + mid[:, None] * d)
            hi = np.where(inside, mid, hi)
            lo = np.where(inside, lo, mid)
        return 0.5 * (lo + hi)

    def normal(self, p: np.ndarray) -> np.ndarray:
        """Unit outward normals ``-grad m`` at local points (M, 3) by central differences of one
        node spacing per axis; zero where the gradient vanishes."""
        index = p / self.spacing
        grad = np.zeros_like(index)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            grad[:, k] = self.value_at_index(index + e) - self.value_at_index(index - e)
        grad = -grad / self.spacing  # d/dp = d/dindex / spacing; outward: towards smaller m
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        return np.where(norm > 0.0, grad / np.where(norm > 0.0, norm, 1.0), 0.0)


def shade_body(color, normal: np.ndarray, view: np.ndarray) -> np.ndarray:
    """The body's colour (M, 3) at unit ``normal`` (M, 3) seen from unit ``view`` (M, 3)
    (towards the eye): ``color (AMBIENT + (1 - AMBIENT) max(n . v, 0))``, a headlight; a zero
    normal (no gradient) counts as facing the eye."""
    cos = np.sum(normal * view, axis=1)
    cos = np.where(np.any(normal != 0.0, axis=1), np.maximum(cos, 0.0), 1.0)
    lit = OBSTACLE_AMBIENT + (1.0 - OBSTACLE_AMBIENT) * cos
    return np.asarray(color, dtype=np.float64)[None, :] * lit[:, None]
