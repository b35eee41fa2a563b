"""Procedural vector fields (formulas in ``docs/math.md`` section 9).

Every dataset accepts any ``shape`` (an int or ``(nz, ny, nx)``, at least 2 nodes per axis) and
is sampled with ``np.linspace`` nodes on an axis-aligned box ``[x0, x1] x [y0, y1] x [z0, z1]``,
the last node included: ``spacing = (x1 - x0, y1 - y0, z1 - z0) / (n - 1)`` per axis and
``origin = (x0, y0, z0)``. The box is the unit cube ``[0, 1]^3`` unless the docstring names
another domain. :data:`NAMES` lists every dataset.

Memory: every dataset fills one preallocated float32 ``(nz, ny, nx, 3)`` array (12 bytes per
node), which the returned :class:`~lic3d.field.VectorField` adopts without a copy. The float64
formulas are evaluated chunk by chunk (whole x rows, about 16k nodes per chunk), so generation
needs a working set of a few MB beyond the field itself, whatever the shape (a 512^3 field is
1.5 GiB). The formulas are elementwise: the values are those of evaluating them on the whole
grid at once, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import _validate
from .field import VectorField

#: Nodes per chunk of :func:`_sample` (whole x rows, at least one): 128 KiB per float64
#: temporary, so a formula's working set stays in the L2 cache.
_CHUNK_NODES = 1 << 14


def _shape(shape) -> tuple[int, int, int]:
    """``shape`` validated as ``(nz, ny, nx)`` (an int means a cube), at least 2 nodes per axis."""
    if isinstance(shape, (int, np.integer)):
        shape = (shape, shape, shape)
    try:
        nz, ny, nx = shape
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (nz, ny, nx) or an int; got {shape!r}") from None
    nz, ny, nx = (
        _validate.integer(f"shape[{i}]", n, low=2, high=4096) for i, n in enumerate((nz, ny, nx))
    )
    return nz, ny, nx


def _grid(
    shape, lower=0.0, upper=1.0, *, endpoint: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nodes of the box ``[x0, x1] x [y0, y1] x [z0, z1]`` sampled with ``np.linspace``.

    ``lower = (x0, y0, z0)`` and ``upper = (x1, y1, z1)`` (a scalar means the same value on every
    axis). Returns the node coordinates ``(z, y, x)`` as broadcastable arrays of shapes
    (nz, 1, 1), (1, ny, 1) and (1, 1, nx), the spacing ``(dx, dy, dz) = (upper - lower) / (n - 1)``
    and the origin ``lower``, so the last node is ``upper``. With ``endpoint=False`` the nodes
    sample one period ``[lower, upper)`` (``boundary="periodic"``): spacing ``(upper - lower) /
    n``, and the node that would sit on ``upper`` (repeating the first) is not stored.
    """
    nz, ny, nx = _shape(shape)
    lo = np.broadcast_to(np.asarray(lower, dtype=np.float64), (3,))
    hi = np.broadcast_to(np.asarray(upper, dtype=np.float64), (3,))
    z = np.linspace(lo[2], hi[2], nz, endpoint=endpoint)[:, None, None]
    y = np.linspace(lo[1], hi[1], ny, endpoint=endpoint)[None, :, None]
    x = np.linspace(lo[0], hi[0], nx, endpoint=endpoint)[None, None, :]
    cells = np.array([nx, ny, nz]) - (1.0 if endpoint else 0.0)
    return z, y, x, (hi - lo) / cells, lo.copy()


# Every dataset is a pure velocity function ``_xxx_velocity(x, y, z, ...)`` of broadcastable
# float64 coordinates, returning the components (u, v, w) (not necessarily broadcast to one
# shape), sampled by ``_sample``. The functions are safe at every point (no division by zero), so
# the tests evaluate them at exact points such as critical points, and elementwise (no reduction
# over the array, nothing that depends on its extent), so sampling them block by block gives the
# same bits as sampling them on the whole grid at once.


