"""``lic3d.load`` against VTK's own reader and ``np.load``: the time to read a vector field.

Run: ``python benchmarks/load_speed.py [--quick] [--repeats N] [--before SRC]``. Writes
``benchmarks/results/load_speed.txt``. Not part of the test suite; about a minute at 256^3.

The field is a seeded random (256, 256, 256, 3) float32 array (64^3 with ``--quick``), written
as a ``.npy`` and as three ``.vti`` files: raw appended data, zlib-compressed appended data and
inline base64 (``format="binary"``). When VTK is importable the ``.vti`` files are written by
``vtkXMLImageDataWriter`` (genuine VTK output: header_type UInt32, zlib blocks of 32 KiB);
without it, by this script in the same layout, and the VTK rows are left out.

Each reader is timed best of ``--repeats`` (5), the readers of a file interleaved so that the
load of other processes falls on all alike; the files are read from the page cache (they have
just been written). Rows:

- ``lic3d.load``: the whole call, a :class:`~lic3d.VectorField` returned;
- ``reader``: the file reader alone (``lic3d.io``'s reader of the format: parse, read, decode,
  inflate, byte order), that is ``lic3d.load`` without ``VectorField``'s validation pass, which
  is timed on its own in ``VectorField(copy=False)``;
- ``VTK``: ``vtkXMLImageDataReader`` ``Update()`` and the vectors as a numpy array
  (``vtk.util.numpy_support.vtk_to_numpy``, a view);
- ``np.load`` for the ``.npy``.

``--before SRC`` also times ``lic3d.load`` of another checkout's ``src`` folder (for example
``/work/main/src``) on the same files, in a subprocess, in the same run.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np
from _report import Report

import lic3d
from lic3d.io import vti
from lic3d.io.numpy_files import _read_npy
from lic3d.io.vti import _read_vti

try:  # optional: the benchmark's reference, never a dependency of lic3d
    from vtkmodules.util import numpy_support
    from vtkmodules.vtkCommonCore import vtkVersion
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader, vtkXMLImageDataWriter
except ImportError:
    numpy_support = None

SPACING = (0.5, 0.25, 2.0)
ORIGIN = (1.0, 2.0, 3.0)
ENCODINGS = {
    "raw": "appended, raw",
    "zlib": "appended, raw, zlib",
    "base64": "inline binary (base64)",
}


def field(n: int) -> np.ndarray:
    return np.random.default_rng(0).standard_normal((n, n, n, 3), dtype=np.float32)


def write_with_vtk(data: np.ndarray, folder: Path) -> dict[str, Path]:
    nz, ny, nx = data.shape[:3]
    image = vtkImageData()
    image.SetDimensions(nx, ny, nz)
    image.SetSpacing(*SPACING)
    image.SetOrigin(*ORIGIN)
    vectors = numpy_support.numpy_to_vtk(data.reshape(-1, 3), deep=1)
    vectors.SetName("velocity")
    image.GetPointData().SetVectors(vectors)
    files = {}
    for key in ENCODINGS:
        writer = vtkXMLImageDataWriter()
        files[key] = folder / f"{key}.vti"
        writer.SetFileName(str(files[key]))
        writer.SetInputData(image)
        if key == "base64":
            writer.SetDataModeToBinary()
        else:
            writer.SetDataModeToAppended()
            writer.EncodeAppendedDataOff()
        if key == "zlib":
            writer.SetCompressorTypeToZLib()
        else:
            writer.SetCompressorTypeToNone()
        if writer.Write() != 1:
            raise RuntimeError(f"vtkXMLImageDataWriter failed to write {files[key]}")
    return files


def write_like_vtk(data: np.ndarray, folder: Path, block: int = 1 << 15) -> dict[str, Path]:
    """The same three files in the layout vtkXMLImageDataWriter writes (UInt32 headers)."""
    nz, ny, nx = data.shape[:3]
    payload = np.ascontiguousarray(data, "<f4").tobytes()
    extent = f"0 {nx - 1} 0 {ny - 1} 0 {nz - 1}"
    files = {}
    for key in ENCODINGS:
        compressor = ' compressor="vtkZLibDataCompressor"' if key == "zlib" else ""
        if key == "zlib":
            blocks = [zlib.compress(payload[i : i + block]) for i in range(0, len(payload), block)]
            words = [len(blocks), block, len(payload) % block, *map(len, blocks)]
            data_bytes = np.array(words, "<u4").tobytes() + b"".join(blocks)
        else:
            data_bytes = np.array([len(payload)], "<u4").tobytes() + payload
        fmt = 'format="binary">\n' if key == "base64" else 'format="appended" offset="0">'
        text = base64.b64encode(data_bytes) if key == "base64" else b""
        head = (
            f'<VTKFile type="ImageData" version="0.1" byte_order="LittleEndian" '
            f'header_type="UInt32"{compressor}>\n'
            f'  <ImageData WholeExtent="{extent}" Origin="{" ".join(map(str, ORIGIN))}" '
            f'Spacing="{" ".join(map(str, SPACING))}" Direction="1 0 0 0 1 0 0 0 1">\n'
            f'    <Piece Extent="{extent}">\n      <PointData Vectors="velocity">\n'
            f'        <DataArray type="Float32" Name="velocity" NumberOfComponents="3" {fmt}'
        ).encode()
        tail = b"\n        </DataArray>\n      </PointData>\n    </Piece>\n  </ImageData>\n"
        if key != "base64":
            tail += b'  <AppendedData encoding="raw">\n   _' + data_bytes + b"\n  </AppendedData>\n"
        files[key] = folder / f"{key}.vti"
        files[key].write_bytes(head + text + tail + b"</VTKFile>\n")
    return files


def read_with_vtk(path: Path) -> np.ndarray:
    reader = vtkXMLImageDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return numpy_support.vtk_to_numpy(reader.GetOutput().GetPointData().GetVectors())


def best_of(calls: dict, repeats: int) -> dict[str, float]:
    """Best wall-clock time of each call, the calls interleaved."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            result = call()
            times[name].append(time.perf_counter() - start)
            del result
    return {name: min(t) for name, t in times.items()}


