"""3D vector fields on uniform grids and their texture encodings.

A :class:`VectorField` holds numpy data only; the :class:`~lic3d.Renderer` uploads it to the GPU
the first time it is drawn and keeps it there while the field object lives.

Texture formats
---------------
The GPU stores the field in one RGBA 3D texture, one texel per grid node:

* ``rgb`` holds the velocity divided by the field's largest speed ``vmax`` (so every component is
  in [-1, 1] and no format overflows, whatever the units), and
* ``a`` holds the speed ``|v| / vmax`` in [0, 1] (interpolated separately; it drives the
  colour and importance transfer functions, as in the paper, sec. 6.1).

The LIC traces along ``normalize(trilinear(rgb))``: the raw vectors are interpolated and then
normalised, so a linear field is reproduced exactly and only the storage precision differs.

The encoding is defined in float32 arithmetic, every operation rounded once, so that the GPU,
which encodes the texture itself from the uploaded float32 vectors (``shaders/encode.comp``),
and :meth:`VectorField.texture_data` (which :mod:`lic3d.reference` reads) give the same bits:

* ``x = clip(u * inv, -1, 1)`` per component, with ``u`` the float32 data and
  ``inv = float32(1 / vmax)`` (float64 data, and speeds ``vmax`` above ``2**125`` or below
  ``2**-100``, are divided by ``vmax`` in float64 and rounded to float32 first: then
  ``u = v / vmax`` and ``inv = 1``, so no input that matters is a float32 subnormal);
* ``s = (x_0 x_0 + x_1 x_1) + x_2 x_2`` and ``m = min(sqrt(s), 1)``, float32.

``vmax`` itself is ``sqrt(max s)`` over the nodes with ``s = |v|^2`` evaluated the same way on
the data (scaled by a power of two when ``|v|^2`` would leave the dtype's range), computed once
when the field is made: it is the largest speed to within float32 rounding (about 1e-7).

``"rgba32f"``
    ``(x, m)`` as float32: relative error about 6e-8 per component; the reference of the other
    two.
``"rgba16f"`` (default)
    ``(x, m)`` rounded to half floats (nearest, ties to even): relative error at most 2**-11
    (4.9e-4) per component, for components down to 6.1e-5 * vmax; smaller ones are subnormal
    (absolute error 3e-8 * vmax) and below 3e-8 * vmax they are zero. The direction error is
    below 1e-3 rad wherever the speed exceeds 1e-3 * vmax.
``"rgba8"``
    8-bit normalised integers: components are stored as ``rint(127 x) + 128`` (zero is
    exact), so the absolute error is at most 0.5/127 = 3.9e-3 * vmax per component and the
    direction error about ``0.0068 * vmax / |v|`` rad: good where the speed is above ~10% of
    ``vmax``, poor in slow regions. The speed channel is ``rint(255 m)``.

The GPU's texels equal these bits wherever its ``sqrt`` is correctly rounded and it keeps
float32 subnormals (llvmpipe does both, and the tests check it). Elsewhere the speed channel may
differ in its last rounding in rare texels, and a GPU that flushes subnormals to zero stores 0
for rgba32f components below ``2**-126 vmax`` (and speeds below about ``1e-19 vmax``); the
half-float and 8-bit formats round those to 0 anyway.

Precision of the *filtering* (the interpolation weights the texture unit uses) adds to this; see
``docs/math.md`` section 4.
"""

from __future__ import annotations

import math
import warnings
from typing import Literal

import numpy as np

from . import _validate
from ._identity import Identified, frozen_array

TextureFormat = Literal["rgba8", "rgba16f", "rgba32f"]
TEXTURE_FORMATS: tuple[str, ...] = ("rgba8", "rgba16f", "rgba32f")
# moderngl dtype for each format ("nu1" is normalised RGBA8; "u1" would be an integer texture
# that float samplers read as zero).
GL_DTYPES = {"rgba8": "nu1", "rgba16f": "f2", "rgba32f": "f4"}


#: Node spacings a field may have, world units: any unit system fits (1e-30 to 1e30 are tested
#: to render the same image), and float64 keeps lengths, camera distances and their ratios.
SPACING_RANGE = (1e-300, 1e300)


#: Nodes per chunk of the passes over the data (validation, speed, encoding): small enough
#: for the temporaries of a chunk to stay in the CPU cache.
CHUNK_NODES = 1 << 15


