"""lic3d.io.load: .npy, .npz, VTK XML ImageData (.vti) and legacy VTK (.vtk), and the CLI.

The VTK files are written here with numpy, base64 and zlib, following VTK's layout: an
uncompressed binary array is one base64 encoding of (byte-count header + data); a compressed
one is base64(header) followed by base64(compressed blocks), the header being
[number of blocks, block size, last block size, compressed size of each block].
"""

from __future__ import annotations

import base64
import builtins
import errno
import io
import lzma
import os
import re
import sys
import tracemalloc
import warnings
import zipfile
import zlib
from typing import ClassVar

import numpy as np
import pytest
from PIL import Image

import lic3d
from _files import compressed_array, npy_bytes, small_vti
from lic3d import cli
from lic3d.io import _common, load

SHAPE = (3, 4, 5)  # (nz, ny, nx)
SPACING = (0.25, 0.5, 1.5)
ORIGIN = (-1.0, 2.5, 0.125)


def _field(shape=SHAPE, dtype=np.float32, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(*shape, 3)).astype(dtype)


def _check(field, data, spacing=SPACING, origin=ORIGIN):
    assert isinstance(field, lic3d.VectorField)
    assert field.shape == data.shape[:3]
    np.testing.assert_array_equal(field.data, data)
    np.testing.assert_array_equal(field.spacing, spacing)
    np.testing.assert_array_equal(field.origin, origin)


# -- writers -----------------------------------------------------------------------------------
_XML_TYPE = {"f4": "Float32", "f8": "Float64", "i4": "Int32", "u1": "UInt8", "i2": "Int16"}


def _blocks(payload: bytes, *, order, header, compressor, block_size=64):
    """(header bytes, data bytes) of one VTK XML binary array."""
    hdt = np.dtype(header).newbyteorder(order)
    if compressor is None:
        return np.array([len(payload)], hdt).tobytes(), payload
    pieces = [payload[i : i + block_size] for i in range(0, len(payload), block_size)]
    packed = [compressor(p) for p in pieces]
    sizes = [len(pieces), block_size, len(payload) % block_size, *map(len, packed)]
    return np.array(sizes, hdt).tobytes(), b"".join(packed)


def _b64(head: bytes, body: bytes, joint: bool) -> str:
    if joint:
        return base64.b64encode(head + body).decode()
    return base64.b64encode(head).decode() + base64.b64encode(body).decode()


def write_vti(
    path,
    arrays,
    *,
    shape=SHAPE,
    spacing=SPACING,
    origin=ORIGIN,
    fmt="ascii",
    compress=False,
    order="<",
    header="u8",
    joint=None,
    vectors="v",
    extent_start=(0, 0, 0),
    image_attrs="",
    file_type="ImageData",
    pieces=1,
    compressor_name=None,
    appended_encoding="raw",
    truncate=0,
    block_size=64,
):
    """Write a .vti; ``arrays`` is a list of (section, name, values (npoints, ncomp))."""
    nz, ny, nx = shape
    x0, y0, z0 = extent_start
    extent = f"{x0} {x0 + nx - 1} {y0} {y0 + ny - 1} {z0} {z0 + nz - 1}"
    compressor = None
    if compress:
        compressor = lzma.compress if compressor_name == "vtkLZMADataCompressor" else zlib.compress
        compressor_name = compressor_name or "vtkZLibDataCompressor"
    if joint is None:
        joint = not compress  # what VTK writes
    byte_order = "LittleEndian" if order == "<" else "BigEndian"
    attrs = f'type="{file_type}" version="1.0" byte_order="{byte_order}"'
    if header is not None:
        attrs += f' header_type="{"UInt32" if header == "u4" else "UInt64"}"'
    if compressor_name:
        attrs += f' compressor="{compressor_name}"'
    appended = b"" if appended_encoding == "raw" else ""
    sections = {"PointData": [], "CellData": []}
    for section, name, values in arrays:
        values = np.asarray(values)
        ncomp = 1 if values.ndim == 1 else values.shape[1]
        tag = (
            f'<DataArray type="{_XML_TYPE[values.dtype.str[1:]]}" Name="{name}" '
            f'NumberOfComponents="{ncomp}"'
        )
        payload = values.astype(values.dtype.newbyteorder(order)).tobytes()
        if fmt == "ascii":
            text = " ".join(repr(v.item()) for v in values.ravel())
            if truncate:
                text = text.rsplit(" ", truncate)[0]
            sections[section].append(f'{tag} format="ascii">\n{text}\n</DataArray>')
            continue
        head, body = _blocks(
            payload,
            order=order,
            header=header or "u4",
            compressor=compressor,
            block_size=block_size,
        )
        if truncate:
            body = body[:-truncate]
        if fmt == "binary":
            text = _b64(head, body, joint)
            sections[section].append(f'{tag} format="binary">\n{text}\n</DataArray>')
        else:
            offset = len(appended)
            sections[section].append(f'{tag} format="appended" offset="{offset}"/>')
            if appended_encoding == "raw":
                appended += head + body
            else:
                appended += _b64(head, body, joint)
    point_attr = f' Vectors="{vectors}"' if vectors else ""
    piece = (
        f'<Piece Extent="{extent}">\n<PointData{point_attr}>\n'
        + "\n".join(sections["PointData"])
        + "\n</PointData>\n<CellData>\n"
        + "\n".join(sections["CellData"])
        + "\n</CellData>\n</Piece>\n"
    )
    xml = (
        f'<?xml version="1.0"?>\n<VTKFile {attrs}>\n'
        f'<ImageData WholeExtent="{extent}" Origin="{" ".join(map(repr, origin))}" '
        f'Spacing="{" ".join(map(repr, spacing))}"{image_attrs}>\n'
        + piece * pieces
        + "</ImageData>\n"
    )
    out = xml.encode()
    if fmt == "appended":
        data = appended if isinstance(appended, bytes) else appended.encode()
        out += f'<AppendedData encoding="{appended_encoding}">\n   _'.encode() + data
        out += b"\n</AppendedData>\n"
    out += b"</VTKFile>\n"
    path.write_bytes(out)
    return path


def write_vtk(path, body, *, binary=False, dataset="STRUCTURED_POINTS", first="# vtk DataFile"):
    """Write a legacy .vtk; ``body`` items are keyword lines (str) or data arrays."""
    out = [f"{first} Version 3.0\ntitle\n{'BINARY' if binary else 'ASCII'}\n".encode()]
    out.append(f"DATASET {dataset}\n".encode())
    for item in body:
        if isinstance(item, str):
            out.append(item.encode() + b"\n")
        elif binary:
            item = np.asarray(item)
            out.append(item.astype(item.dtype.newbyteorder(">")).tobytes() + b"\n")
        else:
            rows = np.asarray(item).reshape(-1, 3 if np.size(item) % 3 == 0 else 1)
            out.append(
                ("\n".join(" ".join(repr(v.item()) for v in r) for r in rows) + "\n").encode()
            )
    path.write_bytes(b"".join(out))
    return path


def _geometry(shape=SHAPE, spacing=SPACING, origin=ORIGIN, n=None):
    nz, ny, nx = shape
    return [
        f"DIMENSIONS {nx} {ny} {nz}",
        f"ORIGIN {' '.join(map(repr, origin))}",
        f"SPACING {' '.join(map(repr, spacing))}",
        f"POINT_DATA {n if n is not None else nx * ny * nz}",
    ]


# -- numpy -------------------------------------------------------------------------------------
def test_npy_defaults_and_overrides(tmp_path):
    data = _field()
    path = tmp_path / "f.npy"
    np.save(path, data)
    _check(load(path), data, (1, 1, 1), (0, 0, 0))
    _check(load(str(path), spacing=SPACING, origin=ORIGIN), data)
    _check(load(path, spacing=2), data, (2, 2, 2), (0, 0, 0))


def test_npy_float64_is_kept_and_ints_become_float32(tmp_path):
    np.save(tmp_path / "d.npy", _field(dtype=np.float64))
    assert load(tmp_path / "d.npy").data.dtype == np.float64
    np.save(tmp_path / "i.npy", np.ones((*SHAPE, 3), dtype=np.int16))
    assert load(tmp_path / "i.npy").data.dtype == np.float32


def test_long_double_becomes_float64_when_exact_and_is_refused_otherwise(tmp_path):
    exact = _field(dtype=np.float64)
    data = exact.astype(np.longdouble)
    assert data.dtype.itemsize > 8  # an extended or quadruple precision type on this platform
    np.save(tmp_path / "l.npy", data)
    np.savez(tmp_path / "l.npz", velocity=data)
    np.savez(tmp_path / "c.npz", vx=data[..., 0], vy=data[..., 1], vz=data[..., 2])
    for name in ("l.npy", "l.npz", "c.npz"):
        field = load(tmp_path / name)
        assert field.data.dtype == np.float64, name
        _check(field, exact, (1, 1, 1), (0, 0, 0))
    data[0, 0, 0, 1] = 1 + np.longdouble(2) ** -60  # between two float64 values
    data[0, 0, 1, 0] = np.longdouble(10) ** 400  # beyond float64
    data[0, 1, 0, 2] = np.nan  # NaN is NaN in float64: a NonFiniteWarning, not an error
    np.save(tmp_path / "l.npy", data)
    np.savez(tmp_path / "l.npz", velocity=data)
    np.savez(tmp_path / "c.npz", vx=data[..., 0], vy=data[..., 1], vz=data[..., 2])
    long = re.escape(str(data.dtype))
    for name, label, n in [("l.npy", "the array", 180), ("l.npz", "key 'velocity'", 180)]:
        with pytest.raises(
            ValueError,
            match=rf"^.*{re.escape(name)}: {label} has dtype {long} \(long double\) and 2 of its "
            rf"{n} values are not exactly representable in float64; load keeps at most float64: "
            r"round it with \.astype\(np\.float64\) and save it to load it$",
        ):
            load(tmp_path / name)
    with pytest.raises(ValueError, match=r"c\.npz: key 'vx' has dtype .* 1 of its 60 values is "):
        load(tmp_path / "c.npz")


