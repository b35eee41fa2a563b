"""Reading VTK XML ImageData (``.vti``) files.

Reads one ``Piece`` of a uniform, axis-aligned grid, its data arrays in ``ascii``, inline
``binary`` (base64) or ``appended`` (``raw`` or ``base64``) format, uncompressed or compressed
with ``vtkZLibDataCompressor`` or ``vtkLZMADataCompressor``, either ``byte_order``,
``header_type`` UInt32 or UInt64, any integer or float ``type``.

The file is read in two passes, never whole:

1. The XML is parsed with expat up to ``<AppendedData>`` (what follows is raw bytes), fed in
   pieces. The base64 text of an inline binary array is not parsed: the piece in which it
   starts is, then the reader skips to the next ``<`` and records where the text lies.
2. The one array returned is read from where it lies in the file, a piece at a time
   (``_CHUNK`` bytes), straight into the array handed to :class:`~lic3d.VectorField`: raw
   bytes are read into it, base64 text is decoded piece by piece and copied into it, and
   compressed blocks are inflated one by one into it (the blocks of a zlib array of 1 MiB or
   more on a few threads: zlib lets go of the GIL; errors still come in the order of the
   blocks). A big-endian array is byte-swapped in place. Every binary header is checked
   against the grid, and against what the file holds, before the array is allocated; each
   compressed block is inflated no further than its size.

Refuses other VTK XML types and multi-piece files, a non-identity ``Direction``, a ``DOCTYPE``
(no entity is declared or expanded), more than 100000 XML elements, cell data as the vectors,
``vtkLZ4DataCompressor`` and any size in a header, a block or a count of values that disagrees
with the grid or the file.
"""

from __future__ import annotations

import base64
import binascii
import collections
import lzma
import os
import re
import sys
import xml.etree.ElementTree as ET
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import IO, Any, NamedTuple
from xml.parsers import expat

import numpy as np

from ._common import (
    _count_words,
    _cut,
    _integers,
    _listing,
    _numbers,
    _open,
    _os_error,
    _parse_tokens,
    _plural,
    _positive_spacing,
    _show,
    _split_words,
)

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


_CHUNK = 1 << 22  # bytes read, decoded or inflated at a time (the tests make it smaller)
_XML_PIECE = 1 << 16  # the first piece of the file fed to the XML parser (then doubling)
# Deflate inflates at most 1032-fold (a 258-byte match per 2 bits): a zlib array's buffer is
# allocated at the size its header gives only if its compressed bytes could hold that much.
_ZLIB_MAX_RATIO = 1032
_WORKERS = min(4, os.cpu_count() or 1)  # threads that inflate the blocks of a zlib array
_PARALLEL_MIN = 1 << 20  # an array of fewer bytes is inflated on the calling thread alone
# What the old whole-text reader stripped as whitespace (str.isspace among ASCII characters)
_SPACE = b" \t\n\r\x0b\x0c\x1c\x1d\x1e\x1f"
_NATIVE = "<" if sys.byteorder == "little" else ">"


class _XmlContext(NamedTuple):
    name: str
    file: IO[bytes]
    order: str  # "<" or ">"
    header: np.dtype  # UInt32 or UInt64 in the file's byte order
    compressor: str | None  # one of _COMPRESSORS
    binary: dict[Any, tuple[int, int]]  # inline binary DataArray -> where its text lies
    appended: tuple[int, int] | None  # where the appended data lie: after "_", to the end
    encoding: str  # of the appended data: "raw" or "base64"
    ends: dict[int, int]  # appended base64 offset -> end of that array's text (an offset)


if sys.version_info >= (3, 11):

    def _a2b(text) -> bytes:
        return binascii.a2b_base64(text, strict_mode=True)

else:  # pragma: no cover - Python 3.10

    def _a2b(text) -> bytes:
        return base64.b64decode(bytes(text), validate=True)