_BEFORE = """
import json, sys, time
import lic3d
times = {}
for key, path in json.loads(sys.argv[1]).items():
    best = []
    for _ in range(int(sys.argv[2])):
        start = time.perf_counter()
        lic3d.load(path)
        best.append(time.perf_counter() - start)
    times[key] = min(best)
print(json.dumps(times))
"""


def time_before(src: str, files: dict[str, Path], repeats: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": src}
    paths = json.dumps({key: str(path) for key, path in files.items()})
    out = subprocess.run(
        [sys.executable, "-c", _BEFORE, paths, str(repeats)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


def loads() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 64^3 field (smoke test)")
    parser.add_argument("--repeats", type=int, default=5, help="best of this many (5)")
    parser.add_argument("--before", metavar="SRC", help="also time lic3d.load of this src folder")
    args = parser.parse_args()
    n = 64 if args.quick else 256
    vtk_note = f"VTK {vtkVersion.GetVTKVersion()}" if numpy_support else "VTK not installed"
    out = Report("load speed", f"field {n}^3 x 3 float32", vtk_note, quick=args.quick)
    data = field(n)
    out(f"field: {data.nbytes / 2**20:.0f} MiB; times are the best of {args.repeats}, in seconds")
    out(f"zlib blocks inflated on {vti._WORKERS} threads; load average at the start: {loads()}")
    with tempfile.TemporaryDirectory(prefix="lic3d-load-") as tmp:
        folder = Path(tmp)
        start = time.perf_counter()
        files = write_with_vtk(data, folder) if numpy_support else write_like_vtk(data, folder)
        np.save(folder / "f.npy", data)
        files["npy"] = folder / "f.npy"
        writer = "vtkXMLImageDataWriter" if numpy_support else "this script, in VTK's layout"
        out(f".vti files written by {writer} in {time.perf_counter() - start:.1f} s")
        for key, path in files.items():
            loaded = lic3d.load(path)
            if not np.array_equal(loaded.data, data):
                raise AssertionError(f"lic3d.load({path.name}) differs from the data written")
            if key != "npy" and numpy_support is not None:
                if not np.array_equal(read_with_vtk(path).reshape(data.shape), data):
                    raise AssertionError(f"VTK's reader of {path.name} differs from the data")
            del loaded
        before = time_before(args.before, files, args.repeats) if args.before else {}
        out()
        columns = ["file", "MiB", "lic3d.load", "reader", "VTK / np", "load/VTK", "reader/VTK"]
        if before:
            columns += ["before", "before/VTK"]
        out(f"{columns[0]:<34}" + "".join(f"{c:>11}" for c in columns[1:]))
        for key, path in files.items():
            reader = _read_npy if key == "npy" else _read_vti
            calls = {
                "load": lambda path=path: lic3d.load(path),
                "reader": lambda path=path, reader=reader: reader(path, str(path), None),
            }
            if key == "npy":
                calls["reference"] = lambda path=path: np.load(path)
            elif numpy_support is not None:
                calls["reference"] = lambda path=path: read_with_vtk(path)
            times = best_of(calls, args.repeats)
            label = ".npy (np.load)" if key == "npy" else f".vti {ENCODINGS[key]}"
            ref = times.get("reference")
            row = [path.stat().st_size / 2**20, times["load"], times["reader"]]
            cells = [f"{row[0]:>11.0f}", *(f"{t:>11.3f}" for t in row[1:])]
            if ref is None:
                cells += [f"{'-':>11}"] * 3
            else:
                cells += [f"{ref:>11.3f}", f"{times['load'] / ref:>10.2f}x"]
                cells.append(f"{times['reader'] / ref:>10.2f}x")
            if before:
                cells.append(f"{before[key]:>11.3f}")
                cells.append(f"{before[key] / ref:>10.2f}x" if ref else f"{'-':>11}")
            out(f"{label:<34}" + "".join(cells))
        validation = []
        for _ in range(args.repeats):
            mine = data.copy()
            start = time.perf_counter()
            lic3d.VectorField(mine, copy=False)
            validation.append(time.perf_counter() - start)
        out(f"VectorField(copy=False) of the array alone: {min(validation):.3f} s")
    out(f"load average at the end: {loads()} (other jobs share the cores)")
    out()
    out("lic3d.load = reader + VectorField(copy=False); VTK / np: vtkXMLImageDataReader plus")
    out("vtk_to_numpy for the .vti files, np.load for the .npy.")
    print(f"written {out.save('load_speed.txt')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