def test_npy_errors(tmp_path):
    path = tmp_path / "bad.npy"
    np.save(path, np.zeros((4, 5, 3)))
    with pytest.raises(ValueError, match=r"bad\.npy: the array must have shape \(nz, ny, nx, 3\)"):
        load(path)
    np.save(path, np.zeros((1, 4, 5, 3)))
    with pytest.raises(ValueError, match=r"bad\.npy: data needs at least 2 nodes"):
        load(path)
    np.save(path, _field())
    with pytest.raises(ValueError, match=r"bad\.npy: a \.npy file holds one array; array="):
        load(path, array="v")
    with pytest.raises(ValueError, match=r"^spacing must be > 0 on every axis; got \[1\.0, 0\.0"):
        load(path, spacing=(1, 0, 1))
    (tmp_path / "junk.npy").write_bytes(b"not numpy")
    with pytest.raises(ValueError, match=r"junk\.npy: cannot read it as a \.npy file"):
        load(tmp_path / "junk.npy")
    with pytest.raises(ValueError, match=r"array must be an array name"):
        load(path, array=3)


def test_npz_keys(tmp_path):
    data = _field()
    np.savez(tmp_path / "a.npz", velocity=data, spacing=SPACING, origin=ORIGIN)
    _check(load(tmp_path / "a.npz"), data)
    _check(load(tmp_path / "a.npz", spacing=(1, 2, 3)), data, (1, 2, 3), ORIGIN)
    np.savez(tmp_path / "b.npz", data=data)
    _check(load(tmp_path / "b.npz"), data, (1, 1, 1), (0, 0, 0))
    np.savez(tmp_path / "c.npz", vx=data[..., 0], vy=data[..., 1], vz=data[..., 2], spacing=0.5)
    _check(load(tmp_path / "c.npz"), data, (0.5, 0.5, 0.5), (0, 0, 0))
    np.savez(tmp_path / "d.npz", u=data * 2, w=data)
    _check(load(tmp_path / "d.npz", array="w"), data, (1, 1, 1), (0, 0, 0))


def test_npz_errors(tmp_path):
    data = _field()
    np.savez(tmp_path / "e.npz", u=data, p=data[..., 0])
    with pytest.raises(ValueError, match=r"e\.npz: no vector data.*keys \['u', 'p'\]"):
        load(tmp_path / "e.npz")
    with pytest.raises(ValueError, match=r"e\.npz: no key 'q'; the file has keys \['u', 'p'\]"):
        load(tmp_path / "e.npz", array="q")
    with pytest.raises(ValueError, match=r"e\.npz: key 'p' must have shape \(nz, ny, nx, 3\)"):
        load(tmp_path / "e.npz", array="p")
    np.savez(tmp_path / "f.npz", vx=data[..., 0], vy=data[..., 1], vz=data[:2, ..., 2])
    with pytest.raises(ValueError, match=r"f\.npz: vx, vy, vz must be arrays of one shape"):
        load(tmp_path / "f.npz")
    np.savez(tmp_path / "g.npz", velocity=data, spacing=(1, 2))
    with pytest.raises(ValueError, match=r"g\.npz: spacing must be 3 real numbers"):
        load(tmp_path / "g.npz")
    np.savez(tmp_path / "h.npz", velocity=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match=r"h\.npz: cannot read key 'velocity'"):
        load(tmp_path / "h.npz")
    np.save(tmp_path / "single.npy", data)
    (tmp_path / "single.npy").rename(tmp_path / "single.npz")
    with pytest.raises(ValueError, match=r"single\.npz: not a \.npz archive"):
        load(tmp_path / "single.npz")


# -- .vti ----------------------------------------------------------------------------------------
ENCODINGS = [
    {"fmt": "ascii"},
    {"fmt": "binary"},
    {"fmt": "binary", "joint": False},  # header and data encoded separately
    {"fmt": "binary", "compress": True},
    {"fmt": "binary", "compress": True, "joint": True},
    {"fmt": "appended"},
    {"fmt": "appended", "compress": True},
    {"fmt": "appended", "appended_encoding": "base64"},
    {"fmt": "appended", "appended_encoding": "base64", "compress": True},
    {"fmt": "binary", "compress": True, "compressor_name": "vtkLZMADataCompressor"},
]


def _ids(value):
    return "-".join(f"{v}" if v is not True else k for k, v in value.items())


@pytest.mark.parametrize("encoding", ENCODINGS, ids=_ids)
@pytest.mark.parametrize(("order", "header"), [("<", "u8"), (">", "u4"), ("<", None)])
def test_vti_round_trip(tmp_path, encoding, order, header):
    data = _field()
    other = np.arange(np.prod(SHAPE), dtype=np.float32)
    arrays = [("PointData", "p", other), ("PointData", "v", data.reshape(-1, 3))]
    arrays.append(("CellData", "c", np.ones((24, 3), np.float32)))
    path = write_vti(tmp_path / "f.vti", arrays, order=order, header=header, **encoding)
    field = load(path)
    _check(field, data)
    assert field.data.dtype == np.float32


@pytest.mark.parametrize("fmt", ["ascii", "binary", "appended"])
def test_vti_types(tmp_path, fmt):
    data = _field(dtype=np.float64)
    path = write_vti(tmp_path / "d.vti", [("PointData", "v", data.reshape(-1, 3))], fmt=fmt)
    field = load(path)
    assert field.data.dtype == np.float64
    _check(field, data)
    ints = np.arange(np.prod(SHAPE) * 3, dtype=np.int16).reshape(-1, 3) - 20
    path = write_vti(tmp_path / "i.vti", [("PointData", "v", ints)], fmt=fmt, order=">")
    _check(load(path), ints.reshape(*SHAPE, 3).astype(np.float32))


def test_vti_many_blocks_and_big_endian_float64(tmp_path):
    data = _field(shape=(6, 7, 8), dtype=np.float64, seed=3)
    arrays = [("PointData", "v", data.reshape(-1, 3))]
    path = write_vti(
        tmp_path / "m.vti", arrays, shape=(6, 7, 8), fmt="appended", compress=True, order=">"
    )
    _check(load(path), data)


def test_vti_extent_offset_and_negative_spacing(tmp_path):
    data = _field()
    arrays = [("PointData", "v", data.reshape(-1, 3))]
    path = write_vti(tmp_path / "e.vti", arrays, extent_start=(2, -1, 4))
    origin = np.array(ORIGIN) + np.array([2, -1, 4]) * np.array(SPACING)
    _check(load(path), data, SPACING, origin)
    path = write_vti(tmp_path / "n.vti", arrays, spacing=(0.25, -0.5, 1.5))
    flipped_origin = np.array(ORIGIN) - np.array([0, 3 * 0.5, 0])
    _check(load(path), data[:, ::-1], SPACING, flipped_origin)


def test_vti_identity_direction_is_accepted(tmp_path):
    data = _field()
    arrays = [("PointData", "v", data.reshape(-1, 3))]
    path = write_vti(tmp_path / "d.vti", arrays, image_attrs=' Direction="1 0 0 0 1 0 0 0 1"')
    _check(load(path), data)


def test_vti_array_choice(tmp_path):
    a, b = _field(seed=1), _field(seed=2)
    arrays = [("PointData", "a", a.reshape(-1, 3)), ("PointData", "b", b.reshape(-1, 3))]
    path = write_vti(tmp_path / "c.vti", arrays, vectors="b")
    _check(load(path), b)
    _check(load(path, array="a"), a)
    path = write_vti(tmp_path / "two.vti", arrays, vectors=None)
    with pytest.raises(
        ValueError, match=r"two\.vti: 2 3-component point arrays \('a', 'b'\).*array="
    ):
        load(path)
    _check(load(path, array="a"), a)
    one = [("PointData", "p", np.zeros(60, np.float32)), arrays[1]]
    _check(load(write_vti(tmp_path / "one.vti", one, vectors=None)), b)


def test_vti_array_errors(tmp_path):
    v = _field().reshape(-1, 3)
    two = np.zeros((60, 2), np.float32)
    arrays = [("PointData", "v", v), ("PointData", "uv", two), ("CellData", "c", np.ones((24, 3)))]
    path = write_vti(tmp_path / "t.vti", arrays, vectors=None)
    with pytest.raises(
        ValueError, match=r"t\.vti: DataArray 'uv' has 2 components; a vector field needs 3"
    ):
        load(path, array="uv")
    with pytest.raises(
        ValueError, match=r"t\.vti: DataArray 'c' is cell data; load needs .* point data"
    ):
        load(path, array="c")
    with pytest.raises(
        ValueError,
        match=r"t\.vti: no point-data DataArray named 'w'; point arrays: "
        r"'v' \(3 components\), 'uv' \(2 components\)",
    ):
        load(path, array="w")
    path = write_vti(tmp_path / "cell.vti", arrays[1:], vectors=None)
    with pytest.raises(ValueError, match=r"cell\.vti: the only vectors are cell data \('c'\)"):
        load(path)
    path = write_vti(tmp_path / "none.vti", arrays[1:2], vectors=None)
    with pytest.raises(
        ValueError, match=r"none\.vti: no 3-component point-data array.*'uv' \(2 components\)"
    ):
        load(path)
    path = write_vti(tmp_path / "attr.vti", arrays[:1], vectors="w")
    with pytest.raises(
        ValueError, match=r"attr\.vti: PointData names Vectors='w' but has no DataArray"
    ):
        load(path)
    path = write_vti(tmp_path / "attr2.vti", arrays[1:2], vectors="uv")
    with pytest.raises(ValueError, match=r"attr2\.vti: DataArray 'uv' has 2 components"):
        load(path)


