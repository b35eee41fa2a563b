"""Small hand-written files for the reader tests (test_io and test_errors share them)."""

from __future__ import annotations

import base64
import io

import numpy as np

VECTOR_TAG = '<DataArray type="Float32" Name="v" NumberOfComponents="3"'


def small_vti(
    path,
    array_xml: str,
    *,
    shape=(2, 2, 2),
    extent: str | None = None,
    compressor: str | None = None,
    appended: bytes | None = None,
    prolog: str = "",
):
    """Write a .vti of one Piece whose PointData holds ``array_xml`` (Vectors="v") and return
    its path. The grid has ``shape`` (nz, ny, nx) nodes unless ``extent`` gives the Extent text;
    ``appended`` is raw AppendedData (after its "_"); ``prolog`` goes before <VTKFile>."""
    if extent is None:
        nz, ny, nx = shape
        extent = f"0 {nx - 1} 0 {ny - 1} 0 {nz - 1}"
    attrs = 'type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64"'
    if compressor:
        attrs += f' compressor="{compressor}"'
    out = (
        f'<?xml version="1.0"?>{prolog}\n<VTKFile {attrs}>\n<ImageData WholeExtent="{extent}">\n'
        f'<Piece Extent="{extent}"><PointData Vectors="v">{array_xml}</PointData></Piece>\n'
        "</ImageData>\n"
    ).encode()
    if appended is not None:
        out += b'<AppendedData encoding="raw">_' + appended + b"\n</AppendedData>\n"
    path.write_bytes(out + b"</VTKFile>\n")
    return path


def compressed_array(words, body: bytes, fmt: str = "binary") -> tuple[str, bytes | None]:
    """The DataArray 'v' element and the appended bytes (None for ``fmt="binary"``) of a
    compressed array with the given UInt64 header words ([number of blocks, block size, last
    block size, compressed sizes...]) and compressed ``body``."""
    head = np.array(words, "<u8").tobytes()
    if fmt == "binary":
        text = base64.b64encode(head).decode() + base64.b64encode(body).decode()
        return f'{VECTOR_TAG} format="binary">{text}</DataArray>', None
    return f'{VECTOR_TAG} format="appended" offset="0"/>', head + body


def npy_bytes(shape, descr: str = "<f4", data: bytes = b"") -> bytes:
    """A .npy 1.0 header for ``shape`` and ``descr`` (whatever they claim), then ``data``."""
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        out, {"descr": descr, "fortran_order": False, "shape": tuple(shape)}
    )
    return out.getvalue() + data
