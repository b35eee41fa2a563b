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

Memory
------
Every function works through the volume in slabs of ``chunk_size`` z-layers. The z-derivatives of
a slab read one node beyond each of its faces (two at the domain's first and last layer, for the
one-sided differences), so every node's result is computed by the same operations whatever the
slab size: a chunked result is identical to the unchunked one. The temporaries of one slab take
about 300 bytes per node (``J``, the strain and rotation tensors, ``S^2 + O^2`` and the
eigenvalues, all float64); the default slab holds about 2**18 nodes (about 80 MB), e.g. 4 layers of
a 256 x 256 grid, and never less than one layer.

Range
-----
The computation is scaled by powers of two (exact) so the float64 intermediates neither overflow
nor underflow for any finite field; the float32 results saturate to ``+-inf`` where their
magnitude exceeds the float32 range (about 3.4e38) and flush to 0 below about 1e-45 (in the
field's units: lambda2 of unit speeds on cells of 1e30 length units is 1e-60).
:func:`scaled_criterion` gives lambda2 and Q as a float64 array and a power of two, for any
units; the renderer's importance volumes use it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from . import _validate
from .field import VectorField

#: Nodes per slab for the default ``chunk_size`` (about 300 bytes of temporaries per node).
SLAB_NODES = 1 << 18


def _check_field(field) -> VectorField:
    if not isinstance(field, VectorField):
        raise ValueError(f"field must be a lic3d.VectorField; got {type(field).__name__}")
    return field


def _layers(field: VectorField, chunk_size) -> int:
    """Number of z-layers per slab: ``chunk_size`` validated, or the default for this grid."""
    nz, ny, nx = field.shape
    if chunk_size is None:
        return max(1, min(nz, SLAB_NODES // (ny * nx)))
    return min(nz, _validate.integer("chunk_size", chunk_size, low=1))


def _slabs(nz: int, layers: int) -> Iterator[tuple[int, int]]:
    for k0 in range(0, nz, layers):
        yield k0, min(k0 + layers, nz)


def _max_abs(data: np.ndarray, layers: int) -> float:
    """``max |data|`` computed slab by slab (no full-size temporary)."""
    return max(float(np.max(np.abs(data[k0:k1]))) for k0, k1 in _slabs(data.shape[0], layers))


def _diff(f: np.ndarray, axis: int, h: float, n: int, w0: int, lo: int, hi: int) -> np.ndarray:
    """Derivative along ``axis`` at the global nodes ``[lo, hi)`` of an axis with ``n`` nodes.

    ``f`` (float64) holds the global nodes ``[w0, w0 + f.shape[axis])`` of that axis, including
    the neighbours the differences need. The formulas and their evaluation order are those of
    ``np.gradient(f, h, edge_order=2 if n >= 3 else 1)`` on uniform spacing.
    """

    def take(a: int, b: int) -> np.ndarray:
        index = [slice(None)] * f.ndim
        index[axis] = slice(a - w0, b - w0)
        return f[tuple(index)]

    shape = list(f.shape)
    shape[axis] = hi - lo
    out = np.empty(shape)

    def put(a: int, b: int, value: np.ndarray) -> None:
        index = [slice(None)] * out.ndim
        index[axis] = slice(a - lo, b - lo)
        out[tuple(index)] = value

    a, b = max(lo, 1), min(hi, n - 1)
    if a < b:  # second-order central differences
        put(a, b, (take(a + 1, b + 1) - take(a - 1, b - 1)) / (2.0 * h))
    if n >= 3:  # second-order one-sided differences at the two ends
        if lo == 0:
            put(0, 1, (-1.5 / h) * take(0, 1) + (2.0 / h) * take(1, 2) + (-0.5 / h) * take(2, 3))
        if hi == n:
            put(
                n - 1,
                n,
                (0.5 / h) * take(n - 3, n - 2)
                + (-2.0 / h) * take(n - 2, n - 1)
                + (1.5 / h) * take(n - 1, n),
            )
    else:  # two nodes: the one (first-order) difference at both
        d = (take(1, 2) - take(0, 1)) / h
        if lo == 0:
            put(0, 1, d)
        if hi == n:
            put(1, 2, d)
    return out


class _Scaled:
    """The field scaled by powers of two: data by ``2**-v_exp``, spacing by ``2**-h_exp``.

    Both scalings are exact, so the scaled gradient is the true one times ``2**-j_exp`` with
    ``j_exp = v_exp - h_exp`` to the last bit, and the scaled values (|data| < 1, min spacing in
    [0.5, 1)) keep every float64 intermediate in range.
    """

    def __init__(self, field: VectorField, layers: int) -> None:
        self.data = field.data
        self.amax = _max_abs(self.data, layers)
        self.v_exp = math.frexp(self.amax)[1]
        spacing = field.spacing
        self.h_exp = math.frexp(float(np.min(spacing)))[1]
        self.spacing = np.ldexp(spacing, -self.h_exp)
        self.j_exp = self.v_exp - self.h_exp

    def gradient(self, k0: int, k1: int) -> np.ndarray:
        """Scaled ``J`` of the slab of z-layers ``[k0, k1)``, shape (k1 - k0, ny, nx, 3, 3)."""
        nz, ny, nx = self.data.shape[:3]
        # window: the slab plus the neighbour layers its z-differences read
        w0, w1 = max(k0 - 1, 0), min(k1 + 1, nz)
        if nz >= 3:
            if k0 == 0:
                w1 = max(w1, 3)
            if k1 == nz:
                w0 = min(w0, nz - 3)
        window = np.ldexp(self.data[w0:w1].astype(np.float64), -self.v_exp)
        slab = window[k0 - w0 : k1 - w0]
        dx, dy, dz = (float(h) for h in self.spacing)
        jac = np.empty((k1 - k0, ny, nx, 3, 3))
        for i in range(3):
            jac[..., i, 0] = _diff(slab[..., i], 2, dx, nx, 0, 0, nx)
            jac[..., i, 1] = _diff(slab[..., i], 1, dy, ny, 0, 0, ny)
            jac[..., i, 2] = _diff(window[..., i], 0, dz, nz, w0, k0, k1)
        return jac


def _empty_output(field: VectorField) -> np.ndarray:
    return np.zeros(field.shape, dtype=np.float32)


def _store(out: np.ndarray, k0: int, k1: int, scaled_values: np.ndarray, exp: int) -> None:
    """``out[k0:k1] = scaled_values * 2**exp`` as float32, saturating to +-inf."""
    with np.errstate(over="ignore"):
        out[k0:k1] = np.ldexp(scaled_values, exp)


def magnitude(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """Speed ``|v|`` at every node.

    Parameters
    ----------
    field : VectorField
        The vector field, velocities in (length unit) / (time unit).
    chunk_size : int, optional
        z-layers per slab (positive); default: about 2**18 nodes per slab. The result does not
        depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        ``sqrt(vx^2 + vy^2 + vz^2)`` in the field's velocity unit, >= 0. The values are those of
        :meth:`VectorField.magnitude` (computed scaled by the largest component, so huge
        velocities do not overflow) rounded to float32; speeds above the float32 range (about
        3.4e38) become ``inf``.
    """
    field = _check_field(field)
    layers = _layers(field, chunk_size)
    data = field.data
    out = _empty_output(field)
    amax = _max_abs(data, layers)
    if amax == 0.0:
        return out
    for k0, k1 in _slabs(field.shape[0], layers):
        scaled = data[k0:k1].astype(np.float64) / amax
        speed = np.sqrt(np.einsum("...i,...i->...", scaled, scaled)) * amax
        with np.errstate(over="ignore"):
            out[k0:k1] = speed
    return out


def velocity_gradient(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """Velocity gradient tensor ``J[..., i, j] = d v_i / d x_j`` at every node.

    Parameters
    ----------
    field : VectorField
        The vector field: components ``(vx, vy, vz)``, nodes ``origin + (i, j, k) * spacing``.
    chunk_size : int, optional
        z-layers per slab (positive); default: about 2**18 nodes per slab. The result does not
        depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx, 3, 3), float64
        Row ``i`` is the velocity component ``(vx, vy, vz)[i]``, column ``j`` the direction
        ``(x, y, z)[j]``; in (velocity unit) / (length unit) = 1 / (time unit). The finite
        differences are those of ``np.gradient`` (see the module docstring), so
        ``J[..., i, 0] == np.gradient(field.data[..., i], dx, axis=2, edge_order=2)`` and so on.
        The output itself takes 72 bytes per node (1.2 GB for 256^3); :func:`lambda2` and
        :func:`q_criterion` never hold more than one slab of it.
    """
    field = _check_field(field)
    layers = _layers(field, chunk_size)
    scaled = _Scaled(field, layers)
    out = np.zeros((*field.shape, 3, 3))
    if scaled.amax == 0.0:
        return out
    with np.errstate(over="ignore"):
        for k0, k1 in _slabs(field.shape[0], layers):
            out[k0:k1] = np.ldexp(scaled.gradient(k0, k1), scaled.j_exp)
    return out


def lambda2(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """The lambda2 vortex criterion (Jeong & Hussain 1995) at every node.

    With the velocity gradient ``J`` (:func:`velocity_gradient`), its symmetric part
    ``S = (J + J^T) / 2`` (strain rate) and antisymmetric part ``O = (J - J^T) / 2`` (rotation
    rate), lambda2 is the middle eigenvalue of the symmetric matrix ``M = S^2 + O^2`` (eigenvalues
    in ascending order, *not* by magnitude, so the sign is kept).

    Parameters
    ----------
    field : VectorField
        The vector field.
    chunk_size : int, optional
        z-layers per slab (positive); default: about 2**18 nodes per slab (about 80 MB of
        temporaries). The result does not depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        lambda2 in (velocity unit / length unit)^2 = 1 / (time unit)^2. **Negative inside a
        vortex** (a pressure minimum in a plane); >= 0 where the flow is irrotational
        (``O = 0``, so ``M = S^2`` is positive semi-definite). Examples: rigid rotation at rate
        ``W``: ``-W^2``; simple shear: 0; pure strain ``diag(1, -2, 1)``: 1. A zero field gives
        zeros.
    """
    return _quadratic_per_slab(field, chunk_size, _lambda2_of_gradient)


def _lambda2_of_gradient(holder: list) -> np.ndarray:
    jac = holder.pop()  # the only reference: freed before the eigenvalues are computed
    jac_t = jac.swapaxes(-1, -2)
    strain = jac + jac_t
    strain *= 0.5
    rotation = jac - jac_t
    rotation *= 0.5
    del jac, jac_t
    m = np.matmul(strain, strain)
    m += np.matmul(rotation, rotation)
    del strain, rotation
    return np.linalg.eigvalsh(m)[..., 1]


def q_criterion(field: VectorField, *, chunk_size: int | None = None) -> np.ndarray:
    """The Q vortex criterion (Hunt, Wray & Moin 1988) at every node.

    ``Q = (|O|_F^2 - |S|_F^2) / 2`` with the rotation rate ``O = (J - J^T) / 2``, the strain rate
    ``S = (J + J^T) / 2`` and the Frobenius norm ``|A|_F^2 = sum_ij A_ij^2``. It equals
    ``-tr(J^2) / 2`` and ``-tr(M) / 2`` with the matrix ``M = S^2 + O^2`` of :func:`lambda2`, i.e.
    minus half the sum of the three eigenvalues whose middle one is lambda2.

    Parameters
    ----------
    field : VectorField
        The vector field.
    chunk_size : int, optional
        z-layers per slab (positive); default: about 2**18 nodes per slab. The result does not
        depend on it.

    Returns
    -------
    ndarray, shape (nz, ny, nx), float32
        Q in (velocity unit / length unit)^2 = 1 / (time unit)^2. **Positive inside a vortex**
        (rotation dominates strain); <= 0 where the flow is irrotational. Examples: rigid
        rotation at rate ``W``: ``W^2``; simple shear: 0; pure strain ``diag(1, -2, 1)``: -3. A
        zero field gives zeros.
    """
    return _quadratic_per_slab(field, chunk_size, _q_of_gradient)


def _q_of_gradient(holder: list) -> np.ndarray:
    jac = holder.pop()
    diagonal = jac[..., 0, 0] ** 2 + jac[..., 1, 1] ** 2 + jac[..., 2, 2] ** 2
    off_s = np.zeros(diagonal.shape)  # sum over i < j of S_ij^2
    off_o = np.zeros(diagonal.shape)  # sum over i < j of O_ij^2
    for i, j in ((0, 1), (0, 2), (1, 2)):
        off_s += (0.5 * (jac[..., i, j] + jac[..., j, i])) ** 2
        off_o += (0.5 * (jac[..., i, j] - jac[..., j, i])) ** 2
    # (|O|^2 - |S|^2) / 2 = off_o - off_s - diagonal / 2
    q = off_o - off_s
    q -= 0.5 * diagonal
    return q


def _quadratic_per_slab(field, chunk_size, of_gradient) -> np.ndarray:
    """A criterion quadratic in the velocity gradient, slab by slab: ``of_gradient([J])`` on the
    power-of-two scaled gradient of each slab, scaled back by the square of that factor. J is
    handed over in a list that the criterion empties, so it can free J (9 float64 per node)
    before its own temporaries peak."""
    out = _empty_output(field)
    for k0, k1, values, exp in _scaled_slabs(field, chunk_size, of_gradient):
        _store(out, k0, k1, values, exp)
    return out


def _scaled_slabs(field, chunk_size, of_gradient):
    """``(k0, k1, values, exp)`` per slab: the criterion is ``values * 2**exp`` there (nothing
    for a zero field)."""
    field = _check_field(field)
    layers = _layers(field, chunk_size)
    scaled = _Scaled(field, layers)
    if scaled.amax == 0.0:
        return
    for k0, k1 in _slabs(field.shape[0], layers):
        yield k0, k1, of_gradient([scaled.gradient(k0, k1)]), 2 * scaled.j_exp


def scaled_criterion(field: VectorField, name: str) -> tuple[np.ndarray, int]:
    """``(values, exp)`` with the criterion ``name`` ("lambda2" or "q") equal to
    ``values * 2**exp``: float64 values of moderate size whatever the field's units (the true
    criterion may lie beyond float64, e.g. for cells of 1e-200 length units)."""
    of_gradient = {"lambda2": _lambda2_of_gradient, "q": _q_of_gradient}[name]
    out = np.zeros(field.shape)
    exp = 0
    for k0, k1, values, slab_exp in _scaled_slabs(field, None, of_gradient):
        out[k0:k1] = values
        exp = slab_exp  # the same for every slab
    return out, exp