@pytest.mark.parametrize(
    ("encoding", "message"),
    [
        ({"fmt": "ascii"}, r"expected 180 values, got 178"),
        (
            {"fmt": "binary"},
            r"truncated: expected 180 values \(720 bytes, says its header\), got 178",
        ),
        (
            {"fmt": "appended"},
            r"truncated: expected 180 values \(720 bytes, says its header\), got 178",
        ),
        ({"fmt": "binary", "compress": True}, r"truncated: its header gives \d+ compressed bytes"),
        (
            {"fmt": "appended", "compress": True},
            r"truncated: its header gives \d+ compressed bytes",
        ),
    ],
    ids=["ascii", "binary", "appended", "binary-zlib", "appended-zlib"],
)
def test_vti_truncated(tmp_path, encoding, message):
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    if encoding["fmt"] == "appended":  # a file cut short 8 bytes before the end of its data
        raw = write_vti(tmp_path / "cut.vti", arrays, **encoding).read_bytes()
        path = tmp_path / "cut.vti"
        path.write_bytes(raw[: raw.rindex(b"\n</AppendedData>") - 8])
    else:
        cut = 2 if encoding["fmt"] == "ascii" else 8  # values or bytes
        path = write_vti(tmp_path / "cut.vti", arrays, truncate=cut, **encoding)
    with pytest.raises(ValueError, match=r"cut\.vti: DataArray 'v'.*" + message):
        load(path)


def test_vti_wrong_size_for_grid(tmp_path):
    arrays = [("PointData", "v", _field(shape=(2, 4, 5)).reshape(-1, 3))]
    for fmt in ("ascii", "binary"):
        path = write_vti(tmp_path / f"{fmt}.vti", arrays, fmt=fmt)  # Extent says (3, 4, 5)
        with pytest.raises(
            ValueError, match=rf"{fmt}\.vti: DataArray 'v': expected 180 values, got 120"
        ):
            load(path)


def test_vti_file_errors(tmp_path):
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    cases = [
        ({"file_type": "StructuredGrid"}, r"VTK XML type 'StructuredGrid' is not supported"),
        ({"pieces": 2}, r"has 2 Piece elements; load reads single-piece files only"),
        (
            {"image_attrs": ' Direction="0 1 0 1 0 0 0 0 1"'},
            r"Direction '0 1 0 1 0 0 0 0 1' is not the identity",
        ),
        (
            {"fmt": "binary", "compress": True, "compressor_name": "vtkLZ4DataCompressor"},
            r"compressor 'vtkLZ4DataCompressor' is not supported",
        ),
        (
            {"fmt": "appended", "appended_encoding": "hex"},
            r"AppendedData encoding 'hex' is not supported",
        ),
        ({"spacing": (1, 0, 1)}, r"spacing must be > 0 on every axis; got \[1\.0, 0\.0, 1\.0\]"),
    ]
    for kwargs, message in cases:
        path = write_vti(tmp_path / "x.vti", arrays, **kwargs)
        with pytest.raises(ValueError, match=r"x\.vti: " + message):
            load(path)
    text = write_vti(tmp_path / "x.vti", arrays).read_text()
    for old, new, message in [
        (
            'byte_order="LittleEndian"',
            'byte_order="Middle"',
            r"byte_order must be 'LittleEndian' or 'BigEndian'; got 'Middle'",
        ),
        (
            'header_type="UInt64"',
            'header_type="Int8"',
            r"header_type must be 'UInt32' or 'UInt64'; got 'Int8'",
        ),
        ('type="Float32"', 'type="String"', r"DataArray 'v' has type 'String'"),
        ('format="ascii"', 'format="hex"', r"DataArray 'v' has format 'hex'"),
        (
            'NumberOfComponents="3"',
            'NumberOfComponents="three"',
            r"DataArray 'v' has NumberOfComponents 'three'; it must be an integer",
        ),
        ('Spacing="', 'Spacing="1 ', r"Spacing must be 3 finite numbers; got '1 0.25 0.5 1.5'"),
        ('<Piece Extent="0 4', '<Piece Extent="5 4', r"Extent '5 4 0 3 0 2' is empty"),
        ("</VTKFile>", "</VTK>", r"not a valid VTK XML file"),
        ("<VTKFile", "<VTKFile><Other/></VTKFile><X", r"not a valid VTK XML file"),
    ]:
        (tmp_path / "y.vti").write_text(text.replace(old, new))
        with pytest.raises(ValueError, match=r"y\.vti: " + message):
            load(tmp_path / "y.vti")
    (tmp_path / "z.vti").write_text('<?xml version="1.0"?><Other/>')
    with pytest.raises(ValueError, match=r"z\.vti: not a VTK XML file \(root element <Other>"):
        load(tmp_path / "z.vti")
    (tmp_path / "w.vti").write_text('<VTKFile type="ImageData"><PolyData/></VTKFile>')
    with pytest.raises(ValueError, match=r"w\.vti: VTKFile of type 'ImageData' has no <ImageData>"):
        load(tmp_path / "w.vti")


def test_vti_bad_binary(tmp_path):
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    text = write_vti(tmp_path / "b.vti", arrays, fmt="binary").read_text()
    start = text.index('format="binary">') + len('format="binary">\n')
    (tmp_path / "c.vti").write_text(text[:start] + "!!!!" + text[start + 4 :])
    with pytest.raises(ValueError, match=r"c\.vti: DataArray 'v': invalid base64 data"):
        load(tmp_path / "c.vti")
    (tmp_path / "d.vti").write_text(text[:start] + "A" + text[start:])
    with pytest.raises(ValueError, match=r"d\.vti: DataArray 'v': invalid base64 data"):
        load(tmp_path / "d.vti")
    (tmp_path / "e.vti").write_text(text[:start] + "AAA=" + text[text.index("\n</DataArray>") :])
    with pytest.raises(
        ValueError, match=r"e\.vti: DataArray 'v': the binary data header is truncated"
    ):
        load(tmp_path / "e.vti")
    raw = write_vti(tmp_path / "z.vti", arrays, fmt="appended", compress=True).read_bytes()
    # the first compressed block follows the header of (3 + 12 blocks of 64 bytes) UInt64 words
    marker = raw.index(b"_", raw.index(b"<AppendedData")) + 1 + 15 * 8
    (tmp_path / "f.vti").write_bytes(raw[:marker] + b"\x00\x00" + raw[marker + 2 :])
    with pytest.raises(ValueError, match=r"f\.vti: DataArray 'v': corrupt compressed block 0"):
        load(tmp_path / "f.vti")
    text = write_vti(tmp_path / "g.vti", arrays, fmt="ascii").read_text()
    start = text.index('format="ascii">\n') + len('format="ascii">\n')
    (tmp_path / "h.vti").write_text(text[:start] + "foo" + text[text.index(" ", start) :])
    with pytest.raises(ValueError, match=r"h\.vti: DataArray 'v': value 0 is 'foo', not a number"):
        load(tmp_path / "h.vti")
    appended_ascii = text.replace('format="ascii">', 'format="appended" offset="0">', 1)
    (tmp_path / "i.vti").write_text(appended_ascii)
    with pytest.raises(
        ValueError, match=r"i\.vti: DataArray 'v' is appended but the file has no AppendedData"
    ):
        load(tmp_path / "i.vti")


def test_vti_nonfinite_warning_names_the_file(tmp_path):
    data = _field()
    data[1, 2, 3, 0] = np.nan
    path = write_vti(tmp_path / "nan.vti", [("PointData", "v", data.reshape(-1, 3))], fmt="binary")
    with pytest.warns(lic3d.NonFiniteWarning, match=r"nan\.vti: 1 of 60 vectors"):
        field = load(path)
    assert field.n_nonfinite == 1 and np.all(field.data[1, 2, 3] == 0)


# -- legacy .vtk ---------------------------------------------------------------------------------
@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_vtk_round_trip_skips_other_attributes(tmp_path, binary):
    data = _field()
    n = data.shape[0] * data.shape[1] * data.shape[2]
    ncells = 2 * 3 * 4
    body = [
        f"DIMENSIONS {SHAPE[2]} {SHAPE[1]} {SHAPE[0]}",
        f"SPACING {' '.join(map(repr, SPACING))}",  # SPACING before ORIGIN
        "FIELD FieldData 1",
        "TIME 1 1 double",
        np.array([0.5]),
        f"ORIGIN {' '.join(map(repr, ORIGIN))}",
        f"CELL_DATA {ncells}",
        "VECTORS cellv float",
        np.ones((ncells, 3), np.float32),
        f"POINT_DATA {n}",
        "SCALARS p float 1",
        "LOOKUP_TABLE default",
        np.arange(n, dtype=np.float32),
        "SCALARS q int",
        "LOOKUP_TABLE my_table",
        np.arange(n, dtype=np.int32),
        "LOOKUP_TABLE my_table 2",
        np.array([0, 0, 0, 255, 255, 255, 255, 255], np.uint8)
        if binary
        else np.array([0, 0, 0, 1, 1, 1, 1, 1.0]),
        "COLOR_SCALARS rgb 3",
        np.zeros(3 * n, np.uint8) if binary else np.zeros(3 * n),
        "FIELD FieldData 2",
        "temperature 1 60 double",
        np.linspace(0, 1, n),
        "NULL_ARRAY",
        "VECTORS v float",
        data,
        "METADATA",
        "INFORMATION 1",
        "NAME L2_NORM_RANGE LOCATION vtkDataArray",
        "DATA 2 0 1",
        "",
        "NORMALS nrm double",
        np.ones((n, 3)),
        "TENSORS t float",
        np.zeros((n, 9), np.float32),
        "TEXTURE_COORDINATES tc 2 float",
        np.zeros((n, 2), np.float32),
    ]
    path = write_vtk(tmp_path / "f.vtk", body, binary=binary)
    field = load(path)
    _check(field, data)
    _check(load(path, array="nrm"), np.ones((*SHAPE, 3)))


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
@pytest.mark.parametrize("dtype", ["double", "int", "unsigned_char"])
def test_vtk_types(tmp_path, binary, dtype):
    np_type = {"double": np.float64, "int": np.int32, "unsigned_char": np.uint8}[dtype]
    data = np.clip(_field() * 10 + 20, 0, 255).astype(np_type)
    body = [*_geometry(), f"VECTORS velocity {dtype}", data]
    field = load(write_vtk(tmp_path / "t.vtk", body, binary=binary))
    _check(field, data.astype(np.float64 if dtype == "double" else np.float32))
    assert field.data.dtype == (np.float64 if dtype == "double" else np.float32)