class _Bytes:
    """The bytes of one binary array's data, read front to back, a piece at a time.

    ``read`` and ``readinto`` give fewer bytes than asked only at the end; ``bound`` is at
    least the number of bytes left (exact for raw bytes), ``available`` the exact number (it
    reads them all: for error messages), ``finish`` checks what is left (base64 text must be
    valid to its end, as it was when it was decoded whole).
    """

    def __init__(self) -> None:
        self.ready = memoryview(b"")  # bytes read (or decoded) and not yet given out
        self.delivered = 0  # bytes given out

    def _fill(self) -> bool:  # pragma: no cover - overridden
        raise NotImplementedError

    def bound(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    def read(self, n: int):
        """Up to ``n`` bytes (a view of the piece read when they lie in one)."""
        if len(self.ready) >= n or (not self.ready and self._fill() and len(self.ready) >= n):
            out, self.ready = self.ready[:n], self.ready[n:]
            self.delivered += n
            return out
        pieces = []
        while n > 0 and (self.ready or self._fill()):
            piece, self.ready = self.ready[:n], self.ready[n:]
            pieces.append(piece)
            n -= len(piece)
            self.delivered += len(piece)
        return b"".join(pieces)

    def readinto(self, view: memoryview) -> int:
        got = 0
        while got < len(view) and (self.ready or self._fill()):
            n = min(len(self.ready), len(view) - got)
            view[got : got + n] = self.ready[:n]
            self.ready = self.ready[n:]
            got += n
        self.delivered += got
        return got

    def available(self) -> int:
        n = len(self.ready)
        self.ready = memoryview(b"")
        while self._fill():
            n += len(self.ready)
            self.ready = memoryview(b"")
        return n

    def finish(self) -> None:
        pass


class _RawBytes(_Bytes):
    """The bytes of ``file[start:stop]`` (raw appended data)."""

    def __init__(self, file: IO[bytes], start: int, stop: int) -> None:
        super().__init__()
        self.file = file
        self.left = max(0, stop - start)
        file.seek(start)

    def _fill(self) -> bool:
        data = self.file.read(min(_CHUNK, self.left)) if self.left else b""
        self.left = self.left - len(data) if data else 0  # 0 once the file ends
        self.ready = memoryview(data)
        return bool(data)

    def bound(self) -> int:
        return len(self.ready) + self.left

    def available(self) -> int:
        return self.bound()  # exact (unless the file has become shorter since it was opened)

    def readinto(self, view: memoryview) -> int:
        got = super().readinto(view[: len(self.ready)])  # what is read already, then the file
        while got < len(view) and self.left:
            n = self.file.readinto(view[got : got + self.left])
            if not n:
                self.left = 0
                break
            got += n
            self.left -= n
            self.delivered += n
        return got


class _Base64Bytes(_Bytes):
    """The bytes that the base64 text ``file[start:stop]`` encodes, decoded a piece at a time.

    Whitespace is skipped. The text may be several encodings one after another (VTK writes a
    compressed array's header and its blocks as two): each padded 4-character group ends one.
    """

    def __init__(self, file: IO[bytes], start: int, stop: int, error: str) -> None:
        super().__init__()
        self.file = file
        self.pos = start
        self.stop = max(start, stop)
        self.error = error  # "name: label: invalid base64 data"
        self.pending = b""  # text of a group not yet complete
        self.length = 0  # characters of text, whitespace not counted
        file.seek(start)

    def bound(self) -> int:
        return len(self.ready) + (len(self.pending) + self.stop - self.pos) * 3 // 4

    def _fill(self) -> bool:
        while self.pos < self.stop:
            text = self.file.read(min(_CHUNK, self.stop - self.pos))
            if not text:  # the file has become shorter
                break
            self.pos += len(text)
            data = self._decode(text)
            if data:
                self.ready = memoryview(data)
                return True
        self.stop = self.pos
        if self.pending:
            raise ValueError(
                f"{self.error} (base64 text of length {self.length} is not a multiple of 4)"
            )
        return False

    def _decode(self, text: bytes) -> bytes:
        text = text.strip(_SPACE)  # VTK writes whitespace around the text only
        try:
            data, rest = _groups(self.pending + text)
            error = "" if len(rest.translate(None, _SPACE)) < len(rest) else None
        except (ValueError, binascii.Error) as exc:
            error = str(exc)
        if error is not None:  # whitespace inside the text (or not base64)
            compact = text.translate(None, _SPACE)
            try:
                if len(compact) == len(text):
                    raise binascii.Error(error)
                data, rest = _groups(self.pending + compact)
            except (ValueError, binascii.Error) as exc:
                raise ValueError(f"{self.error} ({exc})") from None
            text = compact
        self.length += len(text)
        self.pending = rest
        return data

    def finish(self) -> None:
        self.available()


def _groups(text: bytes) -> tuple[bytes, bytes]:
    """Decode the complete 4-character groups of whitespace-free base64 ``text`` (which starts
    at a group); return the bytes and the rest. Each padded group ends one encoding."""
    whole = len(text) - len(text) % 4
    view = memoryview(text)
    pieces = []
    pos = 0
    while pos < whole:
        pad = text.find(b"=", pos, whole)
        end = whole if pad < 0 else (pad // 4 + 1) * 4
        pieces.append(_a2b(view[pos:end]))
        pos = end
    return (pieces[0] if len(pieces) == 1 else b"".join(pieces)), text[whole:]


class _Sink:
    """Where the inflated blocks of an array go, front to back: the array itself, allocated at
    the size the header gives, when the caller knows that the compressed bytes could hold that
    much; else a buffer that grows with what the blocks truly inflate to (its spare capacity is
    never written: it costs address space, not memory)."""

    def __init__(self, nbytes: int, dtype: np.dtype, preallocate: bool) -> None:
        self.dtype = dtype
        self.array: np.ndarray | None = None
        self.grown = bytearray()
        if preallocate:
            try:
                self.array = np.empty(nbytes // dtype.itemsize, dtype)
            except MemoryError:  # more address space than the system grants: grow instead
                self.array = None
        self.view = memoryview(self.array).cast("B") if self.array is not None else None
        self.pos = 0

    def write(self, data) -> None:
        if self.view is None:
            self.grown += data
        else:
            self.view[self.pos : self.pos + len(data)] = data
            self.pos += len(data)

    def result(self) -> np.ndarray:
        if self.array is not None:
            return self.array
        return np.frombuffer(self.grown, self.dtype)  # writable: a view of our bytearray


class _AppendedData(Exception):
    """Raised by the XML parser's start handler at <AppendedData>: what follows is not XML."""


# The rest of a start tag after its name, up to and including ">" (quoted values may hold ">").
_TAG_REST = re.compile(rb"""[^>"']*(?:(?:"[^"]*"|'[^']*')[^>"']*)*>""")
_MARKER = re.compile(rb"\s*_")


class _Xml(NamedTuple):
    root: ET.Element
    appended: int | None  # where the <AppendedData> start tag is (None without one)
    binary: dict[Any, tuple[int, int]]  # inline binary DataArray -> (its start tag, text end)


def _parse_xml(file: IO[bytes], name: str) -> _Xml:
    """The element tree of a .vti, where its appended data start and where the text of each
    inline binary DataArray lies (from its start tag to the next tag).

    The parser (expat) stops at the ``<AppendedData>`` start tag, a child of the root: raw
    appended data is not XML. It refuses a DOCTYPE, so that no entity can be declared (and
    expanded), and more than ``_MAX_XML_ELEMENTS`` elements (each costs some hundred bytes).
    The file is fed in pieces that double in size: what is fed past the appended data's start
    is at most about the size of the XML before it, and the expat of Python 3.11, which rescans
    a token that spans pieces, still takes linear time. A piece that ends in the text of a
    binary DataArray is followed by the file from the next ``<`` on: the text is not parsed.
    """
    parser = expat.ParserCreate()
    parser.buffer_text = True
    parser.buffer_size = 1 << 16
    builder = ET.TreeBuilder()
    open_tags: list[str] = []
    appended: list[int] = []
    binary: dict[Any, tuple[int, int]] = {}
    elements = 0
    skipped = 0  # bytes of the file not fed to the parser (binary text), before this piece
    inside: Any = None  # the binary DataArray whose text the parser is in

    def here() -> int:  # where the current event is in the file
        return parser.CurrentByteIndex + skipped

    def text_ends() -> None:  # at every tag: the text of the binary DataArray ends here
        nonlocal inside
        if inside is not None:
            binary[inside] = (binary[inside][0], here())
            inside = None
            parser.CharacterDataHandler = builder.data

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal elements, inside
        elements += 1
        if elements > _MAX_XML_ELEMENTS:
            raise ValueError(
                f"{name}: more than {_MAX_XML_ELEMENTS} XML elements; load refuses such files "
                "(a VTK ImageData file has a few per data array)"
            )
        text_ends()
        element = builder.start(tag, attrs)
        open_tags.append(tag)
        if tag == "AppendedData" and len(open_tags) == 2:
            appended.append(here())
            raise _AppendedData
        if tag == "DataArray" and attrs.get("format") == "binary":
            binary[element] = (here(), here())
            inside = element
            parser.CharacterDataHandler = None  # its text is read later, if it is returned

    def end(tag: str) -> None:
        text_ends()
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
    pos, step = 0, _XML_PIECE
    try:
        while piece := file.read(step):
            parser.Parse(piece, False)
            pos += len(piece)
            step *= 2
            if inside is not None:  # the piece ends in binary text: go on from its end
                after = _find(file, b"<", pos)
                skipped += after - pos
                pos = after
                file.seek(pos)
        parser.Parse(b"", True)
    except _AppendedData:
        for tag in reversed(open_tags):
            builder.end(tag)
        return _Xml(builder.close(), appended[0], binary)
    except expat.ExpatError as exc:
        raise ValueError(f"{name}: not a valid VTK XML file ({exc})") from None
    return _Xml(builder.close(), None, binary)


def _find(file: IO[bytes], byte: bytes, pos: int) -> int:
    """Where the next ``byte`` is in the file from ``pos`` on (the file is there), or its end."""
    while data := file.read(_CHUNK):
        found = data.find(byte)
        if found >= 0:
            return pos + found
        pos += len(data)
    return pos


def _rfind(file: IO[bytes], text: bytes, start: int, stop: int) -> int:
    """Where the last ``text`` in ``file[start:stop]`` starts, or -1."""
    end, piece = stop, max(_CHUNK, 2 * len(text))
    while end - start >= len(text):
        begin = max(start, end - piece)
        file.seek(begin)
        found = file.read(end - begin).rfind(text)
        if found >= 0:
            return begin + found
        end = begin + len(text) - 1  # the next piece overlaps by what could hold a part of it
        if begin == start:
            break
    return -1


def _match_at(file: IO[bytes], pattern: re.Pattern, pos: int) -> bytes | None:
    """What ``pattern`` matches at ``pos`` in the file, or None. The file is read in pieces that
    double in size until the match (which ends in a byte that the pattern needs) is in one."""
    step = 1 << 12
    while True:
        file.seek(pos)
        data = file.read(step)
        found = pattern.match(data)
        if found:
            return found.group()
        if len(data) < step:
            return None
        step *= 2


def _tag_end(file: IO[bytes], name: str, tag: str, pos: int) -> tuple[int, bool]:
    """The end of the start tag ``<tag ...>`` at ``pos`` and whether the element is empty."""
    rest = _match_at(file, _TAG_REST, pos + 1 + len(tag))
    if rest is None:  # expat has parsed the tag: only a non-ASCII encoding (UTF-16) gets here
        raise ValueError(f"{name}: the {tag} element is cut off")
    return pos + 1 + len(tag) + len(rest), rest.endswith(b"/>")


def _read_vti(file: Path, name: str, array: str | None):
    with _open(file, name) as f:
        try:
            return _read_open_vti(f, name, array)
        except OSError as exc:
            raise _os_error(exc, name) from None


def _read_open_vti(f: IO[bytes], name: str, array: str | None):
    size = os.fstat(f.fileno()).st_size
    root, appended_tag, binary = _parse_xml(f, name)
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

    appended: tuple[int, int] | None = None
    encoding = "raw"
    ends: dict[int, int] = {}
    block = root.find("AppendedData")
    if block is not None:
        start = size
        if appended_tag is not None:
            start, empty = _tag_end(f, name, "AppendedData", appended_tag)
            if empty:
                start = size
            else:
                marker = _match_at(f, _MARKER, start)
                if marker is None:
                    raise ValueError(f"{name}: AppendedData must start with '_'")
                start += len(marker)
        encoding = block.get("encoding", "raw")
        if encoding == "raw":
            appended = (start, size)
        elif encoding == "base64":
            stop = _rfind(f, b"</AppendedData>", start, size)
            appended = (start, size if stop < 0 else stop)
            offsets = sorted(
                {_offset(name, e) for e in root.iter("DataArray") if e.get("format") == "appended"}
            )
            length = appended[1] - start
            ends = dict(zip(offsets, [*offsets[1:], length], strict=True))
        else:
            raise ValueError(
                f"{name}: AppendedData encoding {_show(encoding)} is not supported; "
                "use 'raw' or 'base64'"
            )
    ctx = _XmlContext(
        name, f, order, header.newbyteorder(order), compressor, binary, appended, encoding, ends
    )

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
    """The values of a DataArray element as a flat native-order array of ``expected`` values,
    writable and ours alone (binary data are read straight into it)."""
    name, label = ctx.name, _array_label(element)
    type_name = element.get("type")
    if type_name not in _XML_TYPES:
        raise ValueError(
            f"{name}: {label} has type {_show(type_name)}; load reads {', '.join(_XML_TYPES)}"
        )
    dtype = np.dtype(_XML_TYPES[type_name])
    fmt = element.get("format", "ascii")
    if fmt == "ascii":
        text = element.text or ""
        tokens: list[str] = []
        end, got = _split_words(text, 0, expected, keep=tokens)
        if got == expected:  # more: count the rest, without a list of it
            got += _count_words(text, end)
        if got != expected:
            raise ValueError(f"{name}: {label}: expected {expected} values, got {got}")
        return _parse_tokens(name, label, tokens, dtype)
    invalid = f"{name}: {label}: invalid base64 data"
    source: _Bytes
    if fmt == "binary":
        tag, text_end = ctx.binary[element]
        start, _ = _tag_end(ctx.file, name, "DataArray", tag)
        source = _Base64Bytes(ctx.file, start, text_end, invalid)
    elif fmt == "appended":
        if ctx.appended is None:
            raise ValueError(f"{name}: {label} is appended but the file has no AppendedData")
        offset = _offset(name, element)
        first, stop = ctx.appended
        if offset > stop - first:
            unit = "bytes" if ctx.encoding == "raw" else "characters"
            raise ValueError(
                f"{name}: {label}: offset {offset} is beyond the end of the appended data "
                f"({stop - first} {unit})"
            )
        if ctx.encoding == "raw":
            source = _RawBytes(ctx.file, first + offset, stop)
        else:
            source = _Base64Bytes(ctx.file, first + offset, first + ctx.ends[offset], invalid)
    else:
        raise ValueError(
            f"{name}: {label} has format {_show(fmt)}; load reads 'ascii', 'binary' and 'appended'"
        )
    try:
        values = _unpack(ctx, label, source, expected, dtype)
    except ValueError:
        source.finish()  # invalid base64 text is reported before what it decodes to
        raise
    source.finish()
    if ctx.order != _NATIVE and dtype.itemsize > 1:
        values.byteswap(inplace=True)  # the file's bytes, read into a native-order array
    return values


def _header_words(ctx: _XmlContext, label: str, source: _Bytes, count: int) -> np.ndarray:
    """``count`` binary header words, checked to be there before they are read."""
    size = count * ctx.header.itemsize
    data = source.read(size) if size <= source.bound() else b""
    if len(data) < size:
        raise ValueError(f"{ctx.name}: {label}: the binary data header is truncated")
    return np.frombuffer(data, ctx.header)


def _sum(words: np.ndarray) -> int:
    """The exact sum of unsigned header words (no overflow: 32-bit halves summed apart)."""
    total = 0
    for i in range(0, len(words), 1 << 24):
        part = words[i : i + (1 << 24)].astype(np.uint64)
        total += (int((part >> 32).sum()) << 32) + int((part & 0xFFFFFFFF).sum())
    return total


def _unpack(ctx: _XmlContext, label: str, source: _Bytes, expected: int, dtype: np.dtype):
    """Header plus (possibly compressed) data of one binary array -> its values: a new
    native-dtype array holding the file's bytes (not yet byte-swapped).

    A header must describe the ``expected * itemsize`` bytes the grid needs, and fit in what
    the file holds, before the array is allocated; compressed blocks are inflated one at a
    time, each no further than its size, into the array or a buffer that grows with them.
    """
    name, itemsize = ctx.name, dtype.itemsize
    if ctx.compressor is None:
        (nbytes,) = _header_words(ctx, label, source, 1).tolist()
        if nbytes > source.bound():
            raise _truncated(name, label, nbytes, itemsize, source.available())
        if nbytes != expected * itemsize:
            raise ValueError(
                f"{name}: {label}: expected {expected} values, got {nbytes // itemsize}"
            )
        values = np.empty(expected, dtype)
        got = source.readinto(memoryview(values).cast("B"))
        if got < nbytes:  # the file has become shorter, or its base64 text holds less
            raise _truncated(name, label, nbytes, itemsize, got)
        return values
    nblocks, block_size, last_size = _header_words(ctx, label, source, 3).tolist()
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
    sizes = _header_words(ctx, label, source, nblocks)
    compressed = _sum(sizes)
    if compressed > source.bound():
        raise _truncated_blocks(name, label, compressed, source.available())
    start = source.delivered
    out = _Sink(
        total,
        dtype,
        preallocate=ctx.compressor == "vtkZLibDataCompressor"
        and total <= _ZLIB_MAX_RATIO * compressed,
    )
    blocks = _blocks(sizes, block_size, last)
    try:
        if out.view is not None and _WORKERS > 1 and total >= _PARALLEL_MIN:
            _inflate_parallel(ctx, label, source, blocks, out.view)
        else:
            for index, size, want in blocks:
                _inflate(ctx, label, index, _pieces(source, size), want, out.write)
    except _Short:
        raise _truncated_blocks(name, label, compressed, source.delivered - start) from None
    return out.result()


def _blocks(sizes: np.ndarray, block_size: int, last: int):
    """``(index, compressed size, inflated size)`` of each block."""
    n = len(sizes)
    for i in range(0, n, 1 << 16):
        for j, size in enumerate(sizes[i : i + (1 << 16)].tolist(), i):
            yield j, size, last if j == n - 1 else block_size


class _Short(Exception):
    """The data end inside a compressed block."""


def _pieces(source: _Bytes, size: int):
    """The next ``size`` bytes of ``source``, in pieces of at most ``_CHUNK``."""
    while size:
        data = source.read(min(size, _CHUNK))
        if not data:
            raise _Short
        size -= len(data)
        yield data


def _inflate_parallel(ctx: _XmlContext, label: str, source: _Bytes, blocks, view) -> None:
    """Inflate the blocks into ``view`` on ``_WORKERS`` threads (zlib lets go of the GIL while
    it inflates): in tasks of consecutive blocks of at most ``_CHUNK // 4`` compressed bytes,
    read on this thread, at most ``2 * _WORKERS`` tasks in flight. A bigger block is inflated
    here, in pieces, after the blocks before it. Errors are raised in the order of the blocks,
    as if they were inflated one after another."""
    limit = max(1, _CHUNK // 4)
    pending: collections.deque = collections.deque()
    task: list[tuple[int, int, int, int]] = []  # (index, size, want, offset in view)
    nbytes = 0  # compressed bytes of the task

    def drain(keep: int = 0) -> None:
        while len(pending) > keep:
            pending.popleft().result()  # raises what the task raised

    def submit() -> None:
        nonlocal task, nbytes
        data = source.read(nbytes) if task else b""
        if len(data) < nbytes:
            drain()  # the blocks before come first
            raise _Short
        pos, items, data = 0, [], memoryview(data)
        for index, size, want, offset in task:
            items.append((index, data[pos : pos + size], want, offset))
            pos += size
        if items:
            pending.append(pool.submit(_inflate_task, ctx, label, items, view))
        task, nbytes = [], 0
        drain(2 * _WORKERS)

    pool = ThreadPoolExecutor(_WORKERS, thread_name_prefix="lic3d-inflate")
    try:
        offset = 0
        for index, size, want in blocks:
            if size > limit:
                submit()
                drain()
                _inflate(ctx, label, index, _pieces(source, size), want, _Writer(view, offset))
            else:
                if nbytes + size > limit:
                    submit()
                task.append((index, size, want, offset))
                nbytes += size
            offset += want
        submit()
        drain()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class _Writer:
    """Writes the pieces of one block into ``view`` from ``offset`` on."""

    def __init__(self, view: memoryview, offset: int) -> None:
        self.view, self.pos = view, offset

    def __call__(self, data) -> None:
        self.view[self.pos : self.pos + len(data)] = data
        self.pos += len(data)


def _inflate_task(ctx: _XmlContext, label: str, items, view: memoryview) -> None:
    for index, data, want, offset in items:
        _inflate(ctx, label, index, (data,), want, _Writer(view, offset))


def _truncated(name: str, label: str, nbytes: int, itemsize: int, available: int) -> ValueError:
    return ValueError(
        f"{name}: {label} is truncated: expected {nbytes // itemsize} values ({nbytes} bytes, "
        f"says its header), got {available // itemsize}"
    )


def _truncated_blocks(name: str, label: str, compressed: int, available: int) -> ValueError:
    return ValueError(
        f"{name}: {label} is truncated: its header gives {compressed} compressed bytes, the "
        f"file holds {available}"
    )


def _inflate(ctx: _XmlContext, label: str, index: int, pieces, want: int, write) -> None:
    """Inflate compressed block ``index``, whose bytes come in ``pieces``, passing what it
    inflates to to ``write``; it must inflate to exactly ``want`` bytes: it is inflated to at
    most one byte more, which shows that it holds more."""
    name = ctx.name
    if ctx.compressor == "vtkZLibDataCompressor":
        stream: Any = zlib.decompressobj()
    else:
        stream = lzma.LZMADecompressor(memlimit=_LZMA_MEMLIMIT)
    got = 0
    for data in pieces:
        if stream.eof:  # what follows the end of the stream is ignored
            continue
        try:
            # below the limit, the stream has used all the data (or ended)
            block = stream.decompress(data, min(want + 1 - got, sys.maxsize))
        except (zlib.error, lzma.LZMAError) as exc:
            raise ValueError(f"{name}: {label}: corrupt compressed block {index} ({exc})") from None
        got += len(block)
        if got > want:
            raise ValueError(
                f"{name}: {label}: compressed block {index} holds more than {want} bytes, the "
                "size its header gives (load inflates no further)"
            )
        write(block)
    if not stream.eof:  # all its bytes are used and the stream has not ended
        raise ValueError(
            f"{name}: {label}: corrupt compressed block {index} (the compressed stream is cut "
            "short)"
        )
    if got != want:
        raise ValueError(
            f"{name}: {label}: compressed block {index} holds {got} bytes; its header says {want}"
        )
