"""Reading numpy files: one array (``.npy``) or a zip archive of them (``.npz``).

Reads ``.npy`` format versions 1.0 and 2.0 (what :func:`numpy.save` writes for numeric arrays),
in either memory order, and ``.npz`` archives whose members are stored or deflate-compressed
(what :func:`numpy.savez` and :func:`numpy.savez_compressed` write); a member is read as a
bounded stream, not with :func:`numpy.load`, which allocates what a header claims before reading.

Refuses object arrays (nothing is unpickled), dtypes of 0-byte elements, negative sizes, a header
that claims more bytes than the file or member holds after it, a ``spacing`` or ``origin``
member whose header gives more than 3 numbers (before reading it), encrypted members and other zip
methods, a ``.npy`` file given the name ``.npz``, and data of a shape other than
(nz, ny, nx, 3) (or three (nz, ny, nx) components ``vx``, ``vy``, ``vz``). Long double data
become float64 if every value converts exactly and are refused otherwise.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import struct
import tokenize
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._common import _listing, _native_in_place, _open, _os_error, _show

# The first of these keys found in a .npz holds the (nz, ny, nx, 3) data.
NPZ_DATA_KEYS: tuple[str, ...] = ("velocity", "data")
NPZ_COMPONENT_KEYS: tuple[str, ...] = ("vx", "vy", "vz")


_NPY_MAGIC = b"\x93NUMPY"
_ZIP_METHODS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
_NUMERIC_KINDS = "biufc"  # bool, integer, float, complex: elements of at most 32 bytes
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


def _at_most_float64(name: str, what: str, values: np.ndarray) -> np.ndarray:
    """``values`` as float64 if they are long doubles (float96/float128), which VectorField would
    round to float32; refused unless every value converts exactly (NaN stays NaN)."""
    if values.dtype.kind != "f" or values.dtype.itemsize <= 8:
        return values
    with np.errstate(over="ignore"):  # a value beyond float64 becomes inf: counted below
        rounded = values.astype(np.float64)
    inexact = int(np.count_nonzero((rounded != values) & ~np.isnan(values)))
    if inexact:
        raise ValueError(
            f"{name}: {what} has dtype {values.dtype} (long double) and {inexact} of its "
            f"{values.size} values {'is' if inexact == 1 else 'are'} not exactly representable "
            "in float64; load keeps at most float64: round it with .astype(np.float64) and save "
            "it to load it"
        )
    return rounded


def _check_vectors(name: str, what: str, shape: tuple[int, ...]) -> None:
    if len(shape) != 4 or shape[-1] != 3:
        raise ValueError(
            f"{name}: {what} must have shape (nz, ny, nx, 3) with components (vx, vy, vz); "
            f"got shape {shape}"
        )


def _read_npy_array(
    file: Path, name: str, check: Callable[[_NpyHeader], None] | None = None
) -> np.ndarray:
    """The array of the ``.npy`` file ``file``, read with bounds, in native byte order.

    Its header is checked (no Python objects, no 0-byte elements, sizes >= 0, no more bytes than
    the file holds after it) and ``check(header)`` may refuse it before anything is allocated for
    the data (what follows the array is ignored, as numpy does): unlike
    :func:`numpy.load`, a small file whose header lies costs no more than its size. Every
    refusal is a ValueError (naming the file as ``name``) and every OS error an OSError naming
    it; :func:`load` and the disk cache of :mod:`lic3d.noise` read ``.npy`` files with this.
    """
    with _open(file, name) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            header = _npy_header(f, f"{name}: cannot read it as a .npy file")
            if check is not None:
                check(header)
            data = _npy_data(f, header, name, size - f.tell(), "file")
        except OSError as exc:
            raise _os_error(exc, name) from None
    return _native_in_place(data)


def _read_npy(file: Path, name: str, array: str | None):
    if array is not None:
        raise ValueError(f"{name}: a .npy file holds one array; array= must be None, got {array!r}")
    data = _read_npy_array(file, name, lambda h: _check_vectors(name, "the array", h.shape))
    return _at_most_float64(name, "the array", data), 1.0, 0.0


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
        return _native_in_place(data)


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
        data = npz.read(key, lambda h: _check_vectors(name, f"key {key!r}", h.shape))
        return _at_most_float64(name, f"key {key!r}", data)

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
        data = np.stack(
            [_at_most_float64(name, f"key {k!r}", npz.read(k)) for k in NPZ_COMPONENT_KEYS],
            axis=-1,
        )
    else:
        raise ValueError(
            f"{name}: no vector data: a .npz needs key 'velocity' or 'data' (an (nz, ny, "
            f"nx, 3) array) or keys 'vx', 'vy', 'vz' (or pass array=); {found}"
        )
    spacing = npz.read("spacing", _geometry_check(name, "spacing")) if "spacing" in keys else 1.0
    origin = npz.read("origin", _geometry_check(name, "origin")) if "origin" in keys else 0.0
    return data, spacing, origin


def _geometry_check(name: str, key: str) -> Callable[[_NpyHeader], None]:
    """A check that refuses a ``spacing`` or ``origin`` member holding more than 3 numbers
    before its data is read (a small deflated member can inflate to gigabytes)."""

    def check(header: _NpyHeader) -> None:
        if math.prod(header.shape) > 3 or header.dtype.kind not in _NUMERIC_KINDS:
            raise ValueError(
                f"{name}: key {key!r} must hold 3 numbers (x, y, z) or one for every axis; its "
                f"header gives shape {header.shape} and dtype {header.dtype}"
            )

    return check