def test_vtk_defaults_aspect_ratio_and_nan(tmp_path):
    data = _field()
    data[0, 0, 0, 2] = np.inf
    nz, ny, nx = SHAPE
    body = [f"DIMENSIONS {nx} {ny} {nz}", "ASPECT_RATIO 2 3 4", f"POINT_DATA {nx * ny * nz}"]
    body += ["VECTORS v float", data]
    with pytest.warns(lic3d.NonFiniteWarning, match=r"a\.vtk: 1 of 60 vectors"):
        field = load(write_vtk(tmp_path / "a.vtk", body))
    expected = data.copy()
    expected[0, 0, 0] = 0
    _check(field, expected, (2, 3, 4), (0, 0, 0))
    body = [f"DIMENSIONS {nx} {ny} {nz}", f"POINT_DATA {nx * ny * nz}", "VECTORS v float", _field()]
    _check(load(write_vtk(tmp_path / "b.vtk", body, binary=True)), _field(), (1, 1, 1), (0, 0, 0))


def test_vtk_negative_spacing_is_flipped(tmp_path):
    data = _field()
    body = [*_geometry(spacing=(-0.25, 0.5, 1.5)), "VECTORS v float", data]
    origin = np.array(ORIGIN) - np.array([4 * 0.25, 0, 0])
    _check(load(write_vtk(tmp_path / "n.vtk", body)), data[:, :, ::-1], SPACING, origin)


def test_vtk_array_choice(tmp_path):
    a, b = _field(seed=1), _field(seed=2)
    body = [*_geometry(), "VECTORS a float", a, "VECTORS b float", b]
    path = write_vtk(tmp_path / "two.vtk", body)
    with pytest.raises(
        ValueError,
        match=r"two\.vtk: 2 candidate vector arrays \(VECTORS a \(3 components\), VECTORS b",
    ):
        load(path)
    _check(load(path, array="b"), b)
    body = [*_geometry(), "FIELD f 2", f"a 3 {a[..., 0].size} float", a, "s 1 60 float", a[..., 0]]
    _check(load(write_vtk(tmp_path / "field.vtk", body, binary=True)), a)
    body = [*_geometry(), "SCALARS s float 3", "LOOKUP_TABLE default", a, "NORMALS n float", b]
    with pytest.raises(ValueError, match=r"2 candidate vector arrays \(SCALARS s .*NORMALS n"):
        load(write_vtk(tmp_path / "amb.vtk", body))


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_vtk_truncated(tmp_path, binary):
    data = _field().ravel()[:-2]
    path = write_vtk(tmp_path / "cut.vtk", [*_geometry(), "VECTORS v float", data], binary=binary)
    with pytest.raises(
        ValueError, match=r"cut\.vtk: line \d+: VECTORS v: expected 180 values, got 178"
    ):
        load(path)
    # too few values followed by another section: the keyword is not taken as a value
    body = [*_geometry(), "VECTORS v float", data, "SCALARS p float", "LOOKUP_TABLE default"]
    body.append(np.zeros(60, np.float32))
    path = write_vtk(tmp_path / "cut2.vtk", body)
    with pytest.raises(
        ValueError, match=r"cut2\.vtk: line \d+: VECTORS v: expected 180 values, got 178"
    ):
        load(path)


def test_vtk_errors(tmp_path):
    v = _field()
    good = [*_geometry(), "VECTORS v float", v]
    with pytest.raises(
        ValueError,
        match=r"g\.vtk: DATASET RECTILINEAR_GRID is not supported; "
        r"load reads DATASET STRUCTURED_POINTS",
    ):
        load(write_vtk(tmp_path / "g.vtk", good, dataset="RECTILINEAR_GRID"))
    with pytest.raises(ValueError, match=r"h\.vtk: not a legacy VTK file"):
        load(write_vtk(tmp_path / "h.vtk", good, first="# hello"))
    body = [*_geometry(), "SCALARS p float", "LOOKUP_TABLE default", v[..., 0]]
    with pytest.raises(
        ValueError,
        match=r"s\.vtk: no VECTORS \(or other 3-component array\) in POINT_DATA; "
        r"point arrays: SCALARS p \(1 component\)",
    ):
        load(write_vtk(tmp_path / "s.vtk", body))
    with pytest.raises(
        ValueError, match=r"s\.vtk: SCALARS p has 1 component; a vector field needs 3"
    ):
        load(tmp_path / "s.vtk", array="p")
    body = [*_geometry()[:3], "CELL_DATA 24", "VECTORS cv float", np.ones((24, 3))]
    with pytest.raises(
        ValueError,
        match=r"c\.vtk: the only vectors are CELL_DATA; load needs the vectors as POINT_DATA",
    ):
        load(write_vtk(tmp_path / "c.vtk", body))
    with pytest.raises(ValueError, match=r"c\.vtk: 'cv' is CELL_DATA"):
        load(tmp_path / "c.vtk", array="cv")
    with pytest.raises(
        ValueError, match=r"c\.vtk: no POINT_DATA array named 'w'; point arrays: none"
    ):
        load(tmp_path / "c.vtk", array="w")
    body = [*_geometry(n=59), "VECTORS v float", v]
    with pytest.raises(
        ValueError,
        match=r"n\.vtk: line 8: POINT_DATA 59 does not match DIMENSIONS \[5, 4, 3\] \(60 points\)",
    ):
        load(write_vtk(tmp_path / "n.vtk", body))
    cases = [
        ([*_geometry(), "VECTORS v bit", v], r"VECTORS v has data type 'bit'"),
        ([*_geometry(), "VECTORS v", v], r"VECTORS needs 2 arguments"),
        (
            [*_geometry(), "SCALARS p float", v[..., 0]],
            r"SCALARS p must be followed by LOOKUP_TABLE",
        ),
        ([*_geometry(), "WHATEVER 1", v], r"unexpected 'WHATEVER 1'"),
        (
            ["DIMENSIONS 5 4 x", *_geometry()[1:], "VECTORS v float", v],
            r"DIMENSIONS must be 3 finite numbers",
        ),
        (["DIMENSIONS 5 0 3", *_geometry()[1:], "VECTORS v float", v], r"DIMENSIONS must be >= 1"),
        ([*_geometry()[1:], "VECTORS v float", v], r"POINT_DATA comes before DIMENSIONS"),
        (["ORIGIN 0 0 nan", *good], r"ORIGIN must be 3 finite numbers"),
        ([*_geometry(), "FIELD f 2", "a 3 60 float", v], r"FIELD f is truncated"),
        ([*_geometry(), "FIELD f x"], r"FIELD arrays must be an integer"),
        (
            [*_geometry(), "SCALARS p float -1", "LOOKUP_TABLE default"],
            r"SCALARS components must be >= 0; got -1",
        ),
    ]
    for body, message in cases:
        with pytest.raises(ValueError, match=r"e\.vtk: (line \d+: )?" + message):
            load(write_vtk(tmp_path / "e.vtk", body))
    with pytest.raises(ValueError, match=r"e\.vtk: no DIMENSIONS line"):
        load(write_vtk(tmp_path / "e.vtk", ["ORIGIN 0 0 0"]))
    (tmp_path / "m.vtk").write_bytes(b"# vtk DataFile Version 2.0\ntitle\nHEX\n")
    with pytest.raises(
        ValueError, match=r"m\.vtk: line 3: the third line must be ASCII or BINARY; got 'HEX'"
    ):
        load(tmp_path / "m.vtk")
    (tmp_path / "d.vtk").write_bytes(
        b"# vtk DataFile Version 2.0\ntitle\nASCII\nDIMENSIONS 2 2 2\n"
    )
    with pytest.raises(ValueError, match=r"d\.vtk: line 4: expected 'DATASET STRUCTURED_POINTS'"):
        load(tmp_path / "d.vtk")
    body = [*_geometry(), "VECTORS v float", np.full(180, 1.0)]
    text = write_vtk(tmp_path / "x.vtk", body).read_text()
    text = text.replace("VECTORS v float\n1.0", "VECTORS v float\n1.0.0")
    (tmp_path / "x.vtk").write_text(text)
    with pytest.raises(ValueError, match=r"x\.vtk: VECTORS v: value 0 is '1\.0\.0', not a number"):
        load(tmp_path / "x.vtk")


# -- common ----------------------------------------------------------------------------------------
def test_path_errors(tmp_path):
    with pytest.raises(
        ValueError,
        match=r"f\.vtu: unknown file type '\.vtu'; load reads \.npy, \.npz, \.vti and \.vtk files",
    ):
        load(tmp_path / "f.vtu")
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    _check(load(write_vti(tmp_path / "UPPER.VTI", arrays)), _field())
    assert lic3d.io.SUFFIXES == (".npy", ".npz", ".vti", ".vtk")


# -- files are untrusted: OS errors, lying sizes, bombs, linear-time parsing ----------------------
@pytest.mark.parametrize("suffix", [".npy", ".npz", ".vti", ".vtk"])
def test_os_errors_are_oserrors_naming_the_file(tmp_path, suffix, monkeypatch):
    missing = str(tmp_path / f"missing{suffix}")
    with pytest.raises(FileNotFoundError, match=r"missing\.") as caught:
        load(missing)
    assert (caught.value.errno, caught.value.filename) == (errno.ENOENT, missing)
    folder = tmp_path / f"dir{suffix}"
    folder.mkdir()
    with pytest.raises(IsADirectoryError, match=r"dir\.") as caught:
        load(folder)
    assert (caught.value.errno, caught.value.filename) == (errno.EISDIR, str(folder))
    # an unreadable file (simulated: the tests may run as root, whom chmod does not stop)
    path = tmp_path / f"locked{suffix}"
    np.save(tmp_path / "f.npy", _field())
    path.write_bytes((tmp_path / "f.npy").read_bytes())
    real = {"builtins": builtins.open, "io": io.open, "os": os.open}

    def refuse(opener):
        def fake(file, *args, **kwargs):
            if os.fspath(file) == str(path):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), os.fspath(file))
            return opener(file, *args, **kwargs)

        return fake

    with monkeypatch.context() as patch:
        patch.setattr(builtins, "open", refuse(real["builtins"]))
        patch.setattr(io, "open", refuse(real["io"]))
        patch.setattr(os, "open", refuse(real["os"]))
        with pytest.raises(PermissionError, match=r"locked\.") as caught:
            load(path)
    assert (caught.value.errno, caught.value.filename) == (errno.EACCES, str(path))


