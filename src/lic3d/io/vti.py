"""Reading VTK XML ImageData (``.vti``) files.

Reads one ``Piece`` of a uniform, axis-aligned grid, its data arrays in ``ascii``, inline
``binary`` (base64) or ``appended`` (``raw`` or ``base64``) format, uncompressed or compressed
with ``vtkZLibDataCompressor`` or ``vtkLZMADataCompressor``, either ``byte_order``,
``header_type`` UInt32 or UInt64, any integer or float ``type``. The XML is parsed with expat up
to ``<AppendedData>`` (what follows is raw bytes); every binary header is checked against the
grid before anything is inflated, and each compressed block is inflated no further than its size.

Refuses other VTK XML types and multi-piece files, a non-identity ``Direction``, a ``DOCTYPE``
(no entity is declared or expanded), more than 100000 XML elements, cell data as the vectors,
``vtkLZ4DataCompressor`` and any size in a header, a block or a count of values that disagrees
with the grid or the file.
"""

from __future__ import annotations

import base64
import binascii
import lzma
import re
import sys
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path
from typing import Any, NamedTuple
from xml.parsers import expat

import numpy as np

from ._common import (
    _count_words,
    _cut,
    _integers,
    _listing,
    _native,
    _numbers,
    _parse_tokens,
    _plural,
    _positive_spacing,
    _read_all,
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
        tokens: list[str] = []
        end, got = _split_words(text, 0, expected, keep=tokens)
        if got == expected:  # more: count the rest, without a list of it
            got += _count_words(text, end)
        if got != expected:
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
    before anything is inflated, and each block is inflated no further than its size; what is
    allocated grows with what the blocks truly inflate to.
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
    if nblocks == 1:
        return _inflate(ctx, label, 0, buf[start : start + compressed], total)
    # A buffer that grows with what the blocks truly inflate to, not one of the size the header
    # claims: its spare capacity is never written, so it costs address space, not memory.
    out = bytearray()
    for i, n in enumerate(sizes):
        want = last if i == nblocks - 1 else block_size
        out += _inflate(ctx, label, i, buf[start : start + n], want)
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
