"""Procedural vector fields (formulas in ``MATH.md`` section 9).

Every dataset is sampled with ``np.linspace`` nodes (the last node included) on the unit cube
``[0, 1]^3``, so ``spacing = 1 / (n - 1)`` per axis and ``origin = (0, 0, 0)``, except where its
docstring names another domain.
"""

from __future__ import annotations

import numpy as np

from . import _validate
from .field import VectorField


def _grid(shape, length: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Node coordinates ``(z, y, x)`` on ``[0, length]^3`` as broadcastable arrays, and the
    spacing (dx, dy, dz)."""
    if isinstance(shape, (int, np.integer)):
        shape = (shape, shape, shape)
    try:
        nz, ny, nx = shape
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (nz, ny, nx) or an int; got {shape!r}") from None
    nz, ny, nx = (
        _validate.integer(f"shape[{i}]", n, low=2, high=4096) for i, n in enumerate((nz, ny, nx))
    )
    z = np.linspace(0.0, length, nz)[:, None, None]
    y = np.linspace(0.0, length, ny)[None, :, None]
    x = np.linspace(0.0, length, nx)[None, None, :]
    return z, y, x, length / (np.array([nx, ny, nz]) - 1.0)


def tornado(shape=(128, 128, 128), time: int = 0) -> VectorField:
    """Crawfis' procedural tornado on [0, 1]^3 (z is the tornado's axis).

    Per height z the core sits at ``xc = 0.5 + 0.1 sin(0.04 t + 10 z)``,
    ``yc = 0.5 + 0.1 cos(0.03 t + 3 z)``; with ``r = 0.1 + 0.4 z^2 + 0.1 z sin(8 z)``,
    ``r2 = 0.2 + 0.1 z``, ``rho = |(x, y) - (xc, yc)|``, ``c = 1`` if ``|r - rho| <= r2`` else
    ``0.8 - |r - rho|``, ``z0 = max(0, 0.1 (0.1 - rho z))``, ``rho' = sqrt(rho^2 + z0^2)`` and
    ``s = (r + r2 - rho') c / ((rho' + 1e-11)(1 + z))`` the velocity is
    ``u = s (y - yc) + 0.1 (x - xc)``, ``v = -s (x - xc) + 0.1 (y - yc)``, ``w = s z0``.

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    time : int
        Frame number t of the animated tornado.

    Returns
    -------
    VectorField
        float32 data; speeds are O(1) (about 0.29 on the core line at z = 0).
    """
    z, y, x, spacing = _grid(shape)
    t = float(_validate.real("time", time))
    xc = 0.5 + 0.1 * np.sin(0.04 * t + 10.0 * z)
    yc = 0.5 + 0.1 * np.cos(0.03 * t + 3.0 * z)
    r = 0.1 + 0.4 * z**2 + 0.1 * z * np.sin(8.0 * z)
    r2 = 0.2 + 0.1 * z
    dx, dy = x - xc, y - yc
    rho = np.sqrt(dx**2 + dy**2)
    dev = np.abs(r - rho)
    c = np.where(dev <= r2, 1.0, 0.8 - dev)
    z0 = np.maximum(0.0, 0.1 * (0.1 - rho * z))
    rho1 = np.sqrt(rho**2 + z0**2)
    s = (r + r2 - rho1) * c / ((rho1 + 1e-11) * (1.0 + z))
    u = s * dy + 0.1 * dx
    v = -s * dx + 0.1 * dy
    w = np.broadcast_to(s * z0, u.shape)
    data = np.stack(np.broadcast_arrays(u, v, w), axis=-1).astype(np.float32)
    return VectorField(data, spacing=spacing)


def uniform(shape=(32, 32, 32), direction=(1.0, 0.0, 0.0), speed: float = 1.0) -> VectorField:
    """Constant flow ``v = speed * direction / |direction|`` on [0, 1]^3.

    Streamlines are straight lines, so the LIC has a closed form (``MATH.md`` section 1).
    """
    z, y, x, spacing = _grid(shape)
    d = _validate.vector3("direction", direction)
    norm = np.linalg.norm(d)
    if norm == 0:
        raise ValueError("direction must be a non-zero vector; got [0, 0, 0]")
    speed = _validate.real("speed", speed, low=0.0)
    vec = (speed * d / norm).astype(np.float32)
    data = np.broadcast_to(vec, (z.shape[0], y.shape[1], x.shape[2], 3))
    return VectorField(data, spacing=spacing)


def rotation(
    shape=(32, 32, 32), axis=(0.0, 0.0, 1.0), rate: float = 1.0, center=(0.5, 0.5, 0.5)
) -> VectorField:
    """Solid-body rotation ``v = rate * a x (p - center)``, ``a = axis / |axis|``, on [0, 1]^3.

    Streamlines are circles around the axis through ``center``; the speed is ``rate`` times the
    distance from the axis (zero on it). The field is linear, so trilinear interpolation
    reproduces it exactly and a tracer's radius drift is pure integrator error (``MATH.md`` 2).
    """
    z, y, x, spacing = _grid(shape)
    a = _validate.vector3("axis", axis)
    if np.linalg.norm(a) == 0:
        raise ValueError("axis must be a non-zero vector; got [0, 0, 0]")
    a = a / np.linalg.norm(a)
    c = _validate.vector3("center", center)
    rate = _validate.real("rate", rate)
    px, py, pz = np.broadcast_arrays(x - c[0], y - c[1], z - c[2])
    p = np.stack([px, py, pz], axis=-1)
    data = (rate * np.cross(a, p)).astype(np.float32)
    return VectorField(data, spacing=spacing)


def abc(shape=(64, 64, 64), a: float = 1.0, b: float = 1.0, c: float = 1.0) -> VectorField:
    """Arnold-Beltrami-Childress flow on ``[0, 2 pi]^3`` (periodic; the last node repeats the
    first): ``u = a sin z + c cos y``, ``v = b sin x + a cos z``, ``w = c sin y + b cos x``.

    Divergence-free with ``curl v = v``; for a = b = c = 1 it has 8 stagnation points, at odd
    multiples of pi/4, and chaotic streamlines: a curved-flow test case.
    """
    z, y, x, spacing = _grid(shape, 2.0 * np.pi)
    a, b, c = (_validate.real(n, v) for n, v in (("a", a), ("b", b), ("c", c)))
    u = a * np.sin(z) + c * np.cos(y)
    v = b * np.sin(x) + a * np.cos(z)
    w = c * np.sin(y) + b * np.cos(x)
    data = np.stack(np.broadcast_arrays(u, v, w), axis=-1).astype(np.float32)
    return VectorField(data, spacing=spacing)