def _refusal_peak(path, pattern: str) -> int:
    """Peak traced bytes while ``load(path)`` raises the ValueError ``pattern``."""

    def call():
        with pytest.raises(ValueError, match=pattern):
            load(path)

    return _peak_bytes(call)


def _peak_bytes(call) -> int:
    """Peak memory traced while ``call()`` runs."""
    tracemalloc.start()
    try:
        call()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


BOMB = 1 << 23  # 8 MiB of zeros: a 2x2x2 grid of Float32 vectors needs 96 bytes


@pytest.mark.parametrize("fmt", ["binary", "appended"])
@pytest.mark.parametrize("compressor", ["vtkZLibDataCompressor", "vtkLZMADataCompressor"])
def test_vti_compressed_block_is_inflated_no_further_than_its_header_says(
    tmp_path, fmt, compressor
):
    if compressor == "vtkZLibDataCompressor":
        bomb = zlib.compress(bytes(BOMB))
    else:  # preset 0: a 256 KiB dictionary (the decoder allocates what the stream asks for)
        bomb = lzma.compress(bytes(BOMB), preset=0)
    assert len(bomb) < BOMB // 500
    xml, appended = compressed_array([1, 96, 0, len(bomb)], bomb, fmt)
    path = small_vti(tmp_path / "bomb.vti", xml, compressor=compressor, appended=appended)

    def call():
        with pytest.raises(
            ValueError, match=r"bomb\.vti: DataArray 'v': compressed block 0 holds more than 96 "
        ):
            load(path)

    assert _peak_bytes(call) < BOMB // 8


def test_vti_compressed_array_is_not_allocated_before_its_blocks_inflate(tmp_path):
    """A 500-byte file whose grid and header agree on 3 TiB (3 blocks of 1 TiB, each 26 bytes
    of zlib) fails at block 0, having allocated only what that block inflates to. The grid's
    size is the file's claim: inflating into a buffer of that size made first raised
    MemoryError. (A buffer that grows costs no physical memory for its spare capacity: the
    peak resident size of loading a compressed .vti is that of a .npy of the same data.)"""
    body = zlib.compress(bytes(16))
    xml, _ = compressed_array([3, 1 << 40, 0, *[len(body)] * 3], body * 3)
    nx = (3 << 40) // 12
    path = small_vti(
        tmp_path / "t.vti", xml, extent=f"0 {nx - 1} 0 0 0 0", compressor="vtkZLibDataCompressor"
    )
    assert path.stat().st_size < 600

    assert (
        _refusal_peak(
            path,
            r"t\.vti: DataArray 'v': compressed block 0 holds 16 bytes; its header says "
            r"1099511627776$",
        )
        < 1 << 20
    )


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (
            [1, 1 << 40, 0],
            r"expected 24 values \(96 bytes\); its compression header describes 1099511627776 "
            r"bytes \(1 block of 1099511627776 bytes, the last of 1099511627776\)",
        ),
        (
            [2**32 - 1, 1, 0],
            r"expected 24 values \(96 bytes\); its compression header describes 4294967295 bytes "
            r"\(4294967295 blocks of 1 bytes, the last of 1\)",
        ),
        ([2**64 - 1, 2**63, 5], r"expected 24 values \(96 bytes\); .* describes \d{39} bytes"),
        ([1, 64, 96], r"its compression header says the last block holds 96 bytes, more than "),
    ],
    ids=["block-size", "many-blocks", "overflow", "last-block"],
)
def test_vti_compression_header_is_checked_before_inflating(tmp_path, words, message):
    bomb = zlib.compress(bytes(BOMB))
    xml, _ = compressed_array([*words, len(bomb)], bomb)
    path = small_vti(tmp_path / "h.vti", xml, compressor="vtkZLibDataCompressor")

    def call():
        with pytest.raises(ValueError, match=r"h\.vti: DataArray 'v': " + message):
            load(path)

    assert _peak_bytes(call) < BOMB // 8


def test_vti_appended_offset_beyond_the_data(tmp_path):
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    raw = write_vti(tmp_path / "a.vti", arrays, fmt="appended").read_bytes()
    (tmp_path / "o.vti").write_bytes(raw.replace(b'offset="0"', b'offset="99999999999"'))
    with pytest.raises(
        ValueError,
        match=r"o\.vti: DataArray 'v': offset 99999999999 is beyond the end of the appended "
        r"data \(\d+ bytes\)",
    ):
        load(tmp_path / "o.vti")


@pytest.mark.parametrize(
    ("extent", "message"),
    [
        ("0 99999999999999999999 0 1 0 1", r"Extent values must be integers from -2\*\*63 to "),
        ("-99999999999999999999 0 0 1 0 1", r"Extent values must be integers from -2\*\*63 to "),
        # 2**63 nodes on x: not empty, and exact
        (
            "0 9223372036854775807 0 1 0 1",
            r"DataArray 'v': expected 110680464442257309696 values, got 24",
        ),
        (
            "0 4294967295 0 4294967295 0 0",
            r"DataArray 'v': expected 55340232221128654848 values, got 24",
        ),
    ],
)
def test_vti_extent_is_exact(tmp_path, extent, message):
    values = " ".join(["1"] * 24)
    text = small_vti(
        tmp_path / "e.vti",
        f'<DataArray type="Float32" Name="v" NumberOfComponents="3">{values}</DataArray>',
    ).read_text()
    (tmp_path / "e.vti").write_text(text.replace('Extent="0 1 0 1 0 1"', f'Extent="{extent}"'))
    with pytest.raises(ValueError, match=r"e\.vti: " + message):
        load(tmp_path / "e.vti")


def test_vti_comment_or_cdata_mentioning_appended_data(tmp_path):
    data = _field()
    arrays = [("PointData", "v", data.reshape(-1, 3))]
    for fmt in ("binary", "appended"):
        raw = write_vti(tmp_path / "c.vti", arrays, fmt=fmt).read_bytes()
        raw = raw.replace(
            b"<ImageData",
            b"<!-- written before the <AppendedData> block --><ImageData",
            1,
        ).replace(b"<CellData>", b"<CellData><![CDATA[<AppendedData>]]>", 1)
        (tmp_path / "c.vti").write_bytes(raw)
        _check(load(tmp_path / "c.vti"), data)


def test_vti_doctype_is_refused(tmp_path):
    arrays = [("PointData", "v", _field().reshape(-1, 3))]
    text = write_vti(tmp_path / "d.vti", arrays).read_text()
    laughs = '<!DOCTYPE VTKFile [<!ENTITY a "v">]>\n<VTKFile'
    text = text.replace("<VTKFile", laughs, 1).replace('Name="v"', 'Name="&a;"')
    (tmp_path / "d.vti").write_text(text)
    with pytest.raises(ValueError, match=r"d\.vti: the file has a DOCTYPE declaration"):
        load(tmp_path / "d.vti")


def test_vti_ascii_too_many_values_counted_without_a_token_list(tmp_path):
    extra = 400_000
    values = " ".join(["1"] * 24) + " 10" * extra
    path = small_vti(
        tmp_path / "t.vti",
        f'<DataArray type="Float32" Name="v" NumberOfComponents="3">{values}</DataArray>',
    )

    assert (
        _refusal_peak(
            path,
            rf"t\.vti: DataArray 'v': expected 24 values, got "
            rf"{24 + extra}$",
        )
        < 6 * path.stat().st_size
    )


def test_messages_show_at_most_a_line_of_the_file(tmp_path):
    values = " ".join(["1"] * 24)
    text = small_vti(
        tmp_path / "m.vti",
        f'<DataArray type="Float32" Name="v" NumberOfComponents="3">{values}</DataArray>',
    ).read_text()
    (tmp_path / "m.vti").write_text(text.replace('Extent="0 1', 'Extent="0 ' + "7" * 100_000))
    with pytest.raises(ValueError, match=r"m\.vti: Extent must be 6 finite numbers") as caught:
        load(tmp_path / "m.vti")
    assert len(str(caught.value)) < 300
    body = [*_geometry(), "VECTORS v float", _field(), "FIELD f " + "x" * 100_000]
    with pytest.raises(ValueError, match=r"l\.vtk: line \d+: FIELD arrays must be an integer") as c:
        load(write_vtk(tmp_path / "l.vtk", body))
    assert len(str(c.value)) < 300


def test_messages_list_a_few_arrays_of_a_file(tmp_path):
    np.savez(tmp_path / "k.npz", **{f"p{i}": np.zeros(2) for i in range(20)})
    with pytest.raises(
        ValueError, match=r"k\.npz: no vector data: .*keys \['p0', .*'p7', \.\.\. \(12 more\)\]$"
    ):
        load(tmp_path / "k.npz")
    arrays = [("PointData", f"p{i}", np.zeros(60, np.float32)) for i in range(20)]
    with pytest.raises(
        ValueError, match=r"a\.vti: no 3-component .* 'p7' \(1 component\), \.\.\. \(12 more\)$"
    ):
        load(write_vti(tmp_path / "a.vti", arrays, vectors=None))
    body = [*_geometry()]
    for i in range(20):
        body += [f"SCALARS p{i} float", "LOOKUP_TABLE default", np.zeros(60)]
    with pytest.raises(
        ValueError, match=r"l\.vtk: no VECTORS .* SCALARS p7 \(1 component\), \.\.\. \(12 more\)$"
    ):
        load(write_vtk(tmp_path / "l.vtk", body))