def _sample(
    velocity: Callable[..., tuple],
    shape,
    lower=0.0,
    upper=1.0,
    *,
    args: tuple = (),
    endpoint: bool = True,
) -> VectorField:
    """Sample ``velocity(x, y, z, *args)`` on the nodes of :func:`_grid` into a float32 field.

    ``velocity`` takes broadcastable float64 coordinates and returns the components
    ``(u, v, w)``, each broadcastable to the coordinates' shape (scalars included). It is
    evaluated on blocks of the grid's coordinate arrays (``z[k0:k1]``, ``y[:, j0:j1]`` and all
    of ``x``, about :data:`_CHUNK_NODES` nodes per block) and each block is cast to float32 into
    its slot of one preallocated ``(nz, ny, nx, 3)`` array, which the field adopts without a
    copy. For elementwise formulas the result is bit-identical to evaluating the formula on the
    whole grid and casting the stacked components, at a peak memory of the float32 field plus
    a few block-sized float64 temporaries. ``endpoint=False``: one period, as :func:`_grid`.
    """
    z, y, x, spacing, origin = _grid(shape, lower, upper, endpoint=endpoint)
    nz, ny, nx = z.shape[0], y.shape[1], x.shape[2]
    data = np.empty((nz, ny, nx, 3), dtype=np.float32)
    rows = max(1, _CHUNK_NODES // nx)  # y rows per block
    layers = max(1, rows // ny)  # z layers per block once a block holds every row
    rows = min(rows, ny)
    for k0 in range(0, nz, layers):
        zs = z[k0 : k0 + layers]
        for j0 in range(0, ny, rows):
            block = data[k0 : k0 + layers, j0 : j0 + rows]
            uvw = velocity(x, y[:, j0 : j0 + rows], zs, *args)
            for c in range(3):
                block[..., c] = uvw[c]  # broadcasts, and rounds float64 to float32 as astype
    return VectorField(data, spacing=spacing, origin=origin, copy=False)


def _tornado_velocity(x, y, z, time: float):
    xc = 0.5 + 0.1 * np.sin(0.04 * time + 10.0 * z)
    yc = 0.5 + 0.1 * np.cos(0.03 * time + 3.0 * z)
    r = 0.1 + 0.4 * z**2 + 0.1 * z * np.sin(8.0 * z)
    r2 = 0.2 + 0.1 * z
    dx, dy = x - xc, y - yc
    rho = np.sqrt(dx**2 + dy**2)
    dev = np.abs(r - rho)
    c = np.where(dev <= r2, 1.0, 0.8 - dev)
    z0 = np.maximum(0.0, 0.1 * (0.1 - rho * z))
    rho1 = np.sqrt(rho**2 + z0**2)
    s = (r + r2 - rho1) * c / ((rho1 + 1e-11) * (1.0 + z))
    return s * dy + 0.1 * dx, -s * dx + 0.1 * dy, s * z0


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
        float32 data, origin (0, 0, 0), last node (1, 1, 1); speeds are O(1) (about 0.29 on
        the core line at z = 0).
    """
    shape = _shape(shape)
    t = float(_validate.real("time", time))
    return _sample(_tornado_velocity, shape, args=(t,))


def uniform(shape=(32, 32, 32), direction=(1.0, 0.0, 0.0), speed: float = 1.0) -> VectorField:
    """Constant flow ``v = speed * direction / |direction|`` on [0, 1]^3.

    Streamlines are straight lines, so the LIC has a closed form (``docs/math.md`` section 1).
    """
    shape = _shape(shape)
    d = _validate.vector3("direction", direction)
    norm = _validate.norm(d)
    if norm == 0:
        raise ValueError("direction must be a non-zero vector; got [0, 0, 0]")
    speed = _validate.real("speed", speed, low=0.0)
    vec = tuple(speed * d / norm)
    return _sample(lambda x, y, z: vec, shape)


def _rotation_velocity(x, y, z, axis: np.ndarray, rate: float, center: np.ndarray):
    # rate * (axis x p), p = (x, y, z) - center, in np.cross's order of operations
    px, py, pz = x - center[0], y - center[1], z - center[2]
    a0, a1, a2 = axis
    return rate * (a1 * pz - a2 * py), rate * (a2 * px - a0 * pz), rate * (a0 * py - a1 * px)


def rotation(
    shape=(32, 32, 32), axis=(0.0, 0.0, 1.0), rate: float = 1.0, center=(0.5, 0.5, 0.5)
) -> VectorField:
    """Solid-body rotation ``v = rate * a x (p - center)``, ``a = axis / |axis|``, on [0, 1]^3.

    Streamlines are circles around the axis through ``center``; the speed is ``rate`` times the
    distance from the axis (zero on it). The field is linear, so trilinear interpolation
    reproduces it exactly and a tracer's radius drift is pure integrator error
    (``docs/math.md`` section 2).
    """
    shape = _shape(shape)
    a = _validate.vector3("axis", axis)
    if not np.any(a):
        raise ValueError("axis must be a non-zero vector; got [0, 0, 0]")
    a = a / _validate.norm(a)
    c = _validate.vector3("center", center)
    rate = _validate.real("rate", rate)
    return _sample(_rotation_velocity, shape, args=(a, rate, c))


def _abc_velocity(x, y, z, a: float, b: float, c: float):
    return (
        a * np.sin(z) + c * np.cos(y),
        b * np.sin(x) + a * np.cos(z),
        c * np.sin(y) + b * np.cos(x),
    )


def abc(
    shape=(64, 64, 64),
    a: float = 1.0,
    b: float = 1.0,
    c: float = 1.0,
    *,
    endpoint: bool = True,
) -> VectorField:
    """Arnold-Beltrami-Childress flow on ``[0, 2 pi]^3`` (periodic; by default the last node
    repeats the first): ``u = a sin z + c cos y``, ``v = b sin x + a cos z``, ``w = c sin y + b
    cos x``.

    Divergence-free with ``curl v = v``; for a = b = c = 1 it has 8 stagnation points, at odd
    multiples of pi/4, and chaotic streamlines: a curved-flow test case. ``endpoint=False``
    samples one period the way ``boundary="periodic"`` reads it: spacing ``2 pi / n``, no node
    on ``2 pi``.
    """
    shape = _shape(shape)
    a, b, c = (_validate.real(n, v) for n, v in (("a", a), ("b", b), ("c", c)))
    endpoint = _check_endpoint(endpoint)
    return _sample(_abc_velocity, shape, 0.0, 2.0 * np.pi, args=(a, b, c), endpoint=endpoint)


def _check_endpoint(endpoint) -> bool:
    if not isinstance(endpoint, (bool, np.bool_)):
        raise ValueError(f"endpoint must be True or False; got {_validate._show(endpoint)}")
    return bool(endpoint)


# -- classical flows -------------------------------------------------------------------------------


def _taylor_green_velocity(x, y, z, amplitude: float):
    u = amplitude * np.sin(x) * np.cos(y) * np.cos(z)
    v = -amplitude * np.cos(x) * np.sin(y) * np.cos(z)
    return u, v, np.zeros_like(u)


def taylor_green(
    shape=(64, 64, 64), amplitude: float = 1.0, *, endpoint: bool = True
) -> VectorField:
    """Taylor-Green vortex (initial condition) on ``[0, 2 pi]^3`` (periodic; by default the last
    node repeats the first).

    ``u = V sin x cos y cos z``, ``v = -V cos x sin y cos z``, ``w = 0``: divergence-free, with
    vortex columns along z on the lines ``(x, y) = (pi/2 + m pi, pi/2 + n pi)``, where the
    velocity vanishes, the vorticity is ``omega_z = 2 V sin x sin y cos z = +-2 V cos z`` and
    ``lambda2 = -V^2 cos^2 z`` (a vortex core except on the planes ``z = pi/2 + l pi``).

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis; ``n - 1`` divisible by 4 puts nodes on the columns.
    amplitude : float
        Peak speed V (velocity units; lengths are radians of the periodic box).
    endpoint : bool, default True
        False: the nodes sample one period ``[0, 2 pi)`` (spacing ``2 pi / n``), as
        ``boundary="periodic"`` reads a grid.

    Returns
    -------
    VectorField
        float32 data, origin (0, 0, 0), last node (2 pi, 2 pi, 2 pi) (``endpoint=False``:
        ``2 pi (n - 1) / n``).
    """
    shape = _shape(shape)
    amplitude = _validate.real("amplitude", amplitude)
    endpoint = _check_endpoint(endpoint)
    return _sample(
        _taylor_green_velocity, shape, 0.0, 2.0 * np.pi, args=(amplitude,), endpoint=endpoint
    )


def _burgers_velocity(x, y, z, strain: float, circulation: float, viscosity: float):
    # u_theta / r = G (1 - exp(-q r^2)) / (2 pi r^2) = (G q / 2 pi) phi(q r^2), q = a / (4 nu),
    # phi(s) = (1 - e^-s) / s -> 1 as s -> 0 (so u_theta -> G a r / (8 pi nu) on the axis)
    q = strain / (4.0 * viscosity)
    s = q * (x**2 + y**2)
    pos = s > 0
    phi = np.where(pos, -np.expm1(-s) / np.where(pos, s, 1.0), 1.0)
    swirl = circulation * q / (2.0 * np.pi) * phi  # u_theta / r
    u = -0.5 * strain * x - swirl * y
    v = -0.5 * strain * y + swirl * x
    return u, v, strain * z


def burgers_vortex(
    shape=(64, 64, 64), strain: float = 1.0, circulation: float = 2.0, viscosity: float = 0.0225
) -> VectorField:
    """Burgers vortex: a steady viscous vortex along the z axis in axisymmetric strain, on
    ``[-1, 1]^3`` (the axis ``x = y = 0`` through the domain centre).

    In cylindrical coordinates ``(r, theta, z)`` about the axis: ``u_r = -a r / 2``,
    ``u_z = a z`` and ``u_theta = G / (2 pi r) (1 - exp(-a r^2 / (4 nu)))``, which tends to
    ``G a r / (8 pi nu)`` (solid-body rotation, zero on the axis) as r -> 0. The vorticity is
    ``omega_z = G a / (4 pi nu) exp(-r^2 / r_c^2)`` with core radius ``r_c = sqrt(4 nu / a)``.
    The defaults give ``r_c = 0.3`` (about 10 nodes across the core at 64^3) and a peak swirl of
    ``0.638 G / (2 pi r_c) = 0.68`` at ``r = 1.12 r_c``, comparable to the strain velocities
    (``a r / 2 = 0.5`` and ``a z = 1`` at the domain faces).

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    strain : float
        Axial strain rate a > 0 (1 / time).
    circulation : float
        Circulation G of the vortex (length^2 / time); its sign sets the sense of rotation
        (G > 0: counter-clockwise seen from +z).
    viscosity : float
        Kinematic viscosity nu > 0 (length^2 / time).

    Returns
    -------
    VectorField
        float32 data, origin (-1, -1, -1), last node (1, 1, 1).
    """
    shape = _shape(shape)
    strain = _validate.positive("strain", strain)
    circulation = _validate.real("circulation", circulation)
    viscosity = _validate.positive("viscosity", viscosity)
    return _sample(_burgers_velocity, shape, -1.0, 1.0, args=(strain, circulation, viscosity))


def _hill_inside(x, y, z, radius: float, speed: float):
    c = -1.5 * speed / radius**2
    u = c * x * z
    v = c * y * z
    w = -1.5 * speed * (1.0 - (2.0 * (x**2 + y**2) + z**2) / radius**2)
    return u, v, w


def _hill_outside(x, y, z, radius: float, speed: float):
    big_r = np.maximum(np.sqrt(x**2 + y**2 + z**2), radius)  # used for R >= a only
    a3 = radius**3
    c = -1.5 * speed * a3 / big_r**5
    u = c * x * z
    v = c * y * z
    w = speed * (1.0 - a3 / big_r**3) + 1.5 * speed * a3 * (x**2 + y**2) / big_r**5
    return u, v, w


def _hill_velocity(x, y, z, radius: float, speed: float):
    inside = x**2 + y**2 + z**2 < radius**2
    ins = _hill_inside(x, y, z, radius, speed)
    out = _hill_outside(x, y, z, radius, speed)
    return tuple(np.where(inside, a, b) for a, b in zip(ins, out, strict=True))


def hill_vortex(shape=(64, 64, 64), radius: float = 1.0, speed: float = 1.0) -> VectorField:
    """Hill's spherical vortex in the frame moving with it, on ``[-2 a, 2 a]^3`` (the sphere
    ``R = a`` centred in the domain, its axis along z).

    With ``rho`` the distance from the z axis and ``R`` from the centre, the Stokes stream
    function (``u_z = (1/rho) dpsi/drho``, ``u_rho = -(1/rho) dpsi/dz``) is
    ``psi = -(3 U / (4 a^2)) rho^2 (a^2 - R^2)`` inside and ``psi = (U / 2) rho^2 (1 - a^3 / R^3)``
    outside (``psi = 0`` on the sphere; note the opposite signs of the two prefactors), so

    * inside (``R < a``): ``u_z = -(3U/2) (1 - (2 rho^2 + z^2) / a^2)``,
      ``u_rho = -(3U/2) rho z / a^2``; vorticity ``omega_phi = -(15 U / (2 a^2)) rho``;
    * outside: ``u_z = U (1 - a^3/R^3) + (3U/2) a^3 rho^2 / R^5``,
      ``u_rho = -(3U/2) a^3 rho z / R^5``; irrotational, tending to the stream ``U e_z``
      far away (the vortex moves at ``-U e_z`` through fluid at rest).

    Both components are continuous on ``R = a``; the velocity vanishes on the stagnation ring
    ``rho = a / sqrt 2, z = 0`` and at the poles ``(0, 0, +-a)``, and is ``-3U/2 e_z`` at the
    centre. The field is divergence-free.

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    radius : float
        Vortex radius a > 0 (length); the domain scales with it.
    speed : float
        Free-stream speed U (velocity units); negative reverses the flow.

    Returns
    -------
    VectorField
        float32 data, origin (-2a, -2a, -2a), last node (2a, 2a, 2a).
    """
    radius = _validate.positive("radius", radius)
    shape = _shape(shape)
    speed = _validate.real("speed", speed)
    return _sample(_hill_velocity, shape, -2.0 * radius, 2.0 * radius, args=(radius, speed))


def _sphere_velocity(x, y, z, radius: float, speed: float):
    r2 = x**2 + y**2 + z**2
    outside = r2 >= radius**2
    r = np.maximum(np.sqrt(r2), radius)  # safe: the formula is used for r >= a only
    k = 0.5 * radius**3 / r**3  # a^3 / (2 r^3)
    c = np.where(outside, -3.0 * speed * k * z / r**2, 0.0)  # -3 U a^3 z / (2 r^5)
    return c * x, c * y, np.where(outside, speed * (1.0 + k), 0.0) + c * z


def sphere_potential_flow(
    shape=(64, 64, 64), radius: float = 0.25, speed: float = 1.0, obstacle: bool = False
) -> VectorField:
    """Potential flow past a solid sphere of radius a at the centre of ``[-4 a, 4 a]^3``
    (``[-1, 1]^3`` for the default a = 0.25), free stream ``U e_z``.

    Outside the sphere (``r = |p| >= a``, p relative to the centre) the velocity is the gradient
    of ``phi = U z (1 + a^3 / (2 r^3))``::

        v = U (1 + a^3 / (2 r^3)) e_z - (3 U a^3 z / (2 r^5)) p
          = U e_z + (U a^3 / 2) (e_z / r^3 - 3 z p / r^5)

    irrotational and divergence-free, with ``v . p = U z (1 - a^3 / r^3)``: no flow through the
    surface ``r = a``, where the slip velocity is ``(3/2) U sin(theta)`` (``theta`` from +z);
    stagnation points at the poles ``(0, 0, +-a)``. The disturbance decays like
    ``|v - U e_z| <= U a^3 / r^3`` (below 0.8% of U on the domain faces). Inside the sphere
    (``r < a``, the solid body) the velocity is 0.

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    radius : float
        Sphere radius a > 0 (length); the domain scales with it.
    speed : float
        Free-stream speed U (velocity units).
    obstacle : bool, default False
        True: the nodes inside the sphere (``r < a``) are the field's obstacle mask
        (:attr:`lic3d.VectorField.obstacles`), so that ``obstacles="flow-stops"`` or ``"show"``
        stop the streamlines at the body or draw it. The velocities are the same either way.

    Returns
    -------
    VectorField
        float32 data, origin (-4a, -4a, -4a), last node (4a, 4a, 4a).
    """
    radius = _validate.positive("radius", radius)
    shape = _shape(shape)
    speed = _validate.real("speed", speed)
    if not isinstance(obstacle, bool):
        raise ValueError(f"obstacle must be True or False; got {obstacle!r}")
    field = _sample(_sphere_velocity, shape, -4.0 * radius, 4.0 * radius, args=(radius, speed))
    if not obstacle:
        return field
    z, y, x, spacing, origin = _grid(shape, -4.0 * radius, 4.0 * radius)
    solid = np.empty(shape, dtype=bool)  # one byte per node, filled layer by layer
    for k in range(shape[0]):
        solid[k] = x[0] * x[0] + y[0] * y[0] + z[k] * z[k] < radius * radius
    data = np.array(field.data)  # writable, handed over to the new field
    del field
    return VectorField(data, spacing=spacing, origin=origin, copy=False, obstacles=solid)


def _benard_velocity(x, y, z, amplitude: float, wavenumber: float):
    u = amplitude * np.pi * np.sin(wavenumber * x) * np.cos(np.pi * z)
    w = -amplitude * wavenumber * np.cos(wavenumber * x) * np.sin(np.pi * z)
    return u, np.zeros_like(y), w


def benard_rolls(
    shape=(32, 64, 128),
    amplitude: float = 1.0,
    wavenumber: float = np.pi / np.sqrt(2.0),
    rolls: int = 4,
) -> VectorField:
    """Rayleigh-Benard convection rolls (free-slip onset mode) with axes along y, on
    ``[0, rolls pi / k] x [0, 2 pi / k] x [0, 1]``.

    Stream function ``psi = A sin(k x) sin(pi z)`` in the xz-plane, ``u = dpsi/dz``, ``v = 0``,
    ``w = -dpsi/dx``: ``u = A pi sin(k x) cos(pi z)``, ``w = -A k cos(k x) sin(pi z)``.
    Divergence-free; ``w = 0`` on the plates ``z = 0, 1`` and ``u = 0`` on the side walls
    ``x = 0`` and ``x = rolls pi / k``, so the box holds exactly ``rolls`` counter-rotating rolls
    of width ``pi / k`` (``rolls / 2`` roll pairs of wavelength ``2 pi / k`` when ``rolls`` is
    even, as by default) and y spans one wavelength. The velocity vanishes on the roll axes
    ``x = (2m + 1) pi / (2k), z = 1/2``. The default ``k = pi / sqrt 2`` is the critical
    wavenumber for free-slip plates (roll width sqrt 2, domain 4 sqrt 2 x 2 sqrt 2 x 1).

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    amplitude : float
        Stream-function amplitude A (length^2 / time, with the layer depth as length unit);
        peak speeds are ``A pi`` (horizontal) and ``A k`` (vertical).
    wavenumber : float
        Horizontal wavenumber k > 0 (1 / length).
    rolls : int
        Number of rolls across x, >= 1.

    Returns
    -------
    VectorField
        float32 data, origin (0, 0, 0), last node (rolls pi / k, 2 pi / k, 1).
    """
    wavenumber = _validate.positive("wavenumber", wavenumber)
    rolls = _validate.integer("rolls", rolls, low=1, high=10_000)
    upper = (rolls * np.pi / wavenumber, 2.0 * np.pi / wavenumber, 1.0)
    shape = _shape(shape)
    amplitude = _validate.real("amplitude", amplitude)
    return _sample(_benard_velocity, shape, 0.0, upper, args=(amplitude, wavenumber))


def _double_gyre_velocity(x, y, z, time: float, amplitude: float, omega: float, epsilon: float):
    a = epsilon * np.sin(omega * time)
    b = 1.0 - 2.0 * a
    f = a * x**2 + b * x
    u = -np.pi * amplitude * np.sin(np.pi * f) * np.cos(np.pi * y)
    v = np.pi * amplitude * np.cos(np.pi * f) * np.sin(np.pi * y) * (2.0 * a * x + b)
    w = omega / np.pi * z * (1.0 - z) * (z - 0.5 - epsilon * np.sin(2.0 * omega * time))
    return u, v, w


def double_gyre(
    shape=(64, 64, 128),
    time: float = 0.0,
    amplitude: float = 0.1,
    omega: float = 2.0 * np.pi / 10.0,
    epsilon: float = 0.25,
) -> VectorField:
    """Time-dependent 3D double gyre on ``[0, 2] x [0, 1] x [0, 1]`` at one instant.

    With ``a = eps sin(omega t)``, ``b = 1 - 2a`` and ``f(x) = a x^2 + b x``:
    ``u = -pi A sin(pi f) cos(pi y)``, ``v = pi A cos(pi f) sin(pi y) (2 a x + b)`` (the classic
    2D double gyre, whose gyre boundary ``f = 1`` oscillates about ``x = 1`` with period
    ``2 pi / omega``) and ``w = (omega / pi) z (1 - z) (z - 1/2 - eps sin(2 omega t))``.
    No flow through the walls: ``u = 0`` on ``x = 0, 2``, ``v = 0`` on ``y = 0, 1``, ``w = 0`` on
    ``z = 0, 1``. The horizontal part is divergence-free; w is not (``div v = dw/dz``).

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis.
    time : float
        Time t of the snapshot (time units).
    amplitude : float
        Velocity amplitude A (peak horizontal speed ``pi A``).
    omega : float
        Angular frequency omega of the oscillation (1 / time).
    epsilon : float
        Oscillation amplitude eps in [-0.5, 0.5] (``|eps| <= 1/2`` keeps ``f`` monotonic on
        [0, 2], so there are always exactly two gyres).

    Returns
    -------
    VectorField
        float32 data, origin (0, 0, 0), last node (2, 1, 1).
    """
    shape = _shape(shape)
    time = _validate.real("time", time)
    amplitude = _validate.real("amplitude", amplitude)
    omega = _validate.real("omega", omega)
    epsilon = _validate.real("epsilon", epsilon, low=-0.5, high=0.5)
    args = (time, amplitude, omega, epsilon)
    return _sample(_double_gyre_velocity, shape, 0.0, (2.0, 1.0, 1.0), args=args)


def _lorenz_velocity(x, y, z, sigma: float, rho: float, beta: float):
    return sigma * (y - x), x * (rho - z) - y, x * y - beta * z


def lorenz(
    shape=(64, 64, 64), sigma: float = 10.0, rho: float = 28.0, beta: float = 8.0 / 3.0
) -> VectorField:
    """The Lorenz system as a steady vector field on ``[-25, 25] x [-30, 30] x [0, 55]``.

    ``v = (sigma (y - x), x (rho - z) - y, x y - beta z)``. The box holds the attractor of the
    classic parameters (sigma, rho, beta) = (10, 28, 8/3) (which spans about |x| < 20,
    |y| < 28, 0 < z < 50) and its critical points: the origin (on the bottom face) and
    ``(+-sqrt(beta (rho - 1)), +-sqrt(beta (rho - 1)), rho - 1) = (+-6 sqrt 2, +-6 sqrt 2, 27)``;
    the box does not change with the parameters. Speeds reach several hundred units.

    Parameters
    ----------
    shape : (nz, ny, nx) or int
        Grid nodes, at least 2 per axis; odd nx and ny put nodes on x = 0 and y = 0.
    sigma, rho, beta : float
        The Prandtl number, the Rayleigh-number ratio and the geometric factor (dimensionless).

    Returns
    -------
    VectorField
        float32 data, origin (-25, -30, 0), last node (25, 30, 55).
    """
    shape = _shape(shape)
    sigma, rho, beta = (
        _validate.real(n, v) for n, v in (("sigma", sigma), ("rho", rho), ("beta", beta))
    )
    lower, upper = (-25.0, -30.0, 0.0), (25.0, 30.0, 55.0)
    return _sample(_lorenz_velocity, shape, lower, upper, args=(sigma, rho, beta))


#: Every dataset's name, in a stable order; ``getattr(lic3d.datasets, name)(shape)`` builds it.
NAMES: tuple[str, ...] = (
    "tornado",
    "abc",
    "uniform",
    "rotation",
    "taylor_green",
    "burgers_vortex",
    "hill_vortex",
    "sphere_potential_flow",
    "benard_rolls",
    "double_gyre",
    "lorenz",
)
