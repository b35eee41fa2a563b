"""Reading vector fields from files: numpy ``.npy``/``.npz``, VTK image data ``.vti``/``.vtk``.

:func:`load` is plain numpy plus the standard library (``zlib``, ``lzma``, ``base64``,
``pyexpat``, ``zipfile``); it needs no VTK installation. See its docstring for the formats and
encodings, and for how it treats files that lie about their sizes.
"""

from __future__ import annotations

import base64
import binascii
import contextlib
import errno
import lzma
import math
import os
import re
import stat
import struct
import sys
import tokenize
import warnings
import xml.etree.ElementTree as ET
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, NamedTuple
from xml.parsers import expat

import numpy as np

from . import _validate
from .field import NonFiniteWarning, VectorField

SUFFIXES: tuple[str, ...] = (".npy", ".npz", ".vti", ".vtk")
"""File name endings :func:`load` reads (case-insensitive)."""

# The first of these keys found in a .npz holds the (nz, ny, nx, 3) data.
NPZ_DATA_KEYS: tuple[str, ...] = ("velocity", "data")
NPZ_COMPONENT_KEYS: tuple[str, ...] = ("vx", "vy", "vz")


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
      (what :func:`numpy.savez` and :func:`numpy.savez_compressed` write). Object arrays are
      refused: nothing is unpickled. The data keep their dtype (float64 of either byte order
      stays float64).
    - A compressed ``.vti`` array's header must describe exactly the bytes the grid needs
      before anything is inflated, and each block is inflated with a bound, no further than
      the size the header gives it (one byte more shows that it holds more, and is refused).
    - A ``.vti`` may have no ``DOCTYPE`` (VTK writes none), so no XML entity is declared or
      expanded, and at most 100000 XML elements. ``AppendedData`` is found by the XML parser,
      so comments and ``CDATA`` may mention it.
    - Messages quote at most a line of the file and list at most a few of its arrays.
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
            field = VectorField(data, spacing=spacing, origin=origin)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    for w in caught:
        if issubclass(w.category, NonFiniteWarning):
            warnings.warn(f"{name}: {w.message}", NonFiniteWarning, stacklevel=3)
        else:  # pragma: no cover - VectorField emits no other warning
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return field


# -- opening files ------------------------------------------------------------------------------
def _os_error(exc: OSError, name: str) -> OSError:
    """``exc`` as the same OSError subclass with its errno and strerror, naming the file ``name``
    (the path as the caller gave it), so that every format reports OS errors alike."""
    if exc.errno is None:  # pragma: no cover - the system always gives an errno
        return type(exc)(f"{name}: {exc}")
    return type(exc)(exc.errno, exc.strerror, name)


def _open(file: Path, name: str) -> IO[bytes]:
    """``file`` opened for binary reading; it must be a regular file.

    A directory gives IsADirectoryError, as ``open`` would; a device, pipe or socket is refused
    before it is opened (reading one might never end) and checked again on the open descriptor.
    """
    not_regular = f"{name}: not a regular file; load reads files, not devices, pipes or sockets"
    try:
        mode = os.stat(file).st_mode
    except OSError as exc:
        raise _os_error(exc, name) from None
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), name)
    if not stat.S_ISREG(mode):
        raise ValueError(not_regular)
    try:  # O_NONBLOCK: should the file have become a pipe since, opening it does not wait
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise _os_error(exc, name) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(not_regular)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _read_all(file: Path, name: str) -> bytes:
    with _open(file, name) as f:
        try:
            return f.read()
        except OSError as exc:
            raise _os_error(exc, name) from None


# -- helpers ------------------------------------------------------------------------------------
def _native(values: np.ndarray) -> np.ndarray:
    """The array in native byte order (VectorField keeps only native float64 as float64)."""
    return values.astype(values.dtype.newbyteorder("="), copy=False)


def _positive_spacing(data: np.ndarray, spacing: np.ndarray, origin: np.ndarray):
    """Reverse the data axes with negative spacing so that every spacing is positive."""
    spacing = spacing.copy()
    origin = origin.copy()
    for axis in range(3):
        if spacing[axis] < 0:
            n = data.shape[2 - axis]
            origin[axis] += (n - 1) * spacing[axis]
            spacing[axis] = -spacing[axis]
            data = np.flip(data, axis=2 - axis)
    return data, spacing, origin


_show = _validate._show  # repr, cut to 80 characters: messages quote at most that of a file


def _cut(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _numbers(name: str, what: str, text: str | None, count: int) -> np.ndarray:
    """Parse ``count`` whitespace-separated finite floats of an attribute or keyword line."""
    parts = (text or "").split(maxsplit=count)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name}: {what} must be {count} finite numbers; got {_show(text)}")
    return np.array(values, dtype=np.float64)


def _integers(name: str, what: str, text: str | None, count: int) -> list[int]:
    """Parse ``count`` whitespace-separated integers, exactly (Python ints, no overflow)."""
    parts = (text or "").split(maxsplit=count)
    try:
        values = [int(p) for p in parts]
    except ValueError:  # not an integer, or more digits than int() converts
        values = []
    if len(values) != count:
        raise ValueError(
            f"{name}: {what} must be {count} finite numbers, all integers; got {_show(text)}"
        )
    return values


def _count_words(text: str | bytes, step: int = 1 << 14) -> int:
    """The number of whitespace-separated words in ``text``, in linear time and without a list of
    them all (a piece of ``step`` characters at a time)."""
    count = 0
    for start in range(0, len(text), step):
        count += len(text[start : start + step].split())
        if (
            start
            and not text[start - 1 : start].isspace()
            and not text[start : start + 1].isspace()
        ):
            count -= 1  # a word across the cut was counted twice
    return count


_SPACE = re.compile(rb"\s")


