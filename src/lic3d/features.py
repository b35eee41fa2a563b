"""Feature (importance) functions of a :class:`~lic3d.VectorField` (``docs/math.md`` section 7).

Scalar fields on the grid of a vector field that mark where the flow is interesting, for use as
the importance that drives the transfer functions:

* :func:`magnitude`: the speed ``|v|``;
* :func:`lambda2`: the lambda2 vortex criterion of Jeong & Hussain (1995), vortex where < 0;
* :func:`q_criterion`: the Q criterion of Hunt et al. (1988), vortex where > 0;
* :func:`velocity_gradient`: the velocity gradient tensor ``J`` the two criteria are built from.

Derivatives
-----------
``J[..., i, j] = d v_i / d x_j`` with ``(x_0, x_1, x_2) = (x, y, z)``: ``d/dx`` runs along array
axis 2 with ``spacing[0]``, ``d/dy`` along axis 1 with ``spacing[1]`` and ``d/dz`` along axis 0
with ``spacing[2]``. The differences are those of ``np.gradient``: second-order central
differences at interior nodes, second-order one-sided differences (``edge_order=2``) at the
boundary nodes of an axis with at least 3 nodes, and the first-order difference of the two nodes
of an axis with only 2. A field that is linear in ``(x, y, z)`` therefore has its exact gradient at
every node (up to rounding).

Eigenvalues
-----------
lambda2 is the middle eigenvalue of a symmetric 3 x 3 matrix ``M`` per node, found in closed form
(the trigonometric solution of the characteristic cubic, Smith 1961) in a formulation that keeps
its precision where eigenvalues coincide: the angle is ``atan2(r, s)`` with ``r = det(B) / 2``
and ``s = sqrt(1 - r^2)`` for the normalised deviator ``B``, and ``s`` comes from a sum of
squares that vanishes with the discriminant instead of from ``1 - r^2``, which loses half the
digits at a double eigenvalue (``sqrt(eps) ||M||``: 1.6e-8 ``||M||`` in float64, 4e-4 ``||M||``
in float32). The trace, the deviator and its norm are float64, the angle (most of the work)
float32. The result is within ``2 eps_32 ||M||`` (``eps_32 = 2**-23``, ``||M||`` the spectral
norm) of the exact middle eigenvalue of the float64 matrix at any scale, measured at most
``1.2 eps_32 ||M||`` against ``np.linalg.eigvalsh`` on random, rank-deficient and near-degenerate
matrices (two or three eigenvalues equal, or equal to 1e-12); the float32 outputs add their own
rounding (half a float32 ulp), ``2.5 eps_32 ||M||`` in all. ``docs/math.md`` section 7 derives
the formulas.

Memory
------
Every function works through the volume in chunks of about ``chunk_size`` nodes (default
:data:`CHUNK_NODES`, 2**15): blocks of whole x-rows, a few rows of a few z-layers, so that the
temporaries of one chunk (about 30 float64 per node, 8 MB, allocated once per call and reused)
stay in the processor's caches. The differences of a block read the nodes beyond its faces (two
at the domain's first and last node of an axis, for the one-sided differences), so every node's
result is computed by the same operations whatever the chunk size: a chunked result is identical
to the unchunked one.

Range
-----
The computation is scaled by powers of two (exact): the data by their largest component, the
spacing by its smallest, so no float64 intermediate overflows for any finite field. None
underflows either where the velocity gradient exceeds about 1e-75 times the largest component
over the smallest spacing (the squares of the deviator of ``M`` underflow below); where it is
smaller, lambda2 is the mean eigenvalue ``tr(M) / 3`` instead, off by at most 1e-150 times that
ratio squared. The float32 results saturate to ``+-inf`` where their magnitude exceeds the
float32 range (about 3.4e38) and flush to 0 below about 1e-45 (in the field's units: lambda2 of
unit speeds on cells of 1e30 length units is 1e-60). :func:`scaled_criterion` gives lambda2 and
Q as float32 values in [-1, 1] and a power of two, for any units; the renderer's importance
volumes use it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from . import _validate
from .field import VectorField

#: Nodes per chunk for the default ``chunk_size``: about 30 float64 temporaries per node of a
#: chunk (8 MB) that stay in the caches while a chunk is worked on.
CHUNK_NODES = 1 << 15

_RSQRT3 = 1.0 / math.sqrt(3.0)
#: lower bound of the deviator norm ``p`` the solver divides by: ``p`` is 0 where ``D = M - q I``
#: is 0 or so small (every ``|D_ij| < 2**-537.5``) that its squares underflow; ``B = D / 2**-537``
#: then stays below 1 (no float32 overflow) and the result is ``q``, off by at most ``|D|``
_TINY_P = 2.0**-537


def _check_field(field) -> VectorField:
    if not isinstance(field, VectorField):
        raise ValueError(f"field must be a lic3d.VectorField; got {type(field).__name__}")
    return field


def _chunk_nodes(chunk_size) -> int:
    """``chunk_size`` validated, or the default."""
    if chunk_size is None:
        return CHUNK_NODES
    return _validate.integer("chunk_size", chunk_size, low=1)


def _block_shape(shape: tuple[int, int, int], nodes: int) -> tuple[int, int]:
    """(z-layers, y-rows) of a block of whole x-rows holding at most ``nodes`` nodes (at least
    one row): whole layers when a layer fits, else about as many layers as rows, which keeps
    the neighbour rows and layers that a block's differences read few."""
    nz, ny, nx = shape
    rows = max(1, nodes // nx)
    if rows >= ny:
        return max(1, min(nz, rows // ny)), ny
    layers = max(1, min(nz, math.isqrt(rows)))
    return layers, max(1, rows // layers)


def _blocks(shape: tuple[int, int, int], nodes: int) -> Iterator[tuple[int, int, int, int]]:
    """``(k0, k1, j0, j1)``: the blocks ``[k0, k1) x [j0, j1) x all x`` covering the grid."""
    nz, ny, _ = shape
    layers, rows = _block_shape(shape, nodes)
    for k0 in range(0, nz, layers):
        for j0 in range(0, ny, rows):
            yield k0, min(k0 + layers, nz), j0, min(j0 + rows, ny)


def _max_abs(data: np.ndarray, nodes: int) -> float:
    """``max |data|`` computed chunk by chunk (no full-size temporary)."""
    top = 0.0
    for k0, k1, j0, j1 in _blocks(data.shape[:3], nodes):
        block = data[k0:k1, j0:j1]
        top = max(top, float(block.max()), -float(block.min()))
    return top


def _window(lo: int, hi: int, n: int) -> tuple[int, int]:
    """The nodes ``[w0, w1)`` of an axis with ``n`` nodes that the differences at the nodes
    ``[lo, hi)`` read: one beyond each end, two at the domain's ends (one-sided differences)."""
    w0, w1 = max(lo - 1, 0), min(hi + 1, n)
    if n >= 3:
        if lo == 0:
            w1 = max(w1, 3)
        if hi == n:
            w0 = min(w0, n - 3)
    return w0, w1


def _derivative(
    out: np.ndarray,
    f: np.ndarray,
    axis: int,
    h: float,
    n: int,
    w0: int,
    lo: int,
    hi: int,
    *,
    interior: bool = True,
    ends: bool = True,
) -> None:
    """``out`` = the derivative along ``axis`` at the global nodes ``[lo, hi)`` of an axis with
    ``n`` nodes: the central differences inside (unless ``interior=False``) and the one-sided
    ones at its first and last node where they are in ``[lo, hi)`` (unless ``ends=False``).

    ``f`` (float64) holds the global nodes ``[w0, w0 + f.shape[axis])`` of that axis, including
    the neighbours the differences need, and matches ``out`` on the other axes. The formulas and
    their evaluation order are those of ``np.gradient(f, h, edge_order=2 if n >= 3 else 1)`` on
    uniform spacing, so the results are the same to the last bit.
    """

    def take(a: int, b: int) -> np.ndarray:
        index = [slice(None)] * f.ndim
        index[axis] = slice(a - w0, b - w0)
        return f[tuple(index)]

    def at(a: int, b: int) -> np.ndarray:
        index = [slice(None)] * out.ndim
        index[axis] = slice(a - lo, b - lo)
        return out[tuple(index)]

    a, b = max(lo, 1), min(hi, n - 1)
    if interior and a < b:  # second-order central differences
        dst = at(a, b)
        np.subtract(take(a + 1, b + 1), take(a - 1, b - 1), out=dst)
        np.divide(dst, 2.0 * h, out=dst)
    if not ends:
        return
    if n >= 3:  # second-order one-sided differences at the two ends: (a f0 + b f1) + c f2
        if lo == 0:
            dst = at(0, 1)
            np.multiply(take(0, 1), -1.5 / h, out=dst)
            dst += (2.0 / h) * take(1, 2)
            dst += (-0.5 / h) * take(2, 3)
        if hi == n:
            dst = at(n - 1, n)
            np.multiply(take(n - 3, n - 2), 0.5 / h, out=dst)
            dst += (-2.0 / h) * take(n - 2, n - 1)
            dst += (1.5 / h) * take(n - 1, n)
    else:  # two nodes: the one (first-order) difference at both
        dst = at(lo, lo + 1)
        np.subtract(take(1, 2), take(0, 1), out=dst)
        np.divide(dst, h, out=dst)
        if hi - lo == 2:
            at(1, 2)[...] = dst


def _times_power_of_two(values: np.ndarray, exp: int, out: np.ndarray) -> None:
    """``out[...] = values * 2**exp``, correctly rounded to ``out``'s dtype, saturating to
    +-inf (a multiplication where ``2**exp`` is a normal float64, else ``np.ldexp``)."""
    with np.errstate(over="ignore", under="ignore"):
        if -1022 <= exp <= 1023:
            np.multiply(values, 2.0**exp, out=out)
        else:
            out[...] = np.ldexp(values, exp)


class _Gradient:
    """The velocity gradient block by block, of the field scaled by powers of two: data by
    ``2**-v_exp``, spacing by ``2**-h_exp``.

    Both scalings are exact, so the scaled gradient is the true one times ``2**-j_exp`` with
    ``j_exp = v_exp - h_exp`` to the last bit, and the scaled values (|data| < 1, min spacing in
    [0.5, 1)) keep every float64 intermediate in range. The buffers (the window of a block and
    its gradient) are allocated once and reused: a returned gradient is valid until the next
    call.
    """

    def __init__(self, field: VectorField, nodes: int) -> None:
        self.data = field.data
        self.shape = field.shape
        self.nodes = nodes
        self.amax = _max_abs(self.data, nodes)
        self.v_exp = math.frexp(self.amax)[1]
        spacing = field.spacing
        self.h_exp = math.frexp(float(np.min(spacing)))[1]
        self.spacing = np.ldexp(spacing, -self.h_exp)
        self.j_exp = self.v_exp - self.h_exp
        nz, ny, nx = self.shape
        layers, rows = _block_shape(self.shape, nodes)
        self.block_nodes = layers * rows * nx
        wz, wy = min(nz, max(layers + 2, 3)), min(ny, max(rows + 2, 3))
        self._window = np.empty(3 * wz * wy * nx)
        self._jac = np.empty((3, 3, self.block_nodes))

    def blocks(self) -> Iterator[tuple[int, int, int, int]]:
        return _blocks(self.shape, self.nodes)

    def __call__(self, k0: int, k1: int, j0: int, j1: int) -> np.ndarray:
        """Scaled ``J[i, j]`` of the block ``[k0, k1) x [j0, j1)``, shape (3, 3, n) with the
        block's ``n`` nodes in C order."""
        nz, ny, nx = self.shape
        z0, z1 = _window(k0, k1, nz)
        y0, y1 = _window(j0, j1, ny)
        src = np.moveaxis(self.data[z0:z1, y0:y1], 3, 0)
        window = self._window[: src.size].reshape(src.shape)  # (3, z, y, x) float64
        if -1022 <= -self.v_exp <= 1023:
            np.multiply(src, 2.0**-self.v_exp, out=window, dtype=np.float64)
        else:
            np.copyto(window, src)
            np.ldexp(window, -self.v_exp, out=window)
        block = (3, k1 - k0, j1 - j0, nx)
        n = block[1] * block[2] * nx
        jac = self._jac[:, :, :n]
        dx, dy, dz = (float(h) for h in self.spacing)
        kz, jy = slice(k0 - z0, k1 - z0), slice(j0 - y0, j1 - y0)
        grad_x, grad_y, grad_z = (jac[:, j].reshape(block) for j in range(3))
        # d/dx: the central differences along the rows of each layer of the block taken as one
        # run (views: those rows are contiguous), which is faster than row by row; the wrong
        # ones across the ends of rows are then overwritten by the one-sided differences
        run = (3, block[1], block[2] * nx)
        flat_x, flat_window = grad_x.reshape(run), window[:, kz, jy].reshape(run)
        _derivative(flat_x, flat_window, 2, dx, run[2], 0, 0, run[2], ends=False)
        _derivative(grad_x, window[:, kz, jy], 3, dx, nx, 0, 0, nx, interior=False)
        _derivative(grad_y, window[:, kz], 2, dy, ny, y0, j0, j1)
        _derivative(grad_z, window[:, :, jy], 1, dz, nz, z0, k0, k1)
        return jac


def _empty_output(field: VectorField) -> np.ndarray:
    return np.zeros(field.shape, dtype=np.float32)


def magnitude(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """Speed ``|v|`` at every node.

    Parameters
    ----------
    field : VectorField
        The vector field, velocities in (length unit) / (time unit).
    chunk_size : int, optional
        Nodes per chunk (positive; rounded down to whole x-rows, at least one); default
        :data:`CHUNK_NODES`. The result does not depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        ``sqrt(vx^2 + vy^2 + vz^2)`` in the field's velocity unit, >= 0. The values are those of
        :meth:`VectorField.magnitude` (computed scaled by the largest component, so huge
        velocities do not overflow) rounded to float32; speeds above the float32 range (about
        3.4e38) become ``inf``.
    """
    field = _check_field(field)
    nodes = _chunk_nodes(chunk_size)
    data = field.data
    out = _empty_output(field)
    amax = _max_abs(data, nodes)
    if amax == 0.0:
        return out
    for k0, k1, j0, j1 in _blocks(field.shape, nodes):
        scaled = data[k0:k1, j0:j1].astype(np.float64) / amax
        speed = np.sqrt(np.einsum("...i,...i->...", scaled, scaled)) * amax
        with np.errstate(over="ignore"):
            out[k0:k1, j0:j1] = speed
    return out


def velocity_gradient(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """Velocity gradient tensor ``J[..., i, j] = d v_i / d x_j`` at every node.

    Parameters
    ----------
    field : VectorField
        The vector field: components ``(vx, vy, vz)``, nodes ``origin + (i, j, k) * spacing``.
    chunk_size : int, optional
        Nodes per chunk (positive; rounded down to whole x-rows, at least one); default
        :data:`CHUNK_NODES`. The result does not depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx, 3, 3), float64
        Row ``i`` is the velocity component ``(vx, vy, vz)[i]``, column ``j`` the direction
        ``(x, y, z)[j]``; in (velocity unit) / (length unit) = 1 / (time unit). The finite
        differences are those of ``np.gradient`` (see the module docstring), so
        ``J[..., i, 0] == np.gradient(field.data[..., i], dx, axis=2, edge_order=2)`` and so on
        (for float64 data; float32 data are differenced in float64). The output itself takes
        72 bytes per node (1.2 GB for 256^3); :func:`lambda2` and :func:`q_criterion` never
        hold more than one chunk of it.
    """
    field = _check_field(field)
    gradient = _Gradient(field, _chunk_nodes(chunk_size))
    out = np.zeros((*field.shape, 3, 3))
    if gradient.amax == 0.0:
        return out
    nx = field.shape[2]
    for k0, k1, j0, j1 in gradient.blocks():
        jac = gradient(k0, k1, j0, j1).reshape(3, 3, k1 - k0, j1 - j0, nx)
        _times_power_of_two(jac.transpose(2, 3, 4, 0, 1), gradient.j_exp, out[k0:k1, j0:j1])
    return out


def lambda2(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """The lambda2 vortex criterion (Jeong & Hussain 1995) at every node.

    With the velocity gradient ``J`` (:func:`velocity_gradient`), its symmetric part
    ``S = (J + J^T) / 2`` (strain rate) and antisymmetric part ``O = (J - J^T) / 2`` (rotation
    rate), lambda2 is the middle eigenvalue of the symmetric matrix ``M = S^2 + O^2`` (eigenvalues
    in ascending order, *not* by magnitude, so the sign is kept).

    ``M = (J^2 + (J^2)^T) / 2`` is formed from ``J`` in float64 (its rounding is about
    ``2**-52 |J|^2``) and its middle eigenvalue found in closed form within
    ``2.5 eps_32 ||M||`` of the exact one, float32 rounding included (``eps_32 = 2**-23``,
    ``||M||`` the spectral norm; see the module docstring).

    Parameters
    ----------
    field : VectorField
        The vector field.
    chunk_size : int, optional
        Nodes per chunk (positive; rounded down to whole x-rows, at least one); default
        :data:`CHUNK_NODES` (about 8 MB of temporaries). The result does not depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        lambda2 in (velocity unit / length unit)^2 = 1 / (time unit)^2. **Negative inside a
        vortex** (a pressure minimum in a plane); >= 0 where the flow is irrotational
        (``O = 0``, so ``M = S^2`` is positive semi-definite). Examples: rigid rotation at rate
        ``W``: ``-W^2``; simple shear: 0; pure strain ``diag(1, -2, 1)``: 1. A zero field gives
        zeros.
    """
    return _criterion(field, chunk_size, "lambda2")


def q_criterion(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """The Q vortex criterion (Hunt, Wray & Moin 1988) at every node.

    ``Q = (|O|_F^2 - |S|_F^2) / 2`` with the rotation rate ``O = (J - J^T) / 2``, the strain rate
    ``S = (J + J^T) / 2`` and the Frobenius norm ``|A|_F^2 = sum_ij A_ij^2``. It equals
    ``-tr(J^2) / 2`` and ``-tr(M) / 2`` with the matrix ``M = S^2 + O^2`` of :func:`lambda2`, i.e.
    minus half the sum of the three eigenvalues whose middle one is lambda2. It is computed as
    ``-(J_00^2 + J_11^2 + J_22^2) / 2 - (J_01 J_10 + J_02 J_20 + J_12 J_21)`` in float64.

    Parameters
    ----------
    field : VectorField
        The vector field.
    chunk_size : int, optional
        Nodes per chunk (positive; rounded down to whole x-rows, at least one); default
        :data:`CHUNK_NODES`. The result does not depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        Q in (velocity unit / length unit)^2 = 1 / (time unit)^2. **Positive inside a vortex**
        (rotation dominates strain); <= 0 where the flow is irrotational. Examples: rigid
        rotation at rate ``W``: ``W^2``; simple shear: 0; pure strain ``diag(1, -2, 1)``: -3. A
        zero field gives zeros.
    """
    return _criterion(field, chunk_size, "q")


# -- the criteria on one chunk (flat float64 arrays, results written into preallocated buffers) --
class _Work:
    """The buffers of the per-chunk criteria: ``m`` (6, n) and ``t`` (4, n) float64, ``h``
    (16, n) float32 and the float64 ``result`` (n,); ``m`` and ``h`` (the eigenvalue solver's)
    only with ``solver=True``."""

    def __init__(self, nodes: int, *, solver: bool = True) -> None:
        rows = nodes if solver else 0
        self._m = np.empty((6, rows))
        self._t = np.empty((4, nodes))
        self._h = np.empty((16, rows), dtype=np.float32)
        self._result = np.empty(nodes)

    def views(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(m, t, h, result)`` for a chunk of ``n`` nodes."""
        return self._m[:, :n], self._t[:, :n], self._h[:, :n], self._result[:n]


def _products(jac: np.ndarray, t: np.ndarray) -> None:
    """``t[0:3] = J_01 J_10, J_02 J_20, J_12 J_21``."""
    np.multiply(jac[0, 1], jac[1, 0], out=t[0])
    np.multiply(jac[0, 2], jac[2, 0], out=t[1])
    np.multiply(jac[1, 2], jac[2, 1], out=t[2])


def _m_of_gradient(jac: np.ndarray, m: np.ndarray, t: np.ndarray) -> None:
    """``m[:] = M_00, M_11, M_22, M_01, M_02, M_12`` of ``M = (J^2 + (J^2)^T) / 2 = S^2 + O^2``.

    ``M_ii = J_ii^2 + sum_(k != i) J_ik J_ki`` and, for ``(i, j, k)`` the three indices,
    ``2 M_ij = (J_ij + J_ji)(J_ii + J_jj) + J_ik J_kj + J_jk J_ki``: 36 operations per node.
    """
    _products(jac, t)
    for i, (a, b) in enumerate(((0, 1), (0, 2), (1, 2))):  # the diagonal: J_ii^2 + P + P
        np.multiply(jac[i, i], jac[i, i], out=m[i])
        m[i] += t[a]
        m[i] += t[b]
    for row, (i, j, k) in zip((3, 4, 5), ((0, 1, 2), (0, 2, 1), (1, 2, 0)), strict=True):
        out = m[row]
        np.add(jac[i, j], jac[j, i], out=out)
        np.add(jac[i, i], jac[j, j], out=t[0])
        out *= t[0]
        np.multiply(jac[i, k], jac[k, j], out=t[0])
        out += t[0]
        np.multiply(jac[j, k], jac[k, i], out=t[0])
        out += t[0]
        out *= 0.5


def _q_of_gradient(jac: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
    """``out = Q = -(J_00^2 + J_11^2 + J_22^2) / 2 - (J_01 J_10 + J_02 J_20 + J_12 J_21)``."""
    _products(jac, t)
    t[0] += t[1]
    t[0] += t[2]
    np.multiply(jac[0, 0], jac[0, 0], out=out)
    np.multiply(jac[1, 1], jac[1, 1], out=t[1])
    out += t[1]
    np.multiply(jac[2, 2], jac[2, 2], out=t[1])
    out += t[1]
    out *= -0.5
    out -= t[0]


def _dot12(a, b, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """``(a0 b0 + a1 b1 + 4 (a2 b2 + a3 b3 + a4 b4)) / 12`` of two 5-vectors of arrays (the
    coordinates of symmetric traceless matrices), into ``out``."""
    np.multiply(a[2], b[2], out=out)
    for k in (3, 4):
        np.multiply(a[k], b[k], out=tmp)
        out += tmp
    out *= 4.0
    for k in (0, 1):
        np.multiply(a[k], b[k], out=tmp)
        out += tmp
    out *= 1.0 / 12.0
    return out


def _middle_eigenvalue_into(m: np.ndarray, t: np.ndarray, h: np.ndarray, out: np.ndarray) -> None:
    """``out`` = the middle eigenvalue of the symmetric matrices ``m[:] = M_00, M_11, M_22,
    M_01, M_02, M_12`` (each (n,) float64; ``m`` is overwritten; ``t`` (4, n) float64 and ``h``
    (16, n) float32 are scratch).

    With ``q = tr(M) / 3``, ``D = M - q I``, ``p = sqrt(tr(D^2) / 6)`` and ``B = D / p``
    (eigenvalues ``2 cos(phi + 2 pi k / 3)``), the middle eigenvalue is
    ``q - 2 p sin(atan2(r, s) / 3)`` with ``r = det(B) / 2`` and ``s = sqrt(1 - r^2)``. In the
    5-dimensional coordinates ``u(X) = (X_00 - X_11, (X_00 + X_11 - 2 X_22) / sqrt 3, 2 X_01,
    2 X_02, 2 X_12)`` of symmetric matrices (``u(X) . u(Y) = 2 <dev X, dev Y>``), with ``u =
    u(B)`` (``|u|^2 = 12``) and ``v = u(adj B)``: ``r = u . v / 12`` and ``s = |v - r u| /
    sqrt(12)``, the distance of ``v`` from the line of ``u`` (``s^2`` is the discriminant of
    the cubic over 108). It is computed from differences that vanish with it, not from
    ``1 - r^2``, so it keeps full precision at a double eigenvalue.

    ``q``, ``p``, ``B`` and the result are float64, the angle (from ``B`` rounded to float32)
    float32: about 25 float64 and 60 float32 operations per node, within ``2 eps_32 ||M||``.
    """
    a, b, c, d, e, f = m
    q, p, x, y = t
    np.add(a, b, out=q)
    q += c
    q *= 1.0 / 3.0
    a -= q
    b -= q
    c -= q
    np.multiply(a, a, out=p)  # p = sqrt((D_00^2 + D_11^2 + D_22^2 + 2 (D_01^2 + ...)) / 6)
    np.multiply(b, b, out=x)
    p += x
    np.multiply(c, c, out=x)
    p += x
    np.multiply(d, d, out=y)
    np.multiply(e, e, out=x)
    y += x
    np.multiply(f, f, out=x)
    y += x
    y *= 2.0
    p += y
    p *= 1.0 / 6.0
    np.sqrt(p, out=p)
    np.maximum(p, _TINY_P, out=x)  # p = 0 only where D = 0: then B = 0 and the result is q
    np.divide(1.0, x, out=x)
    for entry in m:
        entry *= x
    np.copyto(h[0:6], m)  # B in float32 (mixed-type ufuncs are slower than a cast)
    b00, b11, b22, b01, b02, b12 = h[0:6]
    c00, c11, c22, c01, c02, c12 = h[6:12]  # adj(B), the cofactors
    tmp, u0, r, s = h[12:16]
    for dst, (p1, p2, m1, m2) in zip(
        h[6:12],
        (
            (b11, b22, b12, b12),
            (b00, b22, b02, b02),
            (b00, b11, b01, b01),
            (b02, b12, b01, b22),
            (b01, b12, b02, b11),
            (b01, b02, b00, b12),
        ),
        strict=True,
    ):
        np.multiply(p1, p2, out=dst)
        np.multiply(m1, m2, out=tmp)
        dst -= tmp
    np.subtract(b00, b11, out=u0)
    u1 = b00  # (B_00 + B_11 - 2 B_22) / sqrt 3
    u1 += b11
    b22 *= 2.0
    u1 -= b22
    u1 *= _RSQRT3
    v1 = c22  # (C_00 + C_11 - 2 C_22) / sqrt 3
    v1 *= -2.0
    v1 += c00
    v1 += c11
    v1 *= _RSQRT3
    v0 = c00
    v0 -= c11
    _dot12((u0, u1, b01, b02, b12), (v0, v1, c01, c02, c12), r, tmp)  # r = u . v / 12
    for vk, uk in ((v0, u0), (v1, u1), (c01, b01), (c02, b02), (c12, b12)):  # w = v - r u
        np.multiply(r, uk, out=tmp)
        vk -= tmp
    _dot12((v0, v1, c01, c02, c12), (v0, v1, c01, c02, c12), s, tmp)  # s = |w|^2 / 12
    np.sqrt(s, out=s)
    np.arctan2(r, s, out=s)  # 3 phi - pi / 2, in [-pi / 2, pi / 2]
    s *= 1.0 / 3.0
    np.sin(s, out=s)
    np.copyto(x, s)
    x *= p
    x *= 2.0
    np.subtract(q, x, out=out)


def _middle_eigenvalue(matrices: np.ndarray, *, chunk_size: int = CHUNK_NODES) -> np.ndarray:
    """The middle eigenvalue of symmetric 3 x 3 matrices ``(..., 3, 3)`` (their upper triangles
    are read), as float64 ``(...)``: the solver of :func:`lambda2` on given matrices."""
    matrices = np.asarray(matrices, dtype=np.float64)
    flat = matrices.reshape(-1, 3, 3)
    out = np.empty(len(flat))
    work = _Work(chunk_size)
    for lo in range(0, len(flat), chunk_size):
        block = flat[lo : lo + chunk_size]
        m, t, h, result = work.views(len(block))
        for row, (i, j) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
            m[row] = block[:, i, j]
        _middle_eigenvalue_into(m, t, h, result)
        out[lo : lo + len(block)] = result
    return out.reshape(matrices.shape[:-2])


def _criterion_blocks(field: VectorField, chunk_size, name: str):
    """``(gradient, k0, k1, j0, j1, values)`` per block: the criterion ``name`` of the scaled
    field there, float64 (n,), valid until the next block; nothing for a zero field. The
    criterion of the field is ``values * 2**(2 * gradient.j_exp)``."""
    field = _check_field(field)
    gradient = _Gradient(field, _chunk_nodes(chunk_size))
    if gradient.amax == 0.0:
        return
    work = _Work(gradient.block_nodes, solver=name == "lambda2")
    for k0, k1, j0, j1 in gradient.blocks():
        jac = gradient(k0, k1, j0, j1)
        m, t, h, result = work.views(jac.shape[-1])
        if name == "lambda2":
            _m_of_gradient(jac, m, t)
            _middle_eigenvalue_into(m, t, h, result)
        else:
            _q_of_gradient(jac, t, result)
        yield gradient, k0, k1, j0, j1, result


def _criterion(field: VectorField, chunk_size, name: str) -> np.ndarray:
    """The criterion ``name`` as float32 (nz, ny, nx) in the field's units."""
    out = _empty_output(field)
    for gradient, k0, k1, j0, j1, values in _criterion_blocks(field, chunk_size, name):
        block = out[k0:k1, j0:j1]
        _times_power_of_two(values.reshape(block.shape), 2 * gradient.j_exp, block)
    return out


def scaled_criterion(
    field: VectorField, name: str, *, chunk_size: int | None = None
) -> tuple[np.ndarray, int]:
    """A vortex criterion as float32 values of moderate size and a power of two, for any units.

    Parameters
    ----------
    field : VectorField
        The vector field.
    name : {"lambda2", "q"}
        The criterion: :func:`lambda2` or :func:`q_criterion`.
    chunk_size : int, optional
        Nodes per chunk, as for :func:`lambda2`. The result does not depend on it (but for the
        values below 2**-126 of the largest, see below).

    Returns
    -------
    values : ndarray, shape (nz, ny, nx), float32
        The criterion divided by ``2**exp``: ``max |values|`` in [0.5, 1] (all zeros for a zero
        criterion). Each chunk is computed in float64 (within the precision stated for
        :func:`lambda2`), stored scaled by a power of two of its own and rounded once, and the
        chunks are brought to the largest one's power of two at the end: exactly, except values
        below 2**-126 of the largest, which become subnormal or zero. No full-size array besides
        ``values`` is made.
    exp : int
        The power of two: the criterion in the field's units is ``values * 2**exp``, which may
        lie beyond float64 (e.g. for cells of 1e-200 length units).
    """
    name = _validate.choice("name", name, ("lambda2", "q"))
    out = _empty_output(_check_field(field))
    parts = []  # (block, exponent of its largest |value|)
    exp0 = 0
    for gradient, k0, k1, j0, j1, values in _criterion_blocks(field, chunk_size, name):
        exp0 = 2 * gradient.j_exp  # the same for every block
        top = max(float(values.max()), -float(values.min()))
        if top == 0.0:
            continue
        e = math.frexp(top)[1]
        block = out[k0:k1, j0:j1]
        _times_power_of_two(values.reshape(block.shape), -e, block)
        parts.append((block, e))
    if not parts:
        return out, exp0
    e_max = max(e for _, e in parts)
    with np.errstate(under="ignore"):
        for block, e in parts:
            if e != e_max:
                block *= np.float32(2.0 ** max(e - e_max, -160))
    return out, exp0 + e_max
