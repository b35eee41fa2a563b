"""Reading vector fields from files: numpy ``.npy``/``.npz``, VTK image data ``.vti``/``.vtk``.

:func:`load` is plain numpy plus the standard library (``zlib``, ``lzma``, ``base64``,
``pyexpat``, ``zipfile``); it needs no VTK installation. See its docstring for the formats and
encodings, and for how it treats files that lie about their sizes.

One module per format, each with a reader that returns ``(data, spacing, origin)`` for
:func:`load` to check and turn into a :class:`~lic3d.VectorField`:

- :mod:`lic3d.io.numpy_files`: ``.npy`` and ``.npz``;
- :mod:`lic3d.io.vti`: VTK XML ImageData ``.vti``;
- :mod:`lic3d.io.vtk`: legacy VTK ``.vtk``;
- ``lic3d.io._common``: what they share: opening files (one convention for OS errors),
  parsing numbers and value lists, and the pieces of their messages.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import _validate
from ..field import NonFiniteWarning, VectorField
from .numpy_files import NPZ_COMPONENT_KEYS, NPZ_DATA_KEYS, _read_npy, _read_npz
from .vti import _read_vti
from .vtk import _read_vtk

__all__ = ["NPZ_COMPONENT_KEYS", "NPZ_DATA_KEYS", "SUFFIXES", "load"]

# the reader of each file ending: (file, name as given, array=) -> (data, spacing, origin)
_READERS: dict[str, Callable[[Path, str, Any], tuple]] = {
    ".npy": _read_npy,
    ".npz": _read_npz,
    ".vti": _read_vti,
    ".vtk": _read_vtk,
}

SUFFIXES: tuple[str, ...] = tuple(_READERS)
"""File name endings :func:`load` reads (case-insensitive)."""


def load(path, *, array: str | None = None, spacing=None, origin=None) -> VectorField:
    """Read a vector field on a uniform grid from a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its ending (case-insensitive) selects the format:

        ``.npy``
            One array of shape (nz, ny, nx, 3), components ``(vx, vy, vz)``, x varying fastest.
            The file holds no geometry: spacing 1 and origin 0 unless given here.
        ``.npz``
            Keys ``velocity`` (or ``data``): the (nz, ny, nx, 3) array; or ``vx``, ``vy``,
            ``vz``: one (nz, ny, nx) array per component. Optional ``spacing`` (3,) and
            ``origin`` (3,), in (x, y, z) order (a scalar spacing is used on all axes).
        ``.vti``
            VTK XML ImageData, one ``Piece``. Data arrays in ``ascii``, inline ``binary``
            (base64) or ``appended`` (``raw`` or ``base64``) format, uncompressed or compressed
            with ``vtkZLibDataCompressor`` or ``vtkLZMADataCompressor``, either ``byte_order``,
            ``header_type`` UInt32 or UInt64, any integer or float ``type``.
        ``.vtk``
            Legacy VTK, ``ASCII`` or ``BINARY`` (big-endian), ``DATASET STRUCTURED_POINTS``
            with ``DIMENSIONS``, ``SPACING`` (or ``ASPECT_RATIO``) and ``ORIGIN``. Other
            attributes (``SCALARS``, ``FIELD``, ``CELL_DATA``, ``METADATA``, ...) are skipped.

    array : str, optional
        Name of the array to read: a ``DataArray`` ``Name`` (.vti), an attribute or field-array
        name (.vtk) or a key (.npz). By default a .vti uses the array its ``PointData Vectors``
        attribute names, a .vtk its ``VECTORS`` (either falls back to the only 3-component
        point array) and a .npz the keys above. Not allowed for .npy.
    spacing : float or (3,) floats, optional
        Node spacing ``(dx, dy, dz)`` in world units, > 0. Overrides what the file stores.
    origin : (3,) floats, optional
        World position ``(x, y, z)`` of node ``data[0, 0, 0]``. Overrides what the file stores.

    Returns
    -------
    VectorField
        Data of shape (nz, ny, nx, 3): float64 if the file stores float64, otherwise float32.
        A long double ``.npy``/``.npz`` array (float96 or float128) becomes float64 if every
        value converts exactly and is refused otherwise (rather than silently rounded to
        float32): round it with ``.astype(np.float64)`` to load it.
        Node ``data[k, j, i]`` sits at ``origin + (i, j, k) * spacing``, in the file's units.

    Raises
    ------
    OSError
        If the file cannot be opened or read: the subclass the system gives
        (:class:`FileNotFoundError`, :class:`PermissionError`, :class:`IsADirectoryError`, ...),
        the same for every format, with its ``errno`` and ``strerror`` and with ``filename``
        set to ``path`` as given, so that its message names the file.
    ValueError
        For an unknown ending, a file that is not a regular file (a device, pipe or socket), a
        file that is not of its format or is truncated, sizes that disagree (a header, a
        compressed block or a count of values against the grid or the file), a grid that is
        not uniform and axis-aligned, or no (or more than one candidate) vector array. The
        message names the file and what is wrong, with the numbers.

    Notes
    -----
    VTK stores points with x varying fastest, the same order as ``data[k, j, i]``, so no
    transposition is needed. The node at VTK extent index ``(i0, j0, k0)`` (the start of
    ``WholeExtent``) becomes ``data[0, 0, 0]``, at ``Origin + (i0, j0, k0) * Spacing``. A
    negative VTK spacing is turned into a positive one by reversing that axis of the data (the
    vectors are unchanged). Not supported: multi-piece and parallel (``.pvti``) files, a
    non-identity ``Direction``, cell data (the field must be given at the grid nodes; VTK's
    ``CellDataToPointData`` filter converts it), other dataset types, ``vtkLZ4DataCompressor``.
    NaN or Inf vectors become zero with a :class:`~lic3d.NonFiniteWarning`, as in
    :class:`~lic3d.VectorField`.

    Every file is treated as untrusted: ``load`` takes time linear in the file's size, and
    allocates only for data the file actually holds (for a compressed array: what its blocks
    truly inflate to, at most the size its grid needs). There is no cap on the grid size;
    instead every size is checked against what the file holds before anything is allocated:

    - Sizes (``Extent``, ``DIMENSIONS``, counts, header words) are exact Python integers;
      ``Extent`` values must lie in the 64-bit range. The data must match the grid exactly:
      ``nx * ny * nz * 3`` values.
    - A ``.npy`` header, or that of a ``.npz`` member, may not claim more bytes than the file,
      or the member, holds after it; what follows the array is ignored, as numpy does. A
      ``.npz`` member is read as a bounded stream and must be stored or deflate-compressed
      (what :func:`numpy.savez` and :func:`numpy.savez_compressed` write). A ``spacing`` or
      ``origin`` member whose header gives more than 3 numbers is refused before it is read.
      Object arrays are refused: nothing is unpickled. The data keep their dtype (float64 of
      either byte order stays float64).
    - A compressed ``.vti`` array's header must describe exactly the bytes the grid needs
      before anything is inflated, and each block is inflated with a bound, no further than
      the size the header gives it (one byte more shows that it holds more, and is refused).
      A zlib array is inflated into an array of that size only if its compressed bytes, which
      the file must hold, could inflate to that much (deflate inflates at most 1032-fold);
      otherwise, and for LZMA, into a buffer that grows with what its blocks truly inflate to.
    - A ``.vti`` may have no ``DOCTYPE`` (VTK writes none), so no XML entity is declared or
      expanded, and at most 100000 XML elements. ``AppendedData`` is found by the XML parser,
      so comments and ``CDATA`` may mention it.
    - Messages quote at most a line of the file and list at most a few of its arrays.

    The data of a ``.npy``, ``.npz`` or ``.vti`` file are read in pieces straight into the
    array that the returned field adopts (``VectorField(copy=False)``): raw bytes with
    ``readinto``, base64 text decoded and compressed blocks inflated a few MiB at a time (a
    zlib array's blocks on up to 4 threads), a foreign byte order swapped in place, so that
    loading holds the data once, plus a few MiB (a legacy ``.vtk`` file is read whole, then
    converted). A ``.vti`` file is never read whole: the XML is parsed up to
    ``AppendedData``, skipping the base64 text of inline arrays, which is decoded only for the
    array returned. (An appended ``base64`` array's offset counts the characters after ``_``
    as they are in the file, as VTK's reader does.)
    """
    file = Path(path)
    name = os.fspath(path)
    if spacing is not None:
        spacing = _validate.vector3("spacing", spacing, positive_only=True)
    if origin is not None:
        origin = _validate.vector3("origin", origin)
    if array is not None and not isinstance(array, str):
        raise ValueError(f"array must be an array name (str) or None; got {_validate._show(array)}")
    suffix = file.suffix.lower()
    if suffix not in _READERS:
        raise ValueError(
            f"{name}: unknown file type {file.suffix!r}; load reads "
            f"{', '.join(SUFFIXES[:-1])} and {SUFFIXES[-1]} files"
        )
    data, file_spacing, file_origin = _READERS[suffix](file, name, array)
    return _make_field(
        name,
        data,
        file_spacing if spacing is None else spacing,
        file_origin if origin is None else origin,
    )


def _make_field(name: str, data, spacing, origin) -> VectorField:
    """VectorField(data, ...) with the file name in its errors and its NonFiniteWarning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NonFiniteWarning)
        try:
            field = VectorField(data, spacing=spacing, origin=origin, copy=False)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    for w in caught:
        if issubclass(w.category, NonFiniteWarning):
            warnings.warn(f"{name}: {w.message}", NonFiniteWarning, stacklevel=3)
        else:  # pragma: no cover - VectorField emits no other warning
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return field