def _skip_words(data: bytes, pos: int, count: int, keep: list | None = None) -> tuple[int, int]:
    """Skip ``count`` whitespace-separated words of ``data`` from ``pos``.

    Returns the position after them (at the next word, as ``bytes.split`` leaves it) and how
    many were found: fewer at the end of ``data``. The words are split a piece at a time, so the
    time is linear in what is skipped and the memory bounded; they are appended to ``keep`` when
    given.
    """
    got, size = 0, len(data)
    step = min(256 + 16 * count, 1 << 16)
    while got < count and pos < size:
        stop = min(pos + step, size)
        space = _SPACE.search(data, stop)  # do not cut a word
        stop = space.start() if space else size
        piece = data[pos:stop]
        need = count - got
        words = piece.split(maxsplit=min(need, len(piece)))
        if len(words) > need:  # the last item is the rest of the piece, from the next word on
            if keep is not None:
                keep.extend(words[:-1])
            return stop - len(words[-1]), count
        if keep is not None:
            keep.extend(words)
        got += len(words)
        pos = stop
    return pos, got


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


_LISTED = 8  # messages list at most this many arrays or keys of a file


def _listing(items: list[str]) -> str:
    """``items`` joined by commas, the first few only: a file may hold very many."""
    text = ", ".join(items[:_LISTED])
    return text if len(items) <= _LISTED else f"{text}, ... ({len(items) - _LISTED} more)"


# -- numpy -----------------------------------------------------------------------------------
_NPY_MAGIC = b"\x93NUMPY"
_ZIP_METHODS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
_READ_STEP = 1 << 20  # bytes read from a .npz member at a time
# what zipfile raises for an archive it cannot read (beside OSError for a bad seek)
_ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    EOFError,
    struct.error,
    NotImplementedError,
    ValueError,
)


class _NpyHeader(NamedTuple):
    shape: tuple[int, ...]
    fortran_order: bool
    dtype: np.dtype
    nbytes: int  # what the shape and dtype claim the data takes


def _npy_header(stream, cannot: str) -> _NpyHeader:
    """Read and check a .npy header; ``cannot`` starts the messages ("x.npy: cannot read ...")."""
    try:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, fortran_order, dtype = np.lib.format.read_array_header_1_0(stream)
        elif version == (2, 0):
            shape, fortran_order, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            raise ValueError(
                f"format version {version[0]}.{version[1]} is not supported; load reads 1.0 "
                "and 2.0 (what np.save writes for numeric arrays)"
            )
    # numpy's header parsing (ast and tokenize) raises more than ValueError for some texts
    except (
        ValueError,
        TypeError,
        EOFError,
        SyntaxError,
        tokenize.TokenError,
        RecursionError,
    ) as exc:
        raise ValueError(f"{cannot} ({exc})") from None
    if dtype.hasobject:
        raise ValueError(
            f"{cannot} (it holds Python objects, dtype {dtype}; load reads numeric arrays and "
            "never unpickles)"
        )
    if any(n < 0 for n in shape):
        raise ValueError(f"{cannot} (its header gives a negative size: shape {shape})")
    if dtype.itemsize == 0:
        raise ValueError(f"{cannot} (its dtype {dtype} has elements of 0 bytes)")
    return _NpyHeader(shape, fortran_order, dtype, math.prod(shape) * dtype.itemsize)


def _npy_data(stream, header: _NpyHeader, label: str, available: int, where: str) -> np.ndarray:
    """The array a checked header describes, read from ``stream`` at the end of the header.

    ``available`` is how many bytes ``where`` ("file" or "member") holds after the header; the
    header may not claim more. A real file is read with ``np.fromfile``; a zip member as a
    bounded stream into a buffer that grows with what is actually read.
    """
    shape, fortran_order, dtype, nbytes = header
    if nbytes > available:
        raise ValueError(
            f"{label}: the header claims an array of shape {shape} and dtype {dtype} "
            f"({nbytes} bytes), but the {where} holds {available} bytes of data"
        )
    count = math.prod(shape)
    if where == "file":
        values = np.fromfile(stream, dtype=dtype, count=count) if count else np.empty(0, dtype)
        got = values.size * dtype.itemsize
    else:
        buffer = bytearray()
        while len(buffer) < nbytes and (
            piece := stream.read(min(nbytes - len(buffer), _READ_STEP))
        ):
            buffer += piece
        got = len(buffer)
        values = np.frombuffer(buffer, dtype=dtype, count=count) if got == nbytes else None
    if got < nbytes:  # the file shrank, or the member's stream ended early
        raise ValueError(f"{label}: the array data is truncated: {got} of {nbytes} bytes")
    if fortran_order:
        return values.reshape(shape[::-1]).transpose()
    return values.reshape(shape)


def _check_vectors(name: str, what: str, shape: tuple[int, ...]) -> None:
    if len(shape) != 4 or shape[-1] != 3:
        raise ValueError(
            f"{name}: {what} must have shape (nz, ny, nx, 3) with components (vx, vy, vz); "
            f"got shape {shape}"
        )


def _read_npy(file: Path, name: str, array: str | None):
    if array is not None:
        raise ValueError(f"{name}: a .npy file holds one array; array= must be None, got {array!r}")
    with _open(file, name) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            header = _npy_header(f, f"{name}: cannot read it as a .npy file")
            _check_vectors(name, "the array", header.shape)
            data = _npy_data(f, header, name, size - f.tell(), "file")
        except OSError as exc:
            raise _os_error(exc, name) from None
    return _native(data), 1.0, 0.0