LIE = (10**5, 10**5, 10**5, 3)  # 1.2e16 bytes of float32


def test_npy_header_claiming_more_than_the_file_holds(tmp_path):
    path = tmp_path / "lie.npy"
    path.write_bytes(npy_bytes(LIE, data=bytes(96)))
    assert path.stat().st_size < 300
    with pytest.raises(
        ValueError,
        match=r"lie\.npy: the header claims an array of shape \(100000, 100000, 100000, 3\) and "
        r"dtype float32 \(12000000000000000 bytes\), but the file holds 96 bytes of data",
    ):
        load(path)


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_npz_member_claiming_more_than_it_holds(tmp_path, compression):
    path = tmp_path / "lie.npz"
    with zipfile.ZipFile(path, "w", compression) as archive:
        archive.writestr("velocity.npy", npy_bytes(LIE, data=bytes(96)))
    with pytest.raises(
        ValueError,
        match=r"lie\.npz: key 'velocity': the header claims an array of shape \(100000, 100000, "
        r"100000, 3\) and dtype float32 \(12000000000000000 bytes\), but the member holds 96 "
        r"bytes of data",
    ):
        load(path)


def test_npz_deflated_member_is_read_no_further_than_its_array(tmp_path):
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("velocity.npy", npy_bytes((2, 2, 2, 3), data=bytes(BOMB)))
    assert path.stat().st_size < BOMB // 500
    peak = _peak_bytes(lambda: _check(load(path), np.zeros((2, 2, 2, 3)), (1, 1, 1), (0, 0, 0)))
    assert peak < BOMB // 8


