"""Fields from and to the Python ecosystem: pyvista ``ImageData`` and xarray.

Neither package is a dependency of lic3d: install ``lic3d[pyvista]`` or ``lic3d[xarray]``.
The functions here only read the attributes those objects document, so they also accept
objects that behave alike (a VTK image wrapped by ``pyvista.wrap``, a dask-backed xarray
object, which is computed when read).

- :func:`from_pyvista` / :func:`to_pyvista`: ``pyvista.ImageData`` with point vectors (VTK
  order, x fastest) <-> :class:`~lic3d.VectorField` (nz, ny, nx, 3).
- :func:`from_xarray`: a ``DataArray`` with a component dimension of length 3, or a
  ``Dataset`` with one variable per component, on uniform coordinates.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from . import _validate
from .field import VectorField

__all__ = ["COMPONENT_DIMS", "COMPONENT_NAMES", "from_pyvista", "from_xarray", "to_pyvista"]

#: Names :func:`from_xarray` takes for a DataArray's component dimension, first match wins.
COMPONENT_DIMS: tuple[str, ...] = ("component", "components", "vector", "c", "dim")
#: Variable names :func:`from_xarray` takes as a Dataset's (x, y, z) components, first match.
COMPONENT_NAMES: tuple[tuple[str, str, str], ...] = (
    ("u", "v", "w"),
    ("vx", "vy", "vz"),
    ("U", "V", "W"),
    ("ux", "uy", "uz"),
)
#: Labels of a DataArray's component coordinate that name the axis x, y or z (case-insensitive).
COMPONENT_LABELS: tuple[tuple[str, ...], ...] = (
    ("x", "u", "vx", "ux"),
    ("y", "v", "vy", "uy"),
    ("z", "w", "vz", "uz"),
)
#: Relative tolerance on the steps of a coordinate, as a fraction of the mean step.
UNIFORM_RTOL = 1e-5


def _names(keys) -> str:
    keys = list(keys)
    return ", ".join(repr(k) for k in keys) if keys else "none"


def from_pyvista(grid, vectors: str | None = None) -> VectorField:
    """A :class:`~lic3d.VectorField` from a ``pyvista.ImageData`` with point vectors.

    Parameters
    ----------
    grid : pyvista.ImageData
        ``dimensions`` (nx, ny, nz) nodes, ``spacing`` and ``origin`` in world units, an
        identity ``direction_matrix`` (rotated grids are not supported), and a point array of
        shape (nx ny nz, 3) in VTK order (x varies fastest).
    vectors : str, optional
        Name of the point array; default the grid's active vectors, else its only point array
        with 3 components.

    Returns
    -------
    VectorField
        Data (nz, ny, nx, 3) (a copy), spacing and origin of the grid.
    """
    for attr in ("dimensions", "spacing", "origin", "point_data"):
        if not hasattr(grid, attr):
            raise ValueError(
                f"grid must be a pyvista.ImageData (or alike: dimensions, spacing, origin, "
                f"point_data); got {type(grid).__name__}, which has no {attr!r}"
            )
    direction = getattr(grid, "direction_matrix", None)
    if direction is not None and not np.allclose(np.asarray(direction), np.eye(3)):
        raise ValueError(
            f"grid has a direction_matrix other than the identity (a rotated grid); lic3d "
            f"grids are axis-aligned: resample it first; got {np.asarray(direction).tolist()}"
        )
    nx, ny, nz = (int(n) for n in grid.dimensions)
    points = grid.point_data
    three = [k for k in points.keys() if np.ndim(points[k]) == 2 and np.shape(points[k])[1] == 3]
    if vectors is None:
        active = getattr(grid, "active_vectors_name", None)
        if active is not None and active in three:
            vectors = active
        elif len(three) == 1:
            vectors = three[0]
        else:
            cells = list(getattr(grid, "cell_data", {}).keys())
            hint = (
                f" (cell arrays {_names(cells)}: convert with grid.cell_data_to_point_data())"
                if cells and not three
                else ""
            )
            raise ValueError(
                f"vectors must name one of the grid's 3-component point arrays; it has "
                f"{_names(three)}{hint}: pass vectors=<name>"
            )
    elif vectors not in points.keys():
        raise ValueError(
            f"vectors must name a point array of the grid ({_names(points.keys())}); "
            f"got {vectors!r}"
        )
    arr = np.asarray(points[vectors])
    if arr.shape != (nx * ny * nz, 3):
        raise ValueError(
            f"vectors {vectors!r} must have shape (nx ny nz, 3) = ({nx * ny * nz}, 3) for a "
            f"grid of dimensions {(nx, ny, nz)}; got shape {arr.shape}"
        )
    return VectorField(
        arr.reshape(nz, ny, nx, 3),
        spacing=tuple(float(s) for s in grid.spacing),
        origin=tuple(float(o) for o in grid.origin),
    )


def to_pyvista(field: VectorField, name: str = "vectors"):
    """The field as a ``pyvista.ImageData`` whose active point vectors ``name`` hold a copy of
    its data (nx ny nz, 3), VTK order; spacing and origin in world units. Needs pyvista.

    The grid's array is its own: pyvista and VTK write into point arrays in place, and the
    field, like every data object the renderer caches textures for, must not change."""
    if not isinstance(field, VectorField):
        raise ValueError(f"field must be a lic3d.VectorField; got {type(field).__name__}")
    try:
        import pyvista
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "lic3d.interop.to_pyvista needs pyvista: pip install 'lic3d[pyvista]'"
        ) from exc
    nz, ny, nx = field.shape
    grid = pyvista.ImageData(
        dimensions=(nx, ny, nz), spacing=tuple(field.spacing), origin=tuple(field.origin)
    )
    # a copy: pyvista wraps a numpy array without copying, and the field's data is frozen
    grid.point_data[name] = np.array(field.data, order="C", copy=True).reshape(-1, 3)
    grid.set_active_vectors(name)
    return grid


def _uniform_axis(name: str, coord) -> tuple[float, float, bool]:
    """(origin, spacing > 0, reversed) of a 1D coordinate that must be uniform."""
    c = np.asarray(coord, dtype=np.float64)
    if c.ndim != 1:
        raise ValueError(f"coordinate {name!r} must be one-dimensional; got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"coordinate {name!r} must be finite; it holds NaN or Inf")
    d = np.diff(c)
    mean = float(d.mean()) if d.size else 0.0
    if d.size == 0 or mean == 0.0 or np.any(np.sign(d) != np.sign(mean)):
        raise ValueError(
            f"coordinate {name!r} must be strictly monotonic with at least 2 values; got "
            f"{c[:4].tolist()}{' ...' if c.size > 4 else ''}"
        )
    # float32 coordinates carry an absolute error of a few ulps of their largest value
    dtype = np.asarray(coord).dtype
    eps = 4.0 * (np.finfo(dtype).eps if dtype.kind == "f" else 0.0) * float(np.abs(c).max())
    worst = float(np.abs(d - mean).max())
    if worst > UNIFORM_RTOL * abs(mean) + eps:
        k = int(np.argmax(np.abs(d - mean)))
        raise ValueError(
            f"coordinate {name!r} must be uniformly spaced (lic3d grids are uniform: "
            f"resample it, e.g. with .interp()); its steps range from {d.min():.6g} to "
            f"{d.max():.6g} (step {k} is {d[k]:.6g}, the mean {mean:.6g})"
        )
    return (float(c[0]) if mean > 0 else float(c[-1])), abs(mean), mean < 0


def _spatial_dims(obj, dims) -> tuple[str, str, str]:
    """The (z, y, x) dimension names: ``dims`` as given (z, y, x), or "z", "y", "x"."""
    present = list(obj.dims)
    if dims is None:
        dims = ("z", "y", "x")
        if not all(d in present for d in dims):
            raise ValueError(
                f"dims must name the (z, y, x) dimensions; the object's dimensions are "
                f"{_names(present)}, not including all of 'z', 'y', 'x': pass dims=(z, y, x)"
            )
    dims = tuple(dims)
    if len(dims) != 3 or len(set(dims)) != 3 or not all(d in present for d in dims):
        raise ValueError(
            f"dims must be three distinct dimensions (z, y, x) of the object (its dimensions: "
            f"{_names(present)}); got {dims!r}"
        )
    return dims  # type: ignore[return-value]


def from_xarray(
    data,
    *,
    vectors: Sequence[str] | str | None = None,
    dims: Sequence[str] | None = None,
) -> VectorField:
    """A :class:`~lic3d.VectorField` from an xarray ``DataArray`` or ``Dataset``.

    Parameters
    ----------
    data : xarray.DataArray or xarray.Dataset
        A DataArray with the three spatial dimensions and one component dimension of length 3
        (components in x, y, z order, or in any order where its coordinate labels them:
        :data:`COMPONENT_LABELS`), or a Dataset with one variable per component on the
        three spatial dimensions. Spatial coordinates, where present, must be uniformly spaced
        (they give the spacing and origin, world units; descending coordinates are flipped);
        a dimension without a coordinate has spacing 1 and origin 0. Other dimensions (a time
        axis) must be selected first, e.g. ``data.isel(time=0)``.
    vectors : str or (str, str, str), optional
        DataArray: the name of its component dimension (default the first of
        :data:`COMPONENT_DIMS` present, else its only other dimension of length 3). Dataset:
        the names of its x, y, z component variables (default the first of
        :data:`COMPONENT_NAMES` present).
    dims : (str, str, str), optional
        The (z, y, x) dimension names; default ``("z", "y", "x")``.

    Returns
    -------
    VectorField
        Data (nz, ny, nx, 3) in memory (a dask-backed object is computed).
    """
    kind = type(data).__name__
    if not (hasattr(data, "dims") and hasattr(data, "coords")) or kind not in (
        "DataArray",
        "Dataset",
    ):
        raise ValueError(f"data must be an xarray.DataArray or xarray.Dataset; got {kind}")
    zyx = _spatial_dims(data, dims)
    if kind == "Dataset":
        names = _dataset_components(data, vectors)
        arrays = [data[n] for n in names]
        for n, a in zip(names, arrays, strict=True):
            if set(a.dims) != set(zyx):
                raise ValueError(
                    f"variable {n!r} must have exactly the dimensions {zyx} (select other "
                    f"dimensions first, e.g. .isel(time=0)); got {a.dims}"
                )
        values = np.stack([np.asarray(a.transpose(*zyx).values) for a in arrays], axis=-1)
    else:
        comp = _component_dim(data, vectors, zyx)
        extra = [d for d in data.dims if d not in (*zyx, comp)]
        if extra:
            raise ValueError(
                f"data must have only the dimensions {(*zyx, comp)}; got also {_names(extra)}: "
                f"select them first, e.g. .isel({extra[0]}=0)"
            )
        values = np.asarray(data.transpose(*zyx, comp).values)
        if comp in data.coords:  # labelled components: read by label, in any order
            values = values[..., _component_order(data.coords[comp].values)]
    origin, spacing = np.zeros(3), np.ones(3)
    for axis, dim in enumerate(zyx):  # axis 0 is z, world index 2
        if dim not in data.coords:
            continue
        o, s, rev = _uniform_axis(dim, data.coords[dim].values)
        origin[2 - axis], spacing[2 - axis] = o, s
        if rev:
            values = np.flip(values, axis=axis)
    return VectorField(values, spacing=tuple(spacing), origin=tuple(origin))


def _dataset_components(data, vectors) -> tuple[str, str, str]:
    present = list(data.data_vars)
    if vectors is None:
        for names in COMPONENT_NAMES:
            if all(n in present for n in names):
                return names
        raise ValueError(
            f"vectors must name the Dataset's (x, y, z) component variables; it has "
            f"{_names(present)}, none of the sets "
            f"{', '.join('/'.join(n) for n in COMPONENT_NAMES)}: pass vectors=(x, y, z)"
        )
    if isinstance(vectors, str) or len(vectors) != 3 or not all(v in present for v in vectors):
        raise ValueError(
            f"vectors must be three variable names (x, y, z) of the Dataset (its variables: "
            f"{_names(present)}); got {_validate._show(vectors)}"
        )
    return tuple(vectors)  # type: ignore[return-value]


def _component_order(labels) -> list[int]:
    """Where x, y and z are among a component coordinate's ``labels``: by
    :data:`COMPONENT_LABELS` where the labels name each axis once, in order where they name
    none (numbers, say)."""
    axes = [
        next((i for i, names in enumerate(COMPONENT_LABELS) if str(label).lower() in names), None)
        for label in labels
    ]
    if all(a is None for a in axes):
        return [0, 1, 2]
    if sorted(a for a in axes if a is not None) != [0, 1, 2]:
        shown = ", ".join(repr(str(label)) for label in labels)
        raise ValueError(
            f"the component labels ({shown}) must name each of x, y, z once "
            f"({'; '.join('/'.join(n) for n in COMPONENT_LABELS)}), or none of them (then the "
            f"components are read in x, y, z order)"
        )
    return [axes.index(k) for k in range(3)]


def _component_dim(data, vectors, zyx) -> str:
    sizes: Mapping[str, int] = dict(data.sizes)
    if vectors is not None:
        if not isinstance(vectors, str) or sizes.get(vectors) != 3 or vectors in zyx:
            raise ValueError(
                f"vectors must name the DataArray's component dimension (length 3, not one of "
                f"{zyx}); got {_validate._show(vectors)} (its dimensions: {sizes})"
            )
        return vectors
    for name in COMPONENT_DIMS:
        if sizes.get(name) == 3 and name not in zyx:
            return name
    others = [d for d, n in sizes.items() if n == 3 and d not in zyx]
    if len(others) == 1:
        return others[0]
    raise ValueError(
        f"vectors must name the DataArray's component dimension (length 3); its dimensions "
        f"besides {zyx} are {_names(d for d in sizes if d not in zyx)}: pass vectors=<dim>"
    )