class _Npz:
    """The .npy members of an open zip archive, read with bounds (not ``np.load``'s NpzFile,
    which allocates what a member's header claims before reading it)."""

    def __init__(self, archive: zipfile.ZipFile, name: str) -> None:
        self.archive = archive
        self.name = name
        self.members = {info.filename.removesuffix(".npy"): info for info in archive.infolist()}

    @contextlib.contextmanager
    def _open(self, key: str):
        """The member's stream and the number of bytes it holds (its declared size)."""
        name, info = self.name, self.members[key]
        if info.flag_bits & 0x1:
            raise ValueError(f"{name}: key {key!r} is encrypted; load reads unencrypted members")
        if info.compress_type not in _ZIP_METHODS:
            raise ValueError(
                f"{name}: key {key!r} is compressed with zip method {info.compress_type}; load "
                "reads members stored or deflated (what np.savez and np.savez_compressed write)"
            )
        size = info.file_size
        if info.compress_type == zipfile.ZIP_STORED:
            size = min(size, info.compress_size)
        try:
            with self.archive.open(info) as stream:
                yield stream, size
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as exc:
            raise ValueError(f"{name}: cannot read key {key!r} ({exc})") from None
        except OSError as exc:
            raise _zip_os_error(exc, name) from None

    def header(self, key: str) -> _NpyHeader:
        with self._open(key) as (stream, _):
            return _npy_header(stream, f"{self.name}: cannot read key {key!r}")

    def read(self, key: str, check: Callable[[_NpyHeader], None] | None = None) -> np.ndarray:
        """Member ``key`` as an array; ``check(header)`` may refuse it before its data is read."""
        with self._open(key) as (stream, size):
            header = _npy_header(stream, f"{self.name}: cannot read key {key!r}")
            if check is not None:
                check(header)
            label = f"{self.name}: key {key!r}"
            data = _npy_data(stream, header, label, size - stream.tell(), "member")
        return _native(data)


def _zip_os_error(exc: OSError, name: str) -> Exception:
    """A bad seek (a negative offset read from the archive) is the file's fault, not the OS's."""
    if exc.errno in (None, errno.EINVAL):
        return ValueError(f"{name}: not a valid .npz file ({exc})")
    return _os_error(exc, name)


def _read_npz(file: Path, name: str, array: str | None):
    with _open(file, name) as f:
        try:
            magic = f.read(len(_NPY_MAGIC))
        except OSError as exc:
            raise _os_error(exc, name) from None
        if magic == _NPY_MAGIC:
            raise ValueError(f"{name}: not a .npz archive (it is a single .npy array)")
        try:
            f.seek(0)
            archive = zipfile.ZipFile(f)
        except _ZIP_ERRORS as exc:
            raise ValueError(
                f"{name}: not a .npz file (a zip archive of .npy arrays; {exc})"
            ) from None
        except OSError as exc:
            raise _zip_os_error(exc, name) from None
        with archive:
            return _read_npz_members(_Npz(archive, name), name, array)


def _read_npz_members(npz: _Npz, name: str, array: str | None):
    keys = list(npz.members)

    def vectors(key: str) -> np.ndarray:
        return npz.read(key, lambda h: _check_vectors(name, f"key {key!r}", h.shape))

    found = (
        f"the file has keys [{_listing([_show(k) for k in keys])}]"
        if keys
        else "the file has no arrays"
    )
    if array is not None:
        if array not in keys:
            raise ValueError(f"{name}: no key {array!r}; {found}")
        data = vectors(array)
    elif any(k in keys for k in NPZ_DATA_KEYS):
        data = vectors(next(k for k in NPZ_DATA_KEYS if k in keys))
    elif all(k in keys for k in NPZ_COMPONENT_KEYS):
        shapes = [npz.header(k).shape for k in NPZ_COMPONENT_KEYS]  # all checked first
        if any(len(s) != 3 for s in shapes) or len(set(shapes)) != 1:
            raise ValueError(
                f"{name}: vx, vy, vz must be arrays of one shape (nz, ny, nx); got shapes {shapes}"
            )
        data = np.stack([npz.read(k) for k in NPZ_COMPONENT_KEYS], axis=-1)
    else:
        raise ValueError(
            f"{name}: no vector data: a .npz needs key 'velocity' or 'data' (an (nz, ny, "
            f"nx, 3) array) or keys 'vx', 'vy', 'vz' (or pass array=); {found}"
        )
    spacing = npz.read("spacing") if "spacing" in keys else 1.0
    origin = npz.read("origin") if "origin" in keys else 0.0
    return data, spacing, origin


# -- VTK XML ImageData (.vti) ----------------------------------------------------------------
_XML_TYPES = {
    "Int8": "i1",
    "UInt8": "u1",
    "Int16": "i2",
    "UInt16": "u2",
    "Int32": "i4",
    "UInt32": "u4",
    "Int64": "i8",
    "UInt64": "u8",
    "Float32": "f4",
    "Float64": "f8",
}
_BYTE_ORDERS = {"LittleEndian": "<", "BigEndian": ">"}
_HEADER_TYPES = {"UInt32": "u4", "UInt64": "u8"}
_COMPRESSORS = ("vtkZLibDataCompressor", "vtkLZMADataCompressor")
_LZMA_MEMLIMIT = 1 << 28  # an LZMA stream may ask for a dictionary of at most 256 MiB
_INT64 = 2**63
_MAX_XML_ELEMENTS = 100_000  # VTK writes a few per array: this bounds the tree's memory


class _XmlContext(NamedTuple):
    name: str
    order: str  # "<" or ">"
    header: np.dtype  # UInt32 or UInt64 in the file's byte order
    compressor: str | None  # one of _COMPRESSORS
    appended: memoryview | str | None  # raw bytes or base64 text after the "_" marker
    appended_ends: dict[int, int]  # appended offset -> end of that array's base64 text