@pytest.mark.parametrize("key", ["spacing", "origin"])
def test_npz_geometry_member_is_checked_before_it_is_read(tmp_path, key):
    """A small archive whose spacing (or origin) inflates to 8 MiB is refused from its header."""
    path = tmp_path / "g.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("velocity.npy", npy_bytes((2, 2, 2, 3), data=bytes(96)))
        archive.writestr(f"{key}.npy", npy_bytes((BOMB // 4,), data=bytes(BOMB)))
    assert path.stat().st_size < BOMB // 500

    assert (
        _refusal_peak(
            path,
            rf"g\.npz: key '{key}' must hold 3 numbers \(x, y, z\) or one for every axis; "
            rf"its header gives shape \({BOMB // 4},\) and dtype float32$",
        )
        < 1 << 20
    )


def test_npz_other_zip_methods_and_non_zip_files(tmp_path):
    path = tmp_path / "b.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_BZIP2) as archive:
        archive.writestr("velocity.npy", npy_bytes((2, 2, 2, 3), data=bytes(96)))
    with pytest.raises(
        ValueError,
        match=r"b\.npz: key 'velocity' is compressed with zip method 12; load reads members "
        r"stored or deflated",
    ):
        load(path)
    (tmp_path / "t.npz").write_bytes(b"just some text, not a zip archive")
    with pytest.raises(
        ValueError, match=r"t\.npz: not a \.npz file \(a zip archive of \.npy arrays; File is not"
    ):
        load(tmp_path / "t.npz")
    with zipfile.ZipFile(tmp_path / "r.npz", "w") as archive:
        archive.writestr("velocity.npy", b"raw bytes, not an array")
    with pytest.raises(ValueError, match=r"r\.npz: cannot read key 'velocity' \("):
        load(tmp_path / "r.npz")


def test_npy_version_2_and_fortran_order(tmp_path):
    data = _field()
    out = io.BytesIO()
    header = {"descr": "<f4", "fortran_order": False, "shape": data.shape}
    np.lib.format.write_array_header_2_0(out, header)
    (tmp_path / "v2.npy").write_bytes(out.getvalue() + data.tobytes())
    _check(load(tmp_path / "v2.npy"), data, (1, 1, 1), (0, 0, 0))
    np.save(tmp_path / "f.npy", np.asfortranarray(data))
    np.savez_compressed(tmp_path / "f.npz", velocity=np.asfortranarray(data))
    for name in ("f.npy", "f.npz"):
        _check(load(tmp_path / name), data, (1, 1, 1), (0, 0, 0))


def test_big_endian_float64_stays_float64(tmp_path):
    data = _field(dtype=np.float64).astype(">f8")
    np.save(tmp_path / "b.npy", data)
    np.savez(tmp_path / "b.npz", velocity=data)
    np.savez(tmp_path / "c.npz", vx=data[..., 0], vy=data[..., 1], vz=data[..., 2])
    for name in ("b.npy", "b.npz", "c.npz"):
        field = load(tmp_path / name)
        assert field.data.dtype == np.float64, name
        _check(field, data.astype(np.float64), (1, 1, 1), (0, 0, 0))


@pytest.mark.parametrize(
    ("dims", "points", "message"),
    [
        (
            "2305843009213693953 8 1",
            8,
            r"POINT_DATA 8 does not match DIMENSIONS \[2305843009213693953, 8, 1\] "
            r"\(18446744073709551624 points\)",
        ),
        (
            "99999999999999999999 1 1",
            8,
            r"POINT_DATA 8 does not match DIMENSIONS \[99999999999999999999, 1, 1\]",
        ),
    ],
)
def test_vtk_dimensions_are_exact(tmp_path, dims, points, message):
    body = [f"DIMENSIONS {dims}", f"POINT_DATA {points}", "VECTORS v float", np.ones(3 * points)]
    with pytest.raises(ValueError, match=r"d\.vtk: line \d+: " + message):
        load(write_vtk(tmp_path / "d.vtk", body))


def _many_arrays_vtk(path, n: int, binary: bool):
    body = [*_geometry(shape=(2, 2, 2)), "VECTORS v float", np.ones(24, np.float32)]
    body.append(f"FIELD f {n}")
    for i in range(n):
        body += [f"array_with_a_rather_long_name_{i:08d} 1 1 float", np.array([0.5], np.float32)]
    return write_vtk(path, body, binary=binary)


class _Scanned(bytes):
    """A file's bytes that count what a parser scans in ``scanned[0]``: a slice its length, find
    up to what it finds, count its range; compiled patterns are counted by :func:`_counting`.
    Any other method raises, so that a new way of scanning the file must be counted here."""

    scanned: ClassVar[list[int]] = [0]

    def __getitem__(self, key):
        if isinstance(key, slice):
            start, stop, _ = key.indices(len(self))
            _Scanned.scanned[0] += max(0, stop - start)
        return bytes.__getitem__(self, key)

    def find(self, sub, start=0, end=None):
        end = len(self) if end is None else end
        found = bytes.find(self, sub, start, end)
        _Scanned.scanned[0] += (found + len(sub) if found >= 0 else end) - start
        return found

    def count(self, sub, start=0, end=None):
        end = len(self) if end is None else end
        _Scanned.scanned[0] += max(0, end - start)
        return bytes.count(self, sub, start, end)

    def __getattribute__(self, attr):
        if not attr.startswith("__") and attr not in ("find", "count"):
            raise AssertionError(f"the parser calls .{attr} on the file's bytes: count it here")
        return object.__getattribute__(self, attr)


class _CountedPattern:
    """A compiled pattern whose searches of _Scanned bytes count what they scan."""

    def __init__(self, pattern: re.Pattern) -> None:
        self.pattern = pattern

    def search(self, string, pos=0, endpos=sys.maxsize):
        found = self.pattern.search(string, pos, endpos)
        if isinstance(string, _Scanned):
            _Scanned.scanned[0] += (found.end() if found else min(endpos, len(string))) - pos
        return found

    def __getattr__(self, attr):
        raise AssertionError(f"the parser calls pattern.{attr}: count it here")


def _counting(monkeypatch, *modules) -> list[int]:
    """Make the readers of ``modules`` read _Scanned bytes and count their patterns' scans."""
    for module in modules:
        for key, value in vars(module).items():
            if isinstance(value, re.Pattern):
                monkeypatch.setattr(module, key, _CountedPattern(value))
    read_all = _common._read_all
    monkeypatch.setattr(lic3d.io.vtk, "_read_all", lambda *args: _Scanned(read_all(*args)))
    _Scanned.scanned[0] = 0
    return _Scanned.scanned


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_vtk_parsing_scans_each_byte_a_few_times(tmp_path, monkeypatch, binary):
    """Linear time, counted: the bytes the parser scans (slices, finds, counts, searches) are a
    few times the file's size, for 100 or 10000 arrays (re-scanning the rest of the file or the
    lines before at every array, as before, scans ~5000 times the file for 10000 arrays)."""
    for n in (100, 10_000):
        path = _many_arrays_vtk(tmp_path / f"{n}.vtk", n, binary)
        scanned = _counting(monkeypatch, lic3d.io.vtk, _common)
        _check(load(path), np.ones((2, 2, 2, 3)), SPACING, ORIGIN)
        size = path.stat().st_size
        assert size < scanned[0] < 4 * size, (n, scanned[0], size)


@pytest.mark.parametrize("kind", ["str", "bytes"])
def test_words_are_split_and_counted_like_split_across_pieces(monkeypatch, kind):
    """The one word splitter of the readers (.vtk values, .vti ascii arrays) agrees with
    str.split / bytes.split when its pieces cut the text everywhere."""
    monkeypatch.setattr(_common, "_PIECE", 5)
    rng = np.random.default_rng(3)
    # "\x1c" and "\u3000" are spaces to str.split and not to bytes.split (nor in UTF-8)
    alphabet = [
        "a",
        "bb",
        "1.5e3",
        "nan",
        " ",
        "\t",
        "\n",
        "\r\n",
        "\x0b",
        "\x0c",
        "\x1c",
        "\u3000",
    ]
    for _ in range(400):
        text = "".join(rng.choice(alphabet, size=rng.integers(0, 40)))
        if kind == "bytes":
            text = text.encode()
        pos = int(rng.integers(0, len(text) + 1))
        stop = int(rng.integers(pos, len(text) + 1))
        count = int(rng.integers(0, 12))
        words, keep = text[pos:stop].split(), []
        end, got = _common._split_words(text, pos, count, stop=stop, keep=keep)
        assert got == min(count, len(words)), (text, pos, stop, count)
        assert keep == words[:got]
        assert pos <= end <= stop
        assert text[pos:end].split() == words[:got] and text[end:stop].split() == words[got:]
        assert _common._count_words(text, pos, stop) == len(words)


def test_vtk_skipped_arrays_are_not_kept_as_tokens(tmp_path):
    body = [*_geometry(shape=(2, 2, 2)), "VECTORS v float", np.ones(24)]
    body += ["FIELD f 1", f"big 1 {300_000} float", np.full(300_000, 10.0)]
    path = write_vtk(tmp_path / "s.vtk", body)
    peak = _peak_bytes(lambda: load(path))
    assert peak < 4 * path.stat().st_size


def test_mutated_files_raise_value_errors_only(tmp_path):
    """Seeded random edits of a file of each format and encoding: load returns a field or
    raises ValueError, nothing else (no MemoryError, OverflowError, TypeError, zlib.error...)."""
    shape = (2, 3, 4)
    data = _field(shape=shape)
    arrays = [("PointData", "v", data.reshape(-1, 3)), ("PointData", "p", np.ones(24, "f4"))]
    seeds = [(".vti", write_vti(tmp_path / "s.vti", arrays, shape=shape, **enc).read_bytes())
             for enc in ENCODINGS]  # fmt: skip
    body = [*_geometry(shape=shape), "SCALARS p float", "LOOKUP_TABLE default", np.ones(24)]
    for binary in (False, True):
        vtk = write_vtk(tmp_path / "s.vtk", [*body, "VECTORS v float", data], binary=binary)
        seeds.append((".vtk", vtk.read_bytes()))
    np.save(tmp_path / "s.npy", data)
    np.savez(tmp_path / "s.npz", velocity=data, spacing=(1, 2, 3))
    np.savez_compressed(tmp_path / "c.npz", vx=data[..., 0], vy=data[..., 1], vz=data[..., 2])
    seeds += [
        (p.suffix, p.read_bytes()) for p in map(tmp_path.joinpath, ["s.npy", "s.npz", "c.npz"])
    ]
    inserts = [
        b"0",
        b"9" * 25,
        b"-1",
        b"=",
        b"<",
        b"_",
        b" ",
        b"\n",
        b"\xff",
        b"4294967295",
        b"nan",
    ]
    rng = np.random.default_rng(7)
    for i in range(1500):
        suffix, raw = seeds[i % len(seeds)]
        path = tmp_path / f"m{suffix}"
        path.write_bytes(_mutated(raw, rng, inserts))
        _load_or_value_error(path)


def _mutated(raw: bytes, rng, inserts) -> bytes:
    """``raw`` with 1 to 3 random byte changes, insertions (of ``inserts``) or deletions."""
    raw = bytearray(raw)
    for _ in range(int(rng.integers(1, 4))):
        pos = int(rng.integers(len(raw)))
        op = rng.integers(3)
        if op == 0:
            raw[pos] = int(rng.integers(256))
        elif op == 1:
            raw[pos:pos] = inserts[rng.integers(len(inserts))]
        else:
            del raw[pos : pos + int(rng.integers(1, 16))]
    return bytes(raw)


def _load_or_value_error(path) -> None:
    """``load(path)``: it may refuse the file with a ValueError, nothing else."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NonFiniteWarning, numpy's Python 2 header warning
        try:
            load(path)
        except ValueError:
            pass


# -- reading straight into the array: VTK's layout, small pieces, no copies -----------------------
VTK_ENCODINGS = ["raw", "zlib", "base64", "base64-zlib", "appended-base64", "lzma"]


def vtk_style_vti(path, data, encoding, *, block_size=64, extra=True):
    """Write ``data`` (nz, ny, nx, 3) float32 as ``vtkXMLImageDataWriter`` of VTK 9 lays a file
    out: header_type UInt32, version 0.1, indentation, an ``InformationKey`` after an inline
    array's text, appended data after a newline and spaces. ``encoding``: ``raw`` or ``zlib``
    (appended raw), ``base64`` or ``base64-zlib`` (inline binary), ``appended-base64``, ``lzma``
    (appended raw, preset 0: the decoder of each block allocates a dictionary of 256 KiB, not
    the 8 MiB of VTK's default level). ``extra`` puts a scalar array before the vectors (to be
    skipped)."""
    nz, ny, nx = data.shape[:3]
    compressor = {
        "zlib": zlib.compress,
        "base64-zlib": zlib.compress,
        "lzma": lambda block: lzma.compress(block, preset=0),  # a 256 KiB dictionary
    }
    compress = compressor.get(encoding)
    arrays = [("s", np.arange(nx * ny * nz, dtype=np.float32), 1)] if extra else []
    arrays.append(("v", np.asarray(data, np.float32), 3))
    info = (
        '\n          <InformationKey name="L2_NORM_RANGE" location="vtkDataArray" length="2">\n'
        '            <Value index="0">\n              0.5\n            </Value>\n'
        '            <Value index="1">\n              2.5\n            </Value>\n'
        "          </InformationKey>\n        "
    )
    elements, appended = [], b""
    for name, values, ncomp in arrays:
        payload = values.astype("<f4").tobytes()
        if compress is None:
            head, body = np.array([len(payload)], "<u4").tobytes(), payload
        else:
            pieces = [payload[i : i + block_size] for i in range(0, len(payload), block_size)]
            packed = [compress(p) for p in pieces]
            words = [len(pieces), block_size, len(payload) % block_size, *map(len, packed)]
            head, body = np.array(words, "<u4").tobytes(), b"".join(packed)
        tag = (
            f'<DataArray type="Float32" Name="{name}" NumberOfComponents="{ncomp}" '
            f'RangeMin="0.5" RangeMax="2.5"'
        )
        if encoding.startswith("base64"):
            text = (
                base64.b64encode(head + body)
                if compress is None
                else (base64.b64encode(head) + base64.b64encode(body))
            )
            elements.append(f'{tag} format="binary">\n          {text.decode()}{info}</DataArray>')
            continue
        offset = f'offset="{len(appended)}"' + " " * 19  # VTK pads it to be rewritten
        elements.append(f'{tag} format="appended" {offset}>{info}</DataArray>')
        if encoding == "appended-base64":
            appended += base64.b64encode(head + body)
        else:
            appended += head + body
    attrs = 'type="ImageData" version="0.1" byte_order="LittleEndian" header_type="UInt32"'
    if compress is not None:
        name = "vtkLZMADataCompressor" if encoding == "lzma" else "vtkZLibDataCompressor"
        attrs += f' compressor="{name}"'
    extent = f"0 {nx - 1} 0 {ny - 1} 0 {nz - 1}"
    xml = (
        f'<?xml version="1.0"?>\n<VTKFile {attrs}>\n'
        f'  <ImageData WholeExtent="{extent}" Origin="{" ".join(map(repr, ORIGIN))}" '
        f'Spacing="{" ".join(map(repr, SPACING))}" Direction="1 0 0 0 1 0 0 0 1">\n'
        f'    <Piece Extent="{extent}">\n      <PointData Vectors="v">\n        '
        + "\n        ".join(elements)
        + "\n      </PointData>\n      <CellData>\n      </CellData>\n    </Piece>\n"
        "  </ImageData>\n"
    ).encode()
    if appended:
        encoded = "base64" if encoding == "appended-base64" else "raw"
        xml += f'  <AppendedData encoding="{encoded}">\n   _'.encode() + appended
        xml += b"\n  </AppendedData>\n"
    path.write_bytes(xml + b"</VTKFile>\n")
    return path


def _threads(monkeypatch, workers: int) -> None:
    """Inflate zlib arrays of any size on ``workers`` threads."""
    monkeypatch.setattr(lic3d.io.vti, "_WORKERS", workers)
    monkeypatch.setattr(lic3d.io.vti, "_PARALLEL_MIN", 0)


@pytest.mark.parametrize("workers", [1, 2], ids=lambda w: f"{w}thread")
@pytest.mark.parametrize("encoding", VTK_ENCODINGS)
@pytest.mark.parametrize("piece", [None, 1, 5, 64, 1000], ids=lambda p: f"piece{p}")
def test_vti_as_vtk_writes_it_is_read_in_any_pieces(
    tmp_path, monkeypatch, encoding, piece, workers
):
    """The data read are those written, whatever the size of the pieces the file is read,
    decoded and inflated in (base64 groups, padded encodings and compressed blocks cut
    anywhere; the XML parser fed a few bytes at a time, skipping the text of the array 's'),
    on one thread or several."""
    _threads(monkeypatch, workers)
    if piece is not None:
        monkeypatch.setattr(lic3d.io.vti, "_CHUNK", piece)
        monkeypatch.setattr(lic3d.io.vti, "_XML_PIECE", 16)
    data = _field(shape=(6, 7, 8), seed=4)
    path = vtk_style_vti(tmp_path / "v.vti", data, encoding)
    _check(load(path), data)
    _check(load(path, array="v"), data)


@pytest.mark.parametrize("workers", [1, 2], ids=lambda w: f"{w}thread")
def test_vti_block_errors_come_in_the_order_of_the_blocks(tmp_path, monkeypatch, workers):
    """With blocks inflated on several threads, the error is still that of the first bad block
    (block 3 inflates to too few bytes, block 30 is not zlib at all), as on one thread."""
    _threads(monkeypatch, workers)
    monkeypatch.setattr(lic3d.io.vti, "_CHUNK", 1000)  # tasks of a few blocks
    data = _field(shape=(4, 8, 8), seed=10)  # 3072 bytes: 48 blocks of 64
    raw = vtk_style_vti(tmp_path / "b.vti", data, "zlib", extra=False).read_bytes()
    start = raw.index(b"_", raw.index(b"<AppendedData")) + 1
    words = np.frombuffer(raw[start : start + 4 * 3], "<u4").tolist()
    sizes = np.frombuffer(raw[start + 12 : start + 12 + 4 * words[0]], "<u4").tolist()
    offsets = np.cumsum([start + 12 + 4 * words[0], *sizes]).tolist()
    short = zlib.compress(bytes(10))
    assert len(short) < sizes[3]  # padded to its size: the stream ends before its bytes do
    edited = bytearray(raw)
    edited[offsets[3] : offsets[4]] = short.ljust(sizes[3], b"\0")
    edited[offsets[30] : offsets[31]] = b"\xff" * sizes[30]
    (tmp_path / "e.vti").write_bytes(bytes(edited))
    with pytest.raises(
        ValueError, match=r"e\.vti: DataArray 'v': compressed block 3 holds 10 bytes; its header "
    ):
        load(tmp_path / "e.vti")
    edited[offsets[3] : offsets[4]] = raw[offsets[3] : offsets[4]]
    (tmp_path / "e.vti").write_bytes(bytes(edited))
    with pytest.raises(ValueError, match=r"e\.vti: DataArray 'v': corrupt compressed block 30 "):
        load(tmp_path / "e.vti")


@pytest.mark.parametrize("compress", [False, True], ids=["plain", "zlib"])
def test_vti_base64_in_wrapped_lines(tmp_path, monkeypatch, compress):
    """Base64 text in lines of 76 characters (as other writers wrap it) is read whatever the
    pieces; a truncated one says how many values it holds, exactly, however much whitespace."""
    monkeypatch.setattr(lic3d.io.vti, "_CHUNK", 50)
    data = _field(seed=5)
    arrays = [("PointData", "v", data.reshape(-1, 3))]
    path = write_vti(tmp_path / "w.vti", arrays, fmt="binary", compress=compress)
    text = path.read_text()
    start = text.index('format="binary">\n') + len('format="binary">\n')
    stop = text.index("\n</DataArray>")
    encoded = text[start:stop]
    wrapped = "\n".join(encoded[i : i + 76] for i in range(0, len(encoded), 76))
    path.write_text(text[:start] + wrapped + text[stop:])
    _check(load(path), data)
    if not compress:
        cut = base64.b64encode(base64.b64decode(encoded)[:-8]).decode()
        path.write_text(text[:start] + cut[:100] + " " * 5000 + cut[100:] + text[stop:])
        with pytest.raises(
            ValueError,
            match=r"w\.vti: DataArray 'v' is truncated: expected 180 values \(720 bytes, says its "
            r"header\), got 178$",
        ):
            load(path)


def _reader_array(monkeypatch, suffix: str) -> list:
    """Record the array the reader of ``suffix`` returns to load."""
    got: list = []
    reader = lic3d.io._READERS[suffix]

    def record(*args):
        result = reader(*args)
        got.append(result[0])
        return result

    monkeypatch.setitem(lic3d.io._READERS, suffix, record)
    return got


def _files_of_each_kind(tmp_path, data):
    """A file of each reader and binary encoding holding ``data``, with its spacing and origin."""
    files = [
        (vtk_style_vti(tmp_path / f"{e}.vti", data, e), SPACING, ORIGIN) for e in VTK_ENCODINGS
    ]
    np.save(tmp_path / "f.npy", data.astype(">f4"))
    np.savez(tmp_path / "f.npz", velocity=data)
    files += [(tmp_path / "f.npy", 1, 0), (tmp_path / "f.npz", 1, 0)]
    for binary in (False, True):
        body = [*_geometry(shape=data.shape[:3]), "VECTORS v float", data]
        files.append((write_vtk(tmp_path / f"{binary}.vtk", body, binary=binary), SPACING, ORIGIN))
    return files


def test_load_hands_the_array_it_reads_to_the_field(tmp_path, monkeypatch):
    """The field adopts the array the reader made (VectorField(copy=False)): no copy."""
    data = _field(shape=(4, 5, 6), seed=6)
    for path, spacing, origin in _files_of_each_kind(tmp_path, data):
        got = _reader_array(monkeypatch, path.suffix)
        field = load(path)
        _check(field, data, spacing, origin)
        assert np.shares_memory(field.data, got[-1]), path.name


@pytest.mark.parametrize("encoding", [*VTK_ENCODINGS, "raw big-endian", "npy", "npy big-endian"])
def test_load_makes_no_copy_of_the_data(tmp_path, monkeypatch, encoding):
    """Loading a 64^3 field (3 MiB) allocates the array once: at its peak, load holds what
    VectorField(copy=False) itself needs for it plus at most 10% of its size and 1 MiB (the
    pieces in flight). Reading the whole file, decoding or inflating it whole, byte-swapping
    into a new array or copying the result holds it twice."""
    monkeypatch.setattr(lic3d.io.vti, "_CHUNK", 1 << 16)
    data = _field(shape=(64, 64, 64), seed=7)
    if encoding.startswith("npy"):
        path = tmp_path / "f.npy"
        np.save(path, data.astype(">f4") if "big" in encoding else data)
    elif encoding == "raw big-endian":
        arrays = [("PointData", "v", data.reshape(-1, 3))]
        path = write_vti(
            tmp_path / "f.vti", arrays, shape=data.shape[:3], fmt="appended", order=">"
        )
    else:
        path = vtk_style_vti(tmp_path / "f.vti", data, encoding, block_size=1 << 15, extra=False)
    mine = data.copy()
    field_alone = _peak_bytes(lambda: lic3d.VectorField(mine, copy=False))
    fields: list = []
    peak = _peak_bytes(lambda: fields.append(load(path)))
    np.testing.assert_array_equal(fields[0].data, data)
    assert peak < data.nbytes * 1.1 + field_alone + (1 << 20), (peak / data.nbytes, field_alone)


def test_vti_zlib_array_falls_back_to_a_growing_buffer(tmp_path, monkeypatch):
    """When the array cannot be allocated at the size its header gives (MemoryError: more
    address space than the system grants), its blocks are inflated into a growing buffer."""
    data = _field(shape=(6, 7, 8), seed=8)
    path = vtk_style_vti(tmp_path / "z.vti", data, "zlib", extra=False)
    empty = np.empty

    def refuse(shape, dtype=float, *args, **kwargs):
        if shape == data.size:
            raise MemoryError
        return empty(shape, dtype, *args, **kwargs)

    monkeypatch.setattr(np, "empty", refuse)
    _check(load(path), data)


@pytest.mark.parametrize(("piece", "workers"), [(7, 1), (300, 2)])
def test_mutated_vti_files_read_in_small_pieces_raise_value_errors_only(
    tmp_path, monkeypatch, piece, workers
):
    """The corruption fuzz of the readers, for .vti files as VTK writes them, read a few bytes
    at a time (pieces cut base64 groups, headers and blocks), blocks inflated on one thread or
    several."""
    _threads(monkeypatch, workers)
    monkeypatch.setattr(lic3d.io.vti, "_CHUNK", piece)
    monkeypatch.setattr(lic3d.io.vti, "_XML_PIECE", 16)
    data = _field(shape=(2, 3, 4), seed=9)
    seeds = [vtk_style_vti(tmp_path / "s.vti", data, e, block_size=40).read_bytes()
             for e in VTK_ENCODINGS]  # fmt: skip
    rng = np.random.default_rng(11)
    for i in range(500):
        inserts = [b"=", b"<", b"\n", b"A", b"9" * 12, b"_"]
        (tmp_path / "m.vti").write_bytes(_mutated(seeds[i % len(seeds)], rng, inserts))
        _load_or_value_error(tmp_path / "m.vti")


# -- CLI -------------------------------------------------------------------------------------------
def _args(*argv):
    return cli._parser().parse_args(["render", *argv, "--out", "x.png"])


def test_cli_load_keeps_file_geometry_unless_overridden(tmp_path):
    data = _field()
    arrays = [("PointData", "a", data.reshape(-1, 3)), ("PointData", "b", 2 * data.reshape(-1, 3))]
    path = write_vti(tmp_path / "f.vti", arrays, vectors="a", fmt="binary", compress=True)
    _check(cli._load_field(_args(str(path))), data)
    field = cli._load_field(_args(str(path), "--spacing", "2", "--origin", "1,2,3", "--array", "b"))
    _check(field, 2 * data, (2, 2, 2), (1, 2, 3))
    np.save(tmp_path / "f.npy", data)
    _check(cli._load_field(_args(str(tmp_path / "f.npy"))), data, (1, 1, 1), (0, 0, 0))


def test_cli_render_vti(tmp_path, capsys):
    field = lic3d.datasets.rotation((8, 8, 8))
    arrays = [("PointData", "v", field.data.reshape(-1, 3))]
    path = write_vti(tmp_path / "rot.vti", arrays, shape=(8, 8, 8), fmt="appended")
    out = tmp_path / "rot.png"
    rc = cli.main(
        ["render", str(path), "--out", str(out), "--size", "16", "--lic-steps", "4", "-q"]
    )
    assert rc == 0, capsys.readouterr().err
    with Image.open(out) as image:
        assert image.size == (16, 16)
    two = [*arrays, ("PointData", "w", field.data.reshape(-1, 3))]
    path = write_vti(tmp_path / "two.vti", two, shape=(8, 8, 8), vectors=None)
    assert cli.main(["render", str(path), "--out", str(out), "--size", "16", "-q"]) == 2
    assert "two.vti: 2 3-component point arrays ('v', 'w')" in capsys.readouterr().err
    assert cli.main(["render", "f.vtu", "--out", str(out)]) == 2
    assert "or a .npy, .npz, .vti, .vtk file; got 'f.vtu'" in capsys.readouterr().err
    assert cli.main(["render", str(tmp_path / "missing.vtk"), "--out", str(out)]) == 2
    assert "No such file or directory" in capsys.readouterr().err