def _chunks(n: int):
    """``(start, stop)`` of the chunks of ``CHUNK_NODES`` among ``n`` nodes."""
    for a in range(0, n, CHUNK_NODES):
        yield a, min(a + CHUNK_NODES, n)


def _chunk_layers(shape) -> int:
    """z-layers of a (nz, ny, nx, ...) array per chunk of about ``CHUNK_NODES`` nodes."""
    return max(1, CHUNK_NODES // max(1, shape[1] * shape[2]))


def _squares(c: np.ndarray, q: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``(x^2 + y^2) + z^2`` of the vectors ``c`` (n, 3) in their dtype, into ``out`` (n,)
    (``q`` (n, 3) is scratch)."""
    np.multiply(c, c, out=q)
    np.add(q[:, 0], q[:, 1], out=out)
    np.add(out, q[:, 2], out=out)
    return out


def _scan(
    arr: np.ndarray, *, copy: bool, dtype
) -> tuple[np.ndarray, int, float, np.ndarray | None]:
    """Copy ``arr`` (nz, ny, nx, 3) into a new array of ``dtype`` slab by slab when ``copy``
    (else work in place), then in one chunked pass zero the vectors with a NaN or Inf component
    and find ``vmax``. Returns ``(data, n_bad, vmax, nan)``; see the module docstring for
    ``vmax``; ``nan`` is a bool array (nz, ny, nx) of the nodes with a NaN component (made only
    when there is one), or None."""
    out = np.empty(arr.shape, dtype) if copy else arr
    if copy:  # slab by slab: a strided input (from_xyz, flipped views) is never copied whole
        layers = _chunk_layers(arr.shape)
        for k0 in range(0, arr.shape[0], layers):
            out[k0 : k0 + layers] = arr[k0 : k0 + layers]
    dst = out.reshape(-1, 3)
    q = np.empty((min(CHUNK_NODES, len(dst)), 3), dtype)
    sq = np.empty(len(q), dtype)
    n_bad, best, in_range = 0, 0.0, True
    nan = None  # the obstacle mask (VectorField.obstacles): made at the first NaN
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        for a, b in _chunks(len(dst)):
            c = dst[a:b]
            m = _squares(c, q[: b - a], sq[: b - a]).max()
            if not np.isfinite(m):  # non-finite components, or |v|^2 beyond the dtype's range
                bad = ~np.isfinite(c).all(axis=1)
                if bad.any():
                    solid = np.isnan(c).any(axis=1)
                    if solid.any():
                        if nan is None:
                            nan = np.zeros(len(dst), dtype=bool)
                        nan[a:b] = solid
                    c[bad] = 0.0
                    n_bad += int(np.count_nonzero(bad))
                    m = _squares(c, q[: b - a], sq[: b - a]).max()
                in_range = in_range and bool(np.isfinite(m))
            best = max(best, float(m))
    info = np.finfo(dtype)
    if nan is not None:
        nan = nan.reshape(arr.shape[:3])
    if not in_range or best < float(info.tiny / info.eps):
        # |v|^2 overflows, or is too tiny to be accurate
        return out, n_bad, _scaled_vmax(dst), nan
    return out, n_bad, best**0.5, nan


def _scaled_vmax(flat: np.ndarray) -> float:
    """``vmax`` of finite vectors ``flat`` (n, 3) whose squares leave the dtype's range: ``s``
    evaluated on the data scaled by ``2**-e`` (exact), with ``2**e`` near the largest
    component."""
    amax = max(float(np.max(np.abs(flat[a:b]))) for a, b in _chunks(len(flat)))
    e = math.frexp(amax)[1]
    q = np.empty((min(CHUNK_NODES, len(flat)), 3), flat.dtype)
    sq = np.empty(len(q), flat.dtype)
    best = 0.0
    with np.errstate(under="ignore"):
        for a, b in _chunks(len(flat)):
            c = np.ldexp(flat[a:b], -e).astype(flat.dtype, copy=False)
            best = max(best, float(_squares(c, q[: b - a], sq[: b - a]).max()))
    return math.ldexp(best**0.5, e)


def _obstacle_mask(obstacles, shape) -> np.ndarray | None:
    """``obstacles=`` of a VectorField validated: None, or a new bool array of the node shape
    ``shape`` (nz, ny, nx)."""
    if obstacles is None:
        return None
    mask = np.asarray(obstacles)
    if mask.dtype != np.bool_ or mask.shape != tuple(shape):
        got = f"dtype {mask.dtype}" if mask.dtype != np.bool_ else f"shape {mask.shape}"
        raise ValueError(
            f"obstacles must be a bool array of the node shape (nz, ny, nx) = {tuple(shape)} "
            f"(True where a node lies in a solid body) or None; got {got}"
        )
    return np.array(mask, dtype=bool, copy=True)


class NonFiniteWarning(RuntimeWarning):
    """Vectors with NaN or Inf components were replaced by zero ("no flow")."""


class VectorField(Identified):
    """A 3D vector field sampled on a uniform grid.

    Parameters
    ----------
    data : array_like, shape (nz, ny, nx, 3)
        Velocity at the grid nodes, C order, components ``(vx, vy, vz)`` in world units per unit
        time. Node ``data[k, j, i]`` sits at ``origin + (i, j, k) * spacing``. Any real dtype;
        float64 input is kept as float64, everything else becomes float32. Vectors with a NaN or
        Inf component are set to zero (no flow: the LIC trace stops there) and one
        :class:`NonFiniteWarning` reports how many. The nodes with a NaN component are kept as
        the obstacle mask :attr:`obstacles` (Inf is an overflow, not a body: zeroed only).
    spacing : float or (3,) floats, default 1
        Distance between nodes along x, y, z in world units, in [1e-300, 1e300] (any units:
        only ratios of lengths matter to the image).
    origin : (3,) floats, default 0
        World position of node ``data[0, 0, 0]``, in ``(x, y, z)`` order.
    copy : bool, default True
        False hands a writable, C-contiguous float32 or float64 array over to the field: it is
        used without a copy (half the memory for a large field), made read-only, and NaN/Inf
        vectors are zeroed in it. Other arrays are copied as with True.
    obstacles : bool ndarray (nz, ny, nx), optional
        A solid mask (True: the node lies in a body), as many solvers store it, added to the
        NaN nodes of ``data``. The vectors are kept as given. Renders and probes use the mask
        with ``obstacles="flow-stops"`` or ``"show"`` (:func:`lic3d.options.resolve_lic`;
        ``docs/math.md``, section "Obstacles").

    Notes
    -----
    The data are copied (unless ``copy=False``) and made read-only: the renderer caches the
    uploaded texture per field object, so a changed field must be a new ``VectorField``.
    """

    def __init__(self, data, *, spacing=1.0, origin=0.0, copy: bool = True, obstacles=None) -> None:
        arr = np.asarray(data)
        if arr.dtype.kind not in "iuf":
            raise ValueError(
                f"data must have a real numeric dtype (integer or float); got dtype {arr.dtype}"
            )
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise ValueError(
                f"data must have shape (nz, ny, nx, 3) with components (vx, vy, vz); "
                f"got shape {arr.shape}"
            )
        if min(arr.shape[:3]) < 2:
            raise ValueError(
                f"data needs at least 2 nodes on every axis; got shape (nz, ny, nx) = "
                f"{arr.shape[:3]}"
            )
        if not isinstance(copy, bool):
            raise ValueError(f"copy must be True or False; got {copy!r}")
        user_mask = _obstacle_mask(obstacles, arr.shape[:3])
        dtype = np.float64 if arr.dtype == np.float64 else np.float32
        owned = not copy and arr.dtype == dtype and arr.flags.c_contiguous and arr.flags.writeable
        arr, n_bad, self._max_magnitude, nan = _scan(arr, copy=not owned, dtype=dtype)
        if n_bad:
            n_nan = 0 if nan is None else int(np.count_nonzero(nan))
            warnings.warn(
                f"{n_bad} of {arr.size // 3} vectors have NaN or Inf components; they are "
                f"treated as zero velocity (no flow); the {n_nan} NaN nodes are kept as the "
                "obstacle mask (VectorField.obstacles): pass obstacles='flow-stops' or 'show' "
                "to stop the streamlines at them or to draw them as a body",
                NonFiniteWarning,
                stacklevel=2,
            )
        if user_mask is not None:
            nan = user_mask if nan is None else np.logical_or(nan, user_mask, out=nan)
        self._obstacles = None if nan is None or not nan.any() else frozen_array(nan, copy=False)
        self._data = frozen_array(arr, copy=False)  # ours alone: frozen for good
        self._spacing = _validate.vector3("spacing", spacing, positive_only=True)
        self._origin = _validate.vector3("origin", origin)
        lo, hi = SPACING_RANGE
        if np.any(self._spacing < lo) or np.any(self._spacing > hi):
            raise ValueError(
                f"spacing must be between {lo:g} and {hi:g} on every axis (lengths, the camera "
                f"distances derived from them and their ratios must stay representable in "
                f"float64); got {self._spacing.tolist()}"
            )
        self.n_nonfinite = n_bad
        self._new_uid()

    @classmethod
    def from_xyz(cls, data, *, spacing=1.0, origin=0.0) -> VectorField:
        """Build a field from pyvista/VTK-style ``(nx, ny, nz, 3)`` data (x varying slowest)."""
        arr = np.asarray(data)
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise ValueError(f"data must have shape (nx, ny, nz, 3); got shape {arr.shape}")
        return cls(np.transpose(arr, (2, 1, 0, 3)), spacing=spacing, origin=origin)

    @classmethod
    def from_pyvista(cls, grid, vectors: str | None = None) -> VectorField:
        """A field from a ``pyvista.ImageData``'s point vectors
        (:func:`lic3d.interop.from_pyvista`)."""
        from .interop import from_pyvista

        return from_pyvista(grid, vectors)

    def to_pyvista(self, name: str = "vectors"):
        """This field as a ``pyvista.ImageData`` (:func:`lic3d.interop.to_pyvista`)."""
        from .interop import to_pyvista

        return to_pyvista(self, name)

    @classmethod
    def from_xarray(cls, data, *, vectors=None, dims=None) -> VectorField:
        """A field from an xarray ``DataArray`` or ``Dataset`` on uniform coordinates
        (:func:`lic3d.interop.from_xarray`)."""
        from .interop import from_xarray

        return from_xarray(data, vectors=vectors, dims=dims)

    # -- geometry ---------------------------------------------------------------------------
    @property
    def data(self) -> np.ndarray:
        """Read-only velocity array, shape (nz, ny, nx, 3)."""
        return self._data

    @property
    def shape(self) -> tuple[int, int, int]:
        """Grid shape ``(nz, ny, nx)``."""
        return tuple(self._data.shape[:3])  # type: ignore[return-value]

    @property
    def nodes(self) -> np.ndarray:
        """Node counts ``(nx, ny, nz)`` as an int array."""
        return np.array(self.shape[::-1])

    @property
    def spacing(self) -> np.ndarray:
        """Node spacing ``(dx, dy, dz)`` in world units."""
        return self._spacing.copy()

    @property
    def origin(self) -> np.ndarray:
        """World position ``(x, y, z)`` of the first node."""
        return self._origin.copy()

    @property
    def extent(self) -> np.ndarray:
        """Size of the domain ``(lx, ly, lz) = (n - 1) * spacing`` in world units."""
        return (self.nodes - 1) * self._spacing

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned domain box, shape (2, 3): ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``."""
        return np.stack([self._origin, self._origin + self.extent])

    @property
    def length_unit(self) -> float:
        """The GPU's unit of length: the largest extent ``max(extent)``, world units.

        The renderer, the probe and :mod:`lic3d.reference` work in box-local coordinates
        ``(world - origin) / length_unit``, in which the domain is ``[0, extent / length_unit]``
        with its largest side 1. float32 positions, steps and squared lengths then have the same
        precision, and the same values, for data in any units: a field with spacing 1e-30 or 1e30
        (and a camera scaled alike) renders the same image as with spacing 1.
        """
        return float(np.max(self.extent))

    @property
    def center(self) -> np.ndarray:
        """Centre of the domain box in world coordinates."""
        return self._origin + 0.5 * self.extent

    @property
    def obstacles(self) -> np.ndarray | None:
        """The obstacle mask, read-only bool (nz, ny, nx): True at the nodes with a NaN vector
        component in the data given and at those of the ``obstacles=`` mask; None when there
        are none. See ``docs/math.md``, section "Obstacles", for how renders use it."""
        return self._obstacles

    # -- magnitudes ---------------------------------------------------------------------------
    def magnitude(self) -> np.ndarray:
        """Speed ``|v|`` at each node, shape (nz, ny, nx), float64 (no overflow for huge values)."""
        amax = float(np.max(np.abs(self._data))) if self._data.size else 0.0
        if amax == 0.0:
            return np.zeros(self.shape)
        scaled = self._data.astype(np.float64) / amax
        return np.sqrt(np.einsum("...i,...i->...", scaled, scaled)) * amax

    @property
    def max_magnitude(self) -> float:
        """Largest speed in the field (``vmax``, to within float32 rounding: see the module
        docstring), world units per unit time; 0.0 for an all-zero field."""
        return self._max_magnitude

    @property
    def velocity_scale(self) -> float:
        """The divisor applied to velocities before storage: ``vmax``, or 1 for a zero field."""
        vmax = self.max_magnitude
        return vmax if vmax > 0 else 1.0

    # -- texture encoding ---------------------------------------------------------------------
    def encoding_input(self) -> tuple[float, bool]:
        """How the data are encoded: ``(inv, prescale)``.

        ``inv`` is ``float32(1 / vmax)``; when ``prescale`` is True (float64 data, or ``vmax``
        above ``2**125`` or below ``2**-100``) the vectors must first be divided by ``vmax`` in
        float64 and rounded to float32, and ``inv`` is 1. See the module docstring.
        """
        inv = 1.0 / self.velocity_scale
        f32 = np.finfo(np.float32)
        # above 2**100 the data that matter (down to 2**-26 vmax) could be float32 subnormals,
        # which GPUs may flush to zero: such fields are prescaled too
        normal = 2.0 * float(f32.tiny) <= inv <= 2.0**100
        prescale = self._data.dtype != np.float32 or not normal
        return (1.0 if prescale else float(np.float32(inv))), prescale

    def encoding_slab(self, k0: int, k1: int, rows: slice = slice(None)) -> np.ndarray:
        """The float32 vectors ``u`` of z-layers ``[k0, k1)`` (and ``rows`` of y) that the
        encoding multiplies by ``inv`` (:meth:`encoding_input`): a view of the data, or the
        prescaled copy."""
        _, prescale = self.encoding_input()
        block = self._data[k0:k1, rows]
        if not prescale:
            return block
        return np.divide(block, self.velocity_scale, dtype=np.float64).astype(np.float32)

    def texture_data(self, texture_format: TextureFormat = "rgba16f") -> np.ndarray:
        """The RGBA texel array the GPU stores, shape (nz, ny, nx, 4).

        dtype is uint8 for ``"rgba8"``, float16 for ``"rgba16f"`` and float32 for ``"rgba32f"``.
        See the module docstring for the encoding; the renderer computes the same bits on the
        GPU, so this is for :mod:`lic3d.reference` and tests.
        """
        _validate.choice("texture_format", texture_format, TEXTURE_FORMATS)
        inv32 = np.float32(self.encoding_input()[0])
        out_dtype = {"rgba8": np.uint8, "rgba16f": np.float16, "rgba32f": np.float32}
        out = np.empty((*self.shape, 4), dtype=out_dtype[texture_format])
        nz = self.shape[0]
        layers = _chunk_layers(self.shape)
        for k0 in range(0, nz, layers):
            k1 = min(k0 + layers, nz)
            x = np.clip(self.encoding_slab(k0, k1) * inv32, -1.0, 1.0).reshape(-1, 3)
            m = _squares(x, np.empty_like(x), np.empty(len(x), np.float32))
            np.minimum(np.sqrt(m, out=m), 1.0, out=m)
            texels = out[k0:k1].reshape(-1, 4)
            if texture_format == "rgba8":
                texels[:, :3] = np.rint(127.0 * x) + 128.0
                texels[:, 3] = np.rint(255.0 * m)
            else:
                texels[:, :3] = x
                texels[:, 3] = m
        return out

    def decoded(self, texture_format: TextureFormat = "rgba32f") -> np.ndarray:
        """What the shader reads back from each texel, as float64, shape (nz, ny, nx, 4).

        Channels are ``(vx, vy, vz) / vmax`` and ``|v| / vmax`` after the storage rounding of
        ``texture_format``. :mod:`lic3d.reference` samples this array so that it sees the same
        quantised data as the GPU.
        """
        texels = self.texture_data(texture_format).astype(np.float64)
        if texture_format == "rgba8":
            texels[..., :3] = (texels[..., :3] - 128.0) / 127.0
            texels[..., 3] /= 255.0
        return texels

    def __repr__(self) -> str:
        nz, ny, nx = self.shape
        return (
            f"VectorField(shape=(nz={nz}, ny={ny}, nx={nx}), spacing={self._spacing.tolist()}, "
            f"origin={self._origin.tolist()}, max_magnitude={self.max_magnitude:.4g})"
        )