def _b64decode(text: str) -> bytes:
    """Decode base64 that may be several encodings one after another (VTK writes a compressed
    array's header and its data as two), by splitting after each padded 4-character group."""
    text = re.sub(r"\s+", "", text)
    if len(text) % 4:
        raise ValueError(f"base64 text of length {len(text)} is not a multiple of 4")
    ends = sorted({(m.start() // 4 + 1) * 4 for m in re.finditer("=", text)})
    out, start = [], 0
    for end in [*ends, len(text)]:
        if end > start:
            out.append(base64.b64decode(text[start:end], validate=True))
            start = end
    return b"".join(out)


class _AppendedData(Exception):
    """Raised by the XML parser's start handler at <AppendedData>: what follows is not XML."""


# The rest of a start tag after its name, up to and including ">" (quoted values may hold ">").
_TAG_REST = re.compile(rb"""[^>"']*(?:(?:"[^"]*"|'[^']*')[^>"']*)*>""")
_MARKER = re.compile(rb"\s*_")


def _parse_xml(raw: bytes, name: str) -> tuple[ET.Element, int | None]:
    """The element tree of a .vti, and where its appended data starts (None without any).

    The parser (expat) stops at the ``<AppendedData>`` start tag, a child of the root: raw
    appended data is not XML. It refuses a DOCTYPE, so that no entity can be declared (and
    expanded), and more than ``_MAX_XML_ELEMENTS`` elements (each costs some hundred bytes).
    The file is fed in pieces that double in size: what is fed past the appended data's start
    is at most about the size of the XML before it, and the expat of Python 3.11, which rescans
    a token that spans pieces, still takes linear time.
    """
    parser = expat.ParserCreate()
    parser.buffer_text = True
    parser.buffer_size = 1 << 16
    builder = ET.TreeBuilder()
    open_tags: list[str] = []
    appended: list[int] = []

    elements = 0

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal elements
        elements += 1
        if elements > _MAX_XML_ELEMENTS:
            raise ValueError(
                f"{name}: more than {_MAX_XML_ELEMENTS} XML elements; load refuses such files "
                "(a VTK ImageData file has a few per data array)"
            )
        builder.start(tag, attrs)
        open_tags.append(tag)
        if tag == "AppendedData" and len(open_tags) == 2:
            appended.append(parser.CurrentByteIndex)
            raise _AppendedData

    def end(tag: str) -> None:
        builder.end(tag)
        open_tags.pop()

    def doctype(*_) -> None:
        raise ValueError(
            f"{name}: the file has a DOCTYPE declaration; load refuses them (VTK writes none, "
            "and one can declare entities that expand without bound)"
        )

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = builder.data
    parser.StartDoctypeDeclHandler = doctype
    view, pos, step = memoryview(raw), 0, 1 << 16
    try:
        while pos < len(raw):
            parser.Parse(view[pos : pos + step], False)
            pos += step
            step *= 2
        parser.Parse(b"", True)
    except _AppendedData:
        for tag in reversed(open_tags):
            builder.end(tag)
        tag_start = appended[0]
        rest = _TAG_REST.match(raw, tag_start + len(b"<AppendedData"))
        if rest is None:  # expat has parsed the tag: only a non-ASCII encoding (UTF-16) gets here
            raise ValueError(f"{name}: the AppendedData element is cut off") from None
        if raw[rest.end() - 2 : rest.end()] == b"/>":
            return builder.close(), len(raw)
        marker = _MARKER.match(raw, rest.end())
        if marker is None:
            raise ValueError(f"{name}: AppendedData must start with '_'") from None
        return builder.close(), marker.end()
    except expat.ExpatError as exc:
        raise ValueError(f"{name}: not a valid VTK XML file ({exc})") from None
    return builder.close(), None


def _read_vti(file: Path, name: str, array: str | None):
    raw = _read_all(file, name)
    root, payload_start = _parse_xml(raw, name)
    if root.tag != "VTKFile":
        raise ValueError(
            f"{name}: not a VTK XML file (root element <{_cut(root.tag)}>, not <VTKFile>)"
        )
    kind = root.get("type")
    if kind != "ImageData":
        raise ValueError(
            f"{name}: VTK XML type {_show(kind)} is not supported; load reads 'ImageData' "
            "(uniform grids) only"
        )
    order = _attr_choice(name, root, "byte_order", _BYTE_ORDERS, "LittleEndian")
    header = np.dtype(_attr_choice(name, root, "header_type", _HEADER_TYPES, "UInt32"))
    compressor = root.get("compressor") or None
    if compressor is not None and compressor not in _COMPRESSORS:
        raise ValueError(
            f"{name}: compressor {_show(compressor)} is not supported; load reads "
            f"{' and '.join(map(repr, _COMPRESSORS))} (or uncompressed) files"
        )

    appended: memoryview | str | None = None
    ends: dict[int, int] = {}
    block = root.find("AppendedData")
    if block is not None:
        payload = memoryview(raw)[payload_start if payload_start is not None else len(raw) :]
        encoding = block.get("encoding", "raw")
        if encoding == "raw":
            appended = payload
        elif encoding == "base64":
            text = str(payload, "ascii", "replace")
            stop = text.rfind("</AppendedData>")
            appended = re.sub(r"\s+", "", text[:stop] if stop >= 0 else text)
            offsets = sorted(
                {_offset(name, e) for e in root.iter("DataArray") if e.get("format") == "appended"}
            )
            ends = dict(zip(offsets, [*offsets[1:], len(appended)], strict=True))
        else:
            raise ValueError(
                f"{name}: AppendedData encoding {_show(encoding)} is not supported; "
                "use 'raw' or 'base64'"
            )
    ctx = _XmlContext(name, order, header.newbyteorder(order), compressor, appended, ends)

    image = root.find("ImageData")
    if image is None:
        raise ValueError(f"{name}: VTKFile of type 'ImageData' has no <ImageData> element")
    pieces = image.findall("Piece")
    if len(pieces) != 1:
        raise ValueError(
            f"{name}: has {len(pieces)} Piece elements; load reads single-piece files only"
        )
    piece = pieces[0]
    extent_text = piece.get("Extent") or image.get("WholeExtent")
    extent = _integers(name, "Extent", extent_text, 6)
    if not all(-_INT64 <= v < _INT64 for v in extent):
        raise ValueError(
            f"{name}: Extent values must be integers from -2**63 to 2**63-1; got "
            f"{_show(extent_text)}"
        )
    lo, hi = extent[0::2], extent[1::2]
    nx, ny, nz = (b - a + 1 for a, b in zip(lo, hi, strict=True))
    if min(nx, ny, nz) < 1:
        raise ValueError(f"{name}: Extent {_show(extent_text)} is empty (needs x0 <= x1 etc.)")
    spacing = _numbers(name, "Spacing", image.get("Spacing", "1 1 1"), 3)
    origin = _numbers(name, "Origin", image.get("Origin", "0 0 0"), 3)
    origin = origin + np.array(lo, dtype=np.float64) * spacing
    direction = image.get("Direction")
    if direction is not None:
        matrix = _numbers(name, "Direction", direction, 9)
        if not np.allclose(matrix, np.eye(3).ravel(), rtol=0.0, atol=1e-12):
            raise ValueError(
                f"{name}: Direction {_show(direction)} is not the identity; load reads "
                "axis-aligned grids only"
            )

    element = _choose_xml_array(name, piece, array)
    values = _read_data_array(ctx, element, nx * ny * nz * 3)
    data = values.reshape(nz, ny, nx, 3)
    return _positive_spacing(data, spacing, origin)


def _attr_choice(name: str, element, attr: str, choices: dict[str, str], default: str) -> str:
    value = element.get(attr, default)
    if value not in choices:
        allowed = " or ".join(repr(c) for c in choices)
        raise ValueError(f"{name}: {attr} must be {allowed}; got {_show(value)}")
    return choices[value]


def _array_label(element) -> str:
    return f"DataArray {_show(element.get('Name'))}"


def _offset(name: str, element) -> int:
    text = element.get("offset")
    try:
        value = int(text)
    except (TypeError, ValueError):
        value = -1
    if value < 0:
        raise ValueError(
            f"{name}: appended {_array_label(element)} needs an offset >= 0; got {_show(text)}"
        )
    return value


def _components(name: str, element) -> int:
    text = element.get("NumberOfComponents", "1")
    try:
        return int(text)
    except ValueError:
        raise ValueError(
            f"{name}: {_array_label(element)} has NumberOfComponents {_show(text)}; "
            "it must be an integer"
        ) from None


def _describe(name: str, elements) -> str:
    if not elements:
        return "none"
    return _listing(
        [f"{_show(e.get('Name'))} ({_plural(_components(name, e), 'component')})" for e in elements]
    )


def _choose_xml_array(name: str, piece, array: str | None):
    point = piece.find("PointData")
    cell = piece.find("CellData")
    points = point.findall("DataArray") if point is not None else []
    cells = cell.findall("DataArray") if cell is not None else []
    need_points = (
        "load needs the vectors as point data (values at the grid nodes); VTK's "
        "CellDataToPointData filter converts cell data"
    )
    if array is not None:
        chosen = next((e for e in points if e.get("Name") == array), None)
        if chosen is None:
            if any(e.get("Name") == array for e in cells):
                raise ValueError(f"{name}: DataArray {array!r} is cell data; {need_points}")
            raise ValueError(
                f"{name}: no point-data DataArray named {array!r}; point arrays: "
                f"{_describe(name, points)}"
            )
    elif point is not None and point.get("Vectors"):
        vectors = point.get("Vectors")
        chosen = next((e for e in points if e.get("Name") == vectors), None)
        if chosen is None:
            raise ValueError(
                f"{name}: PointData names Vectors={vectors!r} but has no DataArray of that "
                f"name; point arrays: {_describe(name, points)}"
            )
    else:
        candidates = [e for e in points if _components(name, e) == 3]
        if len(candidates) > 1:
            raise ValueError(
                f"{name}: {len(candidates)} 3-component point arrays "
                f"({_listing([_show(e.get('Name')) for e in candidates])}) and no PointData "
                "Vectors attribute; choose one with array="
            )
        if not candidates:
            cell_vectors = [e for e in cells if _components(name, e) == 3]
            if cell_vectors:
                raise ValueError(
                    f"{name}: the only vectors are cell data "
                    f"({_listing([_show(e.get('Name')) for e in cell_vectors])}); {need_points}"
                )
            raise ValueError(
                f"{name}: no 3-component point-data array to read as vectors; point arrays: "
                f"{_describe(name, points)}"
            )
        chosen = candidates[0]
    n = _components(name, chosen)
    if n != 3:
        raise ValueError(
            f"{name}: DataArray {chosen.get('Name')!r} has {_plural(n, 'component')}; "
            "a vector field needs 3"
        )
    return chosen


def _read_data_array(ctx: _XmlContext, element, expected: int) -> np.ndarray:
    """The values of a DataArray element as a flat native-order array of ``expected`` values."""
    name, label = ctx.name, _array_label(element)
    type_name = element.get("type")
    if type_name not in _XML_TYPES:
        raise ValueError(
            f"{name}: {label} has type {_show(type_name)}; load reads {', '.join(_XML_TYPES)}"
        )
    dtype = np.dtype(_XML_TYPES[type_name]).newbyteorder(ctx.order)
    fmt = element.get("format", "ascii")
    if fmt == "ascii":
        text = element.text or ""
        tokens = text.split(maxsplit=min(expected, len(text)))
        if len(tokens) != expected:  # more: count the rest, without a list of it
            got = len(tokens) if len(tokens) < expected else expected + _count_words(tokens[-1])
            raise ValueError(f"{name}: {label}: expected {expected} values, got {got}")
        return _parse_tokens(name, label, tokens, dtype.newbyteorder("="))
    if fmt == "binary":
        try:
            buf: bytes | memoryview = _b64decode(element.text or "")
        except (ValueError, binascii.Error) as exc:
            raise ValueError(f"{name}: {label}: invalid base64 data ({exc})") from None
    elif fmt == "appended":
        if ctx.appended is None:
            raise ValueError(f"{name}: {label} is appended but the file has no AppendedData")
        start = _offset(name, element)
        if start > len(ctx.appended):
            unit = "characters" if isinstance(ctx.appended, str) else "bytes"
            raise ValueError(
                f"{name}: {label}: offset {start} is beyond the end of the appended data "
                f"({len(ctx.appended)} {unit})"
            )
        if isinstance(ctx.appended, str):
            text = ctx.appended[start : ctx.appended_ends.get(start, len(ctx.appended))]
            try:
                buf = _b64decode(text)
            except (ValueError, binascii.Error) as exc:
                raise ValueError(f"{name}: {label}: invalid base64 data ({exc})") from None
        else:
            buf = ctx.appended[start:]
    else:
        raise ValueError(
            f"{name}: {label} has format {_show(fmt)}; load reads 'ascii', 'binary' and 'appended'"
        )
    data = _unpack(ctx, label, memoryview(buf), expected, dtype.itemsize)
    got = len(data) // dtype.itemsize
    if got != expected or len(data) % dtype.itemsize:
        raise ValueError(f"{name}: {label}: expected {expected} values, got {got}")
    return _native(np.frombuffer(data, dtype))


def _header_words(ctx: _XmlContext, label: str, buf: memoryview, count: int, start: int = 0):
    """``count`` binary header words at ``start``, checked to be there before they are read."""
    size = ctx.header.itemsize
    if len(buf) - start < count * size:
        raise ValueError(f"{ctx.name}: {label}: the binary data header is truncated")
    return [int(v) for v in np.frombuffer(buf[start : start + count * size], ctx.header)]


def _unpack(ctx: _XmlContext, label: str, buf: memoryview, expected: int, itemsize: int):
    """Header plus (possibly compressed) data of one binary array -> the data bytes.

    A compressed array's header must describe the ``expected * itemsize`` bytes the grid needs
    before anything is inflated, and each block is inflated no further than its size.
    """
    name, size = ctx.name, ctx.header.itemsize
    if ctx.compressor is None:
        (nbytes,) = _header_words(ctx, label, buf, 1)
        if len(buf) - size < nbytes:
            raise ValueError(
                f"{name}: {label} is truncated: expected {nbytes // itemsize} values "
                f"({nbytes} bytes, says its header), got {(len(buf) - size) // itemsize}"
            )
        return buf[size : size + nbytes]
    nblocks, block_size, last_size = _header_words(ctx, label, buf, 3)
    last = last_size or block_size
    if nblocks and last > block_size:
        raise ValueError(
            f"{name}: {label}: its compression header says the last block holds {last} bytes, "
            f"more than the block size {block_size}"
        )
    total = (nblocks - 1) * block_size + last if nblocks else 0
    if total != expected * itemsize:
        raise ValueError(
            f"{name}: {label}: expected {expected} values ({expected * itemsize} bytes); its "
            f"compression header describes {total} bytes ({_plural(nblocks, 'block')} of "
            f"{block_size} bytes, the last of {last})"
        )
    sizes = _header_words(ctx, label, buf, nblocks, 3 * size)
    start = (3 + nblocks) * size
    compressed = sum(sizes)
    if len(buf) - start < compressed:
        raise ValueError(
            f"{name}: {label} is truncated: its header gives {compressed} compressed bytes, "
            f"the file holds {len(buf) - start}"
        )
    out = bytearray()
    for i, n in enumerate(sizes):
        want = last if i == nblocks - 1 else block_size
        block = _inflate(ctx, label, i, buf[start : start + n], want)
        if nblocks == 1:
            return block
        out += block
        start += n
    return out


def _inflate(ctx: _XmlContext, label: str, index: int, data: memoryview, want: int) -> bytes:
    """Compressed block ``index``, which must inflate to exactly ``want`` bytes: it is inflated
    to at most one byte more, which shows that it holds more."""
    name = ctx.name
    limit = min(want + 1, sys.maxsize)
    try:
        if ctx.compressor == "vtkZLibDataCompressor":
            stream: Any = zlib.decompressobj()
        else:
            stream = lzma.LZMADecompressor(memlimit=_LZMA_MEMLIMIT)
        block = stream.decompress(data, limit)
    except (zlib.error, lzma.LZMAError) as exc:
        raise ValueError(f"{name}: {label}: corrupt compressed block {index} ({exc})") from None
    if len(block) > want:
        raise ValueError(
            f"{name}: {label}: compressed block {index} holds more than {want} bytes, the size "
            "its header gives (load inflates no further)"
        )
    if not stream.eof:  # all its bytes are used and the stream has not ended
        raise ValueError(
            f"{name}: {label}: corrupt compressed block {index} (the compressed stream is cut "
            "short)"
        )
    if len(block) != want:
        raise ValueError(
            f"{name}: {label}: compressed block {index} holds {len(block)} bytes; its "
            f"header says {want}"
        )
    return block


def _parse_tokens(name: str, label: str, tokens: list, dtype: np.dtype) -> np.ndarray:
    try:
        return np.array(tokens, dtype=dtype)
    except (ValueError, OverflowError):
        for i, token in enumerate(tokens):
            try:
                np.array([token], dtype=dtype)
            except (ValueError, OverflowError):
                text = token.decode(errors="replace") if isinstance(token, bytes) else token
                raise ValueError(
                    f"{name}: {label}: value {i} is {_show(text)}, not a number of type {dtype}"
                ) from None
        raise  # pragma: no cover - some token failed above


# -- legacy VTK (.vtk) -----------------------------------------------------------------------
_LEGACY_TYPES = {
    "unsigned_char": "u1",
    "char": "i1",
    "signed_char": "i1",
    "unsigned_short": "u2",
    "short": "i2",
    "unsigned_int": "u4",
    "int": "i4",
    "unsigned_long": "u8",
    "long": "i8",
    "vtktypeuint64": "u8",
    "vtktypeint64": "i8",
    "vtkidtype": "i4",  # VTK writes vtkIdType arrays as 32-bit int
    "float": "f4",
    "double": "f8",
}


class _Array(NamedTuple):
    kind: str  # VECTORS, NORMALS, SCALARS, FIELD, ...
    name: str
    components: int
    tuples: int
    values: Callable[[], np.ndarray]  # flat native-order values, parsed on demand


class _Legacy:
    """A cursor over a legacy VTK file: keyword lines and the data blocks after them.

    Every step moves forward from the current position and looks only at what it consumes, so
    reading the whole file takes time linear in its size.
    """

    def __init__(self, raw: bytes, name: str) -> None:
        self.raw = raw
        self.name = name
        self.pos = 0
        self.binary = False
        self.line_no = 0  # lines read: the number of newlines before self.pos

    def raw_line(self) -> str | None:
        if self.pos >= len(self.raw):
            return None
        end = self.raw.find(b"\n", self.pos)
        end = len(self.raw) if end < 0 else end
        line = self.raw[self.pos : end].decode("latin-1").rstrip("\r")
        self.pos = end + 1
        self.line_no += 1
        return line

    def line(self) -> list[str] | None:
        """The next non-blank line split into words (at most 6: the last holds the rest of the
        line), or None at the end of the file."""
        while (line := self.raw_line()) is not None:
            if line.strip():
                return line.split(maxsplit=5)
        return None

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.name}: line {self.line_no}: {message}")

    def values(
        self, label: str, count: int, type_name: str, keep: bool = False
    ) -> Callable[[], np.ndarray]:
        """Consume ``count`` values of a legacy type; return a function that parses them."""
        code = _LEGACY_TYPES.get(type_name.lower())
        if code is None:
            raise self.error(
                f"{label} has data type {_show(type_name)}; load reads {', '.join(_LEGACY_TYPES)}"
            )
        return self.values_of(label, count, np.dtype(code), keep)

    def values_of(
        self, label: str, count: int, dtype: np.dtype, keep: bool = False
    ) -> Callable[[], np.ndarray]:
        """Consume ``count`` values; return a function that parses them.

        ASCII values are split into words now only if ``keep`` (an array that may be the one
        returned); the others are split again if ever parsed, so that the words of arrays that
        are skipped are not held in memory.
        """
        name, raw, start = self.name, self.raw, self.pos
        if self.binary:
            end = start + count * dtype.itemsize
            if end > len(raw):
                raise self.error(
                    f"{label}: expected {count} values, got {(len(raw) - start) // dtype.itemsize} "
                    "(the file is truncated)"
                )
            self.pos = end
            self.line_no += raw.count(b"\n", start, end)
            chunk = memoryview(raw)[start:end]
            return lambda: _native(np.frombuffer(chunk, dtype.newbyteorder(">")))
        tokens: list[bytes] | None = [] if keep else None
        end, got = _skip_words(raw, start, count, tokens)
        # a keyword (a word that is not nan/inf) inside the values means they are cut short
        word = _WORD.search(raw, start, end)
        if word:
            got = _count_words(raw[start : word.start()])
        if got < count:
            raise self.error(f"{label}: expected {count} values, got {got}")
        self.pos = end
        self.line_no += raw.count(b"\n", start, end)
        if tokens is not None:
            return lambda: _parse_tokens(name, label, tokens, dtype)
        return lambda: _parse_tokens(name, label, raw[start:end].split(), dtype)


_WORD = re.compile(rb"(?<!\S)(?!(?i:nan|inf|infinity)(?:\s|$))[A-Za-z_]")


def _line_text(words: list[str]) -> str:
    return _show(" ".join(words))


def _legacy_int(legacy: _Legacy, words: list[str], index: int, what: str) -> int:
    try:
        value = int(words[index])
    except (IndexError, ValueError):
        raise legacy.error(f"{what} must be an integer; line reads {_line_text(words)}") from None
    if value < 0:
        raise legacy.error(f"{what} must be >= 0; got {value}")
    return value


def _words(legacy: _Legacy, words: list[str], count: int) -> list[str]:
    if len(words) < count:
        raise legacy.error(
            f"{words[0]} needs {count - 1} arguments; line reads {_line_text(words)}"
        )
    return words


def _read_vtk(file: Path, name: str, array: str | None):
    legacy = _Legacy(_read_all(file, name), name)
    first = legacy.raw_line() or ""
    if not first.lower().startswith("# vtk datafile"):
        raise ValueError(
            f"{name}: not a legacy VTK file (the first line must be '# vtk DataFile Version "
            f"x.x'; got {_show(first[:60])})"
        )
    legacy.raw_line()  # title
    mode = (legacy.raw_line() or "").strip().upper()
    if mode not in ("ASCII", "BINARY"):
        raise legacy.error(f"the third line must be ASCII or BINARY; got {_show(mode)}")
    legacy.binary = mode == "BINARY"
    words = legacy.line()
    if not words or words[0].upper() != "DATASET":
        raise legacy.error("expected 'DATASET STRUCTURED_POINTS'")
    dataset = words[1] if len(words) > 1 else ""
    if dataset.upper() != "STRUCTURED_POINTS":
        raise ValueError(
            f"{name}: DATASET {_cut(dataset)} is not supported; load reads DATASET "
            "STRUCTURED_POINTS (uniform grids) only"
        )

    dims = None
    spacing = np.ones(3)
    origin = np.zeros(3)
    section = None  # "point" or "cell"
    counts = {"point": 0, "cell": 0}
    arrays: dict[str, list[_Array]] = {"point": [], "cell": []}

    def add(kind: str, aname: str, components: int, tuples: int, values) -> None:
        if section is not None:
            arrays[section].append(_Array(kind, aname, components, tuples, values))

    kept: set[str] = set()

    def keep(kind: str, aname: str, components: int, tuples: int) -> bool:
        """Whether to keep the words of an ASCII array: only of the first array of each kind
        that _choose_legacy_array may return (the others are split again if ever parsed)."""
        if section != "point" or tuples != counts["point"] or kind == "COLOR_SCALARS":
            return False
        if array is not None:
            slot = "named" if aname == array else None
        else:
            slot = "vectors" if kind == "VECTORS" else "other" if components == 3 else None
        if slot is None or slot in kept:
            return False
        kept.add(slot)
        return True

    while (words := legacy.line()) is not None:
        key = words[0].upper()
        n = counts[section] if section else 0
        if key == "DIMENSIONS":
            dims = _integers(name, "DIMENSIONS", " ".join(_words(legacy, words, 4)[1:4]), 3)
            if min(dims) < 1:
                raise legacy.error(f"DIMENSIONS must be >= 1; got {dims}")
        elif key in ("SPACING", "ASPECT_RATIO"):
            spacing = _numbers(name, key, " ".join(_words(legacy, words, 4)[1:4]), 3)
        elif key == "ORIGIN":
            origin = _numbers(name, key, " ".join(_words(legacy, words, 4)[1:4]), 3)
        elif key in ("POINT_DATA", "CELL_DATA"):
            section = "point" if key == "POINT_DATA" else "cell"
            counts[section] = _legacy_int(legacy, _words(legacy, words, 2), 1, key)
            if dims is None:
                raise legacy.error(f"{key} comes before DIMENSIONS")
            if section == "point" and counts[section] != math.prod(dims):
                raise legacy.error(
                    f"POINT_DATA {counts[section]} does not match DIMENSIONS {dims} "
                    f"({math.prod(dims)} points)"
                )
        elif key in ("VECTORS", "NORMALS"):
            _words(legacy, words, 3)
            values = legacy.values(f"{key} {words[1]}", 3 * n, words[2], keep(key, words[1], 3, n))
            add(key, words[1], 3, n, values)
        elif key == "SCALARS":
            _words(legacy, words, 3)
            comps = _legacy_int(legacy, words, 3, "SCALARS components") if len(words) > 3 else 1
            table = legacy.line()
            if not table or table[0].upper() != "LOOKUP_TABLE":
                raise legacy.error(f"SCALARS {words[1]} must be followed by LOOKUP_TABLE")
            label = f"SCALARS {words[1]}"
            values = legacy.values(label, comps * n, words[2], keep(key, words[1], comps, n))
            add(key, words[1], comps, n, values)
        elif key == "COLOR_SCALARS":
            comps = _legacy_int(legacy, _words(legacy, words, 3), 2, "COLOR_SCALARS components")
            dtype = np.dtype("u1" if legacy.binary else "f4")
            add(key, words[1], comps, n, legacy.values_of(f"{key} {words[1]}", comps * n, dtype))
        elif key == "LOOKUP_TABLE":
            size = _legacy_int(legacy, _words(legacy, words, 3), 2, "LOOKUP_TABLE size")
            dtype = np.dtype("u1" if legacy.binary else "f4")
            legacy.values_of(f"LOOKUP_TABLE {words[1]}", 4 * size, dtype)
        elif key == "TEXTURE_COORDINATES":
            dim = _legacy_int(legacy, _words(legacy, words, 4), 2, "TEXTURE_COORDINATES dim")
            label = f"{key} {words[1]}"
            values = legacy.values(label, dim * n, words[3], keep(key, words[1], dim, n))
            add(key, words[1], dim, n, values)
        elif key in ("TENSORS", "TENSORS6"):
            comps = 9 if key == "TENSORS" else 6
            _words(legacy, words, 3)
            label = f"{key} {words[1]}"
            values = legacy.values(label, comps * n, words[2], keep(key, words[1], comps, n))
            add(key, words[1], comps, n, values)
        elif key == "FIELD":
            for _ in range(_legacy_int(legacy, _words(legacy, words, 3), 2, "FIELD arrays")):
                entry = legacy.line()
                if entry is None:
                    raise legacy.error(f"FIELD {words[1]} is truncated")
                if entry[0].upper() == "NULL_ARRAY":
                    continue
                _words(legacy, entry, 4)
                comps = _legacy_int(legacy, entry, 1, "FIELD array components")
                tuples = _legacy_int(legacy, entry, 2, "FIELD array tuples")
                label = f"FIELD array {entry[0]}"
                wanted = keep("FIELD", entry[0], comps, tuples)
                values = legacy.values(label, comps * tuples, entry[3], wanted)
                add("FIELD", entry[0], comps, tuples, values)
        elif key == "METADATA":
            while (line := legacy.raw_line()) is not None and line.strip():
                pass
        else:
            raise legacy.error(f"unexpected {_show(' '.join(words)[:60])}")

    if dims is None:
        raise ValueError(f"{name}: no DIMENSIONS line")
    chosen = _choose_legacy_array(name, arrays, counts["point"], array)
    nx, ny, nz = dims
    data = chosen.values().reshape(nz, ny, nx, 3)
    return _positive_spacing(data, spacing, origin)


def _choose_legacy_array(name: str, arrays: dict[str, list[_Array]], n: int, array: str | None):
    points = [a for a in arrays["point"] if a.tuples == n and a.kind != "COLOR_SCALARS"]
    cells = arrays["cell"]
    need_points = (
        "load needs the vectors as POINT_DATA (values at the grid nodes); VTK's "
        "CellDataToPointData filter converts cell data"
    )

    def describe(items: list[_Array]) -> str:
        if not items:
            return "none"
        return _listing(
            [f"{a.kind} {_cut(a.name)} ({_plural(a.components, 'component')})" for a in items]
        )

    if array is not None:
        chosen = next((a for a in points if a.name == array), None)
        if chosen is None:
            if any(a.name == array for a in cells):
                raise ValueError(f"{name}: {array!r} is CELL_DATA; {need_points}")
            raise ValueError(
                f"{name}: no POINT_DATA array named {array!r}; point arrays: {describe(points)}"
            )
        if chosen.components != 3:
            raise ValueError(
                f"{name}: {chosen.kind} {chosen.name} has "
                f"{_plural(chosen.components, 'component')}; a vector field needs 3"
            )
        return chosen
    vectors = [a for a in points if a.kind == "VECTORS"]
    candidates = vectors or [a for a in points if a.components == 3]
    if len(candidates) == 1:
        return candidates[0]
    if candidates:
        raise ValueError(
            f"{name}: {len(candidates)} candidate vector arrays ({describe(candidates)}); "
            "choose one with array="
        )
    if any(a.kind == "VECTORS" or a.components == 3 for a in cells):
        raise ValueError(f"{name}: the only vectors are CELL_DATA; {need_points}")
    raise ValueError(
        f"{name}: no VECTORS (or other 3-component array) in POINT_DATA; point arrays: "
        f"{describe(points)}"
    )


_READERS: dict[str, Callable[[Path, str, Any], tuple]] = {
    ".npy": _read_npy,
    ".npz": _read_npz,
    ".vti": _read_vti,
    ".vtk": _read_vtk,
}
