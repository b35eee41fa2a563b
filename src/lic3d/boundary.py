"""Boundaries of the LIC domain per axis: ``"clamp"`` (streamlines stop at the box) or
``"periodic"`` (the field is one period of a periodic flow: streamlines wrap around).

Convention (what simulation codes store; ``docs/math.md``, "Periodic boundaries"): on a
periodic axis the grid's ``n`` nodes sample one period of length ``n * spacing``; node ``n``
would repeat node 0 and is not stored. The domain on that axis is ``[0, n * spacing)`` from the
first node, one spacing longer than the clamped box ``(n - 1) * spacing``, and between the last
node and the period's end the field interpolates between node ``n - 1`` and node 0 (a field
texture with ``REPEAT`` wrap does exactly this). Positions along a streamline are wrapped into
``[0, period)`` on periodic axes, where the world-fixed noise is read.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import _validate
from .field import VectorField

#: The boundary names (``boundary=``).
BOUNDARIES: tuple[str, ...] = ("clamp", "periodic")
#: The default: streamlines stop at the domain box on every axis.
CLAMP: tuple[str, str, str] = ("clamp", "clamp", "clamp")


def resolve_boundary(boundary) -> tuple[str, str, str]:
    """Validate ``boundary=``: one name of :data:`BOUNDARIES` for every axis, or a sequence of
    three names for x, y, z; returns the three names."""
    if isinstance(boundary, str) and boundary in BOUNDARIES:
        return (boundary, boundary, boundary)
    allowed = ", ".join(repr(b) for b in BOUNDARIES)
    if (
        isinstance(boundary, str)
        or not isinstance(boundary, Sequence)
        or len(boundary) != 3
        or not all(isinstance(b, str) and b in BOUNDARIES for b in boundary)
    ):
        raise ValueError(
            f"boundary must be one of {allowed}, or a sequence of three of them for the axes "
            f"x, y, z (e.g. ('periodic', 'periodic', 'clamp')); got {_validate._show(boundary)}"
        )
    return tuple(boundary)  # type: ignore[return-value]


def periodic_axes(boundary: Sequence[str]) -> tuple[bool, bool, bool]:
    """``(x, y, z)``: True on the periodic axes of resolved boundary names."""
    return tuple(b == "periodic" for b in boundary)  # type: ignore[return-value]


def domain_extent(field: VectorField, periodic: Sequence[bool]) -> np.ndarray:
    """The domain's size along x, y, z in world units, shape (3,): ``(n - 1) * spacing`` on a
    clamped axis, the period ``n * spacing`` on a periodic one."""
    return field.extent + np.where(np.asarray(periodic, dtype=bool), field.spacing, 0.0)


def wrap(p: np.ndarray, period: np.ndarray, periodic: Sequence[bool]) -> np.ndarray:
    """Positions (M, 3) wrapped into ``[0, period)`` on the periodic axes (unchanged on the
    others): ``p - period floor(p / period)``, as ``wrap_position`` of shaders/field.glsl."""
    mask = np.asarray(periodic, dtype=bool)
    if not mask.any():
        return p
    wrapped = p - period * np.floor(p / period)
    return np.where(mask, wrapped, p)


def glsl_mask(periodic: Sequence[bool]) -> str | None:
    """The ``PERIODIC`` define of the shaders, a ``bvec3`` literal of the periodic axes, or
    None (not defined) where no axis is periodic."""
    if not any(periodic):
        return None
    return "bvec3(" + ", ".join("true" if p else "false" for p in periodic) + ")"


def set_wrap(texture, periodic: Sequence[bool]) -> None:
    """A grid texture (field, importance, colour or LIC volume) repeats on the periodic axes
    and clamps on the others. Set on every bind: textures are cached and shared between
    renders of either boundary."""
    x, y, z = (bool(p) for p in periodic)
    if (texture.repeat_x, texture.repeat_y, texture.repeat_z) != (x, y, z):
        texture.repeat_x, texture.repeat_y, texture.repeat_z = x, y, z


def periodic_brick_ranges(
    lo: np.ndarray, hi: np.ndarray, nodes: Sequence[int], periodic: Sequence[bool], cells: int
) -> tuple[np.ndarray, np.ndarray]:
    """The brick ranges ``(lo, hi)`` (nbz, nby, nbx) of a clamped grid made conservative for
    the periodic axes: the seam cell between node ``n - 1`` and node 0 (and a point rounded
    across the seam) may read either end of the axis, so the first and the last brick take the
    union of their ranges; where the seam cell lies past the last brick (``n - 1`` a multiple
    of ``cells``) a brick holding that union is appended. ``nodes`` is ``(nx, ny, nz)``."""
    lo, hi = np.array(lo), np.array(hi)
    for axis in range(3):
        n, along = int(nodes[axis]), 2 - axis  # x is the last array axis
        if not periodic[axis] or lo.shape[along] == 0:
            continue
        first, last = (slice(None),) * along + (0,), (slice(None),) * along + (-1,)
        u_lo = np.minimum(lo[first], lo[last])
        u_hi = np.maximum(hi[first], hi[last])
        lo[first], lo[last], hi[first], hi[last] = u_lo, u_lo, u_hi, u_hi
        if (n - 1) % cells == 0:
            lo = np.concatenate([lo, np.expand_dims(u_lo, along)], axis=along)
            hi = np.concatenate([hi, np.expand_dims(u_hi, along)], axis=along)
    return lo, hi


def framed(field: VectorField, boundary):
    """What the default camera frames (:meth:`lic3d.Camera.orbit`): the field, or where some
    axis of ``boundary`` (validated here) is periodic, the box rendered, ``[[origin], [origin +
    domain_extent]]`` (2, 3)."""
    periodic = periodic_axes(resolve_boundary(boundary))
    if not any(periodic):
        return field
    return np.stack([field.origin, field.origin + domain_extent(field, periodic)])
